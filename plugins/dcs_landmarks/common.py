"""What the landmark nodes share: the landmark set and its place on the ICT head, from params."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from dcsflow import Node, Param, Segmented, SpecError
from dcsflow.face import anchored, ict, landmarks
from dcsflow.face.fit import HeadFitter

SET_PARAMS = (
    Param("landmark_set", "path", None, "landmark set file (default: the built-in MPEG-4 set)"),
    Param("ict_landmarks", "path", None, "the set's vertex on the ICT head per landmark (default: built in)"),
)


def landmark_set(params) -> tuple[landmarks.LandmarkSet, np.ndarray]:
    """The set and the ICT vertex of each of its landmarks; SpecError naming the file otherwise."""
    try:
        return landmarks.set_on_model(params["landmark_set"] or landmarks.DEFAULT_SET,
                                      params["ict_landmarks"] or landmarks.ICT_PLACEMENT, ict.outline()[0])
    except landmarks.LandmarkFileError as e:
        raise SpecError(str(e)) from None


class SegmentedTracker(Node):
    """What both trackers share: they run in segments restarting at frame 0 and at param
    'keyframes' (and at each edited frame, for a tracker that reads the edits journal), and start
    from landmarks.place."""

    journal = "landmarks"

    def footprint(self, params):
        return Segmented()

    def keyframes(self, params):
        return sorted(set(params["keyframes"]) | {0})

    @staticmethod
    def check_start(inputs, lmset: landmarks.LandmarkSet) -> None:
        if inputs["start"].labels and tuple(inputs["start"].labels) != lmset.ids:
            raise SpecError("input 'start' holds another landmark set than this node's param 'landmark_set'")


@functools.lru_cache(maxsize=4)
def fitter(step: int = 4, weight_sigma: float = 0.05) -> HeadFitter:
    """The ICT head, its expressions held to the skull at ears and eye corners (face.anchored),
    fitted through every step-th vertex of the face (ears included)."""
    model = dataclasses.replace(ict.load(), expressions=anchored.expressions())
    return HeadFitter(model, np.arange(0, ict.FACE_VERTICES, step), weight_sigma=weight_sigma)


#: no edit the journal holds is further from the rig's origin than this (a journal written by a
#: tool that checked nothing): 100 m
EDIT_BOUND_MM = 1e5


def frame_edits(ctx, lmset: landmarks.LandmarkSet, frame: int) -> dict[int, np.ndarray]:
    """The journal's edits of a frame as landmark index -> xyz; unknown ids warned about and skipped."""
    out = {}
    for key, xyz in ctx.edits(frame).items():
        if not lmset.has(key):
            ctx.warn(f"edit of landmark '{key}', which the set '{lmset.name}' does not have: ignored", frame)
            continue
        p = np.asarray(xyz, float)
        if p.shape != (3,) or not np.isfinite(p).all() or np.abs(p).max() > EDIT_BOUND_MM:
            raise ValueError(f"frame {frame}: the journal's edit of landmark '{key}' is {xyz}, not a position "
                             f"within {EDIT_BOUND_MM:g} mm of the rig: undo it (dcsflow landmarks undo)")
        out[lmset.index(key)] = p
    return out
