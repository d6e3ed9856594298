"""Calibrated cameras: the pinhole model with OpenCV's distortion, and the calibration format.

Convention (OpenCV's): a world point X (mm) is seen at x_cam = R X + t; pixels are
K @ distort(x_cam / z). The calibration a rig writes and ``capture.images`` reads is JSON::

    {"units": "mm",
     "cameras": [{"name": "pod0.left", "pod": 0, "role": "left" | "right" | "colour",
                  "width": 640, "height": 480,
                  "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
                  "dist": [k1, k2, p1, p2, k3],
                  "R": [[...], [...], [...]], "t": [tx, ty, tz]}, ...],
     "projectors": [...same fields, role "projector"...]}
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class Camera:
    name: str
    width: int
    height: int
    K: np.ndarray                       # [3, 3]
    R: np.ndarray                       # [3, 3] world -> camera
    t: np.ndarray                       # [3] mm
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    pod: int = 0
    role: str = ""

    @property
    def centre(self) -> np.ndarray:
        """The camera centre in world coordinates (mm)."""
        return -self.R.T @ self.t

    def to_json(self) -> dict:
        return {"name": self.name, "pod": self.pod, "role": self.role, "width": self.width,
                "height": self.height, "K": self.K.tolist(), "dist": self.dist.tolist(), "R": self.R.tolist(),
                "t": self.t.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> "Camera":
        return cls(d["name"], int(d["width"]), int(d["height"]), np.asarray(d["K"], float), np.asarray(d["R"], float),
                   np.asarray(d["t"], float).reshape(3), np.asarray(d.get("dist", [0] * 5), float).ravel(),
                   int(d.get("pod", 0)), d.get("role", ""))

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels [n, 2] of world points [n, 3] (distortion applied), in the dtype of the points
        (float32 points stay float32: projecting a frame's worth of points is a hot path)."""
        pts = np.asarray(points)
        if self.dist.size > 5:  # OpenCV's rational and thin-prism models
            rvec, _ = cv2.Rodrigues(self.R)
            px, _ = cv2.projectPoints(pts.astype(np.float64).reshape(-1, 1, 3), rvec, self.t, self.K, self.dist)
            return px.reshape(-1, 2)
        dt = pts.dtype if pts.dtype in (np.float32, np.float64) else np.float64
        q = pts.astype(dt, copy=False) @ self.R.T.astype(dt) + self.t.astype(dt)
        x, y = q[:, 0] / q[:, 2], q[:, 1] / q[:, 2]
        k1, k2, p1, p2, k3 = (float(v) for v in np.pad(self.dist.ravel(), (0, 5 - self.dist.size)))
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        K = self.K
        return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1).astype(dt, copy=False)

    def depth_of(self, points: np.ndarray) -> np.ndarray:
        """Depth along the optical axis (mm) of world points [n, 3]."""
        return (np.asarray(points) @ self.R.T + self.t)[:, 2]

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """Unit ray directions in world coordinates [n, 3] through pixels [n, 2] (distortion undone)."""
        norm = cv2.undistortPoints(np.asarray(pixels, np.float64).reshape(-1, 1, 2), self.K, self.dist)
        d = np.concatenate([norm.reshape(-1, 2), np.ones((len(norm), 1))], axis=1)
        d = d @ self.R  # camera -> world: R^T d, written for rows
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def pixel_grid(self) -> np.ndarray:
        """Centres of every pixel, row-major [H * W, 2] (x, y)."""
        ys, xs = np.mgrid[0:self.height, 0:self.width]
        return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.float64)


@functools.lru_cache(maxsize=64)
def _pixel_rays(camera_json: str) -> np.ndarray:
    cam = Camera.from_json(json.loads(camera_json))
    d = cam.rays(cam.pixel_grid()).astype(np.float32)
    o = np.broadcast_to(cam.centre.astype(np.float32), d.shape)
    return np.ascontiguousarray(np.concatenate([o, d], axis=1))


def pixel_rays(cam: Camera) -> np.ndarray:
    """Every pixel's ray [H * W, 6] (origin, unit direction), row-major, float32, ready for a
    ray cast. Undistorting 300k pixels takes OpenCV most of a second: done once per camera per
    process (read-only: the cache shares it)."""
    rays = _pixel_rays(json.dumps(cam.to_json(), sort_keys=True))
    rays.setflags(write=False)
    return rays


def look_at(centre: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """R, t of a camera at ``centre`` looking at ``target`` with image y pointing down (world up is up)."""
    z = np.asarray(target, float) - np.asarray(centre, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))  # image x to the right when up is world up and y points down
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ np.asarray(centre, float)


def intrinsics(width: int, height: int, focal_px: float) -> np.ndarray:
    return np.array([[focal_px, 0.0, (width - 1) / 2], [0.0, focal_px, (height - 1) / 2], [0.0, 0.0, 1.0]])


def calibration_json(cameras: list[Camera], projectors: list[Camera] = ()) -> dict:
    return {"units": "mm", "cameras": [c.to_json() for c in cameras], "projectors": [p.to_json() for p in projectors]}


def cameras_of(calibration: dict, role: str | None = None) -> list[Camera]:
    cams = [Camera.from_json(c) for c in calibration["cameras"]]
    return [c for c in cams if role is None or c.role == role]


class CalibrationError(ValueError):
    pass


def check_camera(cam: Camera, where: str) -> None:
    """CalibrationError naming the file and camera unless the camera can project: a positive
    image size, finite K with positive focal lengths, finite distortion and translation, and a
    rotation (orthonormal, determinant 1)."""
    def bad(what: str) -> CalibrationError:
        return CalibrationError(f"{where}: camera '{cam.name}': {what}")
    if cam.width <= 0 or cam.height <= 0:
        raise bad(f"image size {cam.width}x{cam.height} is not positive")
    for name, m, shape in (("K", cam.K, (3, 3)), ("R", cam.R, (3, 3)), ("t", cam.t, (3,))):
        if m.shape != shape:
            raise bad(f"{name} has shape {m.shape}, not {shape}")
        if not np.isfinite(m).all():
            raise bad(f"{name} holds a value that is not a finite number")
    if not np.isfinite(cam.dist).all():
        raise bad("the distortion coefficients hold a value that is not a finite number")
    if not (cam.K[0, 0] > 0 and cam.K[1, 1] > 0):
        raise bad(f"the focal lengths fx {cam.K[0, 0]:g}, fy {cam.K[1, 1]:g} must be positive (pixels)")
    if np.abs(cam.R @ cam.R.T - np.eye(3)).max() > 1e-4 or np.linalg.det(cam.R) < 0:
        raise bad("R is not a rotation (orthonormal with determinant 1)")
