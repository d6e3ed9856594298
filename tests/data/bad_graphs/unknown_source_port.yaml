# expect: node 'src' (debug.ramp) has no output port 'z'; outputs: y
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    inputs: {x: src.z}
