# expect: graph format version 7 is not supported
# line: 3
dcsflow: 7
nodes:
  - {id: src, type: debug.ramp}
