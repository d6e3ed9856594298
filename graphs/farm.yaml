# graphs/capture.yaml for a farm: the tracker restarts every 10 s of take (250 frames at 25 fps),
# so that a long take's landmarks are tracked in parallel segments rather than one chain from the
# neutral frame to the end (docs/farm.md, "A farm past this machine"). Each segment starts from the
# neutral frame's fit of the head, fitted onto its first frame's scan (docs/landmarks.md, Restarts).
#
#   dcsflow: 1
#   extends: /path/to/dcsflow/graphs/farm.yaml
#   override:
#     rig: {params: {folder: /studio/takes/T042}}
dcsflow: 1
extends: capture.yaml
override:
  track: {params: {segment_frames: &segment_frames 250}}
  landmarks: {params: {segment_frames: *segment_frames}}   # the re-track restarts where the track does
