"""Depth from one pod: rectify, match, check left against right, filter, reproject, colour."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .pair import Pair


@dataclass
class PodResult:
    depth: np.ndarray                 # [H, W] mm along the left camera's axis, native pixels; 0 unknown
    points: dict[str, np.ndarray]     # pointcloud fields


def empty_points() -> dict[str, np.ndarray]:
    return {"xyz": np.zeros((0, 3), np.float32), "rgb": np.zeros((0, 3), np.uint8),
            "normal": np.zeros((0, 3), np.float32), "confidence": np.zeros(0, np.float32),
            "pod": np.zeros(0, np.uint8)}


def grid_normals(xyz: np.ndarray, valid: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Normals [H, W, 3] from neighbouring points of an organised point grid, facing the camera."""
    dx = np.zeros_like(xyz)
    dy = np.zeros_like(xyz)
    dx[:, 1:-1] = xyz[:, 2:] - xyz[:, :-2]
    dy[1:-1] = xyz[2:] - xyz[:-2]
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=2, keepdims=True)
    n = np.where(norm > 0, n / np.maximum(norm, 1e-12), 0)
    flip = ((centre - xyz) * n).sum(2) < 0
    n[flip] *= -1
    ok = valid.copy()
    ok[:, 1:-1] &= valid[:, 2:] & valid[:, :-2]
    ok[1:-1] &= valid[2:] & valid[:-2]
    ok[[0, -1]] = False
    ok[:, [0, -1]] = False
    return n, ok


def left_right_consistent(left: np.ndarray, right: np.ndarray, tolerance: float) -> np.ndarray:
    """Pixels whose left disparity d meets a right disparity of -d (within tolerance) at x - d."""
    h, w = left.shape
    xr = np.clip(np.rint(np.arange(w)[None, :] - np.nan_to_num(left)).astype(int), 0, w - 1)
    back = right[np.arange(h)[:, None], xr]
    return np.abs(left + back) <= tolerance


def match_rectified(rl: np.ndarray, rr: np.ndarray, matcher, right_matcher, wls, min_confidence: float,
                    min_signal: float, max_lr_px: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disparity (px, float32, NaN where invalid) and confidence in [0, 1] of a rectified pair.

    The left matches are checked against the right ones; the WLS filter smooths the noise of good
    matches, but where it moved a match by over a pixel it filled a hole or bled across an edge,
    and the checked raw match stands instead."""
    dl = matcher.compute(rl, rr)
    min_disp = matcher.getMinDisparity()
    # only what a projector lights: a dark backdrop holds nothing but sensor noise to match
    lit = cv2.blur(rl, (9, 9)) >= min_signal if min_signal > 0 else np.ones(rl.shape, bool)
    raw = dl.astype(np.float32) / 16.0
    valid = (dl >= min_disp * 16) & lit
    dr16 = right_matcher.compute(rr, rl)
    valid &= left_right_consistent(raw, dr16.astype(np.float32) / 16.0, max_lr_px)
    if wls is not None:
        filtered = wls.filter(dl, rl, disparity_map_right=dr16).astype(np.float32) / 16.0
        conf = wls.getConfidenceMap() / 255.0
        disp = np.where(np.abs(filtered - raw) <= 1.0, filtered, raw)
        valid &= conf >= min_confidence
    else:
        disp = raw
        conf = valid.astype(np.float32)
    disp = disp.copy()
    disp[~valid] = np.nan
    return disp, valid, conf.astype(np.float32)


def match_pod(pair: Pair, left: np.ndarray, right: np.ndarray, colour: np.ndarray | None, colour_cam,
              matcher, right_matcher, wls, min_confidence: float, min_signal: float,
              max_lr_px: float, pod: int) -> PodResult:
    rl = cv2.remap(left, *pair.maps_left, cv2.INTER_LINEAR)
    rr = cv2.remap(right, *pair.maps_right, cv2.INTER_LINEAR)
    disp, valid, conf = match_rectified(rl, rr, matcher, right_matcher, wls, min_confidence, min_signal, max_lr_px)
    # back to the left camera's native pixels; a NaN anywhere under the bilinear footprint stays NaN
    native = cv2.remap(disp, *pair.back, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    native_conf = cv2.remap(conf, *pair.back, cv2.INTER_LINEAR)
    d = native + np.float32(pair.shift)
    ok = np.isfinite(d) & (d > 0)
    # rectified coordinates of each native pixel and its disparity, to 3D (what Q does, in float32)
    f, cx, cy = (np.float32(v) for v in (pair.P1[0, 0], pair.P1[0, 2], pair.P1[1, 2]))
    xr, yr = pair.back
    z = np.where(ok, np.float32(pair.focal * pair.baseline) / np.where(ok, d, 1), 0).astype(np.float32)
    rect = np.stack([(xr - cx) * z / f, (yr - cy) * z / f, z], axis=-1)
    cam = rect @ pair.R1.astype(np.float32)                # left camera frame
    depth = np.where(ok, cam[..., 2], 0).astype(np.float32)
    world = (cam - pair.left.t.astype(np.float32)) @ pair.left.R.astype(np.float32)
    normals, nok = grid_normals(world, ok, pair.left.centre.astype(np.float32))
    keep = ok & nok
    xyz = world[keep]
    if colour is not None and colour_cam is not None and len(xyz):
        px = colour_cam.project(xyz)
        xi = np.clip(np.rint(px[:, 0]).astype(int), 0, colour.shape[1] - 1)
        yi = np.clip(np.rint(px[:, 1]).astype(int), 0, colour.shape[0] - 1)
        rgb = colour[yi, xi]
    else:
        grey = left[keep]
        rgb = np.repeat(grey[:, None], 3, axis=1)
    points = {"xyz": xyz, "rgb": rgb.astype(np.uint8), "normal": normals[keep].astype(np.float32),
              "confidence": native_conf[keep].astype(np.float32), "pod": np.full(len(xyz), pod, np.uint8)}
    return PodResult(depth, points)
