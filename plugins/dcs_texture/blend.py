"""One frame's colour at surface points (texels or vertices) from the colour cameras: each camera's
sample weighted by how well it sees the point (``views``), the light of a strobe at the camera
taken out, the cameras' colour balance evened out, then blended.

Colour is blended in linear light (the cameras' codes decoded first when they are sRGB). With ``light='camera'`` (the seed's rig: a strobe at each
colour camera, section 2) a camera sees albedo times the cosine between the normal and its ray,
and the sample is divided by that cosine. The cameras' gains per channel are the least-squares
solution of the median log ratios of the colours where two cameras see the same points, with
their mean log gain 0: one camera's exposure or white balance off does not show as a seam.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from dcsflow import lazy_import
from dcsflow.face.camera import Camera
from dcsflow.face.sampling import sample
from dcsflow.face.surface import vertex_normals

from .views import ViewParams, depth_map, feather, image_rows, texel_weights, vertex_view

o3d = lazy_import("open3d")

_POOL = ThreadPoolExecutor(2, thread_name_prefix="texture")

LIGHTS = ("camera", "none")
COLOUR_SPACES = ("srgb", "linear")
MIN_SHARED = 200     # points two cameras must both see before their colour ratio is trusted
GAIN_STEP = 7        # every this many shared points enter the ratio's median


@dataclass(frozen=True)
class BlendParams:
    view: ViewParams = ViewParams()
    light: str = "camera"
    camera_space: str = "srgb"
    even_out: bool = True


@dataclass(frozen=True)
class Blended:
    colour: np.ndarray   # [N, 3] float32 linear light (0 where no camera sees the point)
    weight: np.ndarray   # [N] float32: the cameras' summed weight (0: no camera sees it)
    best: np.ndarray     # [N] int16: the camera of the largest weight, -1 for none
    gains: np.ndarray    # [C, 3] the gain applied to each camera's colour
    share: np.ndarray    # [C] each camera's share of the weight over all points


def to_linear(values: np.ndarray, space: str) -> np.ndarray:
    """8-bit code values (any shape) as linear light in 0..1 (IEC 61966-2-1's sRGB curve)."""
    x = np.asarray(values, np.float32) / 255.0
    if space == "linear":
        return x
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def to_srgb(values: np.ndarray) -> np.ndarray:
    """Linear light in 0..1 as sRGB code values in 0..1."""
    x = np.clip(values, 0.0, 1.0)
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1 / 2.4) - 0.055).astype(np.float32)


def camera_gains(weights: list[np.ndarray], weighted: list[np.ndarray]) -> np.ndarray:
    """[C, 3] gains that even out the cameras' colours where they see the same points (each camera's
    weight per point [N], 0 where it does not see it, and its colour times that weight [N, 3])."""
    cams = len(weights)
    rows, ratios, counts = [], [], []
    for a in range(cams):
        for b in range(a + 1, cams):
            both = np.flatnonzero((weights[a][::GAIN_STEP] > 0) & (weights[b][::GAIN_STEP] > 0)) * GAIN_STEP
            ca = weighted[a][both] / weights[a][both, None]
            cb = weighted[b][both] / weights[b][both, None]
            ok = (ca.min(1) > 1e-3) & (cb.min(1) > 1e-3)
            if ok.sum() * GAIN_STEP < MIN_SHARED:
                continue
            row = np.zeros(cams)
            row[a], row[b] = 1.0, -1.0
            rows.append(row)
            ratios.append(np.median(np.log(cb[ok]) - np.log(ca[ok]), axis=0))
            counts.append(np.sqrt(ok.sum()))
    if not rows:
        return np.ones((cams, 3), np.float32)
    # g_a - g_b = log(colour_b / colour_a) for each pair, weighted by its evidence, and sum g = 0
    A = np.vstack([np.array(rows) * np.array(counts)[:, None], np.full((1, cams), max(counts))])
    y = np.vstack([np.array(ratios) * np.array(counts)[:, None], np.zeros((1, 3))])
    log_gain = np.linalg.lstsq(A, y, rcond=None)[0]
    log_gain[np.abs(A[:-1]).sum(0) == 0] = 0.0
    return np.exp(log_gain).astype(np.float32)


def _camera_samples(scene, per_vertex: np.ndarray, view: np.ndarray, cam: Camera, image: np.ndarray,
                    p: BlendParams) -> tuple[np.ndarray, np.ndarray]:
    """What one camera gives, from its view of the vertices [V, 4] and of the N points [N, 4]
    (``vertex_view``): each point's weight [N] (0 where the camera does not see it) and its linear
    colour times that weight [N, 3]."""
    depth = depth_map(scene, cam, image_rows(cam, per_vertex[:, :2]))
    idx, w, seen = texel_weights(cam, view, depth, feather(depth, p.view), p.view)
    c = sample(to_linear(image, p.camera_space), seen[:, :2])
    if p.light == "camera":
        c /= seen[:, 3:4]
    c *= w[:, None]
    weight = np.zeros(len(view), np.float32)
    weighted = np.zeros((len(view), 3), np.float32)
    weight[idx] = w
    weighted[idx] = c
    return weight, weighted


def _mean(weights: list[np.ndarray], weighted: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The weighted mean colour [N, 3] and the summed weight [N]."""
    total = np.sum(weights, axis=0)
    colour = np.sum(weighted, axis=0)
    colour /= np.maximum(total, 1e-12)[:, None]
    return colour, total


def blend(verts: np.ndarray, faces: np.ndarray, interpolate, cams: list[Camera], images: np.ndarray,
          p: BlendParams) -> Blended:
    """The colour of N surface points of a frame's mesh (verts [V, 3], faces [F, 3]) from its colour
    images [C, H, W, 3]: ``interpolate`` maps per-vertex values [V, k] to the points [N, k] (the
    atlas's barycentric matrix, or the identity for the vertices themselves)."""
    verts = np.ascontiguousarray(verts, np.float32)
    normals = vertex_normals(verts, faces)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    per_vertex = [vertex_view(c, verts, normals) for c in cams]
    at = np.asarray(interpolate @ np.concatenate(per_vertex, axis=1), np.float32)
    n = len(at)
    # two cameras at a time: the remaps, ray casts and array arithmetic release the GIL
    views = list(_POOL.map(lambda k: _camera_samples(scene, per_vertex[k], at[:, 4 * k:4 * k + 4], cams[k], images[k],
                                                     p), range(len(cams))))
    weights, weighted = [v[0] for v in views], [v[1] for v in views]
    gains = (camera_gains(weights, weighted) if p.even_out and len(cams) > 1
             else np.ones((len(cams), 3), np.float32))
    for wc, g in zip(weighted, gains):
        wc *= g
    colour, total = _mean(weights, weighted)
    strongest = np.zeros(n, np.float32)
    best = np.full(n, -1, np.int16)
    for k, w in enumerate(weights):
        more = w > strongest
        np.maximum(strongest, w, out=strongest)
        best[more] = k
    summed = np.array([w.sum(dtype=np.float64) for w in weights])
    return Blended(colour, total, best, gains, summed / max(summed.sum(), 1e-12))
