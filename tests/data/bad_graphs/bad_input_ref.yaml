# expect: input 'x' = 'src' must be written 'node.port'
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    inputs: {x: src}
