# expect: param 'factor' = inf is not a finite number
# line: 6
dcsflow: 1
extends: ../graphs/small.yaml
override:
  scaled: {params: {factor: .inf}}
