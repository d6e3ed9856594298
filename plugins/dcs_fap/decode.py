"""``fap.decode``: FAPs applied to any face's neutral landmarks (the paper, section 5: FAPs drive any face)."""

from __future__ import annotations

from dcsflow import FrameSpec, Node, Port, SpecError
from dcsflow.face import fap


class Decode(Node):
    type = "fap.decode"
    version = 1
    doc = ("Animated landmarks and head pose of a face from FAPs: each FAP moves its feature point along its axis "
           "by the value times the face's own FAP unit; head rotation (FAPs 48-50) turns about the face's pivot. "
           "The face is a neutral-face measurement (the fapu output of fap.encode or synthetic.performance).")
    inputs = (Port("faps", "faps", "FAP values per frame"),
              Port("face", "fapu", "the neutral face to animate"))
    outputs = (Port("landmarks", "landmarks", "the face's landmarks per frame, mm"),
               Port("pose", "pose", "head pose per frame: rotation about the pivot"))

    def specs(self, params, inputs, types):
        n = inputs["faps"].n_frames
        labels = inputs["face"].labels
        if not labels:
            raise SpecError("input 'face' does not name its landmarks (connect the fapu output of fap.encode "
                            "or of synthetic.performance)")
        return {"landmarks": FrameSpec(n, (len(labels), 3), "float32", labels=labels),
                "pose": FrameSpec(n, (4, 4), "float64")}

    def compute(self, ctx):
        neutral, lmset = fap.NeutralFace.from_json(ctx.static("face"))
        world, pose = fap.decode(ctx.read("faps"), neutral.mask, neutral, lmset)
        return {"landmarks": world.astype("float32"), "pose": pose}
