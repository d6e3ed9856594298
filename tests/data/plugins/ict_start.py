"""A test plugin: the landmark set on the ICT head's neutral mesh as a tracker's start, placed on
frame 'frame' with confidence 'confidence' (0 by default: what a placement whose checks failed gives)."""

import numpy as np

from dcsflow import Node, Param, Port, StaticSpec, hookimpl
from dcsflow.face import ict, landmarks


class ICTStart(Node):
    type = "test.ict_start"
    doc = "The default set's landmarks on the ICT head's neutral mesh at frame 'frame', confidence 'confidence'."
    inputs = (Port("scan", "scan"),)
    outputs = (Port("keyframe", "landmarks.frame"),)
    params = (Param("frame", "int", 0, min=0, max=100), Param("confidence", "float", 0.0, min=0.0, max=1.0))

    def static_frames(self, params):
        return [params["frame"]]

    def specs(self, params, inputs, types):
        lmset = landmarks.load_set()
        return {"keyframe": StaticSpec(inputs["scan"].n_frames, labels=lmset.ids)}

    def compute_static(self, ctx):
        lmset, vertex_ids = landmarks.set_on_model(landmarks.DEFAULT_SET, landmarks.ICT_PLACEMENT, ict.outline()[0])
        xyz = ict.load().neutral[vertex_ids]
        return {"keyframe": {"frame": ctx.params["frame"], "labels": list(lmset.ids),
                             "xyz": np.round(xyz, 6).tolist(), "confidence": ctx.params["confidence"]}}


@hookimpl
def dcsflow_node_types():
    return [ICTStart]
