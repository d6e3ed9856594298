# expect: param 'factor' = 'two' has the wrong type: expected float
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    params: {factor: two}
    inputs: {x: src.y}
