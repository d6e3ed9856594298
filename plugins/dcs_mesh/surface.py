"""Surface reconstruction steps shared by the meshers, on plain arrays (mm)."""

from __future__ import annotations

import functools
import json

import cv2
import numpy as np

from dcsflow import lazy_import
from dcsflow.face.camera import Camera
from dcsflow.face.meshio import Mesh as Surface

o3d = lazy_import("open3d")


def _cloud(points: dict) -> o3d.geometry.PointCloud:
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points["xyz"].astype(np.float64)))
    pc.normals = o3d.utility.Vector3dVector(points["normal"].astype(np.float64))
    pc.colors = o3d.utility.Vector3dVector(points["rgb"].astype(np.float64) / 255.0)
    return pc


def clean(points: dict, neighbours: int, std: float, voxel: float) -> dict:
    """Fused points without statistical outliers (and thinned on a voxel grid if asked)."""
    if len(points["xyz"]) == 0:
        return points
    pc = _cloud(points)
    if voxel > 0:
        pc = pc.voxel_down_sample(voxel)
    if neighbours > 0 and len(pc.points) > neighbours:
        pc, _ = pc.remove_statistical_outlier(neighbours, std)
    return {"xyz": np.asarray(pc.points, np.float32), "normal": np.asarray(pc.normals, np.float32),
            "rgb": np.clip(np.asarray(pc.colors) * 255 + 0.5, 0, 255).astype(np.uint8)}


def _from_o3d(mesh: o3d.geometry.TriangleMesh) -> Surface:
    v = np.asarray(mesh.vertices, np.float32)
    rgb = (np.clip(np.asarray(mesh.vertex_colors) * 255 + 0.5, 0, 255).astype(np.uint8)
           if mesh.has_vertex_colors() else np.full((len(v), 3), 200, np.uint8))
    return Surface(v, np.asarray(mesh.triangles, np.int32), rgb)


def poisson(points: dict, depth: int, density_quantile: float) -> Surface:
    # one thread: with more, Open3D 0.19-0.20's Poisson segfaults now and then on the same points
    # (isl-org/Open3D#6828, open; it took down a test worker here)
    mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(_cloud(points), depth=depth, n_threads=1)
    dens = np.asarray(dens)
    if density_quantile > 0:
        mesh.remove_vertices_by_mask(dens < np.quantile(dens, density_quantile))
    return _from_o3d(mesh)


def screened_poisson(points: dict, depth: int) -> Surface:
    import pymeshlab
    ms = pymeshlab.MeshSet()
    colours = np.concatenate([points["rgb"] / 255.0, np.ones((len(points["rgb"]), 1))], axis=1)
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=points["xyz"].astype(np.float64),
                               v_normals_matrix=points["normal"].astype(np.float64),
                               v_color_matrix=colours))
    ms.generate_surface_reconstruction_screened_poisson(depth=depth, preclean=True)
    m = ms.current_mesh()
    v = m.vertex_matrix().astype(np.float32)
    rgb = (np.clip(m.vertex_color_matrix()[:, :3] * 255 + 0.5, 0, 255).astype(np.uint8)
           if m.has_vertex_color() else np.full((len(v), 3), 200, np.uint8))
    return Surface(v, m.face_matrix().astype(np.int32), rgb)


@functools.lru_cache(maxsize=32)
def _undistort_maps(camera_json: str):
    cam = Camera.from_json(json.loads(camera_json))
    return cv2.initUndistortRectifyMap(cam.K, cam.dist, np.eye(3), cam.K, (cam.width, cam.height), cv2.CV_32FC1)


def fuse(depth: np.ndarray, calibration: dict, voxel: float, truncation_voxels: float):
    """TSDF fusion of each pod's depth map (undistorted to a pinhole image first), without colour:
    Open3D's voxel block grid, in which a voxel's weight counts the depth maps that saw it."""
    lefts = [c for c in (Camera.from_json(j) for j in calibration["cameras"]) if c.role == "left"]
    grid = o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight"), attr_dtypes=(o3d.core.float32, o3d.core.float32),
                                         attr_channels=((1), (1)), voxel_size=voxel, block_resolution=16,
                                         block_count=4000)  # a head takes about 1,500; the map grows if needed
    for cam, d in zip(lefts, depth):
        if not (d > 0).any():
            continue
        mx, my = _undistort_maps(json.dumps(cam.to_json(), sort_keys=True))
        img = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(cv2.remap(d, mx, my, cv2.INTER_NEAREST))))
        K = o3d.core.Tensor(cam.K, o3d.core.float64)
        E = np.eye(4)
        E[:3, :3], E[:3, 3] = cam.R, cam.t
        E = o3d.core.Tensor(E, o3d.core.float64)
        kw = dict(depth_scale=1.0, depth_max=5000.0, trunc_voxel_multiplier=truncation_voxels)
        grid.integrate(grid.compute_unique_block_coordinates(img, K, E, **kw), img, K, E, **kw)
    return grid


def seen_surface(grid, min_views: int) -> Surface | None:
    """The surface of a fused grid (``fuse``) that at least min_views depth maps see, in
    ``canonical`` order; None where none is seen that often."""
    threshold = min_views - 0.5
    try:
        mesh = grid.extract_triangle_mesh(weight_threshold=threshold)
    except RuntimeError:
        # Open3D fails on a surface with no vertices (it cannot colour them): say so, if that is why
        if (grid.attribute("weight").numpy() > threshold).any():
            raise
        return None
    return canonical(_from_o3d(mesh.to_legacy()))


def canonical(s: Surface) -> Surface:
    """The same mesh in an order that depends on its geometry alone: vertices at one position
    merged into one (a face left with two corners at one vertex dropped), vertices sorted by
    position, each face rotated to start at its smallest index (orientation kept), faces sorted.

    The voxel block grid's hash map yields its surface in an order that varies from run to run
    (threads insert blocks), and the store must not: sorting alone leaves two vertices at one
    position in either order."""
    vertices, first, inverse = unique_rows(s.vertices)
    f = inverse[s.faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    shift = np.argmin(f, axis=1)
    f = np.stack([f[np.arange(len(f)), (shift + k) % 3] for k in range(3)], axis=1)
    f = f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]
    return Surface(vertices, f.astype(np.int32), s.rgb[first])


def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What ``np.unique(a, axis=0, return_index=True, return_inverse=True)`` gives for [n, 3] rows
    (sorted rows, the index of each one's first occurrence, each row's place among them), by a
    stable sort of the three columns: a third of its time on a scan's vertices."""
    order = np.lexsort((a[:, 2], a[:, 1], a[:, 0]))
    rows = a[order]
    new = np.ones(len(rows), bool)
    new[1:] = (rows[1:] != rows[:-1]).any(axis=1)
    inverse = np.empty(len(a), np.int64)
    inverse[order] = np.cumsum(new) - 1
    return rows[new], order[new], inverse


def points_tree(points: dict):
    """The k-d tree of measured points that ``trim`` looks up (one for every surface of a frame)."""
    from scipy.spatial import cKDTree
    return cKDTree(points["xyz"])


def trim(s: Surface, points: dict, max_mm: float, colour: bool = False, tree=None) -> Surface:
    """Drop vertices (and their faces) farther than max_mm from every measured point; with
    ``colour``, give each vertex the colour of its nearest point (one lookup for both) in the
    points' ``points_tree`` (made here if not given)."""
    if not len(s.vertices) or (max_mm <= 0 and not colour):
        return s
    tree = points_tree(points) if tree is None else tree
    d, idx = tree.query(s.vertices, distance_upper_bound=max_mm if max_mm > 0 else np.inf)
    keep = np.isfinite(d)
    rgb = points["rgb"][np.where(keep, idx, 0)] if colour else s.rgb
    faces = s.faces[keep[s.faces].all(axis=1)]
    index = np.cumsum(keep) - 1
    return Surface(s.vertices[keep], index[faces].astype(np.int32), rgb[keep])


def decimate(s: Surface, target_faces: int) -> Surface:
    if len(s.faces) <= target_faces:
        return s
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(s.vertices.astype(np.float64)),
                                  o3d.utility.Vector3iVector(s.faces))
    m.vertex_colors = o3d.utility.Vector3dVector(s.rgb / 255.0)
    return _from_o3d(m.simplify_quadric_decimation(target_faces))
