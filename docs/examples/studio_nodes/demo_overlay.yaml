# studio's changes to the demo graph: its own node gates the solved blend-shape weights before
# they go out to Live Link, so that shapes that should rest do rest. Only the gate and the
# Live Link file rerun on a store the demo has filled.
dcsflow: 1
extends: ../../../graphs/demo.yaml
nodes:
  - {id: gated, type: studio.deadband, params: {threshold: 0.02}, inputs: {x: solve.weights}}
override:
  live_link: {inputs: {weights: gated.y}}
