# Landmarks to FAPs only: the synthetic performance's true landmarks through the encoder, beside
# the reference FAPs it must meet (docs/faps.md); the FAPs written as a .fap file and replayed on
# another face (a second identity), as the paper's section 5 has it.
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 250, identity_seed: 3, expression_seed: 1}
  - id: faps
    type: fap.encode
    inputs: {landmarks: performance.landmarks}
    truth: [landmarks]   # the true landmarks, on purpose: the encoder alone, its best case
  - id: fap_file
    type: export.fap
    inputs: {faps: faps.faps, fapu: faps.fapu}
  - id: other_face
    type: synthetic.performance
    params: {frames: 1, identity_seed: 11, identity_sigma: 1.2}
  - id: on_other_face
    type: fap.decode
    inputs: {faps: faps.faps, face: other_face.fapu}
