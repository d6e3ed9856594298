"""What the landmark nodes share: the landmark set and its place on the ICT head, from params."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from dcsflow import Param, SpecError
from dcsflow.face import anchored, ict, landmarks
from dcsflow.face.fit import HeadFitter

SET_PARAMS = (
    Param("landmark_set", "path", None, "landmark set file (default: the built-in MPEG-4 set)"),
    Param("ict_landmarks", "path", None, "the set's vertex on the ICT head per landmark (default: built in)"),
)


def landmark_set(params) -> tuple[landmarks.LandmarkSet, np.ndarray]:
    """The set and the ICT vertex of each of its landmarks; SpecError naming the file otherwise."""
    try:
        lmset = landmarks.load_set(params["landmark_set"] or landmarks.DEFAULT_SET)
        placement = landmarks.load_placement(params["ict_landmarks"] or landmarks.ICT_PLACEMENT,
                                             len(ict.load().neutral))
        landmarks.check_placement(lmset, placement)
        return lmset, placement.vertex_ids(lmset)
    except landmarks.LandmarkFileError as e:
        raise SpecError(str(e)) from None


@functools.lru_cache(maxsize=4)
def fitter(step: int = 4, weight_sigma: float = 0.05) -> HeadFitter:
    """The ICT head, its expressions held to the skull at ears and eye corners (face.anchored),
    fitted through every step-th vertex of the face (ears included)."""
    model = dataclasses.replace(ict.load(), expressions=anchored.expressions())
    return HeadFitter(model, np.arange(0, ict.FACE_VERTICES, step), weight_sigma=weight_sigma)


def frame_edits(ctx, lmset: landmarks.LandmarkSet, frame: int) -> dict[int, np.ndarray]:
    """The journal's edits of a frame as landmark index -> xyz; unknown ids warned about and skipped."""
    out = {}
    for key, xyz in ctx.edits(frame).items():
        if not lmset.has(key):
            ctx.warn(f"edit of landmark '{key}', which the set '{lmset.name}' does not have: ignored", frame)
            continue
        out[lmset.index(key)] = np.asarray(xyz, float)
    return out
