"""What the synthetic rig's pods see with both their cameras, from its true depth maps: the pixels
and vertices that stereo and scan measures count. For benchmarks and tests; no node reads the
truth."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import ict
from .camera import Camera

TOLERANCE_MM = 1.0   # a point is what a camera sees if its true depth there is this close


def mono_cameras(calibration: dict) -> list[Camera]:
    """The rig's mono cameras, pod-major (left, right, left, right, ...), as its depth is stored."""
    return [Camera.from_json(c) for c in calibration["cameras"] if c["role"] != "colour"]


def visible(points: np.ndarray, camera: Camera, true_depth: np.ndarray) -> np.ndarray:
    """Which points [n, 3] (mm, rig frame) the camera sees: in its image, and not behind what its
    true depth map [H, W] holds at their nearest pixel."""
    px = np.rint(camera.project(points)).astype(int)
    h, w = true_depth.shape
    inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    out = np.zeros(len(points), bool)
    out[inside] = np.abs(true_depth[px[inside, 1], px[inside, 0]] - camera.depth_of(points[inside])) < TOLERANCE_MM
    return out


def seen_vertices(vertices: np.ndarray, calibration: dict, true_depth: np.ndarray) -> np.ndarray:
    """Which vertices [n, 3] some pod sees with both its cameras, given one frame's true depth
    maps [cameras, H, W]."""
    cams = mono_cameras(calibration)
    seen = np.zeros(len(vertices), bool)
    for pod in range(len(cams) // 2):
        seen |= (visible(vertices, cams[2 * pod], true_depth[2 * pod])
                 & visible(vertices, cams[2 * pod + 1], true_depth[2 * pod + 1]))
    return seen


def depth_errors(calibration: dict, true_depth: np.ndarray, depth: np.ndarray, meshes: np.ndarray,
                 face_only: bool = True) -> tuple[np.ndarray, float]:
    """Stereo's depth errors (mm, measured less true) on the pixels each pod's left camera sees
    that its right camera sees too, and the share of those pixels that have a depth. ``true_depth``
    [frames, cameras, H, W] is the rig's, ``depth`` [frames, pods, H, W] stereo's (0: none). With
    ``face_only``, only the pixels whose surface point is nearest a vertex of ICT's face region (the
    face with the ears) of that frame's true mesh count."""
    cams = mono_cameras(calibration)
    errors, seen, valid = [], 0, 0
    for f in range(true_depth.shape[0]):
        nearest = cKDTree(meshes[f]) if face_only else None
        for pod in range(depth.shape[1]):
            left, right = cams[2 * pod], cams[2 * pod + 1]
            t = true_depth[f, 2 * pod]
            ys, xs = np.nonzero(t > 0)
            rays = left.rays(np.stack([xs, ys], 1).astype(float))
            points = left.centre + rays * (t[ys, xs] / (rays @ left.R[2]))[:, None]
            both = visible(points, right, true_depth[f, 2 * pod + 1])
            if face_only:
                both &= nearest.query(points)[1] < ict.FACE_VERTICES
            e, truth = depth[f, pod][ys[both], xs[both]], t[ys[both], xs[both]]
            seen += int(both.sum())
            valid += int((e > 0).sum())
            errors.append(e[e > 0] - truth[e > 0])
    return np.concatenate(errors), valid / max(seen, 1)
