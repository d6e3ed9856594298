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
      # a window that holds enough skin texture to match: more of what two pods see, and more for
      # the conformer to snap onto, than the dots' 3 px (docs/sources.md has the figures)
      block_size: 9
      # passive matches are noisier: smoothing the disparity lowers the depth error; much more
      # eats the face's edges
      smooth_px: 6.0
  scan:
    params:
      # a wider band of the fusion holds the noisier depth maps of two pods together, so that
      # their surfaces meet in what two pods see (output 'overlap', which the conformer snaps onto)
      truncation_voxels: 8.0
