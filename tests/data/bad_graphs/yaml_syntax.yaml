# expect: not valid YAML
# line: 6
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp
  - id: x
