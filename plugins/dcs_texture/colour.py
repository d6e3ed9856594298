"""The sRGB encoding (IEC 61966-2-1) both ways, by tables: a camera's 8-bit codes to linear light,
and linear light to a texture's 8- or 16-bit codes."""

from __future__ import annotations

import cv2
import numpy as np

COLOUR_SPACES = ("srgb", "linear")
STEPS = 65536   # steps of linear light in the table of codes: within a fortieth of an 8-bit level of the curve


def _decode(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _encode(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1 / 2.4) - 0.055)


_LINEAR = {"linear": (np.arange(256) / 255.0).astype(np.float32),
           "srgb": _decode(np.arange(256) / 255.0).astype(np.float32)}
_CODES = {bits: np.rint(_encode(np.linspace(0.0, 1.0, STEPS)) * (2 ** bits - 1)).astype(np.uint8 if bits == 8 else np.uint16)
          for bits in (8, 16)}


def linear_planes(image: np.ndarray, space: str) -> list[np.ndarray]:
    """An 8-bit image [H, W, C] in ``space`` ('srgb' or 'linear' codes) as C planes [H, W] of
    linear light in 0..1, float32."""
    table = _LINEAR[space]
    return [table[image[..., k]] for k in range(image.shape[-1])]


def srgb_codes(values: np.ndarray, bits: int = 8) -> np.ndarray:
    """Linear light (float32, any shape; clipped to 0..1) as sRGB codes of ``bits`` bits (8 or 16)."""
    values = np.asarray(values, np.float32)
    # OpenCV's saturating conversion rounds and clips in one pass
    index = cv2.multiply(values.reshape(-1, 1), STEPS - 1.0, dtype=cv2.CV_16U).reshape(values.shape)
    return _CODES[bits][index]
