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

A camera of the rig may serve several pods (a converging rig's middle camera is the right of one
pod's pair and the left of the next's, and maybe their colour camera too). The calibration then
holds one entry per pod and role, named ``pod<i>.<role>``, each with ``rig_camera``, the name of
the rig's camera it is (its folder of images in a take folder); a file holds such a rig in the
shared form, each camera once and pods that name them (``pod_cameras``, ``shared_form``)::

    {"units": "mm",
     "cameras": [{"name": "middle", "width": ..., "K": ..., "dist": ..., "R": ..., "t": ...}, ...],
     "pods": [{"left": "left", "right": "middle", "colour": "middle"}, {"left": "middle", "right": "right"}],
     "projectors": [...]}
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field, replace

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
    rig_camera: str = ""                # the rig's camera this is, where a pod names it under another name

    def __post_init__(self):
        if not self.rig_camera:
            object.__setattr__(self, "rig_camera", self.name)

    @property
    def centre(self) -> np.ndarray:
        """The camera centre in world coordinates (mm)."""
        return -self.R.T @ self.t

    def to_json(self) -> dict:
        shared = {"rig_camera": self.rig_camera} if self.rig_camera != self.name else {}
        return {"name": self.name, "pod": self.pod, "role": self.role, **shared, "width": self.width,
                "height": self.height, "K": self.K.tolist(), "dist": self.dist.tolist(), "R": self.R.tolist(),
                "t": self.t.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> "Camera":
        return cls(d["name"], int(d["width"]), int(d["height"]), np.asarray(d["K"], float), np.asarray(d["R"], float),
                   np.asarray(d["t"], float).reshape(3), np.asarray(d.get("dist", [0] * 5), float).ravel(),
                   int(d.get("pod", 0)), d.get("role", ""), d.get("rig_camera", ""))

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


#: the roles a pod gives its cameras, in the order a calibration lists them
POD_ROLES = ("left", "right", "colour")
#: the fields of a camera that are the rig camera's own (the rest say where a pod uses it)
_OWN_FIELDS = ("width", "height", "K", "dist", "R", "t")


def pod_cameras(rig: dict[str, Camera], pods: list[dict[str, str]]) -> list[Camera]:
    """Every pod's cameras, pod by pod in POD_ROLES order: each the rig camera its pod names for
    the role (``pods``: role -> name in ``rig``), named ``pod<i>.<role>``."""
    return [replace(rig[pod[role]], name=f"pod{i}.{role}", pod=i, role=role, rig_camera=pod[role])
            for i, pod in enumerate(pods) for role in POD_ROLES if role in pod]


def shared_form(calibration: dict) -> dict:
    """The calibration as a file holds it: as it is where every entry is its own camera; else
    the rig's cameras once each, by name, and the pods naming them, in pod order (``pod_cameras``
    reverses it). CalibrationError where two entries of one rig camera disagree."""
    entries = calibration["cameras"]
    if all(c.get("rig_camera", c["name"]) == c["name"] for c in entries):
        return calibration
    rig: dict[str, dict] = {}
    pods: dict[int, dict[str, str]] = {}
    for c in entries:
        name = c.get("rig_camera", c["name"])
        own = {"name": name, **{k: c[k] for k in _OWN_FIELDS}}
        if rig.setdefault(name, own) != own:
            raise CalibrationError(f"camera '{name}': its pods' entries ({c['name']} and another) differ in "
                                   "intrinsics or pose: a camera of the rig has one calibration")
        pods.setdefault(c["pod"], {})[c["role"]] = name
    return {"units": calibration.get("units", "mm"), "cameras": list(rig.values()),
            "pods": [pods[p] for p in sorted(pods)], "projectors": calibration.get("projectors", [])}


class CalibrationError(ValueError):
    pass


#: the field of view, along either image axis, that a calibrated camera may have (degrees)
FOV_DEG = (1.0, 175.0)
#: the largest image side read (pixels)
MAX_SIDE = 100_000
#: how far the distortion may move the image's edge from where the pinhole puts it: the
#: undistorted radius that reaches the edge lies within these multiples of the pinhole radius
EDGE_SCALE = (0.25, 4.0)
_RAYS_PER_SIDE = 8      # rays from the principal point to the image's edge, per side
_STEPS = 400            # samples along each ray, out to EDGE_SCALE[1] times the edge


def check_camera(cam: Camera, where: str) -> None:
    """CalibrationError naming the file, the camera and the field unless the camera can project
    its image: a positive image size, finite K with focal lengths giving a field of view within
    FOV_DEG, the principal point inside the image, a distortion that maps the image onto itself
    (``distortion_problem``), a finite translation and a rotation (orthonormal, determinant 1)."""
    def bad(what: str) -> CalibrationError:
        return CalibrationError(f"{where}: camera '{cam.name}': {what}")
    if not (0 < cam.width <= MAX_SIDE and 0 < cam.height <= MAX_SIDE):
        raise bad(f"image size {cam.width}x{cam.height} is not between 1 and {MAX_SIDE} pixels a side")
    for name, m, shape in (("K", cam.K, (3, 3)), ("R", cam.R, (3, 3)), ("t", cam.t, (3,))):
        if m.shape != shape:
            raise bad(f"{name} has shape {m.shape}, not {shape}")
        if not np.isfinite(m).all():
            raise bad(f"{name} holds a value that is not a finite number")
    if not np.isfinite(cam.dist).all():
        raise bad("the distortion coefficients hold a value that is not a finite number")
    if not (cam.K[0, 0] > 0 and cam.K[1, 1] > 0):
        raise bad(f"the focal lengths fx {cam.K[0, 0]:g}, fy {cam.K[1, 1]:g} must be positive (pixels)")
    problem = intrinsics_problem(cam) or distortion_problem(cam)
    if problem:
        raise bad(problem)
    if np.abs(cam.R @ cam.R.T - np.eye(3)).max() > 1e-4 or np.linalg.det(cam.R) < 0:
        raise bad("R is not a rotation (orthonormal with determinant 1)")


def intrinsics_problem(cam: Camera) -> str | None:
    """What is wrong with K for the camera's image, in words, or None: K's last row and K[1][0]
    not those of a camera matrix, a field of view outside FOV_DEG, a principal point outside the
    image (pixel centres at whole numbers: the image spans -0.5 to width - 0.5)."""
    K = cam.K
    if K[1, 0] != 0 or not np.array_equal(K[2], [0.0, 0.0, 1.0]):
        return f"K is not a camera matrix: K[1][0] must be 0 and the last row 0 0 1 (it is {K[2].tolist()})"
    if abs(K[0, 1]) > K[0, 0]:
        return f"the skew K[0][1] {K[0, 1]:g} is larger than the focal length fx {K[0, 0]:g}: no camera's pixels lean so"
    for axis, f, side in (("x", K[0, 0], cam.width), ("y", K[1, 1], cam.height)):
        fov = float(np.degrees(2 * np.arctan2(side / 2, f)))
        if not FOV_DEG[0] <= fov <= FOV_DEG[1]:
            return (f"focal length f{axis} (K[{0 if axis == 'x' else 1}][{0 if axis == 'x' else 1}]) {f:g} px "
                    f"gives a field of view of {fov:.3g} degrees over the image's {side} px: a camera sees "
                    f"{FOV_DEG[0]:g} to {FOV_DEG[1]:g} degrees")
    for axis, c, side, k in (("x", K[0, 2], cam.width, "K[0][2]"), ("y", K[1, 2], cam.height, "K[1][2]")):
        if not -0.5 <= c <= side - 0.5:
            return (f"principal point c{axis} ({k}) {c:g} px is outside the image (-0.5 to {side - 0.5:g}, "
                    "pixel centres at whole numbers)")
    return None


def distortion_problem(cam: Camera) -> str | None:
    """What keeps the distortion from mapping the image onto itself, in words, or None.

    Along rays from the principal point towards points all round the image's edge, in normalised
    coordinates, the distorted radius must grow steadily (a model that turns back folds the image
    over itself) and reach the edge at an undistorted radius within EDGE_SCALE of the pinhole's
    (farther in or out is no lens's image)."""
    if cam.dist.size > 5 and cam.dist.size not in (8, 12, 14):
        return f"dist has {cam.dist.size} coefficients: OpenCV's distortion model takes up to 5, or 8, 12 or 14"
    if not np.any(cam.dist):
        return None
    edge_px = _edge_points(cam.width, cam.height)
    K = cam.K
    y = (edge_px[:, 1] - K[1, 2]) / K[1, 1]
    edge = np.stack([(edge_px[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0], y], axis=1)
    b = np.linalg.norm(edge, axis=1)
    edge, edge_px, b = edge[b > 1e-9], edge_px[b > 1e-9], b[b > 1e-9]
    s = np.linspace(EDGE_SCALE[1] / _STEPS, EDGE_SCALE[1], _STEPS)
    pts = (edge[:, None, :] * s[None, :, None]).reshape(-1, 2)
    lens = Camera(cam.name, cam.width, cam.height, np.eye(3), np.eye(3), np.zeros(3), cam.dist)  # normalised
    moved = lens.project(np.concatenate([pts, np.ones((len(pts), 1))], axis=1))
    r = np.linalg.norm(moved.reshape(len(edge), _STEPS, 2), axis=2) / b[:, None]   # 1 at the edge
    coefficients = " ".join(f"{v:g}" for v in cam.dist)
    for k in range(len(edge)):
        reached = np.flatnonzero(r[k] >= 1.0)
        last = reached[0] + 1 if len(reached) else _STEPS - 1   # a step past the edge, where there is one
        turns = np.flatnonzero(~(np.diff(r[k, :last + 1]) > 0))   # NaN too: a rational term's pole
        towards = f"towards pixel ({edge_px[k, 0]:g}, {edge_px[k, 1]:g})"
        if len(turns):
            return (f"the distortion (dist {coefficients}) folds the image over itself: {towards} the distorted "
                    f"radius turns back at {r[k, turns[0]]:.3g} of the way to the image's edge")
        if not len(reached) or s[reached[0]] < EDGE_SCALE[0]:
            scale = f"{s[reached[0]]:.3g}" if len(reached) else f"more than {EDGE_SCALE[1]:g}"
            return (f"the distortion (dist {coefficients}) puts the image's edge {towards} at {scale} times the "
                    f"pinhole's radius (a lens keeps it within {EDGE_SCALE[0]:g} to {EDGE_SCALE[1]:g})")
    return None


def _edge_points(width: int, height: int) -> np.ndarray:
    """Points all round the image's edge (pixel centres at whole numbers), corners included [n, 2]."""
    xs = np.linspace(-0.5, width - 0.5, _RAYS_PER_SIDE + 1)
    ys = np.linspace(-0.5, height - 0.5, _RAYS_PER_SIDE + 1)
    return np.concatenate([np.stack([xs, np.full_like(xs, -0.5)], 1), np.stack([xs, np.full_like(xs, height - 0.5)], 1),
                           np.stack([np.full_like(ys, -0.5), ys], 1), np.stack([np.full_like(ys, width - 0.5), ys], 1)])
