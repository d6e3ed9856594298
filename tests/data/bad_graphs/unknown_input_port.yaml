# expect: 'debug.scale' has no input port 'z'; inputs: x
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: scaled
    type: debug.scale
    inputs: {z: src.y}
