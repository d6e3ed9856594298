"""Depth from one pod: rectify, match, check left against right, filter, reproject, colour."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import refine
from .pair import Pair


@dataclass
class PodResult:
    depth: np.ndarray                 # [H, W] mm along the left camera's axis, native pixels; 0 unknown
    points: dict[str, np.ndarray]     # pointcloud fields


def empty_points() -> dict[str, np.ndarray]:
    return {"xyz": np.zeros((0, 3), np.float32), "rgb": np.zeros((0, 3), np.uint8),
            "normal": np.zeros((0, 3), np.float32), "confidence": np.zeros(0, np.float32),
            "pod": np.zeros(0, np.uint8)}


_CENTRAL = np.array([[-1.0, 0.0, 1.0]], np.float32)
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def grid_normals(grid: np.ndarray, valid: np.ndarray, pixels: np.ndarray, centre: np.ndarray):
    """Normals [n, 3] at the given flat pixel indices of an organised point grid [H, W, 3], from
    the central differences to their four neighbours, facing the camera at ``centre``; and which
    of those pixels have all four neighbours valid (and are off the border)."""
    dx = np.take(cv2.filter2D(grid, -1, _CENTRAL, borderType=cv2.BORDER_CONSTANT).reshape(-1, 3), pixels, axis=0)
    dy = np.take(cv2.filter2D(grid, -1, _CENTRAL.T, borderType=cv2.BORDER_CONSTANT).reshape(-1, 3), pixels, axis=0)
    inner = cv2.erode(valid.view(np.uint8), _CROSS, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    ok = np.take(inner, pixels) > 0
    n = np.stack([dx[:, 1] * dy[:, 2] - dx[:, 2] * dy[:, 1], dx[:, 2] * dy[:, 0] - dx[:, 0] * dy[:, 2],
                  dx[:, 0] * dy[:, 1] - dx[:, 1] * dy[:, 0]], axis=1)
    norm = np.sqrt(np.einsum("ij,ij->i", n, n))
    ok &= norm > 0
    n /= np.where(norm > 0, norm, 1)[:, None]
    away = np.einsum("ij,ij->i", centre - np.take(grid.reshape(-1, 3), pixels, axis=0), n) < 0
    n[away] *= -1
    return n, ok


def left_right_error(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """|d + d'| per pixel (px): how far the right disparity d' at x - d is from -d, the left
    disparity d. A consistent match has it small."""
    h, w = left.shape
    xr = np.arange(w, dtype=np.float32)[None, :] - np.nan_to_num(left)
    back = cv2.remap(right, xr, np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)).copy(),
                     cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    return np.abs(left + back)


@dataclass(frozen=True)
class Checks:
    """What a pod's matching keeps and how it refines what it keeps (the node's params)."""
    min_confidence: float           # the WLS filter's confidence a pixel needs
    min_signal: float               # DN: darker on average is unlit backdrop
    max_lr_px: float                # the left-right check's tolerance
    fill: bool = False              # fill the lit holes, at a lower confidence
    backdrop_margin_px: int = 0     # pixels this close to the unlit backdrop are left out
    refine_window: int = 0          # px; 0: no sub-pixel refinement against the images
    refine_iterations: int = 2
    max_refine_px: float = 0.5      # a refinement moving a match further is not taken
    smooth_px: float = 0.0          # sigma of the smoothing over valid pixels (0: none)

    @classmethod
    def from_params(cls, p: dict) -> "Checks":
        return cls(p["min_confidence"], p["min_signal"], p["max_lr_px"], p["fill"],
                   p["backdrop_margin_px"], p["refine_window"] if p["refine"] else 0, p["refine_iterations"],
                   p["max_refine_px"], p["smooth_px"])


def lit_pixels(image: np.ndarray, checks: Checks) -> np.ndarray:
    """Where a projector lights the scene, less a margin along the unlit backdrop: a matching
    window across the head's outline lines up the outline, not the surface behind the window's
    centre."""
    if checks.min_signal <= 0:
        return np.ones(image.shape, bool)
    lit = (cv2.blur(image, (9, 9)) >= checks.min_signal).view(np.uint8)
    if checks.backdrop_margin_px > 0:
        size = 2 * checks.backdrop_margin_px + 1
        lit = cv2.erode(lit, np.ones((size, size), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=1)
    return lit > 0


def match_rectified(rl: np.ndarray, rr: np.ndarray, matcher, right_matcher, wls,
                    checks: Checks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Disparity (px, float32, NaN where invalid), which pixels have one, and confidence in [0, 1]
    of a rectified pair.

    The left matches are checked against the right ones and by the WLS filter's confidence.
    Refined (``checks.refine_window``), each kept match is fitted to the images to sub-pixel
    precision (refine.py); unrefined, the WLS filter smooths the noise of good matches, but where
    it moved a match by over a pixel it filled a hole or bled across an edge, and the checked raw
    match stands instead. With ``checks.fill`` the holes that a projector lights are filled: from
    the matcher's own match (unchecked), else from the WLS filter's interpolation, below all of
    those."""
    dl = matcher.compute(rl, rr)
    min_disp = matcher.getMinDisparity()
    # only what a projector lights: a dark backdrop holds nothing but sensor noise to match
    lit = lit_pixels(rl, checks)
    raw = dl.astype(np.float32) / 16.0
    matched = (dl >= min_disp * 16) & lit
    dr16 = right_matcher.compute(rr, rl)
    lr = left_right_error(raw, dr16.astype(np.float32) / 16.0)
    valid = matched & (lr <= checks.max_lr_px)
    filtered = None
    if wls is not None:
        filtered = wls.filter(dl, rl, disparity_map_right=dr16).astype(np.float32) / 16.0
        edge_conf = wls.getConfidenceMap() / np.float32(255.0)
        disp = raw if checks.refine_window else np.where(np.abs(filtered - raw) <= 1.0, filtered, raw)
        valid &= edge_conf >= checks.min_confidence
    else:
        disp = raw
        edge_conf = np.ones(raw.shape, np.float32)
    disp = np.where(valid, disp, np.nan).astype(np.float32)
    unmatched = np.zeros(raw.shape, bool)
    if checks.fill:
        disp, valid, unmatched = _filled(disp, valid, ~valid & lit, matched, raw, filtered, min_disp)
    lhp, rhp = refine.highpass(rl), refine.highpass(rr)
    if checks.refine_window:
        disp = refine.refine(lhp, rhp, disp, checks.refine_window, checks.refine_iterations, checks.max_refine_px)
    disp = refine.smooth(disp, checks.smooth_px)
    conf = confidence(refine.agreement(lhp, rhp, disp, checks.refine_window or WINDOW_PX), edge_conf)
    # the WLS filter's interpolation, where no match was, ranks below every match
    conf[unmatched] = _UNMATCHED
    return disp, valid, np.where(valid, conf, 0).astype(np.float32)


def _filled(disp: np.ndarray, valid: np.ndarray, holes: np.ndarray, matched: np.ndarray, raw: np.ndarray,
            filtered: np.ndarray | None, min_disp: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``disp`` with its ``holes`` filled from the matcher's own (unchecked) match where it made
    one, else from the WLS filter's interpolation; the pixels that now have a disparity; and those
    filled from the interpolation (no match there)."""
    from_match = holes & matched
    disp = np.where(from_match, raw, disp)
    unmatched = np.zeros(holes.shape, bool)
    if filtered is not None:
        unmatched = holes & ~from_match & (filtered >= min_disp)
        disp = np.where(unmatched, filtered, disp)
    return disp.astype(np.float32), valid | from_match | unmatched, unmatched


WINDOW_PX = 9         # the window the agreement of unrefined matches is measured over
_UNMATCHED = 1e-3


def confidence(agreement: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """A match's confidence in [0, 1]: how well its windows agree (normalised cross-correlation,
    0 if negative), less near a depth edge and where the left and right matches disagree (the
    WLS filter's confidence, 0 there, from a floor of a sixth). (A factor for the left-right
    disagreement itself, 1 / (1 + |d + d'|), ranks the Middlebury pair's matches worse.)"""
    return (np.maximum(agreement, 0) * (0.2 + edge) / 1.2).astype(np.float32)


def to_native(disp: np.ndarray, pair: Pair) -> np.ndarray:
    """A rectified disparity map (NaN where unknown) resampled at the left camera's native pixels:
    bilinear over the known disparities under each footprint, unknown where they weigh less than
    half of it."""
    known = np.isfinite(disp).astype(np.float32)
    weight = cv2.remap(known, *pair.back_fixed, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    total = cv2.remap(np.where(known > 0, disp, 0).astype(np.float32), *pair.back_fixed, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return np.where(weight >= 0.5, total / np.maximum(weight, 1e-6), np.nan).astype(np.float32)


def match_pod(pair: Pair, left: np.ndarray, right: np.ndarray, colour: np.ndarray | None, colour_cam,
              matcher, right_matcher, wls, checks: Checks, pod: int) -> PodResult:
    rl = cv2.remap(left, *pair.maps_left, cv2.INTER_LINEAR)
    rr = cv2.remap(right, *pair.maps_right, cv2.INTER_LINEAR)
    disp, valid, conf = match_rectified(rl, rr, matcher, right_matcher, wls, checks)
    native = to_native(disp, pair)
    native_conf = cv2.remap(conf, *pair.back_fixed, cv2.INTER_LINEAR)
    d = native + np.float32(pair.shift)
    ok = np.isfinite(d) & (d > 0)
    pixels = np.flatnonzero(ok)
    # rectified coordinates of each native pixel and its disparity, to 3D (what Q does, in float32)
    f, cx, cy = (np.float32(v) for v in (pair.focal, *pair.centre))
    z = np.float32(pair.focal * pair.baseline) / d.ravel()[pixels]
    rect = np.stack([(pair.back[0].ravel()[pixels] - cx) * (z / f), (pair.back[1].ravel()[pixels] - cy) * (z / f), z],
                    axis=1)
    cam = rect @ pair.to_rect.astype(np.float32)           # left camera frame
    depth = np.zeros(left.shape, np.float32)
    depth.flat[pixels] = cam[:, 2]
    world = (cam - pair.left.t.astype(np.float32)) @ pair.left.R.astype(np.float32)
    grid = np.zeros(left.shape + (3,), np.float32)
    grid.reshape(-1, 3)[pixels] = world
    normals, keep = grid_normals(grid, ok, pixels, pair.left.centre.astype(np.float32))
    xyz = world[keep]
    pixels = pixels[keep]
    if colour is not None and colour_cam is not None and len(xyz):
        px = colour_cam.project(xyz)
        xi = np.clip(np.rint(px[:, 0]), 0, colour.shape[1] - 1).astype(np.intp)
        yi = np.clip(np.rint(px[:, 1]), 0, colour.shape[0] - 1).astype(np.intp)
        rgb = np.take(colour.reshape(-1, 3), yi * colour.shape[1] + xi, axis=0)
    else:
        grey = left.ravel()[pixels]
        rgb = np.repeat(grey[:, None], 3, axis=1)
    points = {"xyz": xyz, "rgb": rgb.astype(np.uint8), "normal": normals[keep],
              "confidence": native_conf.ravel()[pixels], "pod": np.full(len(xyz), pod, np.uint8)}
    return PodResult(depth, points)
