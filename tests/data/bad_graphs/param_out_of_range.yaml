# expect: param 'radius' = -1 is out of range: allowed int in [0, 10000]
# line: 10
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: smooth
    type: debug.moving_average
    inputs: {x: src.y}
    params:
      radius: -1
