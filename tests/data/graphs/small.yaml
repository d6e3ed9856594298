dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 45, width: 3}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}}
  - {id: smooth, type: debug.moving_average, params: {radius: 3}, inputs: {x: scaled.y}}
  - {id: acc, type: debug.cumulative, inputs: {x: smooth.y}}
  - {id: csv, type: debug.summary, inputs: {x: acc.y}}
