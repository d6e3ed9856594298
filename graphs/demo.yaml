# The main job: a synthetic take of the ICT head, end to end through what dcsflow has:
# a performance, the 4-pod rig that films it, stereo from every pod, one scan mesh per frame
# (TSDF fusion of the pods' depth maps), written out as VRML 2.0 as the 3D-DCS did.
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 50, identity_seed: 3, expression_seed: 0}
  - id: rig
    type: synthetic.rig
    inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}
  - id: stereo
    type: stereo.sgbm
    inputs: {mono: rig.mono, colour: rig.colour, calibration: rig.calibration}
  - id: scan
    type: mesh.tsdf
    inputs: {points: stereo.points, depth: stereo.depth, calibration: rig.calibration}
  - id: models
    type: export.vrml
    inputs: {scan: scan.scan}
