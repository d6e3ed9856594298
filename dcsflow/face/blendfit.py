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
    centre: np.ndarray      # [3] what the small rotation turns about
    columns: np.ndarray     # [6 + A, R * 3]: a small rotation and shift of the neutral, then the targets
    gram: np.ndarray        # [6 + A, 6 + A]

    def restrict(self, keep: np.ndarray) -> "Basis":
        """The basis on some of its rows ([R] bool)."""
        return _basis(self.active, self.neutral[keep], self.deltas[:, keep])


def _basis(active: np.ndarray, neutral: np.ndarray, deltas: np.ndarray, centre: np.ndarray | None = None) -> Basis:
    centre = neutral.mean(0) if centre is None else np.asarray(centre, np.float64)
    centred = neutral - centre
    axes = np.eye(3)
    turn = np.stack([np.cross(axes[k], centred) for k in range(3)])
    shift = np.broadcast_to(axes[:, None, :], (3, len(neutral), 3))
    columns = np.concatenate([turn, shift, deltas]).reshape(6 + len(deltas), -1)
    return Basis(active, neutral, deltas, centre, columns, columns @ columns.T)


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


def from_rotated(deltas: np.ndarray, neutral: np.ndarray, like: Basis | None = None) -> Basis:
    """The basis of targets already in the subject's frame [S, R, 3] and its neutral rows [R, 3];
    ``like``: a basis whose shapes and pose centre this one shares (marks beside a surface)."""
    deltas = np.asarray(deltas, np.float64)
    active = np.linalg.norm(deltas, axis=2).max(1) > VISIBLE_MM if like is None else like.active
    return _basis(active, np.asarray(neutral, np.float64), deltas[active], None if like is None else like.centre)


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


@dataclass(frozen=True)
class Marks:
    """Rows fitted in 3D beside a surface fit (the landmark vertices of a conformed mesh), each
    counting ``weight`` squared times a surface row."""
    basis: Basis
    points: np.ndarray     # [F, R, 3] in the rig
    weight: float


def _columns(basis: Basis, pose_free: bool) -> tuple[np.ndarray, np.ndarray]:
    return (basis.columns, basis.gram) if pose_free else (basis.columns[6:], basis.gram[6:, 6:])


def _point_system(basis: Basis, head: np.ndarray, pose_free: bool):
    """(Gram [K, K], projections [F, K], |x|^2 [F]) of rows fitted in 3D."""
    x = (head - basis.neutral[None]).reshape(len(head), -1)
    columns, gram = _columns(basis, pose_free)
    return gram, x @ columns.T, np.einsum("fk,fk->f", x, x)


def _normal_system(basis: Basis, head: np.ndarray, normals: np.ndarray, pose_free: bool, pose_blind: bool):
    """(Gram [F, K, K], projections [F, K], |x|^2 [F]) of rows fitted along their normals [F, R, 3]
    only: their distance from the surface, not where on it they lie. ``pose_blind``: the rows say
    nothing of the pose (a surface that slides would drag it along)."""
    x = np.einsum("frc,frc->fr", head - basis.neutral[None], normals)
    columns, _ = _columns(basis, pose_free)
    along = np.einsum("krc,frc->fkr", columns.reshape(len(columns), -1, 3), normals)
    if pose_free and pose_blind:
        along[:, :6] = 0.0
    return along @ np.swapaxes(along, 1, 2), np.einsum("fkr,fr->fk", along, x), np.einsum("fr,fr->f", x, x)


def _solve(basis: Basis, head: np.ndarray, l1: float, smooth: float, pose_free: bool,
           normals: np.ndarray | None = None, marks: tuple[Basis, np.ndarray, float] | None = None):
    """(weights [F, A], the residual small motion [F, 6] or None, RMS residual [F] mm of the
    basis's rows) for points in the head's frame [F, R, 3], in 3D or along normals [F, R, 3]
    (head frame), with marks (basis, head-frame points, weight) beside them."""
    gram, b, xx = (_point_system(basis, head, pose_free) if normals is None
                   else _normal_system(basis, head, normals, pose_free, marks is not None))
    total_gram, total_b = gram, b
    if marks is not None:
        m_gram, m_b, _ = _point_system(marks[0], marks[1], pose_free)
        total_gram, total_b = gram + marks[2] ** 2 * m_gram, b + marks[2] ** 2 * m_b
    u = bounded.solve(total_gram, total_b, l1=l1, smooth=smooth, free=6 if pose_free else 0).weights
    gu = u @ gram if gram.ndim == 2 else np.einsum("fa,fab->fb", u, gram)
    sq = xx - 2 * np.einsum("fa,fa->f", u, b) + np.einsum("fa,fa->f", gu, u)
    rms = np.sqrt(np.maximum(sq, 0.0) / basis.neutral.shape[0])
    return (u[:, 6:], u[:, :6], rms) if pose_free else (u, None, rms)


def _fit_known(basis: Basis, points: np.ndarray, poses: np.ndarray | None, l1: float, smooth: float,
               rounds: int, normals: np.ndarray | None = None, marks: Marks | None = None):
    """Gauss-Newton on pose and weights together: the pose's small correction is solved with the
    weights (six unbounded columns), applied, and the solve repeated."""
    if poses is None:
        poses = headpose.fit_poses(basis.neutral, points)
    for r in range(rounds + 1):
        turned = None if normals is None else np.einsum("fji,frj->fri", poses[:, :3, :3], normals)
        beside = None if marks is None else (marks.basis, headpose.to_head(marks.points, poses), marks.weight)
        w, motion, rms = _solve(basis, headpose.to_head(points, poses), l1, smooth, rounds > 0, turned, beside)
        if motion is not None and r < rounds:
            poses = poses @ _small_motion(motion, basis.centre)
    return w, poses, rms


def fit_surface(basis: Basis, points: np.ndarray, normals: np.ndarray, marks: Marks | None = None,
                poses: np.ndarray | None = None, l1: float = 0.0, smooth: float = 0.0,
                rounds: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As ``fit``, for points on a surface [F, R, 3] whose place along it is not to be trusted (a
    conformed mesh slides): fitted along their normals [F, R, 3] (rig) only, with marks in 3D;
    where there are marks, the pose is refined on them alone. The RMS residual is the surface's
    distance from the re-made face. Every point must be known."""
    points = np.asarray(points, np.float64)
    if not (np.isfinite(points).all() and np.isfinite(normals).all()):
        raise ValueError("a surface fit needs every point and normal known")
    if marks is not None and not np.isfinite(marks.points).all():
        raise ValueError("a surface fit needs every mark known")
    given = None if poses is None else np.asarray(poses, np.float64)
    w, poses, rms = _fit_known(basis, points, given, l1, smooth, rounds, np.asarray(normals, np.float64), marks)
    weights = np.zeros((len(points), len(basis.active)))
    weights[:, basis.active] = w
    return weights, poses, rms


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
