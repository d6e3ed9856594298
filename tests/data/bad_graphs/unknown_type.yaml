# expect: unknown node type 'debug.scal' (closest: debug.scale
# line: 7
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scal
    inputs: {x: src.y}
