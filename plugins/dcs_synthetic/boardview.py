"""How the rig's cameras film a calibration board: the printed board seen through each pixel's
ray, averaged over the pixel, lit evenly (the projectors off, as for a calibration take), through
the rig's sensor."""

from __future__ import annotations

import functools
import json

import cv2
import numpy as np

from dcsflow.face.board import Board
from dcsflow.face.camera import Camera, pixel_rays

from .optics import sensor

TEXELS_PER_MM = 10.0       # the printed board's resolution: a fifth of a pixel's footprint at 800 mm
SUBSAMPLES = 4             # per pixel and axis: the board's edges are averaged over the pixel's area
BACKGROUND = 0.15          # the studio behind the board
BACK_OF_BOARD = 0.45       # the board's unprinted back


@functools.lru_cache(maxsize=4)
def printed(board_json: str) -> tuple[np.ndarray, float]:
    """The board's albedo [rows, cols] float32 (black 0.05, white 0.9) with a white margin of half a
    square all round, and the margin in mm."""
    board = Board.from_json(json.loads(board_json))
    img = board.printed(TEXELS_PER_MM)
    return (0.05 + img.astype(np.float32) * (0.85 / 255)).astype(np.float32), board.margin_mm


def board_view(cam: Camera, board: Board, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What a camera sees of the board: the light reaching each pixel [H, W] (0 to 1, before the
    sensor) and the depth of the board along the optical axis [H, W] (0 where it is not seen)."""
    h, w = cam.height, cam.width
    direction = pixel_rays(cam)[:, 3:]                     # every ray leaves the camera centre
    R, t = pose[:3, :3], pose[:3, 3]
    to_camera = ((cam.centre - t) @ R).astype(np.float32)  # the camera in the board's frame
    along = (direction @ R[:, 2].astype(np.float32)).reshape(h, w)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.float32(-to_camera[2]) / along              # distance along each ray to the board's plane
    s[~(s > 0)] = np.nan                                   # rays that never meet it
    local = direction @ R[:, :2].astype(np.float32)        # the rays' directions in the board's x, y
    albedo, margin = printed(json.dumps(board.to_json(), sort_keys=True))
    margin = np.float32(margin)
    if to_camera[2] > 0:                                   # the camera is behind the board: its plain back
        albedo = np.full_like(albedo, BACK_OF_BOARD)
    # texel coordinates of each pixel's hit, and their steps to the neighbouring pixels
    u = ((to_camera[0] + margin) + s * local[:, 0].reshape(h, w)) * np.float32(TEXELS_PER_MM) - np.float32(0.5)
    v = ((to_camera[1] + margin) + s * local[:, 1].reshape(h, w)) * np.float32(TEXELS_PER_MM) - np.float32(0.5)
    u, v = np.nan_to_num(u, nan=-1e6), np.nan_to_num(v, nan=-1e6)
    uu, uv, vu, vv = np.gradient(u, axis=1), np.gradient(u, axis=0), np.gradient(v, axis=1), np.gradient(v, axis=0)
    light = np.zeros((h, w), np.float32)
    offsets = [np.float32(k) for k in (np.arange(SUBSAMPLES) + 0.5) / SUBSAMPLES - 0.5]
    for a in offsets:
        for b in offsets:
            light += cv2.remap(albedo, u + a * uu + b * uv, v + a * vu + b * vv, cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=BACKGROUND)
    light /= np.float32(SUBSAMPLES * SUBSAMPLES)
    rows, cols = albedo.shape
    seen = (u >= -0.5) & (u < cols - 0.5) & (v >= -0.5) & (v < rows - 0.5)
    # even light from all round the rig: the board darkens a little as it turns away
    shade = np.where(seen, 0.55 + 0.45 * np.abs(along), 1.0).astype(np.float32)
    axis = (direction @ cam.R[2].astype(np.float32)).reshape(h, w)
    depth = np.where(seen, np.nan_to_num(s) * axis, 0.0).astype(np.float32)
    return light * shade, depth


def film(cams: list[Camera], board: Board, poses: np.ndarray, frames: range, p) -> dict[str, np.ndarray]:
    """The rig's images and true depth of the board in these frames, through the rig's sensor."""
    mono_cams = [c for c in cams if c.role != "colour"]
    colour_cams = [c for c in cams if c.role == "colour"]
    n, h, w = len(frames), p["height"], p["width"]
    mono = np.zeros((n, len(mono_cams), h, w), np.uint8)
    colour = np.zeros((n, len(colour_cams), h, w, 3), np.uint8)
    depth = np.zeros((n, len(mono_cams), h, w), np.float32)
    order = {c.name: k for k, c in enumerate(cams)}
    for i, frame in enumerate(frames):
        for j, cam in enumerate(mono_cams):
            light, depth[i, j] = board_view(cam, board, poses[i])
            mono[i, j] = sensor(light, p, _seed(p, frame, order[cam.name]))
        for j, cam in enumerate(colour_cams):
            light, _ = board_view(cam, board, poses[i])
            colour[i, j] = sensor(np.repeat(light[..., None], 3, axis=2), p, _seed(p, frame, order[cam.name]))
    return {"mono": mono, "colour": colour, "depth": depth}


def _seed(p, frame: int, camera: int) -> int:
    return int(np.random.default_rng([p["noise_seed"], frame, camera]).integers(2**31))
