# expect: 'nodes' must be a list of nodes
# line: 4
dcsflow: 1
nodes:
  src: {type: debug.ramp}
