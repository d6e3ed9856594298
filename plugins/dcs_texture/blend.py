"""One frame's colour at surface points (texels or vertices) from the colour cameras: each camera's
sample weighted by how well it sees the point (``views``), the light of a strobe at the camera
taken out, the cameras' colour balance evened out, then blended.

Colour is blended in linear light (the cameras' codes decoded first when they are sRGB). With
``light='camera'`` (the paper's rig: a strobe at each colour camera, section 2) a camera sees
albedo times the cosine between the normal and its ray, and the sample is divided by that
cosine. The cameras' gains per channel are the least-squares solution of the median log ratios
of the colours where two cameras see the same points (every ``GAIN_STEP``-th point), with their
mean log gain 0, applied to the images before the blend: one camera's exposure or white balance
off does not show as a seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow.face import threads
from dcsflow import lazy_import
from dcsflow.face.camera import Camera
from dcsflow.face.surface import vertex_normals

from .colour import linear_planes
from .points import Runs, SurfacePoints, runs_touching
from .views import (
    ViewParams,
    camera_looks,
    depth_map,
    feather,
    full_size,
    image_rows,
    vertex_view,
)

o3d = lazy_import("open3d")

POOL = threads.pool(2, "texture")

LIGHTS = ("camera", "none")
MIN_SHARED = 200     # points two cameras must both see before their colour ratio is trusted
GAIN_STEP = 16       # the gains are measured on every this many points


@dataclass(frozen=True)
class BlendParams:
    view: ViewParams = ViewParams()
    light: str = "camera"
    camera_space: str = "srgb"
    even_out: bool = True


@dataclass(frozen=True)
class Blended:
    colour: np.ndarray   # [3, N] float32 linear light, channels first (0 where no camera sees the point)
    weight: np.ndarray   # [N] float32: the cameras' summed weight (0: no camera sees it)
    best: np.ndarray     # [N] int16: the camera of the largest weight, -1 for none
    gains: np.ndarray    # [C, 3] the gain applied to each camera's colour
    share: np.ndarray    # [C] each camera's share of the weight over all points


def camera_gains(weights: list[np.ndarray], weighted: list[np.ndarray]) -> np.ndarray:
    """[C, 3] gains that even out the cameras' colours where they see the same points, from each
    camera's weight per point [n] (0 where it does not see it) and its colour there times that
    weight [3, n]."""
    cams = len(weights)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = [np.log(wc / w) for w, wc in zip(weights, weighted)]
    floor = np.float32(np.log(1e-3))
    usable = [(w > 0) & (lg > floor).all(0) for w, lg in zip(weights, logs)]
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
            ratios.append(np.median(logs[b][:, both] - logs[a][:, both], axis=1))
            counts.append(np.sqrt(n))
    if not rows:
        return np.ones((cams, 3), np.float32)
    # g_a - g_b = log(colour_b / colour_a) for each pair, weighted by its evidence, and sum g = 0
    A = np.vstack([np.array(rows) * np.array(counts)[:, None], np.full((1, cams), max(counts))])
    y = np.vstack([np.array(ratios) * np.array(counts)[:, None], np.zeros((1, 3))])
    log_gain = np.linalg.lstsq(A, y, rcond=None)[0]
    log_gain[np.abs(A[:-1]).sum(0) == 0] = 0.0
    return np.exp(log_gain).astype(np.float32)


@dataclass(frozen=True)
class _Camera:
    """One camera's view of a frame: its depth map and feather at every pixel, and its image's
    channels in linear light."""
    cam: Camera
    depth: np.ndarray          # [H, W] float32 mm
    edges: np.ndarray          # [H, W] float32 in 0..1
    planes: list[np.ndarray]   # [H, W] float32 each: red, green, blue


def _camera(scene, cam: Camera, per_vertex: np.ndarray, image: np.ndarray, p: BlendParams) -> _Camera:
    depth = depth_map(scene, cam, image_rows(cam, per_vertex[:, :2]))
    return _Camera(cam, full_size(cam, depth), full_size(cam, feather(depth, p.view)),
                   linear_planes(image, p.camera_space))


def _looks(c: _Camera, view: np.ndarray, p: BlendParams, gain=None, soften=None) -> tuple[np.ndarray, np.ndarray]:
    """One camera's weight of the points [n] (times ``soften(weight)`` if given) and their colour
    in linear light times that weight [3, n]: the strobe's shading divided out (``light='camera'``),
    times ``gain`` [3] if given."""
    planes = c.planes if gain is None else [plane * g for plane, g in zip(c.planes, gain)]
    weight, colour, cos = camera_looks(c.cam, view, c.depth, c.edges, planes, p.view)
    if soften is not None:
        weight *= soften(weight)
    colour *= weight / cos if p.light == "camera" else weight
    return weight, colour


def _sum(points: SurfacePoints, runs: list[Runs], views: list[tuple[np.ndarray, np.ndarray]]):
    """The weighted mean colour [3, N], the summed weight [N] and the camera of the largest weight
    [N] (-1 for none), from each camera's weights and weighted colours over its runs of points."""
    total = np.zeros(points.n, np.float32)
    mean = np.zeros((3, points.n), np.float32)
    strongest = np.zeros(points.n, np.float32)
    best = np.full(points.n, -1, np.int16)
    for k, (r, (weight, weighted)) in enumerate(zip(runs, views)):
        for a, b, o in zip(r.begin, r.end, r.offset):
            w = weight[o:o + b - a]
            total[a:b] += w
            mean[:, a:b] += weighted[:, o:o + b - a]
            best[a:b] = np.where(w > strongest[a:b], np.int16(k), best[a:b])
            np.maximum(strongest[a:b], w, out=strongest[a:b])
    mean /= np.maximum(total, 1e-12)
    return mean, total, best


def _gains(n: int, runs: list[Runs], seen: list[_Camera], at: list[np.ndarray], p: BlendParams) -> np.ndarray:
    """The cameras' gains, from every ``GAIN_STEP``-th of the n points."""
    m = -(-n // GAIN_STEP)
    weights, weighted = [], []
    every = [r.every(GAIN_STEP) for r in runs]
    views = POOL.map(lambda k: _looks(seen[k], at[k][every[k][0]], p), range(len(runs)))
    for (_, few), (w, wc) in zip(every, views):
        weights.append(np.zeros(m, np.float32))
        weighted.append(np.zeros((3, m), np.float32))
        weights[-1][few], weighted[-1][:, few] = w, wc
    return camera_gains(weights, weighted)


def blend(verts: np.ndarray, faces: np.ndarray, points: SurfacePoints, cams: list[Camera], images: np.ndarray,
          p: BlendParams, soften=None) -> Blended:
    """The colour of N surface points of a frame's mesh (verts [V, 3], faces [F, 3]) from its colour
    images [C, H, W, 3] (``points``: the atlas's texels, or the vertices themselves). Each camera
    looks only at the blocks of points that draw on a vertex facing it. ``soften(runs, weights)``,
    if given, scales a camera's weights of the points ``runs`` where they stop on the surface
    (``Atlas.soften``)."""
    verts = np.ascontiguousarray(verts, np.float32)
    normals = vertex_normals(verts, faces)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    per_vertex = [vertex_view(c, verts, normals) for c in cams]
    runs = [runs_touching(points, v[:, 3] > p.view.min_cos) for v in per_vertex]
    # one product for every camera (SciPy's holds the GIL; one wide one beats one a camera), each
    # camera's points then copied out of it
    both = np.asarray(points.interpolate @ np.hstack(per_vertex), np.float32)
    # a camera's four values as one 16-byte item: copied out of the wide rows ten times quicker
    items = both.view(np.complex128)
    at = [r.rows(items[:, k]).view(np.float32).reshape(-1, 4) for k, r in enumerate(runs)]
    del both, items
    # two cameras at a time: the remaps, ray casts and array arithmetic release the GIL
    seen = list(POOL.map(lambda k: _camera(scene, cams[k], per_vertex[k], images[k], p), range(len(cams))))
    gains = (_gains(points.n, runs, seen, at, p) if p.even_out and len(cams) > 1
             else np.ones((len(cams), 3), np.float32))

    def looks(k: int) -> tuple[np.ndarray, np.ndarray]:
        near = None if soften is None else (lambda w: soften(runs[k], w))
        return _looks(seen[k], at[k], p, gains[k], near)
    views = list(POOL.map(looks, range(len(cams))))
    colour, total, best = _sum(points, runs, views)
    summed = np.array([v[0].sum(dtype=np.float64) for v in views])
    return Blended(colour, total, best, gains, summed / max(summed.sum(), 1e-12))
