# Passive capture: graphs/capture.yaml for a rig with no projected pattern, whose mono cameras see
# the skin's own texture (pores, freckles, mottling) under even room light. capture.yaml's
# defaults suit projected dots, a texture of a pixel or two everywhere; bare skin has less of it,
# over larger patches, so the matcher needs a wider window and the depth more averaging. Each
# value below was measured on the synthetic rig with its projectors off (docs/sources.md, "A real
# passive rig, step by step", has the figures and the command); only params of capture.yaml's
# nodes are set.
#
# Give the take folder as for capture.yaml, in an overlay of this one:
#
#   dcsflow: 1
#   extends: /path/to/dcsflow/graphs/passive.yaml
#   override:
#     rig: {params: {folder: /studio/takes/T042}}
dcsflow: 1
extends: capture.yaml
override:
  stereo:
    params:
      # A 9 px window holds enough skin texture to match: on the synthetic passive take the scan
      # covers 71-73 % of the face with 5 to 11 px against 67 % with the default 3 px, the surface
      # two pods see grows from 39 % to 55 %, and the wider window keeps growing what conform
      # snaps onto up to 11-15 px at the cost of coverage and accuracy (coverage 68 % at 15 px).
      block_size: 9
      # Passive matches are noisier (about 1.8 mm median depth error at 800 mm against a few
      # tenths with dots): smoothing the disparity over 6 px takes it to 1.45 mm and the scan's
      # median distance to the surface from 1.39 to 1.19 mm; 10 px loses coverage at the edges.
      smooth_px: 6.0
  scan:
    params:
      # A truncation of 8 voxels (8 mm) holds the noisier depth maps of two pods in one band of
      # the fusion, so that their surfaces meet: what two pods see (output 'overlap', which the
      # conformer snaps onto) grows from 56 % to 57 % of the face, the conformer's snapped share
      # from 32 % to 34 %. 2 mm voxels are smoother but lose 5 % of the face.
      truncation_voxels: 8.0
