# A .fap file read and written again: integers in, integers out, so the bytes are the same on every
# machine. tests/test_demo_exports.py compares them with the digests in fap_bytes.json.
dcsflow: 1
nodes:
  - id: joy
    type: fap.read
    params: {path: ../../../data/fap-files/xface_joy.fap}
  - id: fap_file
    type: export.fap
    inputs: {faps: joy.faps, mask: joy.mask}
