# expect: extends a file that does not exist
# line: 4
dcsflow: 1
extends: no_such_base.yaml
override:
  src: {params: {frames: 10}}
