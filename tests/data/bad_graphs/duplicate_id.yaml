# expect: node 'src': duplicate node id (first defined at
# line: 7
dcsflow: 1
nodes:
  - id: src
    type: debug.ramp
  - id: src
    type: debug.ramp
