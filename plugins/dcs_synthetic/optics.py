"""The synthetic rig's optics: the sensor that turns light into 8-bit pixels."""

from __future__ import annotations

import cv2
import numpy as np


def sensor(value: np.ndarray, p, seed: int) -> np.ndarray:
    """Optics blur, then shot and read noise on the signal in DN, then 8-bit quantisation.

    The noise comes from OpenCV's generator (one per thread, seeded here), which draws normal
    samples four times faster than NumPy's."""
    signal = cv2.GaussianBlur(value, (0, 0), p["blur_px"]) if p["blur_px"] > 0 else value.copy()
    signal *= 255.0
    variance = np.maximum(signal, 0)
    variance *= p["shot_noise"]
    variance += p["read_noise_dn"] ** 2
    noisy = np.empty_like(signal)
    cv2.setRNGSeed(seed)
    cv2.randn(noisy, 0.0, 1.0)
    noisy *= np.sqrt(variance, out=variance)
    noisy += signal
    return np.clip(np.rint(noisy, out=noisy), 0, 255, out=noisy).astype(np.uint8)
