# expect: cannot load plugin '../plugins/broken.py': ImportError: studio library 'libfx' is missing
# line: 5
dcsflow: 1
plugins:
  - ../plugins/broken.py
nodes:
  - {id: src, type: debug.ramp}
