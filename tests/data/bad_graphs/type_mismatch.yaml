# expect: input 'x' takes type 'series' but 'csv.csv' gives 'files'
# line: 10
dcsflow: 1
nodes:
  - {id: src, type: debug.ramp}
  - {id: csv, type: debug.summary, inputs: {x: src.y}}
  - id: scaled
    type: debug.scale
    inputs:
      x: csv.csv
