# expect: key 'params' appears twice in one mapping
# line: 9
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    params: {factor: 2}
    params: {factor: 3}
    inputs: {x: src.y}
