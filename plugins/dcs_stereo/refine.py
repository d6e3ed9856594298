"""Sub-pixel refinement of a rectified pair's disparity, and smoothing over the valid pixels.

A semi-global matcher's sub-pixel step fits a parabola to its matching cost, which pulls each
disparity towards whole pixels ("pixel locking": on a face, bands of error along the lines of
equal depth). The refinement here fits the disparity to the images themselves, as Lucas and
Kanade's image registration does (Lucas & Kanade, "An iterative image registration technique
with an application to stereo vision", IJCAI 1981), along the rectified rows: each pixel's match
is moved to where the window around it lines up best with the right image, in the least-squares
sense, on images whose local mean is taken out (so that the two cameras' gains and the projector's
falloff do not count).
"""

from __future__ import annotations

import cv2
import numpy as np

_DERIVATIVE = np.array([[-0.5, 0.0, 0.5]], np.float32)
_FAR = np.float32(1e6)  # a disparity no pixel has
HIGHPASS_PX = 15   # the box whose mean the fit takes out of both images: wider than its window


def highpass(image: np.ndarray) -> np.ndarray:
    """The image (float32) less its local mean: what refine and agreement compare."""
    f = image.astype(np.float32)
    return f - cv2.blur(f, (HIGHPASS_PX, HIGHPASS_PX))


def refine(lhp: np.ndarray, rhp: np.ndarray, disparity: np.ndarray, window: int, iterations: int,
           max_move_px: float) -> np.ndarray:
    """``disparity`` (float32 px, the left pixel x matching the right one at x - d) refined against
    the rectified images, high-passed (``highpass``), NaN kept as NaN.

    Each iteration linearises the right image about the current match of every pixel and solves,
    for each ``window`` x ``window`` box, for the one disparity that best explains the residuals of
    all its pixels (their own estimates weighted by the squared image gradient): a weighted local
    least-squares fit, stable under iteration. A pixel whose fit lands more than ``max_move_px``
    from its match (a box across a depth edge, or without texture) keeps its match."""
    known = np.isfinite(disparity)
    start = np.where(known, disparity, 0).astype(np.float32)
    gradient = cv2.filter2D(rhp, -1, _DERIVATIVE)
    h, w = lhp.shape
    xs = np.broadcast_to(np.arange(w, dtype=np.float32)[None, :], (h, w))
    ys = np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)).copy()
    d = start
    box = (window, window)
    for _ in range(iterations):
        x = xs - d
        warped = cv2.remap(rhp, x, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        # the holes lend nothing to their neighbours' fits
        g = cv2.remap(gradient, x, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE) * known
        g2 = g * g
        weight = cv2.boxFilter(g2, -1, box, normalize=False)
        fit = cv2.boxFilter(g2 * d - g * (lhp - warped), -1, box, normalize=False) / np.maximum(weight, 1e-3)
        d = np.where(np.abs(fit - start) <= max_move_px, fit, start).astype(np.float32)
    return np.where(known, d, np.nan).astype(np.float32)


def agreement(lhp: np.ndarray, rhp: np.ndarray, disparity: np.ndarray, window: int) -> np.ndarray:
    """The zero-mean normalised cross-correlation, in [-1, 1], of the ``window`` x ``window`` box
    around each left pixel with the right image's box at its match (NaN disparities count as 0),
    on high-passed images."""
    h, w = lhp.shape
    x = np.arange(w, dtype=np.float32)[None, :] - np.nan_to_num(disparity).astype(np.float32)
    ys = np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)).copy()
    warped = cv2.remap(rhp, x, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def mean(a):
        return cv2.boxFilter(a, -1, (window, window))
    ml, mr = mean(lhp), mean(warped)
    covariance = mean(lhp * warped) - ml * mr
    spread = (mean(lhp * lhp) - ml * ml) * (mean(warped * warped) - mr * mr)
    return covariance / np.sqrt(np.maximum(spread, 1e-6))


def smooth(disparity: np.ndarray, sigma_px: float, max_step_px: float = 1.0) -> np.ndarray:
    """A Gaussian average (sigma in px) of the valid (finite) disparities around each valid pixel,
    across no depth edge: a pixel whose 3 x 3 neighbourhood spans more than ``max_step_px`` keeps
    its own disparity and lends it to no neighbour. Holes stay holes and lend nothing."""
    if sigma_px <= 0:
        return disparity
    known = np.isfinite(disparity)
    zeroed = np.where(known, disparity, 0).astype(np.float32)
    square = np.ones((3, 3), np.uint8)
    top = cv2.dilate(np.where(known, disparity, -_FAR).astype(np.float32), square)
    bottom = cv2.erode(np.where(known, disparity, _FAR).astype(np.float32), square)
    flat = known & (top - bottom <= max_step_px)
    size = 2 * int(np.ceil(3 * sigma_px)) + 1
    total = cv2.GaussianBlur(np.where(flat, zeroed, 0), (size, size), sigma_px)
    weight = cv2.GaussianBlur(flat.astype(np.float32), (size, size), sigma_px)
    out = np.where(flat & (weight > 0), total / np.maximum(weight, 1e-6), zeroed)
    return np.where(known, out, np.nan).astype(np.float32)
