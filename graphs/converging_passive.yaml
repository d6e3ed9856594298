# A passive rig of converging cameras close to the face: graphs/passive.yaml for cameras turned in
# on a face 400-600 mm away (three 1024x1024 colour cameras in a row 115 mm apart, the side ones
# turned in 20 degrees, each neighbouring pair a pod), with the studio's wall a few metres behind.
# Only params of capture.yaml's nodes are set; each value was measured on the synthetic rig filming
# such a take (benchmark stereo.real_rig; docs/sources.md, "A real passive rig, step by step"): the
# depth range on the row of three cameras itself, the other values' sweeps (their figures below) on
# two pods of two cameras each, 115 mm apart and turned in 10 degrees, that stood in for it.
#
# Give the take folder as for capture.yaml, in an overlay of this one:
#
#   dcsflow: 1
#   extends: /path/to/dcsflow/graphs/converging_passive.yaml
#   override:
#     rig: {params: {folder: /studio/takes/T042}}
dcsflow: 1
extends: passive.yaml
override:
  stereo:
    params:
      # near_mm and far_mm are left to be found (capture.yaml's 'auto'): the nearest cluster of the
      # features matched is the face's (400-675 mm in one pod, 375-680 in the other, the head's true
      # depths 430-655), the wall 2 m behind it another, left out; the fixed 350-750 covered 87.4 %
      # of the seen face, the range found 87.6 % (2 frames)
      # skin in focus at 0.34 mm a pixel shows pores and freckles a pixel or two across (the
      # synthetic rig's skin_detail): a 7 px window holds enough of them and reaches less far
      # across the face's edges than passive.yaml's 9 (13 px: 75.4 % of the seen face covered,
      # 9: 78.3 %, 7: 79.1 %, 5: 79.1 %)
      block_size: 7
      # the WLS filter's confidence taken at the depth edges it finds too: the temples and the
      # sides of the nose, seen obliquely, are what it marks as edges (radius 1: 79.1 % covered,
      # 0: 82.7 %)
      edge_radius: 0
      # the skin's own detail matches more precisely than the albedo's blotches: less smoothing
      # keeps more of the face's edges (passive.yaml's 6 px: 82.7 % covered, 3 px: 83.4 %)
      smooth_px: 3.0
      # the wall lies beyond the disparities searched, so what the matcher finds there is the best
      # of wrong matches, scattered in small patches: dropping patches of under 2000 px that
      # disagree with their neighbours makes it a hole (14.8 % of the wall's pixels had a false
      # depth, 0.15 % with it)
      speckle_window: 2000
      speckle_range: 2
