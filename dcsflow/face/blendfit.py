"""Blend-shape weights that explain tracked points: per frame, the head pose taken out, the weights
in [0, 1] of a shape set's targets that best reproduce the points' displacement from the subject's
neutral (dcsflow.face.bounded), and the fit's RMS residual.

The points are any rows of the set's mesh: every vertex of a region (a conformed mesh) or the
landmark vertices. The subject's neutral is a frame of the capture, so the set's own neutral only
gives the orientation of its targets (a rigid fit of it to the subject's). With no pose given,
the pose is fitted to the neutral; either way it is then refined ``rounds`` times against the
posed model (neutral + weighted targets), so the expression does not leak into the pose: a small
rotation and shift are solved together with the weights, applied, and the solve repeated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import bounded, headpose
from .shapeset import ShapeSet

VISIBLE_MM = 0.2  # a target that moves no fitted row further than this cannot be seen: its weight is 0


@dataclass(frozen=True)
class Basis:
    active: np.ndarray      # [S] bool: the targets fitted (the rest stay 0)
    neutral: np.ndarray     # [R, 3] the subject's neutral rows, in the head's frame, mm
    deltas: np.ndarray      # [A, R, 3] the active targets at the rows, in the head's frame
    columns: np.ndarray     # [6 + A, R * 3]: a small rotation and shift of the neutral, then the targets
    gram: np.ndarray        # [6 + A, 6 + A]

    def restrict(self, keep: np.ndarray) -> "Basis":
        """The basis on some of its rows ([R] bool)."""
        return _basis(self.active, self.neutral[keep], self.deltas[:, keep])


def _basis(active: np.ndarray, neutral: np.ndarray, deltas: np.ndarray) -> Basis:
    centred = neutral - neutral.mean(0)
    axes = np.eye(3)
    turn = np.stack([np.cross(axes[k], centred) for k in range(3)])
    shift = np.broadcast_to(axes[:, None, :], (3, len(neutral), 3))
    columns = np.concatenate([turn, shift, deltas]).reshape(6 + len(deltas), -1)
    return Basis(active, neutral, deltas, columns, columns @ columns.T)


def orientation(shapes: ShapeSet, rows: np.ndarray, neutral: np.ndarray, rounds: int = 5) -> np.ndarray:
    """The rotation [3, 3] taking the set's frame to the subject's: the set's neutral rows rigidly
    fitted to the subject's neutral rows [R, 3]. Where the set has identity shapes, the fit
    alternates with a least-squares fit of them, so that the subject's own proportions do not tilt
    the answer (a rigid fit of one face to another is off by a degree or two)."""
    target = np.asarray(neutral, np.float64)[None]
    base = shapes.neutral[rows]
    pose = headpose.fit_poses(base, target)
    if shapes.identities is None:
        return pose[0, :3, :3]
    basis = shapes.identities[:, rows].reshape(len(shapes.identities), -1).astype(np.float64)
    for _ in range(rounds):
        local = headpose.to_head(target, pose)[0]
        amounts = np.linalg.lstsq(basis.T, (local - base).ravel(), rcond=None)[0]
        pose = headpose.fit_poses(base + (amounts @ basis).reshape(-1, 3), target)
    return pose[0, :3, :3]


def make_basis(shapes: ShapeSet, rows: np.ndarray, neutral: np.ndarray) -> Basis:
    """The fit's basis for the rows [R] (vertex ids) of a subject whose neutral rows are [R, 3]."""
    rot = orientation(shapes, rows, neutral)
    return from_rotated(shapes.deltas[:, rows].astype(np.float64) @ rot.T, neutral)


def from_rotated(deltas: np.ndarray, neutral: np.ndarray) -> Basis:
    """The basis of targets already in the subject's frame [S, R, 3] and its neutral rows [R, 3]."""
    deltas = np.asarray(deltas, np.float64)
    active = np.linalg.norm(deltas, axis=2).max(1) > VISIBLE_MM
    return _basis(active, np.asarray(neutral, np.float64), deltas[active])


def _small_motion(step: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Poses [F, 4, 4] of small rotations (axis-angle [F, 3]) about centre and shifts [F, 3]."""
    angle = np.linalg.norm(step[:, :3], axis=1)
    axis = step[:, :3] / np.maximum(angle, 1e-15)[:, None]
    k = np.zeros((len(step), 3, 3))
    k[:, [2, 0, 1], [1, 2, 0]] = axis
    k[:, [1, 2, 0], [2, 0, 1]] = -axis
    rot = np.eye(3) + np.sin(angle)[:, None, None] * k + (1 - np.cos(angle))[:, None, None] * (k @ k)
    out = np.tile(np.eye(4), (len(step), 1, 1))
    out[:, :3, :3] = rot
    out[:, :3, 3] = centre - rot @ centre + step[:, 3:6]
    return out


def _solve(basis: Basis, head: np.ndarray, l1: float, smooth: float, pose_free: bool):
    """(weights [F, A], the residual small motion [F, 6] or None, RMS residuals [F] mm) for points in
    the head's frame [F, R, 3]."""
    x = (head - basis.neutral[None]).reshape(len(head), -1)
    columns, gram = (basis.columns, basis.gram) if pose_free else (basis.columns[6:], basis.gram[6:, 6:])
    b = x @ columns.T
    u = bounded.solve(gram, b, l1=l1, smooth=smooth, free=6 if pose_free else 0).weights
    sq = np.einsum("fk,fk->f", x, x) - 2 * np.einsum("fa,fa->f", u, b) + np.einsum("fa,ab,fb->f", u, gram, u)
    rms = np.sqrt(np.maximum(sq, 0.0) / basis.neutral.shape[0])
    return (u[:, 6:], u[:, :6], rms) if pose_free else (u, None, rms)


def _fit_known(basis: Basis, points: np.ndarray, poses: np.ndarray | None, l1: float, smooth: float,
               rounds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Newton on pose and weights together: the pose's small correction is solved with the
    weights (six unbounded columns), applied, and the solve repeated."""
    if poses is None:
        poses = headpose.fit_poses(basis.neutral, points)
    centre = basis.neutral.mean(0)
    for r in range(rounds + 1):
        w, motion, rms = _solve(basis, headpose.to_head(points, poses), l1, smooth, rounds > 0)
        if motion is not None and r < rounds:
            poses = poses @ _small_motion(motion, centre)
    return w, poses, rms


def fit(basis: Basis, points: np.ndarray, poses: np.ndarray | None = None, l1: float = 0.0, smooth: float = 0.0,
        rounds: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(weights [F, S], poses [F, 4, 4], RMS residual [F] mm) for rows [F, R, 3] in the rig.

    Frames with unknown (NaN) rows are fitted on their known rows, one at a time (and without time
    coupling); a frame with fewer than 4 known rows gets NaN."""
    points = np.asarray(points, np.float64)
    n = len(points)
    known = np.isfinite(points).all(2)
    whole = known.all(1)
    weights = np.full((n, len(basis.active)), np.nan)
    rms = np.full(n, np.nan)
    out_poses = np.full((n, 4, 4), np.nan) if poses is None else np.array(poses, np.float64)
    if whole.any():
        given = None if poses is None else out_poses[whole]
        w, out_poses[whole], rms[whole] = _fit_known(basis, points[whole], given, l1, smooth if whole.all() else 0.0,
                                                     rounds)
        weights[np.ix_(whole, basis.active)] = w
    for f in np.flatnonzero(~whole & (known.sum(1) >= 4)):
        part = basis.restrict(known[f])
        given = None if poses is None else out_poses[f:f + 1]
        w, out_poses[f:f + 1], rms[f:f + 1] = _fit_known(part, points[f:f + 1, known[f]], given, l1, 0.0, rounds)
        weights[f, basis.active] = w[0]
    weights[np.ix_(np.isfinite(rms), ~basis.active)] = 0.0
    return weights, out_poses, rms
