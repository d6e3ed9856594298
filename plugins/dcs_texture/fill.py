"""Pull-push hole filling (Gortler et al., "The Lumigraph", SIGGRAPH 1996, section 3.3): the known
texels averaged down a pyramid (pull), then each level's holes filled from the level above,
blended by how much of each texel was known (push). Every texel of the image gets a colour that
varies smoothly from the known texels around it, and the known ones keep theirs.

The pyramid weighs each known texel by how sure its colour is: a hole bordered by texels only a
grazing view saw (bright where the normal's error divides the shading out too far) takes the
colour of the well-seen skin beyond them, not theirs."""

from __future__ import annotations

import cv2
import numpy as np


def _pull(colour: np.ndarray, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The next level up: known-weighted averages of 2x2 blocks, and how known each block is."""
    h, w = known.shape
    size = (-(-w // 2), -(-h // 2))
    k4 = cv2.resize(known, size, interpolation=cv2.INTER_AREA)
    c4 = cv2.resize(colour * known[..., None], size, interpolation=cv2.INTER_AREA).reshape(size[1], size[0], -1)
    return c4 / np.maximum(k4, 1e-12)[..., None], np.minimum(k4 * 4.0, 1.0)


def pull_push(colour: np.ndarray, known: np.ndarray) -> np.ndarray:
    """colour [H, W, C] float32 with its texels' knownness [H, W] in 0..1 (1 known, 0 a hole):
    every hole filled. An image with no known texel comes back as it is."""
    colour = colour.astype(np.float32)
    known = known.astype(np.float32)
    if not known.any():
        return colour
    levels = [(colour, known)]
    while min(levels[-1][1].shape) > 1:
        levels.append(_pull(*levels[-1]))
    filled = levels[-1][0]
    for c, k in reversed(levels[:-1]):
        up = cv2.resize(filled, (k.shape[1], k.shape[0]), interpolation=cv2.INTER_LINEAR)
        filled = c + (up.reshape(c.shape) - c) * (1.0 - k[..., None])
    return filled


def fill_holes(planes: np.ndarray, known: np.ndarray, confidence: np.ndarray) -> np.ndarray:
    """Channels [C, H, W] with the holes (``known`` False [H, W]) filled in place by pull-push over
    the known texels weighted by ``confidence`` [H, W] in 0..1; the known texels keep their values.
    (The first pull runs on the channels premultiplied by the weight, in one resize; pull-push's
    last push at full size only matters for the holes, which take the level above as it is.)"""
    h, w = known.shape
    weight = np.where(known, np.maximum(confidence, 1e-3), 0.0).astype(np.float32)
    premultiplied = cv2.merge([np.multiply(plane, weight, dtype=np.float32) for plane in planes] + [weight])
    half = cv2.resize(premultiplied, (-(-w // 2), -(-h // 2)), interpolation=cv2.INTER_AREA)
    above = half[..., -1]
    coarse = pull_push(half[..., :-1] / np.maximum(above, 1e-12)[..., None], np.minimum(above * 4.0, 1.0))
    up = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w, -1)
    holes = ~known
    for k, plane in enumerate(planes):
        np.copyto(plane, up[..., k], where=holes)
    return planes
