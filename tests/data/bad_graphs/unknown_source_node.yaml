# expect: input 'x' refers to unknown node 'scr' (did you mean 'src'?)
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    inputs: {x: scr.y}
