# The demo with the scans' detail finer than the head's mesh: each frame's displacement map of the
# smoothed head against its scan (texture.displacement, the head's two UDIM tiles), written as
# OpenEXR (export.maps, maps/), and the USD's and FBX's textured materials displaced by it
# (docs/textures.md, "Displacement maps"). On the demo's store only these nodes run:
#
#   dcsflow run graphs/displaced.yaml --store demo.dcs --out demo-out
dcsflow: 1
extends: demo.yaml
override:
  usd: {inputs: {maps: maps.folder}}
  fbx: {inputs: {maps: maps.folder}}
nodes:
  - id: displacement
    type: texture.displacement
    inputs: {mesh: smooth.output, topology: conform.topology, scan: scan.overlap}
    params: {tiles: [1001, 1002]}
  - id: maps
    type: export.maps
    inputs: {displacement: displacement.displacement, mask: displacement.mask, info: displacement.info}
