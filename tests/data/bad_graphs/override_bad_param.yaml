# expect: param 'radius' = 1.5 has the wrong type: expected int in [0, 10000]
# line: 6
dcsflow: 1
extends: ../graphs/small.yaml
override:
  smooth: {params: {radius: 1.5}}
