# expect: node id 'my.src' must be a name
# line: 5
dcsflow: 1
nodes:
  - {id: my.src, type: debug.ramp}
