# expect: param 'separator' = '|' is not allowed: one of ','
# line: 8
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - id: csv
    type: debug.summary
    params: {separator: "|"}
    inputs: {x: src.y}
