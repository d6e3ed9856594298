# The demo graph on 6 frames: every node of it runs and every exporter writes, in about a minute.
# tests/test_demo_exports.py reads each of its exports back with a reader of its own and compares
# it with the store arrays it was written from.
dcsflow: 1
extends: ../../../graphs/demo.yaml
override:
  performance: {params: {frames: 6}}
  texture: {params: {size: 256}}    # the same code on a sixteenth of the texels
