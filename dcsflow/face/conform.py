"""A generic mesh conformed to a frame's scan (the paper, section 4, after Ju and Siebert; both in
docs/design.md, References).

Two stages, as the paper describes them:

1. Global mapping: a thin-plate spline with an affine part, fitted to the landmark
   correspondences (generic landmarks -> the frame's landmarks), moves every vertex of the
   generic mesh. It puts the mesh in place and fixes where its features go along the surface.
2. Local deformation: the mapped mesh is pulled onto the closest surface of the scan. Each round
   finds, for every vertex allowed to snap, the closest point on the scan's triangles; a match is
   rejected when it is farther than the round's distance, when the scan's normal there turns more
   than ``max_normal_angle`` from the mesh's, or when it lies on a triangle at the scan's border
   (where closest points slide to the edge). The displacements are then solved for all vertices
   at once: matched vertices are drawn to their matches, landmark vertices held on their
   landmarks, and a membrane term (the mesh's graph Laplacian) keeps the displacement field
   smooth. The rounds go from stiff to supple and from far to near (coarse to fine).

Vertices outside the snap mask (mouth interior, eye rims, the back of the head) and vertices no
pod saw never get a match: they follow the smooth field of their neighbours.

Where this interprets the paper (docs/conform.md has the figures):
- The spline's bending energy is measured over the generic mesh's surface by default (``spline =
  "surface"``: the affine part fitted to the landmarks by least squares, the rest interpolated by
  minimising the discrete thin-plate energy, the squared cotangent Laplacian, with the landmarks
  held). A spline through space (``"space"``, the paper's radial basis function r^2 log r) cannot
  part what touches in the generic mesh: the lips and the eyelids of a neutral face are a
  millimetre apart in space, so an open mouth drags each lip half-way to the other. Over the
  surface they are far apart (round the mouth corner) and move freely.
- Ju and Siebert's local stage is written for a mesh deformed one vertex at a time with a
  smoothing pass; here each round is one sparse linear solve of the data + smoothness energy,
  the same trade-off without an order of visits.
- Landmarks stay as soft anchors in the local stage (the paper uses them only globally), so the
  tracked points are not lost where the scan is smooth and closest points would slide.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from dcsflow import lazy_import

sp = lazy_import("scipy.sparse")
interpolate = lazy_import("scipy.interpolate")

from .surface import Surface, vertex_normals

MIN_LANDMARKS = 6  # a thin-plate spline with an affine part needs 4 points off one plane; 6 for some margin


class ConformError(ValueError):
    """A generic mesh or input the conformer cannot use; the message says which and why."""


def check_mesh(vertices: np.ndarray, faces: np.ndarray, source: str) -> None:
    """ConformError naming ``source`` for faces that name missing vertices, degenerate faces (a
    repeated vertex or no area) and non-manifold edges (shared by more than two faces)."""
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or not len(faces):
        raise ConformError(f"{source}: needs triangles [T, 3], got shape {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ConformError(f"{source}: faces name vertices outside 0..{len(vertices) - 1}")
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    v = np.asarray(vertices, np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]]), axis=1)
    scale = np.median(area[~repeated]) if (~repeated).any() else 0.0
    bad = np.flatnonzero(repeated | (area <= 1e-9 * max(scale, 1e-30)))
    if len(bad):
        raise ConformError(f"{source}: {len(bad)} degenerate faces (a repeated vertex or no area), "
                           f"the first {bad[:5].tolist()}")
    uniq, count = _edge_counts(faces)
    over = uniq[count > 2]
    if len(over):
        raise ConformError(f"{source}: {len(over)} non-manifold edges (shared by more than two faces), "
                           f"the first between vertices {over[0].tolist()}")


def _edge_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unique undirected edges [E, 2] of a triangle mesh and how many faces use each."""
    e = np.sort(np.asarray(faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def edges_of(faces: np.ndarray) -> np.ndarray:
    """The unique undirected edges [E, 2] of a triangle mesh."""
    return _edge_counts(faces)[0]


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Edges [B, 2] used by one face only: the mesh's borders."""
    uniq, count = _edge_counts(faces)
    return uniq[count == 1]


def laplacian(n: int, faces: np.ndarray) -> sp.csr_matrix:
    """The graph Laplacian D - A [n, n] of a mesh's edges (positive semi-definite)."""
    e = edges_of(faces)
    a = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    a = (a + a.T).tocsr()
    return (sp.diags(np.asarray(a.sum(1)).ravel()) - a).tocsr()


def rings(faces: np.ndarray, n_vertices: int, seeds: np.ndarray, depth: int) -> np.ndarray:
    """[n_vertices] bool: the seed vertices and every vertex within ``depth`` edges of one."""
    e = edges_of(faces)
    adj = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n_vertices, n_vertices))
    adj = (adj + adj.T).tocsr()
    hop = np.zeros(n_vertices, bool)
    hop[np.asarray(seeds, np.int64)] = True
    for _ in range(depth):
        hop |= (adj @ hop.astype(np.float64)) > 0
    return hop


def border_loops(faces: np.ndarray) -> list[np.ndarray]:
    """The mesh's border as loops of vertex ids (one array per hole or outer border)."""
    nxt: dict[int, list[int]] = {}
    for a, b in boundary_edges(faces):
        nxt.setdefault(int(a), []).append(int(b))
        nxt.setdefault(int(b), []).append(int(a))
    seen: set[int] = set()
    loops = []
    for start in nxt:
        if start in seen:
            continue
        loop, queue = [], deque([start])
        seen.add(start)
        while queue:
            v = queue.popleft()
            loop.append(v)
            for w in nxt[v]:
                if w not in seen:
                    seen.add(w)
                    queue.append(w)
        loops.append(np.array(loop, np.int64))
    return loops


def border_triangles(surface: Surface) -> np.ndarray:
    """[T] bool: the scan's triangles with an edge on its border."""
    faces = surface.faces.astype(np.int64)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 3, 2), axis=2)
    key = edges[..., 0] * (len(surface.vertices) + 1) + edges[..., 1]
    uniq, inverse, count = np.unique(key.ravel(), return_inverse=True, return_counts=True)
    return (count[inverse] == 1).reshape(-1, 3).any(1)


def cotangent_laplacian(vertices: np.ndarray, faces: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """The cotangent Laplacian [V, V] (positive semi-definite) and each vertex's barycentric area [V]."""
    v = np.asarray(vertices, np.float64)
    n = len(v)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        a, b = v[i] - v[o], v[j] - v[o]
        cot = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(np.cross(a, b), axis=1), 1e-12)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
    w = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    area = 0.5 * np.linalg.norm(np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]]), axis=1)
    mass = np.zeros(n)
    for k in range(3):
        np.add.at(mass, faces[:, k], area / 3)
    return (sp.diags(np.asarray(w.sum(1)).ravel()) - w).tocsr(), mass


def factorise(A: sp.spmatrix):
    """A sparse LU of a symmetric positive definite matrix (SuperLU in its symmetric mode)."""
    return lazy_import("scipy.sparse.linalg").splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def affine_fit(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The affine map [4, 3] taking source points [L, 3] nearest to target points (least squares)."""
    A, *_ = np.linalg.lstsq(np.c_[source, np.ones(len(source))], target, rcond=None)
    return A


def space_spline(source: np.ndarray, target: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points moved by the thin-plate spline through space with an affine part (r^2 log r) that
    takes source landmarks [L, 3] to target landmarks [L, 3] exactly."""
    warp = interpolate.RBFInterpolator(source, target - source, kernel="thin_plate_spline", degree=1)
    return points + warp(points)


class SurfaceSpline:
    """The thin-plate spline over a mesh's surface: an affine map fitted to the landmarks, plus
    the displacement that minimises the discrete bending energy |M^-1/2 L d|^2 with the landmark
    vertices held on their targets. Factorised once per set of landmarks given."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, landmark_vertices: np.ndarray):
        self.vertices = np.asarray(vertices, np.float64)
        self.landmark_vertices = np.asarray(landmark_vertices, np.int64)
        L, mass = cotangent_laplacian(self.vertices, faces)
        # vertices in no face have no area: a tiny regulariser leaves them on the affine map
        self.Q = (L.T @ sp.diags(1.0 / np.maximum(mass, 1e-12)) @ L + sp.identity(len(mass)) * 1e-9).tocsr()
        self._solvers: dict[bytes, tuple] = {}

    def _solver(self, used: np.ndarray):
        key = used.tobytes()
        if key not in self._solvers:
            if len(self._solvers) >= 4:
                self._solvers.pop(next(iter(self._solvers)))
            held = np.unique(self.landmark_vertices[used])
            free = np.ones(len(self.vertices), bool)
            free[held] = False
            self._solvers[key] = (free, factorise(self.Q[free][:, free]), self.Q[free][:, ~free])
        return self._solvers[key]

    def bend(self, displacement: np.ndarray, used: np.ndarray) -> np.ndarray:
        """The smoothest displacement field [V, 3] (least bending over the surface) that moves the
        used landmarks' vertices by ``displacement`` [L, 3]."""
        ids = self.landmark_vertices[used]
        free, solver, coupling = self._solver(used)
        held = np.zeros((len(self.vertices), 3))
        held[ids] = displacement[used]
        out = held.copy()
        out[free] = solver.solve(-(coupling @ held[~free]))
        return out

    def map(self, target: np.ndarray, used: np.ndarray) -> np.ndarray:
        """The vertices [V, 3] moved so the used landmarks [L] bool land on target [L, 3]: the
        affine map fitted to them, then the bending that takes them the rest of the way."""
        ids = self.landmark_vertices[used]
        A = affine_fit(self.vertices[ids], target[used])
        out = np.c_[self.vertices, np.ones(len(self.vertices))] @ A
        rest = np.zeros((len(self.landmark_vertices), 3))
        rest[used] = target[used] - out[ids]
        return out + self.bend(rest, used)


@dataclass(frozen=True)
class Round:
    """One round of the local deformation: the membrane stiffness and the farthest accepted match (mm)."""

    stiffness: float
    max_distance: float


def schedule(stiffness: float = 0.3, max_distance: float = 1.5) -> tuple[Round, ...]:
    """The coarse-to-fine rounds ending at this stiffness and match distance: three rounds, 10,
    3.3 and 1 times as stiff, accepting matches 4, 1.5 and 1 times as far."""
    return (Round(10 * stiffness, 4 * max_distance), Round(3.3 * stiffness, 1.5 * max_distance),
            Round(stiffness, max_distance))


@dataclass(frozen=True)
class Result:
    vertices: np.ndarray   # [V, 3] float64, mm
    matched: float         # fraction of snap-mask vertices with a match in the last round
    rms: float             # RMS distance of the matched vertices to their matches, last round (mm)


class Conformer:
    """A generic mesh with landmarks, ready to be conformed to frame after frame.

    ``landmarks`` [L, 3] are the generic landmarks (NaN where the mesh has none) and
    ``landmark_vertices`` [L] the vertex each sits on (-1: the nearest vertex stands for it).
    ``snap`` [V] says which vertices may be drawn to the scan. ``spline`` is "surface" or "space"
    (see the module's notes).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, landmarks: np.ndarray,
                 landmark_vertices: np.ndarray, snap: np.ndarray, rounds: tuple[Round, ...] = schedule(), spline: str = "surface",
                 max_normal_angle: float = 60.0, landmark_weight: float = 10.0):
        self.vertices = np.asarray(vertices, np.float64)
        self.faces = np.asarray(faces, np.int64)
        self.landmarks = np.asarray(landmarks, np.float64)
        ids = np.asarray(landmark_vertices, np.int64).copy()
        known = np.isfinite(self.landmarks).all(1)
        for i in np.flatnonzero((ids < 0) & known):
            ids[i] = int(np.argmin(np.linalg.norm(self.vertices - self.landmarks[i], axis=1)))
        self.landmark_vertices = ids
        self.snap = np.asarray(snap, bool)
        if len(self.snap) != len(self.vertices):
            raise ConformError(f"the snap mask has {len(self.snap)} entries for {len(self.vertices)} vertices")
        if spline not in ("surface", "space"):
            raise ConformError(f"spline must be 'surface' or 'space', not {spline!r}")
        self.spline = SurfaceSpline(self.vertices, self.faces, ids) if spline == "surface" else None
        self.rounds = tuple(rounds)
        self.cos_limit = float(np.cos(np.deg2rad(max_normal_angle)))
        self.landmark_weight = float(landmark_weight)
        self.K = laplacian(len(self.vertices), self.faces)

    def used(self, frame_landmarks: np.ndarray) -> np.ndarray:
        """[L] bool: the landmarks known on both the generic mesh and the frame; ConformError when
        there are too few for the spline."""
        used = np.isfinite(frame_landmarks).all(1) & np.isfinite(self.landmarks).all(1)
        if used.sum() < MIN_LANDMARKS:
            raise ConformError(f"only {int(used.sum())} landmarks known on both the generic mesh and the frame: "
                               f"the spline needs at least {MIN_LANDMARKS}")
        return used

    def global_map(self, frame_landmarks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stage 1: the generic mesh mapped by the spline through the landmarks both have; returns
        the vertices and which landmarks were used [L] bool."""
        target = np.asarray(frame_landmarks, np.float64)
        used = self.used(target)
        if self.spline is not None:
            return self.spline.map(target, used), used
        return space_spline(self.landmarks[used], target[used], self.vertices), used

    def local(self, start: np.ndarray, surface: Surface, anchors: dict[int, np.ndarray]) -> Result:
        """Stage 2: the mapped vertices [V, 3] drawn onto the scan's surface, round by round."""
        n = len(start)
        if surface.empty:
            return Result(start.copy(), 0.0, float("nan"))
        border = border_triangles(surface)
        anchor_ids = np.fromiter(anchors, np.int64, len(anchors))
        anchor_xyz = np.array([anchors[i] for i in anchor_ids]).reshape(-1, 3)
        snap_ids = np.flatnonzero(self.snap)
        current = start.copy()
        matched, rms = 0.0, float("nan")
        for rnd in self.rounds:
            normals = vertex_normals(current, self.faces)
            closest, scan_normals, tri = surface.closest_triangles(current[snap_ids])
            dist = np.linalg.norm(closest - current[snap_ids], axis=1)
            ok = (np.isfinite(dist) & (dist <= rnd.max_distance) & ~border[tri]
                  & (np.einsum("ij,ij->i", normals[snap_ids], scan_normals) >= self.cos_limit))
            w = np.zeros(n)
            target = np.zeros((n, 3))
            w[snap_ids[ok]] = 1.0
            target[snap_ids[ok]] = closest[ok]
            w[anchor_ids] = self.landmark_weight
            target[anchor_ids] = anchor_xyz
            # minimise sum w |x - target|^2 + stiffness * membrane(x - start), i.e. (W + sK) u = W (target - start);
            # 1e-9 keeps a piece of mesh without any match where the spline put it
            u = factorise(sp.diags(w + 1e-9) + rnd.stiffness * self.K).solve(w[:, None] * (target - start))
            current = start + u
            matched = float(ok.mean()) if len(ok) else 0.0
            rms = float(np.sqrt(np.mean(dist[ok] ** 2))) if ok.any() else float("nan")
        return Result(current, matched, rms)

    def anchors(self, frame_landmarks: np.ndarray, used: np.ndarray) -> dict[int, np.ndarray]:
        """The used landmarks' targets [3] keyed by the generic vertex each holds."""
        target = np.asarray(frame_landmarks, np.float64)
        return {int(self.landmark_vertices[i]): target[i] for i in np.flatnonzero(used)}

    def conform(self, frame_landmarks: np.ndarray, surface: Surface) -> Result:
        """Both stages for one frame."""
        mapped, used = self.global_map(frame_landmarks)
        return self.local(mapped, surface, self.anchors(frame_landmarks, used))
