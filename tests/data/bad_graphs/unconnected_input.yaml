# expect: input port 'x' (series) is not connected
# line: 6
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
