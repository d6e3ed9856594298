"""A pod's stereo pair: rectification from the calibration, and the way back to the rig frame."""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import cv2
import numpy as np

from dcsflow.face.camera import Camera


@dataclass(frozen=True)
class Pair:
    left: Camera
    right: Camera
    maps_left: tuple[np.ndarray, np.ndarray]
    maps_right: tuple[np.ndarray, np.ndarray]
    R1: np.ndarray          # left camera -> rectified left frame
    P1: np.ndarray          # rectified left projection [3, 4]
    Q: np.ndarray           # disparity -> rectified 3D [4, 4]
    back: tuple[np.ndarray, np.ndarray]  # for each native left pixel, where it is in the rectified image
    back_fixed: tuple[np.ndarray, np.ndarray]  # the same as OpenCV's fixed-point maps (remap is 3x faster)
    shift: float            # the right image is moved by this: true disparity = matched + shift

    @property
    def focal(self) -> float:
        return float(self.P1[0, 0])

    @property
    def baseline(self) -> float:
        return float(1.0 / abs(self.Q[3, 2]))

    def disparity_range(self, near_mm: float, far_mm: float) -> tuple[int, int]:
        """(minDisparity, numDisparities) of the shifted pair covering depths from near to far,
        numDisparities a multiple of 16."""
        lo = int(np.floor(self.focal * self.baseline / far_mm - self.shift)) - 2
        hi = int(np.ceil(self.focal * self.baseline / near_mm - self.shift)) + 2
        return lo, int(np.ceil((hi - lo) / 16.0) * 16)

    def to_world(self, rect_points: np.ndarray) -> np.ndarray:
        """Rectified-left 3D points [n, 3] -> rig frame (mm)."""
        cam = rect_points @ self.R1            # R1^T x, written for rows
        return (cam - self.left.t) @ self.left.R


def _pair(left_json: str, right_json: str) -> Pair:
    left, right = Camera.from_json(json.loads(left_json)), Camera.from_json(json.loads(right_json))
    size = (left.width, left.height)
    R = right.R @ left.R.T
    T = right.t - R @ left.t
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(left.K, left.dist, right.K, right.dist, size, R, T.reshape(3, 1),
                                                flags=cv2.CALIB_ZERO_DISPARITY, alpha=1)
    # A converging pair sees the head at a large disparity, and a matcher cannot match the first
    # minDisparity + numDisparities columns: shift the right image so that the head's distance
    # (where the optical axes cross) comes out near zero disparity.
    axis_cross = float(np.linalg.norm(T)) / (2 * np.tan(max(_convergence(R) / 2, 1e-6)))
    shift = float(P1[0, 0] * np.linalg.norm(T) / axis_cross)
    P2s = P2.copy()
    P2s[0, 2] += shift
    ml = cv2.initUndistortRectifyMap(left.K, left.dist, R1, P1, size, cv2.CV_32FC1)
    mr = cv2.initUndistortRectifyMap(right.K, right.dist, R2, P2s, size, cv2.CV_32FC1)
    px = left.pixel_grid().reshape(-1, 1, 2)
    rect = cv2.undistortPoints(px, left.K, left.dist, R=R1, P=P1).reshape(left.height, left.width, 2)
    back = (np.ascontiguousarray(rect[..., 0], np.float32), np.ascontiguousarray(rect[..., 1], np.float32))
    back_fixed = cv2.convertMaps(*back, cv2.CV_16SC2)
    ml, mr = cv2.convertMaps(*ml, cv2.CV_16SC2), cv2.convertMaps(*mr, cv2.CV_16SC2)
    return Pair(left, right, ml, mr, R1, P1, Q, back, back_fixed, shift)


def _convergence(R: np.ndarray) -> float:
    """The angle between two cameras' optical axes (rad)."""
    return float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


_cached = functools.lru_cache(maxsize=16)(_pair)


def pair(left: Camera, right: Camera) -> Pair:
    """The rectified pair, made once per process per calibration (the maps take a while)."""
    return _cached(json.dumps(left.to_json(), sort_keys=True), json.dumps(right.to_json(), sort_keys=True))


def unpaired(calibration: dict) -> list[str]:
    """The pods that have one mono camera without its partner, in words."""
    cams = [Camera.from_json(c) for c in calibration["cameras"]]
    out = []
    for p in sorted({c.pod for c in cams}):
        roles = {c.role for c in cams if c.pod == p} & {"left", "right"}
        if len(roles) == 1:
            have = roles.pop()
            out.append(f"pod {p} has a {have} camera and no {'right' if have == 'left' else 'left'} one")
    return out


def pods(calibration: dict) -> list[tuple[int, Camera, Camera, Camera | None]]:
    """(pod, left, right, colour or None) for every pod with a stereo pair, in pod order."""
    cams = [Camera.from_json(c) for c in calibration["cameras"]]
    out = []
    for p in sorted({c.pod for c in cams}):
        by_role = {c.role: c for c in cams if c.pod == p}
        if "left" in by_role and "right" in by_role:
            out.append((p, by_role["left"], by_role["right"], by_role.get("colour")))
    return out
