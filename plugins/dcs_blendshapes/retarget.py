"""``blendshapes.retarget``: solved weights played on another face's shapes. Weights are matched to
the target's shapes by name (dcsflow.face.arkit: ARKit and ICT names meet, split shapes combined
or spread), so a capture solved on the ICT expressions drives any rig named after ARKit."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face import arkit, headpose

from .common import SHAPE_PARAMS, outline, shape_set


class Retarget(Node):
    type = "blendshapes.retarget"
    version = 1
    doc = ("Plays blend-shape weights on a target face's shapes (the ICT expressions on an identity of the ICT "
           "head, a folder of OBJ targets or an FBX's shapes), matched by name: the target's mesh per frame, in "
           "the head pose given, with its topology, shapes and weights for the exporters.")
    inputs = (
        Port("weights", "series", "each source shape's weight per frame, named (blendshapes.solve, blendshapes.read)"),
        Port("pose", "pose", "the head pose per frame, to put the target's head in; else it stays at rest",
             optional=True),
    )
    outputs = (
        Port("mesh", "mesh.sequence", "the target's vertices per frame, mm"),
        Port("topology", "mesh.topology", "the target's faces (and UVs)"),
        Port("shapes", "mesh.shapes", "the target's shapes (deltas) and neutral"),
        Port("weights", "series", "each target shape's weight per frame, named by the target's shapes"),
    )
    params = SHAPE_PARAMS + (
        Param("identity_weights", "list", [], "for shapes 'ict': the target's identity weights (first ones of "
              "the ICT head's identities); none: the generic head", item_kind="float", min=-5.0, max=5.0),
    )

    def _target(self, params):
        return shape_set(params, tuple(float(v) for v in params["identity_weights"]))

    def specs(self, params, inputs, types):
        spec = inputs["weights"]
        if len(spec.frame_shape) != 1 or not spec.labels:
            raise SpecError("input 'weights' must be one value per shape a frame, named by the shapes")
        names, n_vertices = outline(params)
        mapping, unmatched = arkit.matrix(spec.labels, names)
        if not mapping.any():
            raise SpecError(f"no shape of input 'weights' ({', '.join(spec.labels[:4])}, ...) matches a shape of "
                            f"{params['shapes']} ({', '.join(names[:4])}, ...) by name")
        n = spec.n_frames
        return {"mesh": FrameSpec(n, (n_vertices, 3), "float32"), "topology": StaticSpec(n),
                "shapes": StaticSpec(n, labels=names),
                "weights": FrameSpec(n, (len(names),), "float32", labels=names)}

    def compute_static(self, ctx):
        target = self._target(ctx.params)
        _, unmatched = arkit.matrix(ctx.labels("weights"), target.names)
        if unmatched:
            ctx.warn(f"no source shape drives the target's {unmatched}: they stay 0")
        return {"topology": target.topology(),
                "shapes": {"deltas": target.deltas, "neutral": target.neutral.astype(np.float32)}}

    def compute(self, ctx):
        target = self._target(ctx.params)
        mapping, _ = arkit.matrix(ctx.labels("weights"), target.names)
        weights = np.clip(np.nan_to_num(ctx.read("weights").astype(np.float64)) @ mapping, 0.0, 1.0)
        flat = target.deltas.reshape(len(target.names), -1)
        mesh = target.neutral[None] + (weights @ flat).reshape(len(weights), -1, 3)
        if ctx.connected("pose"):
            mesh = headpose.from_head(mesh, ctx.read("pose"))
        return {"mesh": mesh.astype(np.float32), "weights": weights.astype(np.float32)}
