"""Conformed meshes against a known truth or a real scan (for benchmarks and tests): distances to
the true surface, vertex errors and their part along the surface, and a fit graded both ways."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scipy.spatial import cKDTree

from dcsflow.face.surface import Surface, vertex_normals

SEEN_MM = 2.0  # a true vertex within this of the scan is one the pods saw
#: the grader's own rule for where a surface ends: a closest point this close to the surface's
#: border (its edges of one triangle) lies where the surface may simply stop, and is not graded
BORDER_BAND_MM = 2.0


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
              scan_faces: np.ndarray, graded: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distances (mm) from the region's vertices [V] bool to the scan, and from the scan's vertices
    to the region, each where the other has surface: a closest point farther than BORDER_BAND_MM
    from that surface's border. A fit over the whole region, not only the part that snapped; the
    border rule is the grader's own (a band in mm), not the conformer's (which triangles it snaps
    to), so the grade does not leave out exactly what the fit left out. ``graded`` [V] bool (by
    default the region) narrows the vertices measured to the scan, not the surface the scan is
    measured to (``facing_scan``)."""
    scan_faces = np.asarray(scan_faces, np.int64)
    part = faces[region[faces].all(1)]
    return (_to_surface(vertices[region if graded is None else graded], scan_vertices, scan_faces),
            _to_surface(scan_vertices, vertices, part))


def facing_scan(vertices: np.ndarray, reference: np.ndarray, faces: np.ndarray, region: np.ndarray,
                scan_vertices: np.ndarray, scan_faces: np.ndarray) -> np.ndarray:
    """[V] bool: the region's vertices whose surface faces the same side as the scan's at their
    closest point, the side taken from ``reference`` (the generic head) turned by the rigid motion
    that fits the region best. The others are surfaces the scan has none of: the mouth's inside
    behind a closed lip line, the insides of nostrils a scan closes, the far side of an ear fold."""
    normals = vertex_normals(np.asarray(reference, np.float64), faces) @ _rotation(reference, vertices, region).T
    scan_normals = Surface(scan_vertices, np.asarray(scan_faces, np.int64)).closest(vertices)[1]
    return region & (np.einsum("ij,ij->i", normals, scan_normals) > 0)


def _to_surface(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Distances from points to a mesh, of the points whose closest point lies off its border band."""
    closest = Surface(vertices, faces).closest(points)[0]
    border = _border_samples(vertices, faces)
    if len(border):
        inside = cKDTree(border).query(closest)[0] > BORDER_BAND_MM
    else:
        inside = np.ones(len(points), bool)
    return np.linalg.norm(closest - points, axis=1)[inside]


def folded_edges(vertices: np.ndarray, faces: np.ndarray, region: np.ndarray) -> int:
    """How many of the region's interior edges (both ends in ``region`` [V] bool) fold: the normals
    of their two triangles turn more than 90 degrees from each other."""
    normal = _triangle_normals(vertices, faces)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    pair = (edges[1:] == edges[:-1]).all(1) & region[edges[1:]].all(1)
    a, b = owner[:-1][pair], owner[1:][pair]
    return int(np.sum(np.einsum("ij,ij->i", normal[a], normal[b]) < 0))


def flipped_triangles(vertices: np.ndarray, reference: np.ndarray, faces: np.ndarray, region: np.ndarray) -> int:
    """How many of the region's triangles (all corners in ``region`` [V] bool) face the other way
    from the same triangle of ``reference`` [V, 3] turned onto ``vertices`` by the rigid motion
    that fits the region best (Kabsch; the reference: the generic mesh)."""
    inside = region[faces].all(1)
    turned = _triangle_normals(reference, faces) @ _rotation(reference, vertices, region).T
    return int(np.sum(np.einsum("ij,ij->i", _triangle_normals(vertices, faces), turned)[inside] < 0))


def _rotation(reference: np.ndarray, vertices: np.ndarray, region: np.ndarray) -> np.ndarray:
    """The rotation [3, 3] of the rigid motion taking the region of ``reference`` nearest to ``vertices``."""
    a = reference[region] - reference[region].mean(0)
    b = vertices[region] - vertices[region].mean(0)
    u, _, vt = np.linalg.svd(a.T @ b)
    return (u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt).T


def _triangle_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices, np.float64)
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def _border_samples(vertices: np.ndarray, faces: np.ndarray, step_mm: float = 0.1) -> np.ndarray:
    """Points along the mesh's border (the edges only one triangle has), ``step_mm`` apart or closer."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    a, b = vertices[unique[count == 1, 0]], vertices[unique[count == 1, 1]]
    steps = np.maximum(np.ceil(np.linalg.norm(b - a, axis=1) / step_mm).astype(int), 1)
    at = np.repeat(np.arange(len(a)), steps + 1)
    t = np.concatenate([np.linspace(0.0, 1.0, n + 1) for n in steps]) if len(a) else np.zeros(0)
    return a[at] + t[:, None] * (b[at] - a[at])
