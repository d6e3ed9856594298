# expect: unknown top-level key 'node' (did you mean 'nodes'?)
# line: 4
dcsflow: 1
node:
  - {id: src, type: debug.ramp}
