"""How a baked texture compares with the truth: the subject's true albedo laid out in the same UV
atlas, the texels whose true surface point some colour camera sees, and the texture's figures
(PSNR after one gain per channel, coverage, seams, flicker).

It shares no code with what it checks: the UV layout is rasterized here by trying every texel
centre in each triangle's bounding box (the baker draws its triangles with OpenCV and takes the
rest from Open3D's closest points),
and visibility is a ray from each camera to each texel's point on the true mesh (the baker uses
depth maps of its own mesh)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Layout:
    """The truth's rasterized UV layout: per texel of [tiles, S, S] its triangle (-1 for none) and
    barycentric coordinates."""
    triangle: np.ndarray   # [T, S, S] int64
    bary: np.ndarray       # [T, S, S, 3] float64

    @property
    def on_mesh(self) -> np.ndarray:
        return self.triangle >= 0


def _barycentric(corners: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Barycentric coordinates [n, 3] of points p [n, 2] in triangles [n, 3, 2] (NaN if degenerate)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
        t = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
    return np.stack([1 - s - t, s, t], axis=1)


def _candidates(xy: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (triangle, x, y) of an integer point of a size x size grid inside the bounding box of
    triangles xy [F, 3, 2], by enumeration."""
    lo = np.clip(np.ceil(xy.min(1)), 0, size).astype(np.int64)
    hi = np.clip(np.floor(xy.max(1)) + 1, 0, size).astype(np.int64)
    w, h = np.maximum(hi - lo, 0).T
    count = w * h
    f = np.repeat(np.arange(len(xy)), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    return f, lo[f, 0] + k % w[f], lo[f, 1] + k // w[f]


def layout(faces_uv: np.ndarray, uv: np.ndarray, size: int, tiles: tuple[int, ...]) -> Layout:
    """Each texel centre's triangle and barycentric coordinates, tile by tile: every texel centre
    in each triangle's bounding box tried, kept where its barycentric coordinates put it inside
    (on a shared edge, in the first such triangle)."""
    corner = uv[faces_uv].astype(np.float64)                           # [F, 3, 2]
    tri = np.full((len(tiles), size, size), -1, np.int64)
    bary = np.zeros((len(tiles), size, size, 3))
    for k, tile in enumerate(tiles):
        du, dv = (tile - 1001) % 10, (tile - 1001) // 10
        xy = np.stack([(corner[..., 0] - du) * size - 0.5, (1.0 - (corner[..., 1] - dv)) * size - 0.5], axis=-1)
        mine = np.flatnonzero(((corner[..., 0].mean(1) // 1) == du) & ((corner[..., 1].mean(1) // 1) == dv))
        f, xs, ys = _candidates(xy[mine], size)
        w = _barycentric(xy[mine][f], np.stack([xs, ys], axis=1).astype(np.float64))
        inside = np.flatnonzero(np.isfinite(w).all(1) & (w >= -1e-6).all(1))
        texel, first = np.unique(ys[inside] * size + xs[inside], return_index=True)
        at = inside[first]
        tri[k].ravel()[texel] = mine[f[at]]
        bary[k].reshape(-1, 3)[texel] = w[at]
    return Layout(tri, bary)


def at_texels(lay: Layout, faces: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Per-vertex values [V, k] at the texels on the mesh [n, k] (in the order of ``on_mesh``)."""
    on = lay.on_mesh
    corners = faces[lay.triangle[on]]                                   # [n, 3]
    return np.einsum("nc,nck->nk", lay.bary[on], np.asarray(values, np.float64)[corners])


def seen(lay: Layout, faces: np.ndarray, verts: np.ndarray, cams, min_cos: float) -> np.ndarray:
    """[n] for the texels on the mesh: whether some camera sees the texel's point on this mesh, at
    a cosine to its surface of at least ``min_cos`` (nothing on the ray from the camera to it)."""
    import open3d as o3d
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(verts.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    tri = lay.triangle[lay.on_mesh]
    points = at_texels(lay, faces, verts)
    e1 = verts[faces[tri, 1]] - verts[faces[tri, 0]]
    e2 = verts[faces[tri, 2]] - verts[faces[tri, 0]]
    normal = np.cross(e1, e2)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    out = np.zeros(len(points), bool)
    for cam in cams:
        to = points - cam.centre[None]
        dist = np.linalg.norm(to, axis=1)
        d = to / dist[:, None]
        facing = -(normal * d).sum(1) >= min_cos
        rays = np.concatenate([np.broadcast_to(cam.centre, points.shape), d], axis=1).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        px = cam.project(points)
        in_image = (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] <= cam.width - 1) & (px[:, 1] <= cam.height - 1)
        out |= facing & in_image & (hit >= dist - 0.5)
    return out


def srgb_codes(linear_codes: np.ndarray) -> np.ndarray:
    """8-bit codes of linear light (a linear camera's, or synthetic.rig's albedo) as sRGB codes
    (IEC 61966-2-1), the encoding texture.bake writes."""
    x = np.clip(np.asarray(linear_codes, np.float64) / 255.0, 0.0, 1.0)
    return 255.0 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def gained(texture: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """The texture's texels [n, 3] times the one gain per channel that brings them closest (least
    squares) to the truth's."""
    t, x = np.asarray(truth, np.float64), np.asarray(texture, np.float64)
    return x * ((t * x).sum(0) / np.maximum((x * x).sum(0), 1e-12))


def psnr(texture: np.ndarray, truth: np.ndarray, peak: float = 255.0) -> float:
    """PSNR (dB) of texels [n, 3] against the truth's after one gain per channel."""
    mse = float(((gained(texture, truth) - truth) ** 2).mean())
    return 10 * np.log10(peak ** 2 / max(mse, 1e-12))


def trimmed_mean(values: np.ndarray, keep: float = 0.95) -> float:
    """The mean of the values up to their ``keep`` quantile: robust to a few outliers, and finer
    than a median of 8-bit differences, which moves in steps of a third of a level."""
    values = np.asarray(values, np.float64)
    if not len(values):
        return 0.0
    return float(values[values <= np.quantile(values, keep)].mean())


def _pairs(mask: np.ndarray) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Index tuples of the horizontally and vertically neighbouring texel pairs both in the mask
    (neighbours in the image: across a UV cut they may lie far apart on the surface)."""
    a, b = [], []
    for axis in (1, 2):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        both = mask[tuple(lo)] & mask[tuple(hi)]
        i = np.nonzero(both)
        a.append(i)
        j = list(i)
        j[axis] = j[axis] + 1
        b.append(tuple(j))
    return (tuple(np.concatenate([x[k] for x in a]) for k in range(3)),
            tuple(np.concatenate([x[k] for x in b]) for k in range(3)))


def view_seams(image: np.ndarray, source: np.ndarray, mask: np.ndarray, points: np.ndarray,
               band: int = 6) -> tuple[float, float]:
    """The (trimmed) mean colour jump of an image [T, S, S, 3] between neighbouring texels whose cameras of
    largest weight differ, and between those within ``band`` texels of such a boundary that do not
    cross it; over the mask, and only for texels neighbours on the surface too (their points
    [T, S, S, 3] closer than twice the median neighbour distance: not across a UV cut). A seam, an
    offset along a boundary, moves it; the few outliers where a boundary meets an eyelid or a
    nostril do not. The truth's own jumps at the same texels say how much of it is the skin."""
    a, b = _pairs(mask & (source > 0))
    gap = np.linalg.norm(points[a] - points[b], axis=1)
    near = gap < 2 * np.median(gap)
    a, b = tuple(i[near] for i in a), tuple(i[near] for i in b)
    change = source[a] != source[b]
    boundary = np.zeros(mask.shape, np.uint8)
    boundary[tuple(i[change] for i in a)] = 1
    beside = np.stack([cv2.distanceTransform(1 - t, cv2.DIST_L2, 3) <= band for t in boundary])
    jump = np.abs(image[a] - image[b]).mean(1)
    rest = ~change & beside[a] & beside[b]
    return trimmed_mean(jump[change]), trimmed_mean(jump[rest])


def island_seams(image: np.ndarray, faces: np.ndarray, faces_uv: np.ndarray, uv: np.ndarray,
                 mask: np.ndarray, tiles: tuple[int, ...], inset: float = 1.5) -> tuple[float, float]:
    """The (trimmed) mean colour jump of an image [T, S, S, 3] across UV-island borders (the two sides of an
    edge the mesh shares but its UV layout cuts), and across the other edges, sampled at three
    points along each edge, ``inset`` texels inside each of its two triangles; only where both
    sides are in the mask."""
    size = image.shape[1]
    edge_of = {}
    for f, (tri, tuv) in enumerate(zip(faces, faces_uv)):
        for k in range(3):
            key = tuple(sorted((int(tri[k]), int(tri[(k + 1) % 3]))))
            edge_of.setdefault(key, []).append((f, k))
    cut, whole = [], []
    for key, sides in edge_of.items():
        if len(sides) != 2:
            continue
        (fa, ka), (fb, kb) = sides
        uv_a = {int(faces[fa, ka]): int(faces_uv[fa, ka]), int(faces[fa, (ka + 1) % 3]): int(faces_uv[fa, (ka + 1) % 3])}
        uv_b = {int(faces[fb, kb]): int(faces_uv[fb, kb]), int(faces[fb, (kb + 1) % 3]): int(faces_uv[fb, (kb + 1) % 3])}
        (cut if uv_a != uv_b else whole).append((key, fa, fb, uv_a, uv_b))
    tile_index = {t: i for i, t in enumerate(tiles)}

    def lookup(points_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tile = 1001 + np.floor(points_uv[:, 0]).astype(int) + 10 * np.floor(points_uv[:, 1]).astype(int)
        k = np.array([tile_index.get(int(t), -1) for t in tile])
        x = (points_uv[:, 0] % 1.0) * size - 0.5
        y = (1.0 - points_uv[:, 1] % 1.0) * size - 0.5
        xi, yi = np.clip(np.rint(x).astype(int), 0, size - 1), np.clip(np.rint(y).astype(int), 0, size - 1)
        ok = k >= 0
        ok[ok] &= mask[k[ok], yi[ok], xi[ok]]
        out = np.zeros((len(x), 3))
        out[ok] = image[k[ok], yi[ok], xi[ok]]
        return out, ok

    def jumps(edges) -> float:
        if not edges:
            return 0.0
        sa, sb = [], []
        for (v0, v1), fa, fb, uv_a, uv_b in edges:
            for side, f, uvs in ((sa, fa, uv_a), (sb, fb, uv_b)):
                p0, p1 = uv[uvs[v0]], uv[uvs[v1]]
                centre = uv[faces_uv[f]].mean(0)
                for t in (0.25, 0.5, 0.75):
                    p = p0 + t * (p1 - p0)
                    d = centre - p
                    side.append(p + d / max(np.linalg.norm(d) * size, 1e-12) * inset)
        ra, oka = lookup(np.array(sa))
        rb, okb = lookup(np.array(sb))
        ok = oka & okb
        return trimmed_mean(np.abs(ra[ok] - rb[ok]).mean(1))

    return jumps(cut), jumps(whole)
