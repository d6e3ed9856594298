# expect: is not a Python file (.py) nor a package folder
# line: 5
dcsflow: 1
plugins:
  - ../plugins/notes.txt
nodes:
  - {id: src, type: debug.ramp}
