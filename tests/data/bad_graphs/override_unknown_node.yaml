# expect: override names a node the graph does not have (did you mean 'scaled'?)
# line: 6
dcsflow: 1
extends: ../graphs/small.yaml
override:
  scaledd: {params: {factor: 3}}
