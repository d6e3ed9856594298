# expect: unknown param 'factr' (did you mean 'factor'?)
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    params: {factr: 3}
    inputs: {x: src.y}
