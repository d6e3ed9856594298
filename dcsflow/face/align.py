"""Aligning a base head with landmarks to a frame's scan (the paper, section 3: docs/design.md,
References), and snapping points onto it.

The rigid steps every placement shares (Kabsch, rigid ICP, the frame that faces the cameras, a
start from placed landmarks), and the route for any base mesh other than the ICT head: rigid ICP,
then a radial-basis-function warp of the base towards the scan (thin-plate spline through matched
control points), refined a few times, its landmarks projected onto the scan. The ICT head's own
route, from many starts with its checks, is ``placement``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from dcsflow import lazy_import

from .camera import Camera
from .surface import Surface
from .fit import FitState, HeadFitter


def kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t minimising |R src + t - dst| (rows)."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    R = vt.T @ np.diag([1, 1, d]) @ u.T
    return R, cd - R @ cs


def facing_cameras(scan_vertices: np.ndarray, cameras: list[Camera]) -> np.ndarray:
    """A rotation model -> rig that has the model's +z (forward) point at the cameras' mean centre
    and its +y along the cameras' mean up; identity when there are no cameras."""
    if not cameras:
        return np.eye(3)
    centroid = scan_vertices.mean(0)
    z = np.mean([c.centre for c in cameras], axis=0) - centroid
    z /= np.linalg.norm(z)
    up = -np.mean([c.R[1] for c in cameras], axis=0)  # image rows grow downwards
    y = up - (up @ z) * z
    y /= np.linalg.norm(y)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _front(vertices: np.ndarray) -> np.ndarray:
    """The centroid of the front of a head in its own frame (+z forward): what a scan sees."""
    front = vertices[:, 2] > np.quantile(vertices[:, 2], 0.6)
    return vertices[front].mean(0)


def rough_pose(scan_vertices: np.ndarray, base_vertices: np.ndarray, cameras: list[Camera]):
    R = facing_cameras(scan_vertices, cameras)
    seen_front = scan_vertices.mean(0)
    return R, seen_front - R @ _front(base_vertices)


def rigid_icp(surface: Surface, points: np.ndarray, R: np.ndarray, t: np.ndarray, iterations: int = 30,
              max_distance: float = 20.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Point-to-point ICP of base points onto the scan, with a shrinking rejection distance."""
    rms = np.inf
    for it in range(iterations):
        moved = points @ R.T + t
        s, _ = surface.closest(moved)
        d = np.linalg.norm(moved - s, axis=1)
        limit = max(max_distance * (1 - it / iterations), 3.0)
        ok = np.isfinite(d) & (d < limit)
        if ok.sum() < 10:
            break
        rms = float(np.sqrt(np.mean(d[ok] ** 2)))
        dR, dt = kabsch(moved[ok], s[ok])
        R, t = dR @ R, dR @ t + dt
    return R, t, rms


def snap(surface: Surface, points: np.ndarray, max_distance: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Points moved onto the scan where it is within max_distance (kept where not), and the
    distance each moved [n] (inf where the scan is too far or empty)."""
    s, _ = surface.closest(points)
    d = np.linalg.norm(points - s, axis=1)
    near = np.isfinite(d) & (d <= max_distance)
    out = np.where(near[:, None], s, points)
    return out, np.where(near, d, np.inf)


def landmark_start(fitter: HeadFitter, landmark_vertices: np.ndarray, points: np.ndarray) -> FitState:
    """The neutral head posed rigidly onto placed landmarks [L, 3] (NaN rows skipped): the start
    of a fit that follows an earlier placement."""
    ok = np.isfinite(points).all(1)
    state = fitter.neutral_state(np.eye(3), np.zeros(3))
    R, t = kabsch(fitter.local(state, np.asarray(landmark_vertices)[ok]), np.asarray(points, np.float64)[ok])
    return replace(state, rotation=R, translation=t)


def place_mesh(surface: Surface, base_vertices: np.ndarray, base_landmarks: np.ndarray, cameras: list[Camera],
               controls: int = 400, rounds: int = 3, smoothing: float = 10.0) -> tuple[np.ndarray, float]:
    """Any base mesh with landmarks: rigid ICP, then RBF warps towards the scan; landmarks [L, 3]
    on the scan and the RMS distance (mm) of the control points at the end."""
    base = np.asarray(base_vertices, np.float64)
    rng = np.random.default_rng(0)
    R, t = rough_pose(surface.vertices, base, cameras)
    sample = base[rng.choice(len(base), min(len(base), 4000), replace=False)]
    R, t, rms = rigid_icp(surface, sample, R, t)
    verts = base @ R.T + t
    marks = np.asarray(base_landmarks, np.float64) @ R.T + t
    for _ in range(rounds):
        ctrl = verts[rng.choice(len(verts), min(len(verts), controls), replace=False)]
        s, _ = surface.closest(ctrl)
        d = np.linalg.norm(ctrl - s, axis=1)
        ok = np.isfinite(d) & (d < 10.0)
        if ok.sum() < 20:
            break
        rms = float(np.sqrt(np.mean(d[ok] ** 2)))
        warp = lazy_import("scipy.interpolate").RBFInterpolator(ctrl[ok], s[ok] - ctrl[ok], kernel="thin_plate_spline", smoothing=smoothing)
        verts = verts + warp(verts)
        marks = marks + warp(marks)
    points, _ = snap(surface, marks)
    return points, rms
