# The main job: a synthetic take of the ICT head through the whole of graphs/capture.yaml: a
# performance, and the 4-pod rig that films it in place of a real rig's take folder.
dcsflow: 1
extends: capture.yaml
override:
  rig:
    type: synthetic.rig
    inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}
  texture:
    params: {camera_colour_space: linear}   # synthetic.rig's colour cameras record linear light
  coloured:
    params: {camera_colour_space: linear}
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 50, identity_seed: 3, expression_seed: 0}
