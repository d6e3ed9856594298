"""Conformed meshes against a known truth, in the terms issue 7 sets (for benchmarks and tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow.face.conform import boundary_edges
from dcsflow.face.surface import Surface, vertex_normals

SEEN_MM = 2.0  # a true vertex within this of the scan is one the pods saw


@dataclass(frozen=True)
class Accuracy:
    median: float       # mm, conformed vertex to the true surface, over the seen face
    p95: float          # mm, the same, 95th percentile
    vertex_rmse: float  # mm, conformed vertex to its own true vertex, over the seen face
    seen: float         # fraction of the face's vertices seen
    along_rmse: float = float("nan")  # mm, the part of vertex_rmse along the true surface (sliding)
    whole_rmse: float = float("nan")  # mm, conformed vertex to its own true vertex, over the whole face

    def figures(self) -> dict:
        return {k: round(float(v), 4) for k, v in self.__dict__.items()}


def seen_face(truth: np.ndarray, scan: Surface, face: np.ndarray) -> np.ndarray:
    """[V] bool: vertices of the face (mask) whose true position lies within SEEN_MM of the scan."""
    if scan.empty:
        return np.zeros(len(truth), bool)
    near = np.linalg.norm(scan.closest(truth)[0] - truth, axis=1) <= SEEN_MM
    return face & near


def measure(conformed: np.ndarray, truth: np.ndarray, faces: np.ndarray, scans: list[Surface],
            face: np.ndarray) -> Accuracy:
    """Conformed vertices [F, V, 3] against the true ones [F, V, 3] (same topology, faces [T, 3]),
    over the vertices of ``face`` [V] bool that each frame's scan covers."""
    dist, err, along, whole, seen = [], [], [], [], []
    for got, true, scan in zip(conformed.astype(np.float64), truth.astype(np.float64), scans):
        s = seen_face(true, scan, face)
        surface = Surface(true, faces)
        dist.append(np.linalg.norm(surface.closest(got[s])[0] - got[s], axis=1))
        off = got - true
        normals = vertex_normals(true, faces)
        tangent = off - np.einsum("ij,ij->i", off, normals)[:, None] * normals
        err.append(np.sum(off[s] ** 2, axis=1))
        along.append(np.sum(tangent[s] ** 2, axis=1))
        whole.append(np.sum(off[face] ** 2, axis=1))
        seen.append(s.sum() / max(face.sum(), 1))
    d = np.concatenate(dist)

    def rms(parts):
        return float(np.sqrt(np.mean(np.concatenate(parts))))
    return Accuracy(float(np.median(d)), float(np.percentile(d, 95)), rms(err), float(np.mean(seen)), rms(along),
                    rms(whole))


def both_ways(vertices: np.ndarray, faces: np.ndarray, region: np.ndarray, scan_vertices: np.ndarray,
              scan_faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (mm) from the region's vertices [V] bool to the scan where the scan has surface
    (the closest point on a triangle off the scan's border), and from the scan's vertices to the
    region where it has surface (the closest point on a triangle off the region's border): a fit
    over the whole region, not only the part that snapped."""
    scan_faces = np.asarray(scan_faces, np.int64)
    scan = Surface(scan_vertices, scan_faces)
    closest, _, tri = scan.closest_triangles(vertices[region])
    scan_edge = np.zeros(len(scan_vertices), bool)
    scan_edge[boundary_edges(scan_faces).ravel()] = True
    inside = ~scan_edge[scan_faces[tri]].any(1)
    to_scan = np.linalg.norm(closest - vertices[region], axis=1)[inside]
    part = faces[region[faces].all(1)]
    edge = np.zeros(len(vertices), bool)
    edge[boundary_edges(part).ravel()] = True
    closest, _, tri = Surface(vertices, part).closest_triangles(scan_vertices)
    inside = ~edge[part[tri]].any(1)
    return to_scan, np.linalg.norm(closest - scan_vertices, axis=1)[inside]
