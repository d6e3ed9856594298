# expect: param 'factor' = nan is not a finite number
# line: 6
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - {id: scaled, type: debug.scale, params: {factor: .nan}, inputs: {x: src.y}}
