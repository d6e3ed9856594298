# expect: unknown node type 'stereo.nope'
# line: 6
dcsflow: 1
extends: ../graphs/small.yaml
override:
  smooth: {type: stereo.nope}
