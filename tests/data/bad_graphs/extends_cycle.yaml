# expect: extends forms a cycle
# line: 0
dcsflow: 1
extends: extends_cycle.yaml
