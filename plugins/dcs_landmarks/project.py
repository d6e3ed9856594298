"""``landmarks.project``: the geometric tracker for model sequences without images (the paper, section 3).

Outward from the neutral frame (param 'neutral_frame', where the landmarks were placed): forwards
to the end and backwards to frame 0. Each frame: the landmarks of the frame before it in that order,
as one rigid body, are aligned to this frame's scan by ICP (the head's motion), then each is projected onto the surface and refined locally: a second,
small ICP of its own neighbourhood of landmarks within param 'radius_mm'. No images, no model: it
drifts where the surface slides under the points, which is why it is the baseline the tracker
must beat.
"""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Param, Port
from dcsflow.face import align
from dcsflow.face.surface import Surface

from .common import (NEUTRAL_FRAME, SET_PARAMS, UNTRUSTED_KEYFRAME, SegmentedTracker, check_neutral_frame,
                     edited_frames, frame_edits, landmark_set, start_trust)


def follow(surface: Surface, previous: np.ndarray, radius: float, snap_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Landmarks [L, 3] of the previous frame carried onto this frame's surface, and the distance
    each had to move onto it at the end (inf where the scan is too far)."""
    ok = np.isfinite(previous).all(1)
    R, t, _ = align.rigid_icp(surface, previous[ok], np.eye(3), np.zeros(3), iterations=15, max_distance=10.0)
    moved = previous @ R.T + t
    out = moved.copy()
    for i in np.flatnonzero(ok):
        near = ok & (np.linalg.norm(moved - moved[i], axis=1) <= radius)
        if near.sum() >= 3:
            Ri, ti, _ = align.rigid_icp(surface, moved[near], np.eye(3), np.zeros(3), iterations=5, max_distance=4.0)
            out[i] = Ri @ moved[i] + ti
    return align.snap(surface, out, snap_mm)


class Project(SegmentedTracker):
    type = "landmarks.project"
    version = 2
    doc = ("Geometric tracking without images: each frame the previous landmarks are aligned rigidly to the new "
           "scan, then refined in local neighbourhoods and projected onto the surface. Starts at param 'neutral_frame' "
           "(the placed landmarks), forwards after it and backwards before it, restarting at param 'keyframes' and "
           "each manually edited frame. Landmarks placed with confidence 0 give every frame tracked from them "
           "confidence 0 (edited landmarks aside), or fail (param 'untrusted_keyframe').")
    inputs = (Port("scan", "scan", "the scan mesh of each frame"),
              Port("start", "landmarks.frame", "the landmarks placed on the neutral frame (landmarks.place)"))
    outputs = (Port("landmarks", "landmarks", "landmarks per frame, mm"),
               Port("confidence", "landmarks.confidence", "1 on the scan, falling with how far it had to move; 0 "
                    "from a start placed with confidence 0"))
    params = (
        NEUTRAL_FRAME,
        Param("keyframes", "list", [], "extra frames to restart at", item_kind="int", min=0, max=10_000_000),
        Param("radius_mm", "float", 25.0, "neighbourhood of the local refinement", min=1.0, max=200.0, units="mm"),
        Param("snap_mm", "float", 3.0, "move landmarks onto the scan when it is this close", min=0.0, max=20.0,
              units="mm"),
        UNTRUSTED_KEYFRAME,
    ) + SET_PARAMS

    def specs(self, params, inputs, types):
        lmset, _ = landmark_set(params)
        self.check_start(inputs, lmset)
        n = inputs["scan"].n_frames
        check_neutral_frame(params, n)
        return {"landmarks": FrameSpec(n, (len(lmset.ids), 3), "float32", labels=lmset.ids),
                "confidence": FrameSpec(n, (len(lmset.ids),), "float32", labels=lmset.ids)}

    def compute(self, ctx):
        p = ctx.params
        lmset, _ = landmark_set(p)
        fp = self.footprint(p)
        keyframes = sorted(set(self.keyframes(p)) | set(edited_frames(ctx)))
        keys = set(fp.keys(keyframes))
        start = np.array(ctx.static("start")["xyz"], float)
        self.check_start_frame(ctx.static("start"), p["neutral_frame"])
        trust = start_trust(ctx, ctx.frames)
        a, n = ctx.frames.start, len(ctx.frames)
        out = np.zeros((n, len(lmset.ids), 3), np.float32)
        conf = np.zeros((n, len(lmset.ids)), np.float32)
        for walk in fp.walks(a, ctx.frames.stop, keyframes):
            prev = ctx.state("landmarks") if walk.step == 1 and walk.start == a else None
            prev = prev.astype(np.float64) if prev is not None else None
            for f in walk:
                points, moved = self._frame(ctx, f, None if f in keys else prev, start, lmset)
                if f in ctx.frames:
                    out[f - a] = points
                    conf[f - a] = trust * np.where(np.isfinite(moved), np.exp(-moved / max(p["snap_mm"], 1e-6)), 0.0)
                    for k in frame_edits(ctx, lmset, f):
                        conf[f - a, k] = 1.0
                prev = points
        return {"landmarks": out, "confidence": conf}

    @staticmethod
    def _frame(ctx, f: int, prev, start: np.ndarray, lmset) -> tuple[np.ndarray, np.ndarray]:
        """A frame's landmarks and how far each moved onto its scan: from the frame before it in
        the walk (``prev``), or at a keyframe (``prev`` None) from the placed landmarks; then the
        frame's edits."""
        p = ctx.params
        scan = ctx.read("scan", range(f, f + 1))[0]
        surface = Surface(scan["vertices"], scan["faces"])
        if f == p["neutral_frame"]:
            points, moved = start.copy(), np.zeros(len(start))
        elif surface.empty:
            if prev is None:
                raise ValueError(f"frame {f}: keyframe with an empty scan: nothing to start from")
            ctx.warn("the scan is empty: landmarks held from the neighbouring frame, confidence 0", f)
            points, moved = prev.copy(), np.full(len(prev), np.inf)
        else:
            points, moved = follow(surface, start if prev is None else prev, p["radius_mm"], p["snap_mm"])
        for k, xyz in frame_edits(ctx, lmset, f).items():
            points[k], moved[k] = xyz, 0.0
        return points, moved
