# expect: cannot load plugin '../plugins/interrupts.py': its import raised KeyboardInterrupt
# line: 5
dcsflow: 1
plugins:
  - ../plugins/interrupts.py
nodes:
  - {id: src, type: debug.ramp}
