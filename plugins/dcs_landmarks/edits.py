"""``landmarks.edits``: the store's journal of manual corrections merged over a tracker's output."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Port, SpecError
from dcsflow.face import landmarks

from .common import frame_edits


class Edits(Node):
    type = "landmarks.edits"
    version = 1
    doc = ("The landmarks as corrected by hand: every journal edit (dcsflow landmarks edit, the mark-up page) "
           "replaces its landmark at its frame, with confidence 1. Edits are source data kept in the store's "
           "journal; undo them with dcsflow landmarks undo.")
    inputs = (Port("landmarks", "landmarks", "a tracker's landmarks"),
              Port("confidence", "landmarks.confidence", "its confidence", optional=True))
    outputs = (Port("landmarks", "landmarks", "with the edits"),
               Port("confidence", "landmarks.confidence", "1 where edited"))
    journal = "landmarks"

    def specs(self, params, inputs, types):
        lm = inputs["landmarks"]
        if not lm.labels:
            raise SpecError("input 'landmarks' does not name its landmarks: edits need landmark ids")
        conf = inputs.get("confidence")
        spec = type(lm)(lm.n_frames, (lm.frame_shape[0],), "float32", labels=lm.labels)
        if conf is not None and conf.frame_shape != spec.frame_shape:
            raise SpecError(f"input 'confidence' has {conf.frame_shape[0]} landmarks, 'landmarks' {lm.frame_shape[0]}")
        return {"landmarks": lm, "confidence": spec}

    def compute(self, ctx):
        lmset = landmarks.LandmarkSet.from_ids(ctx.labels("landmarks"))
        out = ctx.read("landmarks").copy()
        conf = ctx.read("confidence") if ctx.connected("confidence") else None
        conf = conf.copy() if conf is not None else np.where(np.isfinite(out).all(-1), 1.0, 0.0).astype(np.float32)
        for i, f in enumerate(ctx.frames):
            for k, xyz in frame_edits(ctx, lmset, f).items():
                out[i, k], conf[i, k] = xyz, 1.0
        return {"landmarks": out, "confidence": conf}
