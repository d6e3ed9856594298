"""What the landmark nodes share: the landmark set and its place on the ICT head, from params."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from dcsflow import Node, Outward, Param, SpecError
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


UNTRUSTED_KEYFRAME = Param(
    "untrusted_keyframe", "str", "zero", "what the frames tracked from a start placed with confidence 0 (one "
    "whose placement checks failed, landmarks.place) get: 'zero', confidence 0 and a warning naming the frames; "
    "'fail', a failed item naming the node and the frame", choices=("zero", "fail"))


def start_trust(ctx, frames: range) -> float:
    """1 for frames tracked from a trusted start (input 'start'), 0 for one placed with confidence 0:
    then a warning naming ``frames``, or with param 'untrusted_keyframe' 'fail' a ValueError naming
    the start's frame. A start that gives no confidence (landmarks.read's: a person's or another
    tool's) is trusted."""
    start = ctx.static("start")
    if float(start.get("confidence", 1.0)) > 0:
        return 1.0
    k, last = int(start["frame"]), frames.stop - 1
    if ctx.params["untrusted_keyframe"] == "fail":
        raise ValueError(f"frame {k}: the landmarks placed there (input 'start') have confidence 0: frames "
                         f"{frames.start}-{last} are not tracked from them (param 'untrusted_keyframe' is 'fail')")
    ctx.warn(f"the landmarks placed on frame {k} have confidence 0: frames {frames.start}-{last} tracked from them "
             "get confidence 0", frames.start, {"keyframe": k, "frames": [frames.start, last]})
    return 0.0


NEUTRAL_FRAME = Param(
    "neutral_frame", "int", 0, "the take's neutral frame: the landmarks are placed on it, tracked from it forwards "
    "to the end and backwards to frame 0, and the FAP units measured on it; one value for the graph's nodes "
    "(a YAML anchor, docs/landmarks.md)", min=0, max=10_000_000)


def check_neutral_frame(params, n_frames: int) -> None:
    """SpecError (a graph error before anything runs) when param 'neutral_frame' is outside the take."""
    if params["neutral_frame"] >= n_frames:
        raise SpecError(f"param 'neutral_frame' = {params['neutral_frame']}, but the take has {n_frames} frames "
                        f"(0 to {n_frames - 1})")


class SegmentedTracker(Node):
    """What the trackers share: they run outward from the neutral frame (forwards after it,
    backwards before it) in segments restarting at param 'keyframes' (and at each edited frame,
    for a tracker that reads the edits journal), and start from landmarks.place."""

    journal = "landmarks"

    def footprint(self, params):
        return Outward(params["neutral_frame"])

    def keyframes(self, params):
        return sorted(set(params["keyframes"]) | {params["neutral_frame"]})

    @staticmethod
    def check_start_frame(start: dict, neutral: int) -> None:
        """ValueError when the start was placed on another frame than param 'neutral_frame'."""
        if int(start["frame"]) != neutral:
            raise ValueError(f"input 'start' places the landmarks on frame {start['frame']}, param 'neutral_frame' "
                             f"is {neutral}: give the placement and the tracker the same neutral frame")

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


def edited_frames(ctx) -> list[int]:
    """The frames whose journal edits the item reads."""
    return [f for f in range(ctx.n_frames) if ctx.edits(f)]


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
