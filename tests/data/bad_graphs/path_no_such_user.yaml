# expect: param 'file' = '~nosuchuser_dcsflow/x.npy': Could not determine home directory
# line: 5
dcsflow: 1
nodes:
  - {id: src, type: debug.load, params: {file: ~nosuchuser_dcsflow/x.npy}}
