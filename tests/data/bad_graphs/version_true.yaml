# expect: graph format version True is not supported
# line: 3
dcsflow: true
nodes:
  - {id: src, type: debug.ramp}
