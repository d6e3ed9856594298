"""Non-rigid ICP with annealed stiffness: a mesh drawn onto a scan in both directions.

After Amberg, Romdhani and Vetter, "Optimal Step Nonrigid ICP Algorithms for Surface
Registration" (CVPR 2007): the template starts where a global map put it (here the landmark
spline of ``conform``), and a sequence of stages goes from stiff to supple. Each iteration of a
stage pairs points, then solves one sparse linear system for the displacement of every vertex:

    sum_i w_i |x_i - c_i|^2                 each snappable vertex to its closest scan point
  + sum_j w_j |sum_k b_jk x_k - s_j|^2      each scan vertex to its closest point on the mesh
  + landmark_weight * sum_l |x_l - t_l|^2   the landmarks held on their targets
  + stiffness * membrane(x - start)         the displacement field kept smooth

Where this differs from Amberg et al., and why:
- The stiffness term is the membrane energy of the displacement (the mesh's graph Laplacian),
  not of per-vertex affine transforms: a system of V unknowns per coordinate instead of 4V, a
  fifth of the cost, and the three coordinates share one factorisation.
- The scan-to-mesh direction (the second sum, each scan point tied to the barycentric point of
  its closest mesh triangle) is added: closest points from the mesh alone never pull the mesh
  over scan surface it does not already lie near, so cheeks, jaw and neck that the spline left
  short of the scan would stay short.
- Pairs are kept only when their normals agree within ``max_normal_angle``, when the scan point
  is not on the scan's border (closest points slide to it) and when the mesh point is not on the
  snappable region's border. The match distance stays generous through the stiff stages and
  narrows as the field is allowed to bend; a last polishing stage at the final distance accepts
  any pair whose surfaces face the same side (``anneal``'s ``polish_angle``).

- The solve runs in the frame that puts the template's own landmark vertices best on the
  frame's landmarks (Kabsch; the rigid pose of the landmarks), and the result is put back: a
  scan and landmarks moved rigidly come to the same problem up to rounding, wherever the rig
  put the head. (The open3d queries are in float32: far from the origin their rounding alone
  tipped pairs over the thresholds.)

Vertices with no match follow the smooth field of their neighbours.

The residual: each iteration's system is solved exactly (one sparse Cholesky-like factorisation,
SuperLU in its symmetric mode); what is left is the energy above at the last pairing, reported as
the RMS distance of the matched vertices to their scan points (``Result.rms``) and the share of
snappable vertices matched. The pairing is a hard rule (distance, normal angle, border), so the
result is not a smooth function of its input: on menpo3d's james a change of the scan at the
float32 rounding (1e-5 mm) moves a few vertices by millimetres (ears, nostrils), and where the
template has openings or folds the scan closes (nostrils, the eyes) the supple stages fold the
mesh onto the closed surface (docs/conform.md gives the figures).

References: B. Amberg, S. Romdhani, T. Vetter, "Optimal Step Nonrigid ICP Algorithms for Surface
Registration", CVPR 2007; W. Kabsch, "A solution for the best rotation to relate two sets of
vectors", Acta Crystallographica A32, 1976; R. W. Sumner, J. Popovic, "Deformation Transfer for
Triangle Meshes", SIGGRAPH 2004 (the peer trimesh's ``nricp_sumner`` follows, which the
benchmark runs beside this).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow import lazy_import

from .align import kabsch
from .conform import Result, border_triangles, boundary_edges, factorise, laplacian
from .surface import Surface, vertex_normals

sp = lazy_import("scipy.sparse")


@dataclass(frozen=True)
class Stage:
    """One stage: the membrane stiffness, the farthest accepted pair (mm), how often it re-pairs,
    and the largest angle between a pair's normals (degrees; None: the ICP's own)."""

    stiffness: float
    max_distance: float
    iterations: int
    max_normal_angle: float | None = None


def anneal(stiffness: float = 0.1, max_distance: float = 2.0, first_distance: float = 40.0,
           stages: int = 7, iterations: int = 2, polish_angle: float | None = 90.0) -> tuple[Stage, ...]:
    """Stages from 1000 times ``stiffness`` down to it (evenly on a log scale), with match
    distances falling geometrically from ``first_distance`` to ``max_distance`` (mm), each
    re-pairing ``iterations`` times but the first, which pairs once (it moves the mesh nearly as a
    whole: a second pairing there changed no figure); then, with ``polish_angle``, one more at the last stiffness and
    distance accepting pairs whose normals differ up to that angle (90: any surface on the same
    side). Within the last distance such pairs are the folds a stricter angle leaves off the scan
    (nostrils, lip and ear creases); from further away they could be the wrong surface."""
    s = stiffness * 1000.0 ** np.linspace(1.0, 0.0, stages)
    d = max_distance * (first_distance / max_distance) ** np.linspace(1.0, 0.0, stages)
    out = tuple(Stage(float(a), float(b), iterations if k else 1) for k, (a, b) in enumerate(zip(s, d)))
    if polish_angle is not None:
        out += (Stage(float(stiffness), float(max_distance), iterations, float(polish_angle)),)
    return out


def barycentric(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentric coordinates [n, 3] of points p [n, 3] in the triangles (a, b, c) [n, 3] each."""
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-20)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.stack([1.0 - v - w, v, w], axis=1)


class NonRigidICP:
    """A template mesh (faces [T, 3], snappable vertices [V] bool) ready to be drawn onto scans.

    ``reference`` [V, 3] is the template as made (the generic mesh): the solve works in the frame
    that puts its landmark vertices best on the frame's landmarks (see the module's notes).
    ``scan_weight`` weighs a scan point's pull against a mesh vertex's (1: alike);
    ``scan_points`` caps how many scan vertices pull (an even subsample of a denser scan).
    """

    def __init__(self, faces: np.ndarray, snap: np.ndarray, reference: np.ndarray, stages: tuple[Stage, ...] = anneal(),
                 max_normal_angle: float = 60.0, landmark_weight: float = 10.0, scan_weight: float = 1.0,
                 scan_points: int = 40_000):
        self.faces = np.asarray(faces, np.int64)
        self.snap = np.asarray(snap, bool)
        self.reference = np.asarray(reference, np.float64)
        self.n = len(self.snap)
        self.K = laplacian(self.n, self.faces)
        self.stages = tuple(stages)
        self.cos_limit = float(np.cos(np.deg2rad(max_normal_angle)))
        self.landmark_weight = float(landmark_weight)
        self.scan_weight = float(scan_weight)
        self.scan_points = int(scan_points)
        self.snap_ids = np.flatnonzero(self.snap)
        self.snap_faces = self.faces[self.snap[self.faces].all(1)]
        edge = np.zeros(self.n, bool)
        edge[boundary_edges(self.snap_faces).ravel()] = True
        self.snap_face_on_border = edge[self.snap_faces].any(1)

    def _scan_samples(self, surface: Surface) -> tuple[np.ndarray, np.ndarray]:
        """The scan vertices that pull [m, 3] (those in a face, evenly thinned to ``scan_points``)
        and their normals [m, 3]."""
        faces = surface.faces.astype(np.int64)
        v = surface.vertices.astype(np.float64)
        normals = vertex_normals(v, faces)
        used = np.unique(faces)
        if len(used) > self.scan_points:
            used = used[np.linspace(0, len(used) - 1, self.scan_points).astype(np.int64)]
        return v[used], normals[used]

    def _cos(self, stage: Stage) -> float:
        return self.cos_limit if stage.max_normal_angle is None else float(np.cos(np.deg2rad(stage.max_normal_angle)))

    def _mesh_to_scan(self, current, normals, surface, on_border, stage: Stage):
        """Snappable vertices paired with their closest scan points: (vertex ids, points)."""
        ids = self.snap_ids
        closest, scan_normals, tri = surface.closest_triangles(current[ids])
        dist = np.linalg.norm(closest - current[ids], axis=1)
        ok = (np.isfinite(dist) & (dist <= stage.max_distance) & ~on_border[tri]
              & (np.einsum("ij,ij->i", normals[ids], scan_normals) >= self._cos(stage)))
        return ids[ok], closest[ok]

    def _scan_to_mesh(self, current, points, point_normals, stage: Stage):
        """Scan points paired with the barycentric points of their closest snappable triangles:
        (matrix B [m, V] of barycentric weights, the scan points [m, 3])."""
        mesh = Surface(current, self.snap_faces)
        closest, mesh_normals, tri = mesh.closest_triangles(points)
        dist = np.linalg.norm(closest - points, axis=1)
        ok = ((dist <= stage.max_distance) & ~self.snap_face_on_border[tri]
              & (np.einsum("ij,ij->i", point_normals, mesh_normals) >= self._cos(stage)))
        j = np.flatnonzero(ok)
        corners = self.snap_faces[tri[j]]
        b = barycentric(closest[j], current[corners[:, 0]], current[corners[:, 1]], current[corners[:, 2]])
        B = sp.csr_matrix((b.ravel(), (np.repeat(np.arange(len(j)), 3), corners.ravel())), shape=(len(j), self.n))
        return B, points[j]

    def fit(self, start: np.ndarray, surface: Surface, anchors: dict[int, np.ndarray]) -> Result:
        """The vertices ``start`` [V, 3] drawn onto the scan, landmark vertices held on ``anchors``:
        solved in the frame that puts the reference's landmark vertices best on the anchors (Kabsch),
        the result put back."""
        start = np.asarray(start, np.float64)
        if surface.empty:
            return Result(start.copy(), 0.0, float("nan"))
        ids = np.fromiter(anchors, np.int64, len(anchors))
        R, t = kabsch(self.reference[ids], np.array([anchors[i] for i in ids], np.float64).reshape(-1, 3))

        def local(x):
            return (np.asarray(x, np.float64) - t) @ R
        got = self._fit(local(start), Surface(local(surface.vertices), surface.faces),
                        {i: local(x) for i, x in anchors.items()})
        return Result(got.vertices @ R.T + t, got.matched, got.rms)

    def _fit(self, start: np.ndarray, surface: Surface, anchors: dict[int, np.ndarray]) -> Result:
        on_border = border_triangles(surface)
        points, point_normals = self._scan_samples(surface)
        anchor_ids = np.fromiter(anchors, np.int64, len(anchors))
        anchor_xyz = np.array([anchors[i] for i in anchor_ids]).reshape(-1, 3)
        current = start.copy()
        matched, rms = 0.0, float("nan")
        for stage in self.stages:
            for _ in range(stage.iterations):
                normals = vertex_normals(current, self.faces)
                ids, closest = self._mesh_to_scan(current, normals, surface, on_border, stage)
                w = np.zeros(self.n)
                target = np.zeros((self.n, 3))
                w[ids], target[ids] = 1.0, closest
                w[anchor_ids], target[anchor_ids] = self.landmark_weight, anchor_xyz
                A = sp.diags(w + 1e-9) + stage.stiffness * self.K
                rhs = w[:, None] * (target - start)
                if self.scan_weight > 0:
                    B, pulled = self._scan_to_mesh(current, points, point_normals, stage)
                    A = A + self.scan_weight * (B.T @ B)
                    rhs = rhs + self.scan_weight * (B.T @ (pulled - B @ start))
                current = start + factorise(A).solve(rhs)
                matched = len(ids) / max(len(self.snap_ids), 1)
                rms = float(np.sqrt(np.mean(np.sum((current[ids] - closest) ** 2, axis=1)))) if len(ids) else rms
        return Result(current, matched, rms)
