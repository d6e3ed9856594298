"""One frame's colour at surface points (texels or vertices) from the colour cameras: each camera's
sample weighted by how well it sees the point (``views``), the light of a strobe at the camera
taken out, the cameras' colour balance evened out, then blended.

Colour is blended in linear light (the cameras' codes decoded first when they are sRGB). With
``light='camera'`` (the seed's rig: a strobe at each colour camera, section 2) a camera sees
albedo times the cosine between the normal and its ray, and the sample is divided by that cosine. The cameras' gains per channel are the least-squares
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

from .views import (
    ViewParams,
    depth_map,
    feather,
    image_rows,
    texel_weights,
    vertex_view,
)

o3d = lazy_import("open3d")

_POOL = ThreadPoolExecutor(2, thread_name_prefix="texture")

LIGHTS = ("camera", "none")
COLOUR_SPACES = ("srgb", "linear")
MIN_SHARED = 200     # points two cameras must both see before their colour ratio is trusted
GAIN_STEP = 16       # every this many shared points enter the ratio's median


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


def _srgb(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1 / 2.4) - 0.055)


_SRGB_TABLE = _srgb(np.linspace(0.0, 1.0, 65536)).astype(np.float32)


def to_srgb(values: np.ndarray) -> np.ndarray:
    """Linear light in 0..1 as sRGB code values in 0..1 (IEC 61966-2-1), by a table of 65,536
    steps of linear light: within 1e-4 of the curve (a fortieth of an 8-bit level)."""
    index = np.clip(values, 0.0, 1.0)
    index *= 65535.0
    return _SRGB_TABLE[np.rint(index, out=index).astype(np.uint16)]


def camera_gains(weights: list[np.ndarray], weighted: list[np.ndarray]) -> np.ndarray:
    """[C, 3] gains that even out the cameras' colours where they see the same points (each camera's
    weight per point [N], 0 where it does not see it, and its colour times that weight [N, 3]),
    from every ``GAIN_STEP``-th point."""
    cams = len(weights)
    seen = [w[::GAIN_STEP] > 0 for w in weights]
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = [np.log(wc[::GAIN_STEP] / w[::GAIN_STEP, None]) for w, wc in zip(weights, weighted)]
    floor = np.float32(np.log(1e-3))
    usable = [s & (lg[:, 0] > floor) & (lg[:, 1] > floor) & (lg[:, 2] > floor) for s, lg in zip(seen, logs)]
    rows, ratios, counts = [], [], []
    for a in range(cams):
        for b in range(a + 1, cams):
            both = usable[a] & usable[b]
            n = int(both.sum())
            if n * GAIN_STEP < MIN_SHARED:
                continue
            row = np.zeros(cams)
            row[a], row[b] = 1.0, -1.0
            rows.append(row)
            ratios.append(np.median(logs[b][both] - logs[a][both], axis=0))
            counts.append(np.sqrt(n))
    if not rows:
        return np.ones((cams, 3), np.float32)
    # g_a - g_b = log(colour_b / colour_a) for each pair, weighted by its evidence, and sum g = 0
    A = np.vstack([np.array(rows) * np.array(counts)[:, None], np.full((1, cams), max(counts))])
    y = np.vstack([np.array(ratios) * np.array(counts)[:, None], np.zeros((1, 3))])
    log_gain = np.linalg.lstsq(A, y, rcond=None)[0]
    log_gain[np.abs(A[:-1]).sum(0) == 0] = 0.0
    return np.exp(log_gain).astype(np.float32)


def _camera_samples(scene, per_vertex: np.ndarray, view: np.ndarray, cam: Camera, image: np.ndarray,
                    p: BlendParams, soften) -> tuple[np.ndarray, np.ndarray]:
    """What one camera gives, from its view of the vertices [V, 4] and of the n points [n, 4]
    (``vertex_view``): each point's weight [n] (0 where the camera does not see it) and its linear
    colour times that weight [n, 3]."""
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
    if soften is not None:
        scale = soften(weight)
        weight *= scale
        weighted *= scale[:, None]
    return weight, weighted


def _mean(weights: list[np.ndarray], weighted: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The weighted mean colour [n, 3] and the summed weight [n]."""
    total, colour = weights[0].copy(), weighted[0].copy()
    for w, wc in zip(weights[1:], weighted[1:]):
        total += w
        colour += wc
    colour /= np.maximum(total, 1e-12)[:, None]
    return colour, total


def blend(verts: np.ndarray, faces: np.ndarray, interpolate, cams: list[Camera], images: np.ndarray,
          p: BlendParams, soften=None) -> Blended:
    """The colour of N surface points of a frame's mesh (verts [V, 3], faces [F, 3]) from its colour
    images [C, H, W, 3]: ``interpolate`` (CSR) maps per-vertex values [V, k] to the points [N, k]
    (the atlas's barycentric matrix, or the identity for the vertices themselves). Points none of
    whose vertices faces a camera are left out from the start. ``soften(points, weights)``, if
    given, scales a camera's weights of those points where they stop on the surface
    (``Atlas.soften``)."""
    verts = np.ascontiguousarray(verts, np.float32)
    normals = vertex_normals(verts, faces)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    per_vertex = [vertex_view(c, verts, normals) for c in cams]
    facing = np.zeros(len(verts), np.float32)
    for v in per_vertex:
        facing[v[:, 3] > p.view.min_cos] = 1.0
    live = np.flatnonzero(interpolate @ facing)
    sub = interpolate[live]
    # one product a camera (SciPy's holds the GIL; four narrow ones beat one wide one, whose result
    # is four times the memory to fault in)
    at = [np.asarray(sub @ v, np.float32) for v in per_vertex]
    near = None if soften is None else (lambda w: soften(live, w))
    # two cameras at a time: the remaps, ray casts and array arithmetic release the GIL
    views = list(_POOL.map(lambda k: _camera_samples(scene, per_vertex[k], at[k], cams[k], images[k], p, near),
                           range(len(cams))))
    weights, weighted = [v[0] for v in views], [v[1] for v in views]
    gains = (camera_gains(weights, weighted) if p.even_out and len(cams) > 1
             else np.ones((len(cams), 3), np.float32))
    for wc, g in zip(weighted, gains):
        wc *= g
    colour, total = _mean(weights, weighted)
    strongest = np.zeros(len(live), np.float32)
    best = np.full(len(live), -1, np.int16)
    for k, w in enumerate(weights):
        more = w > strongest
        np.maximum(strongest, w, out=strongest)
        best[more] = k
    summed = np.array([w.sum(dtype=np.float64) for w in weights])
    n = interpolate.shape[0]
    out_colour, out_total, out_best = np.zeros((n, 3), np.float32), np.zeros(n, np.float32), np.full(n, -1, np.int16)
    out_colour[live], out_total[live], out_best[live] = colour, total, best
    return Blended(out_colour, out_total, out_best, gains, summed / max(summed.sum(), 1e-12))
