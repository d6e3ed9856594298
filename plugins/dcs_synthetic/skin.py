"""Skin detail finer than the head model's vertices, for the synthetic rig: pores, freckles and
fine mottling, as a seeded texture in the head's UV atlas.

The problem: the subject's albedo is one colour per vertex, 2-3 mm apart, so its skin carries
nothing an optical flow or a passive stereo matcher could follow at the scale of a pixel (0.3-0.5
mm on the face for the rigs simulated here), where real skin shows pores, freckles and blotches
(Beeler et al. 2010 reconstruct faces to a fraction of a millimetre from that texture alone).

The algorithm: one periodic tile of TILE x TILE texels of TEXEL_MM, a factor per RGB channel
that multiplies the albedo (and its grey for the mono cameras), made once per seed:

- pores: dark Gaussian dots, PORES_PER_MM2 of them, PORE_DIAMETER_MM across (full width at half
  depth), PORE_DEPTH darker at the centre, grey;
- freckles and moles: FRECKLES_PER_CM2, FRECKLE_DIAMETER_MM across (log-uniform), FRECKLE_DEPTH
  darker, browner (melanin takes more blue than red);
- mottling: two band-limited noise fields over MOTTLE_WAVELENGTHS_MM (equal power per octave):
  brightness of MOTTLE_RMS, and red blotches where the other is positive (haemoglobin takes
  green), of about REDNESS_RMS;

docs/sources.md ("The skin's detail") gives where each figure comes from and which are assumed.
A hit's texture coordinates are its triangle's atlas coordinates (the topology's ``uv`` and
``faces_uv``) interpolated by the hit's barycentric coordinates, scaled by atlas_mm(): the same
skin point in every frame, however the head moves or the face deforms. The atlas, not the head's
rest frame in 3D, because the tile can be prefiltered once: every rig simulated here has pixels
coarser than the pores, and a texture sampled at one point per pixel without prefiltering
aliases into noise that differs between two cameras (and between frames) where a real sensor
integrates over its pixel. A mip-map (L. Williams, *Pyramidal parametrics*, SIGGRAPH 1983)
holds the tile averaged over 2^k texels; each camera reads the two levels about its pixel's
footprint on the face and blends them, one cv2.remap per level, a few percent of the rig's time.

The residual: the atlas stretches the texture where its scale departs from atlas_mm() (within
10 % over two thirds of the face's area, 20 % over 87 %); islands' seams cut pores and show the
mottling's step; the tile repeats every TILE * TEXEL_MM (about the face's width); one footprint
a camera, so obliquely seen skin is slightly under-filtered.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from dcsflow.face import ict
from dcsflow.face.sampling import pixel_grid

TEXEL_MM = 0.1          # the finest texels: detail down to 0.2 mm wavelengths
TILE = 2048             # texels a side: the tile repeats every 204.8 mm
COARSE = 4              # freckles and mottling are drawn on texels this many times coarser (0.4 mm)
PORES_PER_MM2 = 3.0
PORE_DIAMETER_MM = (0.1, 0.3)
PORE_DEPTH = 0.3
FRECKLES_PER_CM2 = 0.5
FRECKLE_DIAMETER_MM = (0.5, 3.0)
FRECKLE_DEPTH = (0.1, 0.3)
MOTTLE_WAVELENGTHS_MM = (2.0, 20.0)
MOTTLE_RMS = 0.04
REDNESS_RMS = 0.03
MELANIN_RGB = np.float32([0.7, 1.0, 1.3])     # a freckle's darkening per channel, relative
HAEMOGLOBIN_RGB = np.float32([0.0, 1.0, 0.5])  # redness: less green, some less blue
SKIN_RGB = np.array([205.0, 160.0, 135.0])     # the subject's plain skin colour (8-bit sRGB values)
LUMA = np.float32([0.3, 0.59, 0.11])           # what the mono cameras see of a colour
FWHM_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))  # a Gaussian's full width at half maximum over its sigma


@dataclass(frozen=True)
class Texture:
    """The tile's mip-map: ``rgb[k]`` [s, s, 3] and ``grey[k]`` [s, s] float32 factors about 1,
    level k of texels TEXEL_MM * 2^k (s = TILE / 2^k)."""
    rgb: tuple[np.ndarray, ...]
    grey: tuple[np.ndarray, ...]


@functools.lru_cache(maxsize=1)
def atlas_mm() -> float:
    """Millimetres of the neutral ICT face per unit of its UV atlas: the median over the face's
    triangles of sqrt(area on the head / area in the atlas)."""
    neutral, faces, uv, faces_uv = ict.mesh()
    face = (faces < ict.FACE_VERTICES).all(1)
    p, t = neutral[faces[face]].astype(np.float64), uv[faces_uv[face]].astype(np.float64)
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    flat = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    return float(np.median(np.sqrt(area / np.maximum(flat, 1e-12))))


def _spots(size: int, rng: np.random.Generator, count: int, sigma: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """[size, size] float32: ``count`` Gaussian spots at seeded places of a periodic image, each of
    its ``sigma`` (texels) and peak ``depth``, summed."""
    centre = rng.uniform(0, size, (count, 2))
    reach = int(np.ceil(3 * sigma.max()))
    offset = np.arange(-reach, reach + 1)
    cell = np.floor(centre).astype(np.int64)
    dx = cell[:, 0, None] + offset[None] - centre[:, 0, None] + 0.5   # texel centres at +0.5
    dy = cell[:, 1, None] + offset[None] - centre[:, 1, None] + 0.5
    gx, gy = (np.exp(-d * d / (2 * sigma[:, None] ** 2)) for d in (dx, dy))
    value = (depth[:, None, None] * gy[:, :, None] * gx[:, None, :]).ravel()
    xs, ys = ((cell[:, k, None] + offset[None]) % size for k in (0, 1))
    index = (ys[:, :, None] * size + xs[:, None, :]).ravel()
    return np.bincount(index, value, size * size).reshape(size, size).astype(np.float32)


def _band_noise(size: int, texel_mm: float, rng: np.random.Generator, rms: float) -> np.ndarray:
    """[size, size] float32 periodic noise of wavelengths MOTTLE_WAVELENGTHS_MM, equal power per
    octave (a power spectrum falling as 1 / f^2), of RMS ``rms``."""
    f = np.hypot(*np.meshgrid(np.fft.fftfreq(size, texel_mm), np.fft.rfftfreq(size, texel_mm), indexing="ij"))
    low, high = (1.0 / w for w in MOTTLE_WAVELENGTHS_MM[::-1])
    band = ((f >= low) & (f <= high)) / np.maximum(f, low)
    field = np.fft.irfft2(np.fft.rfft2(rng.normal(size=(size, size))) * band, s=(size, size))
    return (field * (rms / field.std())).astype(np.float32)


def _upsample(img: np.ndarray, factor: int) -> np.ndarray:
    """A periodic image [s, s, c] bilinearly ``factor`` times finer, [s * factor, s * factor, c]."""
    fine = (np.arange(img.shape[0] * factor, dtype=np.float32) + 0.5) / factor - 0.5
    x, y = np.meshgrid(fine, fine)
    return cv2.remap(img, x, y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)


@functools.lru_cache(maxsize=2)
def texture(seed: int) -> Texture:
    """The seeded tile and its mip-map down to 16 texels."""
    rng = np.random.default_rng([seed, 0x5C1])
    coarse_size, coarse_mm = TILE // COARSE, TEXEL_MM * COARSE
    area_mm2 = (TILE * TEXEL_MM) ** 2
    n = rng.poisson(FRECKLES_PER_CM2 * area_mm2 / 100.0)
    diameter = np.exp(rng.uniform(*np.log(FRECKLE_DIAMETER_MM), n))
    melanin = _spots(coarse_size, rng, n, diameter / FWHM_SIGMA / coarse_mm, rng.uniform(*FRECKLE_DEPTH, n))
    brightness = _band_noise(coarse_size, coarse_mm, rng, MOTTLE_RMS)
    redness = np.maximum(_band_noise(coarse_size, coarse_mm, rng, 2 * REDNESS_RMS), 0)  # red blotches only
    coarse = ((1.0 + brightness)[..., None] * (1.0 - np.clip(melanin, 0, 0.9)[..., None] * MELANIN_RGB)
              * (1.0 - redness[..., None] * HAEMOGLOBIN_RGB))
    n = rng.poisson(PORES_PER_MM2 * area_mm2)
    pores = _spots(TILE, rng, n, rng.uniform(*PORE_DIAMETER_MM, n) / FWHM_SIGMA / TEXEL_MM,
                   np.full(n, PORE_DEPTH))
    rgb = _upsample(coarse.astype(np.float32), COARSE) * (1.0 - np.clip(pores, 0, 0.9))[..., None]
    rgb = np.clip(rgb / rgb.mean((0, 1)), 0.0, 2.0)  # the albedo's mean colour kept: detail only
    weight = (LUMA * SKIN_RGB / (LUMA @ SKIN_RGB)).astype(np.float32)
    levels = [rgb]
    while levels[-1].shape[0] > 16:
        a = levels[-1]
        levels.append(0.25 * (a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2]))
    return Texture(tuple(levels), tuple(np.ascontiguousarray(a @ weight) for a in levels))


def factors(tex: Texture, uv: np.ndarray, footprint_mm: float, grey: bool) -> np.ndarray:
    """The texture's factors at atlas coordinates uv [2, n], prefiltered to a pixel footprint of
    ``footprint_mm`` on the skin: [n] grey, or [3, n] per RGB channel."""
    level = float(np.clip(np.log2(max(footprint_mm, 1e-6) / TEXEL_MM), 0, len(tex.rgb) - 1))
    low = int(np.floor(level))
    out = None
    for k, weight in ((low, 1.0 - (level - low)), (low + 1, level - low)):
        if weight <= 0:
            continue
        scale = atlas_mm() / (TEXEL_MM * 2 ** k)
        px = np.empty((uv.shape[1], 2), np.float32)
        np.multiply(uv[0], scale, out=px[:, 0])
        np.multiply(uv[1], scale, out=px[:, 1])
        px -= 0.5
        grid = pixel_grid(px)
        img = tex.grey[k] if grey else tex.rgb[k]
        got = cv2.remap(img, grid.map, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        got = got.reshape(-1, *img.shape[2:])[:grid.n]
        out = got * weight if out is None else out + got * weight
    return out if grey else np.ascontiguousarray(out.T)
