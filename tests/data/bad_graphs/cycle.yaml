# expect: the graph has a cycle: a -> b -> c -> a
# line: 5
dcsflow: 1
nodes:
  - {id: a, type: debug.add, inputs: {a: c.y, b: src.y}}
  - {id: b, type: debug.scale, inputs: {x: a.y}}
  - {id: c, type: debug.scale, inputs: {x: b.y}}
  - {id: src, type: debug.ramp}
