# expect: param 'file': file not found:
# line: 7
dcsflow: 1
nodes:
  - id: src
    type: debug.load
    params: {file: no_such_take.npy}
