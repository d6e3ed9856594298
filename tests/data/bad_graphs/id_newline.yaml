# expect: node id 'scaled\n' must be a name of letters
# line: 5
dcsflow: 1
nodes:
  - id: "scaled\n"
    type: debug.ramp
