# expect: cannot load plugin '../plugins/exits.py': its import called sys.exit(0)
# line: 5
dcsflow: 1
plugins:
  - ../plugins/exits.py
nodes:
  - {id: src, type: debug.ramp}
