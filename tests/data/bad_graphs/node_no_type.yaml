# expect: node 'src': missing 'type'
# line: 5
dcsflow: 1
nodes:
  - id: src
    params: {frames: 10}
