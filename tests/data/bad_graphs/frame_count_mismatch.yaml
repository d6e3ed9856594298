# expect: inputs have different frame counts (a: 10, b: 20)
# line: 7
dcsflow: 1
nodes:
  - {id: short, type: debug.ramp, params: {frames: 10}}
  - {id: long, type: debug.ramp, params: {frames: 20}}
  - {id: both, type: debug.add, inputs: {a: short.y, b: long.y}}
