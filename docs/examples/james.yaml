# The ICT head conformed by conform.nicp to menpo3d's "james" scan (data/menpo3d-james,
# BSD-3) through its annotated iBUG landmarks, the jaw contour left out (docs/conform.md):
#   dcsflow run docs/examples/james.yaml --store james.dcs
#   dcsflow plot fit james.dcs --node conform -o docs/img/conform_james.png
dcsflow: 1
nodes:
  - id: scan
    type: capture.models
    params: {folder: ../../data/menpo3d-james}
  - id: landmarks
    type: landmarks.read
    params:
      path: ../../data/menpo3d-james/james.ljson
      drop: [ibug_00, ibug_01, ibug_02, ibug_03, ibug_04, ibug_05, ibug_06, ibug_07, ibug_08, ibug_09, ibug_10,
             ibug_11, ibug_12, ibug_13, ibug_14, ibug_15, ibug_16]
    inputs: {scan: scan.scan}
  - id: conform
    type: conform.nicp
    params: {generic_landmarks: ../../dcsflow/face/data/ict_ibug68.yaml}
    inputs: {scan: scan.scan, landmarks: landmarks.landmarks}
