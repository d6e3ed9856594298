# The passive preset (graphs/passive.yaml) on a short synthetic take filmed without a pattern: the
# rig of graphs/demo.yaml with its projectors off and the room light raised, so that the mono
# cameras see the skin's albedo (its mottling, freckles, brows and lips) and nothing else.
# tests/test_passive.py measures its scans against the synthetic truth, and those of the same
# take with capture.yaml's defaults.
dcsflow: 1
extends: ../../../graphs/passive.yaml
frame_chunk: 3
override:
  rig:
    type: synthetic.rig
    inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}
    params:
      projector_power: 0.0   # no pattern
      ambient: 0.8           # even room light: the skin's grey level about 130 DN, as a real passive rig exposes it
  texture:
    params: {camera_colour_space: linear}   # synthetic.rig's colour cameras record linear light
  coloured:
    params: {camera_colour_space: linear}
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 6, identity_seed: 3, expression_seed: 0}
