# expect: cannot load plugin 'studio_nodes_that_do_not_exist'
# line: 4
dcsflow: 1
plugins: [studio_nodes_that_do_not_exist]
nodes:
  - {id: src, type: debug.ramp}
