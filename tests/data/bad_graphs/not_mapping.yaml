# expect: a graph file must be a mapping
# line: 1
- dcsflow: 1
