"""Image values at sub-pixel positions, through OpenCV's remap (pixel centres at integers, as
``Camera.project`` gives them)."""

from __future__ import annotations

import cv2
import numpy as np

_COLUMNS = 4096  # remap wants maps under 32767 rows: the samples are laid out as an image this wide


def sample(img: np.ndarray, px: np.ndarray, nearest: bool = False, outside: float = 0.0) -> np.ndarray:
    """Samples [n] (or [n, channels]) of an image [H, W] (or [H, W, channels]) at pixels px [n, 2]
    (x, y), bilinear unless ``nearest``; ``outside`` beyond the image."""
    n = len(px)
    rows = max(1, -(-n // _COLUMNS))
    m = np.empty((rows * _COLUMNS, 2), np.float32)
    m[:n] = px
    m[n:] = -1e6
    out = cv2.remap(img, m.reshape(rows, _COLUMNS, 2), None, cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=outside)
    return out.reshape(rows * _COLUMNS, *img.shape[2:])[:n]
