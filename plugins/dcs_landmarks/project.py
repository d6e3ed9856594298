"""``landmarks.project``: the geometric tracker for model sequences without images (the paper, section 3).

Each frame: the previous frame's landmarks, as one rigid body, are aligned to this frame's scan by
ICP (the head's motion), then each is projected onto the surface and refined locally: a second,
small ICP of its own neighbourhood of landmarks within param 'radius_mm'. No images, no model: it
drifts where the surface slides under the points, which is why it is the baseline the tracker
must beat.
"""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Param, Port
from dcsflow.face import align
from dcsflow.face.surface import Surface

from .common import SET_PARAMS, SegmentedTracker, frame_edits, landmark_set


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
    version = 1
    doc = ("Geometric tracking without images: each frame the previous landmarks are aligned rigidly to the new "
           "scan, then refined in local neighbourhoods and projected onto the surface. Restarts at frame 0 (the "
           "placed landmarks), param 'keyframes' and each manually edited frame.")
    inputs = (Port("scan", "scan", "the scan mesh of each frame"),
              Port("start", "landmarks.frame", "the landmarks placed on the first frame (landmarks.place)"))
    outputs = (Port("landmarks", "landmarks", "landmarks per frame, mm"),
               Port("confidence", "landmarks.confidence", "1 on the scan, falling with how far it had to move"))
    params = (
        Param("keyframes", "list", [], "extra frames to restart at", item_kind="int", min=0, max=10_000_000),
        Param("radius_mm", "float", 25.0, "neighbourhood of the local refinement", min=1.0, max=200.0, units="mm"),
        Param("snap_mm", "float", 3.0, "move landmarks onto the scan when it is this close", min=0.0, max=20.0,
              units="mm"),
    ) + SET_PARAMS

    def specs(self, params, inputs, types):
        lmset, _ = landmark_set(params)
        self.check_start(inputs, lmset)
        n = inputs["scan"].n_frames
        return {"landmarks": FrameSpec(n, (len(lmset.ids), 3), "float32", labels=lmset.ids),
                "confidence": FrameSpec(n, (len(lmset.ids),), "float32", labels=lmset.ids)}

    def compute(self, ctx):
        p = ctx.params
        lmset, _ = landmark_set(p)
        keys = set(ctx.keyframes)
        prev = ctx.state("landmarks")
        prev = prev.astype(np.float64) if prev is not None else None
        start = np.array(ctx.static("start")["xyz"], float)
        n = len(ctx.frames)
        out = np.zeros((n, len(lmset.ids), 3), np.float32)
        conf = np.zeros((n, len(lmset.ids)), np.float32)
        for i, f in enumerate(ctx.frames):
            scan = ctx.read("scan", range(f, f + 1))[0]
            surface = Surface(scan["vertices"], scan["faces"])
            edits = frame_edits(ctx, lmset, f)
            if f in keys:  # a segment starts: from the placed landmarks, never from the one before
                prev = None
            if f == 0:
                points, moved = start.copy(), np.zeros(len(start))
            elif surface.empty:
                if prev is None:
                    raise ValueError(f"frame {f}: keyframe with an empty scan: nothing to start from")
                ctx.warn("the scan is empty: landmarks held from the previous frame, confidence 0", f)
                points, moved = prev.copy(), np.full(len(prev), np.inf)
            else:
                points, moved = follow(surface, start if prev is None else prev, p["radius_mm"], p["snap_mm"])
            for k, xyz in edits.items():
                points[k], moved[k] = xyz, 0.0
            out[i] = points
            conf[i] = np.where(np.isfinite(moved), np.exp(-moved / max(p["snap_mm"], 1e-6)), 0.0)
            prev = points
        return {"landmarks": out, "confidence": conf}
