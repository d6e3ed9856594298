# expect: unknown key 'param' (did you mean 'params'?)
# line: 7
dcsflow: 1
nodes:
  - id: src
    type: debug.ramp
    param: {frames: 10}
