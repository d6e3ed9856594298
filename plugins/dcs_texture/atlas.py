"""A mesh's UV layout rasterized: which surface point each texel of each UDIM tile shows.

Texel (row r, column c) of a tile of S x S texels is centred at u = c + 0.5 over S, v = 1 - (r + 0.5)
over S in the tile (image rows run down, v up: the convention of USD, FBX and every package's image
textures). UDIM tile 1001 holds u, v in 0..1, 1002 u in 1..2, and 1011 v in 1..2 (tile = 1001 +
floor(u) + 10 floor(v)).

Each texel inside a UV triangle is that triangle's point at its barycentric coordinates; texels
within ``gutter`` texels of a chart take their nearest chart point, so that a package's bilinear
and mip-mapped lookups at a chart's border read surface colour, not the fill. The rasterization
is a sparse matrix from vertices to texels: one product gives any per-vertex quantity at every
texel.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from dcsflow import lazy_import

from .points import Runs, SurfacePoints, surface_points

o3d = lazy_import("open3d")
sparse = lazy_import("scipy.sparse")

BLOCK_SIDE = 16  # texels along the side of a block of the texture (its texels are consecutive in the atlas)


class AtlasError(ValueError):
    """A mesh whose UV layout cannot be textured: no UVs, UVs outside the tiles asked for, or a
    triangle across a tile border."""


def udim(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The UDIM tile number of UV coordinates."""
    return 1001 + np.floor(u).astype(np.int64) + 10 * np.floor(v).astype(np.int64)


def tile_origin(tile: int) -> tuple[int, int]:
    """(u, v) of a UDIM tile's lower left corner."""
    return (tile - 1001) % 10, (tile - 1001) // 10


def check_layout(topology: dict, tiles: tuple[int, ...], n_vertices: int) -> None:
    """AtlasError unless the topology has UVs, one per face corner, every triangle inside one tile
    of ``tiles`` (and the UVs finite and non-negative)."""
    if "uv" not in topology or "faces_uv" not in topology or not len(topology["uv"]):
        raise AtlasError("the mesh has no UVs (its topology has no 'uv' and 'faces_uv'): texture a generic "
                         "with a UV layout (the ICT head has one; an OBJ generic needs 'vt' coordinates)")
    uv, faces_uv, faces = (np.asarray(topology[k]) for k in ("uv", "faces_uv", "faces"))
    if faces_uv.shape != faces.shape:
        raise AtlasError(f"the topology has UV ids {faces_uv.shape} for faces {faces.shape}: one per face corner")
    if faces.max() >= n_vertices:
        raise AtlasError(f"the topology's faces use vertex {faces.max()}, the mesh has {n_vertices}")
    if faces_uv.min() < 0 or faces_uv.max() >= len(uv):
        raise AtlasError(f"the topology's UV ids reach {faces_uv.max()}, it has {len(uv)} UVs")
    corner = uv[faces_uv]                                       # [T, 3, 2]
    if not np.isfinite(corner).all() or corner.min() < 0:
        raise AtlasError(f"the mesh has UVs that are negative or not numbers (smallest {np.nanmin(corner):g}): "
                         f"UDIM tiles start at u, v = 0")
    # a corner on a tile's upper or right border belongs to the tile its triangle lies in
    centre = udim(*corner.mean(1).T)
    lo = udim(*corner.min(1).T)
    hi = udim(*np.nextafter(corner.max(1), -np.inf).T)
    across = np.flatnonzero((lo != centre) | (hi != centre))
    if len(across):
        raise AtlasError(f"{len(across)} triangles lie across a UDIM tile border (the first: triangle {across[0]}, "
                         f"UVs {corner[across[0]].round(4).tolist()}): each triangle must lie in one tile")
    missing = sorted(set(np.unique(centre).tolist()) - set(tiles))
    if missing:
        counts = {t: int((centre == t).sum()) for t in missing}
        raise AtlasError(f"the mesh's UVs reach UDIM tile(s) {missing} ({counts} triangles), which param 'tiles' "
                         f"{list(tiles)} does not list: add them (tile 1001 is u, v in 0..1, 1002 u in 1..2)")


@dataclass(frozen=True)
class Atlas:
    size: int                  # texels along a tile's side
    tiles: tuple[int, ...]     # UDIM tile numbers, in the order of the texture's first axis
    texel: np.ndarray          # [N] flat index into [tiles, size, size] of each texel that shows the surface
    inside: np.ndarray         # [N] bool: inside a UV triangle (not the gutter around a chart)
    points: SurfacePoints      # the texels on the surface: barycentric weights from the vertices, in square blocks

    @property
    def shape(self) -> tuple[int, int, int]:
        return len(self.tiles), self.size, self.size

    @cached_property
    def off_mesh(self) -> np.ndarray:
        """[tiles * size * size] uint8: 1 for the texels that show no surface, 0 for the others."""
        out = np.ones(int(np.prod(self.shape)), np.uint8)
        out[self.texel] = 0
        return out

    def soften(self, points: Runs, weight: np.ndarray, width: float) -> np.ndarray:
        """Scales [n] for one camera's weights [n] of some of the texels (``points``; the others
        it does not see): 0 on the seen texels next to those the camera does not see (an
        occlusion, a grazing cut-off, the image's border: the seen texels there are the least
        sure), rising to 1 at ``width`` texels beyond them (city-block distance), so that no
        camera's share stops abruptly. Texels off the mesh count as seen: a chart's border is not
        the camera's."""
        if width <= 0:
            return np.ones(len(weight), np.float32)
        at = points.rows(self.texel)
        clear = self.off_mesh.copy()
        clear[at] = weight > 0
        # city-block distances in whole texels, up to 255: twice as quick as Euclidean ones
        dist = np.stack([cv2.distanceTransform(tile, cv2.DIST_L1, 3, dstType=cv2.CV_8U)
                         for tile in clear.reshape(self.shape)])
        return np.clip((dist.reshape(-1)[at] - np.float32(1.0)) * np.float32(1.0 / width), 0.0, 1.0)

    def planes(self, values: list[np.ndarray]) -> np.ndarray:
        """Values per texel channels first (k arrays [N]) laid out as images [k, tiles, size,
        size], 0 off the mesh."""
        out = np.zeros((len(values), int(np.prod(self.shape))), values[0].dtype)
        for row, v in zip(out, values):
            row[self.texel] = v
        return out.reshape(len(values), *self.shape)

    def image(self, values: np.ndarray, fill=0) -> np.ndarray:
        """Values per texel [N, ...] laid out as images [tiles, size, size, ...], ``fill`` off the mesh."""
        values = np.asarray(values)
        out = np.full((int(np.prod(self.shape)), *values.shape[1:]), fill, values.dtype)
        out[self.texel] = values
        return out.reshape(*self.shape, *values.shape[1:])


def _drawn_triangles(px: np.ndarray, size: int) -> np.ndarray:
    """[size, size] int32: the triangle (index into ``px``, [n, 3, 2] in texel units) drawn at each
    texel, -1 where none is. OpenCV centres pixel c at c, the atlas texel c at c + 0.5."""
    ids = np.full((size, size), -1, np.int32)
    for k, corners in enumerate(np.round((px - 0.5) * 16).astype(np.int32)):
        cv2.fillConvexPoly(ids, corners, k, cv2.LINE_8, shift=4)
    return ids


def _barycentric(tri: np.ndarray, q: np.ndarray) -> np.ndarray:
    """[n, 3] barycentric coordinates of points q [n, 2] in triangles tri [n, 3, 2] (NaN in a
    triangle of no area)."""
    e1, e2, d = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], q - tri[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        area = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
        b1 = (d[:, 0] * e2[:, 1] - e2[:, 0] * d[:, 1]) / area
        b2 = (e1[:, 0] * d[:, 1] - d[:, 0] * e1[:, 1]) / area
    return np.stack([1.0 - b1 - b2, b1, b2], axis=1)


def _nearest_on_charts(px: np.ndarray, centres: np.ndarray):
    """For texel centres [n, 2] off every drawn triangle: the distance to the nearest triangle of
    ``px``, that triangle and the barycentric coordinates of the nearest point (Open3D)."""
    scene = o3d.t.geometry.RaycastingScene()
    flat = px.reshape(-1, 2)
    scene.add_triangles(o3d.core.Tensor(np.concatenate([flat, np.zeros((len(flat), 1))], 1).astype(np.float32)),
                        o3d.core.Tensor(np.arange(len(flat), dtype=np.uint32).reshape(-1, 3)))
    q = np.concatenate([centres, np.zeros((len(centres), 1))], 1).astype(np.float32)
    ans = scene.compute_closest_points(o3d.core.Tensor(q))
    dist = np.linalg.norm(ans["points"].numpy()[:, :2] - q[:, :2], axis=1)
    b = ans["primitive_uvs"].numpy()
    return dist, ans["primitive_ids"].numpy().astype(np.int64), np.stack([1.0 - b[:, 0] - b[:, 1], b[:, 0], b[:, 1]], 1)


def _tile_texels(faces_uv: np.ndarray, uv: np.ndarray, tile: int, size: int, gutter: int):
    """The texels of one tile that show the surface: (flat index in the tile, inside, triangle,
    barycentric [n, 3]). A texel whose centre lies in the triangle drawn there takes that
    triangle's point; every other texel within ``gutter`` texels of a chart, its nearest point."""
    du, dv = tile_origin(tile)
    tri_uv = uv[faces_uv] - np.float32([du, dv])
    keep = np.flatnonzero(udim(*(uv[faces_uv].mean(1).T)) == tile)
    if not len(keep):
        return np.zeros(0, np.int64), np.zeros(0, bool), np.zeros(0, np.int64), np.zeros((0, 3), np.float32)
    # the tile's triangles in texel units (x right, y down)
    px = np.stack([tri_uv[keep, :, 0] * size, (1.0 - tri_uv[keep, :, 1]) * size], axis=-1).astype(np.float64)
    # which texels the charts cover, drawn conservatively, then grown by the gutter
    covered = np.zeros((size, size), np.uint8)
    cv2.fillPoly(covered, list(np.round(px * 16).astype(np.int32)), 1, cv2.LINE_8, shift=4)
    near = cv2.dilate(covered, np.ones((2 * gutter + 3, 2 * gutter + 3), np.uint8))
    flat = np.flatnonzero(near.ravel())
    ys, xs = np.divmod(flat, size)
    centres = np.stack([xs + 0.5, ys + 0.5], axis=1)
    tri = _drawn_triangles(px, size).ravel()[flat].astype(np.int64)
    bary = np.full((len(flat), 3), np.nan)
    drawn = tri >= 0
    bary[drawn] = _barycentric(px[tri[drawn]], centres[drawn])
    dist = np.where((bary >= -1e-9).all(axis=1), 0.0, np.inf)
    rest = np.flatnonzero(~np.isfinite(dist))
    if len(rest):
        dist[rest], tri[rest], bary[rest] = _nearest_on_charts(px, centres[rest])
    ok = dist <= max(gutter, 1e-3)
    return flat[ok], dist[ok] < 1e-4, keep[tri[ok]], bary[ok].astype(np.float32)


def rasterize(faces: np.ndarray, uv: np.ndarray, faces_uv: np.ndarray, n_vertices: int, size: int,
              tiles: tuple[int, ...], gutter: int = 2) -> Atlas:
    """The atlas of a UV layout (checked first with ``check_layout``)."""
    faces, uv, faces_uv = np.asarray(faces), np.asarray(uv, np.float32), np.asarray(faces_uv)
    parts = [_tile_texels(faces_uv, uv, t, size, gutter) for t in tiles]
    texel = np.concatenate([p[0] + k * size * size for k, p in enumerate(parts)])
    inside, triangle, bary = (np.concatenate([p[i] for p in parts]) for i in (1, 2, 3))
    # texels in square blocks, so that a camera can skip the blocks it does not face
    tile, rest = np.divmod(texel, size * size)
    y, x = np.divmod(rest, size)
    side = -(-size // BLOCK_SIDE)
    block = (tile * side + y // BLOCK_SIDE) * side + x // BLOCK_SIDE
    order = np.argsort(block, kind="stable")
    texel, inside, triangle, bary, block = texel[order], inside[order], triangle[order], bary[order], block[order]
    rows = np.repeat(np.arange(len(texel)), 3)
    weights = sparse.csr_matrix((bary.ravel(), (rows, faces[triangle].ravel())), shape=(len(texel), n_vertices))
    starts = np.flatnonzero(np.diff(block, prepend=-1))
    return Atlas(size, tuple(tiles), texel, inside, surface_points(weights, starts))


def _key(topology: dict) -> str:
    h = hashlib.blake2b(digest_size=16)
    for k in ("faces", "uv", "faces_uv"):
        a = np.ascontiguousarray(topology[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


_ATLASES: dict[tuple, Atlas] = {}


def atlas_of(topology: dict, n_vertices: int, size: int, tiles: tuple[int, ...], gutter: int = 2) -> Atlas:
    """The checked, rasterized atlas of a topology, once per process for each layout and size."""
    check_layout(topology, tiles, n_vertices)
    key = (_key(topology), n_vertices, size, tuple(tiles), gutter)
    if key not in _ATLASES:
        if len(_ATLASES) >= 2:
            _ATLASES.pop(next(iter(_ATLASES)))
        _ATLASES[key] = rasterize(topology["faces"], topology["uv"], topology["faces_uv"], n_vertices, size,
                                  tuple(tiles), gutter)
    return _ATLASES[key]
