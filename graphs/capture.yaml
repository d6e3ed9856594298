# A real rig's take, end to end: its take folder (one folder of images per camera and the rig's
# calibration, docs/sources.md) through stereo from every pod, one scan mesh per frame (TSDF
# fusion: everything a pod sees, for the landmarks, and only what two pods see, the cleaner surface
# the conformer snaps onto), coloured from the colour cameras and written out as VRML 2.0 as the
# 3D-DCS did; the MPEG-4 landmark set placed on the first scan, tracked through the take, with any
# manual edits from the store's journal (dcsflow landmarks edit) re-tracked until they rejoin the
# track, then MPEG-4 FAPs as a .fap file; and the ICT head's mesh conformed to every scan (from
# the tracker's fitted head, held to the landmarks, drawn onto the scan by non-rigid ICP), textured
# from the colour cameras (a UDIM atlas per frame), smoothed per vertex through time in the head's frame, and written for 3D packages
# (FBX with a skinned rig, USD, both textured, a PC2 point cache) and, with the FAPs, as a channel
# table for CreaToon; and the ICT expressions' weights solved from the smoothed mesh per frame,
# written as a Live Link Face CSV (ARKit's 52) and as blend-shape rigs in USD (UsdSkel) and FBX.
#
# The take folder is the 'rig' node's param 'folder': give yours in an overlay (docs/sources.md,
# "A studio's own rig, step by step"):
#
#   dcsflow: 1
#   extends: /path/to/dcsflow/graphs/capture.yaml
#   override:
#     rig: {params: {folder: /studio/takes/T042}}
dcsflow: 1
nodes:
  - id: rig
    type: capture.images
    params: {folder: take}
  - id: stereo
    type: stereo.sgbm
    keep: false   # its depth maps and points are only the meshers' input: dropped once the scans are made
    inputs: {mono: rig.mono, colour: rig.colour, calibration: rig.calibration}
  - id: scan
    type: mesh.tsdf
    inputs: {points: stereo.points, depth: stereo.depth, calibration: rig.calibration}
  - id: coloured
    type: texture.scan
    inputs: {scan: scan.scan, colour: rig.colour, calibration: rig.calibration}
  - id: models
    type: export.vrml
    inputs: {scan: scan.scan, colours: coloured.colours}
  - id: place
    type: landmarks.place
    params: {neutral_frame: &neutral_frame 0}   # the take's neutral face: placement, tracking both ways, FAP units
    inputs: {scan: scan.scan, calibration: rig.calibration}
  - id: track
    type: landmarks.track
    params: {neutral_frame: *neutral_frame, segment_frames: &segment_frames 0}   # restarts (graphs/farm.yaml)
    inputs: {colour: rig.colour, calibration: rig.calibration, scan: scan.scan, start: place.keyframe}
  - id: landmarks
    type: landmarks.retrack
    params: {neutral_frame: *neutral_frame, segment_frames: *segment_frames}
    inputs: {colour: rig.colour, calibration: rig.calibration, scan: scan.scan, landmarks: track.landmarks,
             confidence: track.confidence, fit: track.fit, tracks: track.tracks, head: track.head,
             subject: track.subject}
  - id: landmark_table
    type: export.landmarks
    inputs: {landmarks: landmarks.landmarks, confidence: landmarks.confidence}
  - id: faps
    type: fap.encode
    params: {neutral_frame: *neutral_frame}
    inputs: {landmarks: landmarks.landmarks}
  - id: fap_file
    type: export.fap
    inputs: {faps: faps.faps, fapu: faps.fapu}
  - id: conform
    type: conform.nicp
    inputs: {scan: scan.overlap, landmarks: landmarks.landmarks, start: landmarks.head}
  - id: texture
    type: texture.bake
    inputs: {mesh: conform.mesh, topology: conform.topology, colour: rig.colour, calibration: rig.calibration}
    params: {tiles: [1001, 1002]}
  - id: smooth
    type: filter.gaussian
    inputs: {input: conform.mesh, pose: faps.pose}
    params: {sigma: 1.0}
  - id: textures   # the atlases' PNGs, once: fbx and usd name these files (textures/texture.<tile>.<frame>.png)
    type: export.texture
    inputs: {texture: texture.texture, info: texture.info}
  - id: fbx
    type: export.fbx
    inputs: {mesh: smooth.output, topology: conform.topology, landmarks: landmarks.landmarks, pose: faps.pose,
             textures: textures.folder}
  - id: usd
    type: export.usd
    inputs: {mesh: smooth.output, topology: conform.topology, textures: textures.folder}
  - id: point_cache
    type: export.pc2
    inputs: {mesh: smooth.output, topology: conform.topology}
  - id: creatoon
    type: export.creatoon
    inputs: {faps: faps.faps, fapu: faps.fapu}
  - id: solve
    type: blendshapes.solve
    params: {neutral_frame: *neutral_frame}
    inputs: {mesh: smooth.output, pose: faps.pose}
  - id: live_link
    type: export.livelink
    inputs: {weights: solve.weights, pose: solve.pose}
  - id: rig_usd
    type: export.usdskel
    inputs: {shapes: solve.shapes, weights: solve.weights, topology: conform.topology, pose: solve.pose}
  - id: rig_fbx
    type: export.fbx
    inputs: {mesh: smooth.output, topology: conform.topology, shapes: solve.shapes, weights: solve.weights,
             pose: solve.pose}
    params: {rig: blendshapes}
