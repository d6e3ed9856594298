# expect: missing format header 'dcsflow: 1'
# line: 3
nodes:
  - {id: src, type: debug.ramp}
