"""A triangle surface to measure against: vertex normals, closest points and ray hits (mm)."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # see dcs_synthetic.rig: Open3D's threads must not spin

import numpy as np  # noqa: E402

from dcsflow import lazy_import  # noqa: E402

o3d = lazy_import("open3d")  # half a second to import: only when a surface is built


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit normals of a triangle mesh, of one frame [V, 3] or of each of many
    [F, V, 3] (0 for unused vertices)."""
    if verts.ndim == 3:
        return np.stack([vertex_normals(v, faces) for v in verts])
    fn = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    n = np.zeros_like(verts)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


class Surface:
    """A frame's scan (or any mesh) as a query structure: Open3D's BVH over its triangles."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.ascontiguousarray(vertices, np.float32)
        self.faces = np.ascontiguousarray(faces, np.uint32)
        self.empty = len(self.faces) == 0
        self.scene = o3d.t.geometry.RaycastingScene()
        if not self.empty:
            self.scene.add_triangles(o3d.core.Tensor(self.vertices), o3d.core.Tensor(self.faces))

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The closest surface points [n, 3] and the unit normals of their triangles [n, 3]
        (NaN on an empty surface)."""
        if self.empty:
            nan = np.full((len(points), 3), np.nan)
            return nan, nan
        return self.closest_triangles(points)[:2]

    def closest_triangles(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As ``closest``, plus the index of each closest point's triangle [n]; not on an empty surface."""
        if self.empty:
            raise ValueError("an empty surface has no triangles")
        ans = self.scene.compute_closest_points(o3d.core.Tensor(np.ascontiguousarray(points, np.float32)))
        return (ans["points"].numpy().astype(np.float64), ans["primitive_normals"].numpy().astype(np.float64),
                ans["primitive_ids"].numpy().astype(np.int64))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Each point's distance to the surface [n] (mm; inf on an empty surface)."""
        if self.empty:
            return np.full(len(points), np.inf)
        return self.scene.compute_distance(o3d.core.Tensor(np.ascontiguousarray(points, np.float32))).numpy()

    def hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distances along unit rays to the first hit [n] (inf where a ray misses)."""
        if self.empty:
            return np.full(len(origins), np.inf)
        rays = np.ascontiguousarray(np.concatenate([np.broadcast_to(origins, directions.shape), directions], 1),
                                    np.float32)
        return self.scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
