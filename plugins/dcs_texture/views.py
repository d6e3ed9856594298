"""What each colour camera sees of a frame's mesh: every texel's pixel, whether the camera sees
its surface point (a depth test against the mesh's own depth map), and how much its colour counts.

A texel's weight in a camera is the cosine between the surface normal and the ray to the camera,
raised to ``angle_power``, over the squared distance, times a feather that rises from the image
positions where the mesh's depth folds (silhouettes and occluding edges, where a pixel mixes two
surfaces and calibration errors show most) to 1 at ``feather_px`` pixels from them. Between views
the weights fall smoothly to zero, so the blend has no seam where one camera's view ends (the
atlas feathers them on the surface too: ``Atlas.soften``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from dcsflow import lazy_import
from dcsflow.face.camera import Camera, pixel_rays
from dcsflow.face.sampling import pixel_grid, sample, sample_planes

o3d = lazy_import("open3d")

DEPTH_STEP = 2  # the depth maps sample every second pixel of each row and column
FOLD_MM = 8.0   # a second difference of the depth between neighbouring samples beyond this is a fold
FAR = 1e7  # the depth of a pixel that sees no front face (finite, so that bilinear samples stay numbers)


@dataclass(frozen=True)
class ViewParams:
    min_cos: float = 0.25        # views more grazing than this do not count
    angle_power: float = 2.0     # weight ~ cos ** angle_power
    depth_tol_mm: float = 2.0    # a texel is seen when its depth is within this of the depth map's (plus a pixel's slope)
    feather_px: float = 12.0     # weight rises over this many pixels from a depth edge


def depth_map(scene, cam: Camera, rows: tuple[int, int]) -> np.ndarray:
    """The mesh's depth along the camera's axis at every ``DEPTH_STEP``-th pixel of each row and
    column [H / step, W / step] (mm, FAR where no front face is hit), cast only for the image rows
    ``rows`` the mesh spans."""
    h, w = -(-cam.height // DEPTH_STEP), -(-cam.width // DEPTH_STEP)
    depth = np.full((h, w), FAR, np.float32)
    y0, y1 = -(-rows[0] // DEPTH_STEP), -(-rows[1] // DEPTH_STEP)
    if y1 <= y0:
        return depth
    grid = pixel_rays(cam).reshape(cam.height, cam.width, 6)
    rays = np.ascontiguousarray(grid[y0 * DEPTH_STEP:y1 * DEPTH_STEP:DEPTH_STEP, ::DEPTH_STEP]).reshape(-1, 6)
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy()
    normal = ans["primitive_normals"].numpy()
    direction = rays[:, 3:]
    front = np.einsum("ij,ij->i", normal, direction) < 0
    along = direction @ cam.R[2].astype(np.float32)
    depth[y0:y1] = np.where(front & np.isfinite(t), t * along, FAR).reshape(y1 - y0, w)
    return depth


def feather(depth: np.ndarray, p: ViewParams) -> np.ndarray:
    """The depth map's shape, in [0, 1]: 0 on and beyond the mesh's silhouette and its folds (where
    the depth's second difference between neighbouring samples exceeds ``FOLD_MM``: an occluding
    edge, not a slope seen obliquely), rising to 1 at ``feather_px`` image pixels from them."""
    seen = depth < FAR
    d = np.where(seen, depth, 0.0).astype(np.float32)
    fold = np.zeros(depth.shape, bool)
    fold[:, 1:-1] |= np.abs(d[:, 2:] - 2 * d[:, 1:-1] + d[:, :-2]) > FOLD_MM
    fold[1:-1] |= np.abs(d[2:] - 2 * d[1:-1] + d[:-2]) > FOLD_MM
    clear = (seen & ~fold).astype(np.uint8)
    dist = cv2.distanceTransform(clear, cv2.DIST_L2, 3)
    return np.clip(dist * (DEPTH_STEP / max(p.feather_px, 1e-6)), 0.0, 1.0).astype(np.float32)


def vertex_view(cam: Camera, verts: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Per vertex [V, 4] float32: pixel x, y, depth along the axis (mm) and the cosine between the
    normal and the ray to the camera."""
    px = cam.project(verts)
    q = verts.astype(np.float64) @ cam.R.T + cam.t
    to = cam.centre[None] - verts
    cos = np.einsum("ij,ij->i", normals, to) / np.linalg.norm(to, axis=1)
    return np.column_stack([px, q[:, 2], cos]).astype(np.float32)


def image_rows(cam: Camera, px: np.ndarray) -> tuple[int, int]:
    """The band of image rows the projected points span (with a margin), clipped to the image."""
    y = px[:, 1][np.isfinite(px[:, 1])]
    if not len(y):
        return 0, 0
    return (int(np.clip(np.floor(y.min()) - 4, 0, cam.height)), int(np.clip(np.ceil(y.max()) + 5, 0, cam.height)))


def full_size(cam: Camera, maps: np.ndarray) -> np.ndarray:
    """A map at every ``DEPTH_STEP``-th pixel [h, w] (``depth_map``, ``feather``) as a map at
    every pixel of the camera's image [H, W], bilinear (sample j of a row is pixel ``DEPTH_STEP`` j)."""
    to = np.float32([[1.0 / DEPTH_STEP, 0.0, 0.0], [0.0, 1.0 / DEPTH_STEP, 0.0]])
    return cv2.warpAffine(maps, to, (cam.width, cam.height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


def camera_looks(cam: Camera, view: np.ndarray, depth: np.ndarray, edges: np.ndarray, planes: list[np.ndarray],
                 p: ViewParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One camera's weight of each of n texels [n] float32 (0 where it does not see them), its
    image's values at them, channels first [k, n], and the cosine to it (at least ``min_cos``) [n],
    from the texels' interpolated view [n, 4] (pixel x, y, depth, cosine), the camera's depth map
    and feather at every pixel [H, W] (``full_size``) and its image's k channels [H, W] each
    (float32). Dense over the texels: masking costs less than gathering the seen ones, and
    arithmetic runs fastest along contiguous rows."""
    at = pixel_grid(view[:, :2])
    z, c = np.ascontiguousarray(view[:, 2]), np.ascontiguousarray(view[:, 3])
    looks = sample_planes(planes, at)
    cos = np.maximum(c, np.float32(p.min_cos))
    tol = np.sqrt(np.maximum(1.0 - cos * cos, 0.0))
    tol /= cos
    tol *= z
    tol *= DEPTH_STEP / float(cam.K[0, 0])   # a depth sample's footprint at the texel's slope, mm
    tol += p.depth_tol_mm
    w = np.clip(sample(edges, at), np.float32(0.01), np.float32(1.0))
    w *= cos * cos if p.angle_power == 2.0 else cos ** np.float32(p.angle_power)
    w *= (np.float32(1000.0) / z) ** 2
    w[(c <= p.min_cos) | (np.abs(sample(depth, at, outside=FAR) - z) >= tol)] = 0.0
    return w, looks, cos
