"""``mesh.from_sequence``: a fixed-topology mesh sequence as one scan mesh per frame.

For takes that arrive as a mesh cache from another tool (or the synthetic performance's true
mesh), so the landmark trackers and the conformer, which work on scans, can run on them.
"""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Port, RaggedSpec, SpecError


class FromSequence(Node):
    type = "mesh.from_sequence"
    version = 1
    doc = ("A fixed-topology mesh sequence as a scan mesh per frame (the same faces every frame), with the "
           "per-vertex colours if given, grey otherwise.")
    inputs = (Port("mesh", "mesh.sequence", "vertex positions per frame, mm"),
              Port("topology", "mesh.topology", "its faces"),
              Port("colours", "mesh.colours", "an RGB colour per vertex", optional=True))
    outputs = (Port("scan", "scan", "the mesh of each frame as a scan"),)

    def specs(self, params, inputs, types):
        return {"scan": RaggedSpec(inputs["mesh"].n_frames)}

    def compute(self, ctx):
        faces = np.asarray(ctx.static("topology")["faces"], np.int32)
        verts = ctx.read("mesh")
        if faces.size and faces.max() >= verts.shape[1]:
            raise SpecError(f"the topology's faces refer to vertex {faces.max()}, the mesh has {verts.shape[1]}")
        rgb = (np.asarray(ctx.static("colours"), np.uint8) if ctx.connected("colours")
               else np.full((verts.shape[1], 3), 200, np.uint8))
        if len(rgb) != verts.shape[1]:
            raise SpecError(f"input 'colours' has {len(rgb)} colours for {verts.shape[1]} vertices")
        return {"scan": [{"vertices": v, "faces": faces, "rgb": rgb} for v in verts]}
