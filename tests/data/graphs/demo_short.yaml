# The demo graph on 6 frames: every node of it runs and every exporter writes, in about a minute.
# tests/test_golden_exports.py checks its exports against tests/data/golden/demo_short.json.
dcsflow: 1
extends: ../../../graphs/demo.yaml
override:
  performance: {params: {frames: 6}}
  texture: {params: {size: 256}}    # the same code on a sixteenth of the texels
