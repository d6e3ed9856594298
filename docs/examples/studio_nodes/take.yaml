# A take that uses the production's node next to the built-in ones.
dcsflow: 1
nodes:
  - {id: channels, type: debug.ramp, params: {frames: 60, width: 4}}
  - {id: gated, type: studio.deadband, params: {threshold: 0.5}, inputs: {x: channels.y}}
  - {id: report, type: debug.summary, inputs: {x: gated.y}}
