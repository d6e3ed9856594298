"""Image values at sub-pixel positions, through OpenCV's remap (pixel centres at integers, as
``Camera.project`` gives them)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_COLUMNS = 4096  # remap wants maps under 32767 rows: the samples are laid out as an image this wide


@dataclass(frozen=True)
class PixelGrid:
    """Pixel positions laid out as the map OpenCV's remap reads: ``map`` [rows, 4096, 2] float32,
    the first ``n`` of them the positions, the rest outside every image."""
    map: np.ndarray
    n: int


def pixel_grid(px: np.ndarray) -> PixelGrid:
    """Pixels px [n, 2] (x, y) as a ``PixelGrid``: made once, it serves every image sampled there."""
    px = np.asarray(px, np.float32)
    n = len(px)
    rows = max(1, -(-n // _COLUMNS))
    m = np.empty((rows * _COLUMNS, 2), np.float32)
    if px.strides[1] == 4:   # each (x, y) copied as one 8-byte item: ten times quicker from a wider array's columns
        m.view(np.complex64)[:n, 0] = px.view(np.complex64)[:, 0]
    else:
        m[:n] = px
    m[n:] = -1e6
    return PixelGrid(m.reshape(rows, _COLUMNS, 2), n)


def sample(img: np.ndarray, px, nearest: bool = False, outside: float = 0.0) -> np.ndarray:
    """Samples [n] (or [n, channels]) of an image [H, W] (or [H, W, channels]) at pixels px [n, 2]
    (x, y) or a ``PixelGrid`` of them, bilinear unless ``nearest``; ``outside`` beyond the image."""
    grid = px if isinstance(px, PixelGrid) else pixel_grid(px)
    out = cv2.remap(img, grid.map, None, cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=outside)
    return out.reshape(-1, *img.shape[2:])[:grid.n]


def sample_planes(planes: list[np.ndarray], grid: PixelGrid) -> np.ndarray:
    """Bilinear samples [k, n] of k single-channel images [H, W] at a ``PixelGrid``'s pixels (0
    beyond the images), channels first: each row a remap's output, with no copy."""
    rows, columns = grid.map.shape[:2]
    out = np.empty((len(planes), rows * columns), np.float32)
    for plane, row in zip(planes, out):
        cv2.remap(plane, grid.map, None, cv2.INTER_LINEAR, dst=row.reshape(rows, columns),
                  borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return out[:, :grid.n]
