"""Expression wrinkles of the synthetic subject: folds of the skin finer than the head's mesh,
driven by the expression weights, as real geometry the rig films and as the true displacement a
displacement map is graded against.

The problem: the ICT head's vertices lie 2 to 3 mm apart, so the performance's skin holds no
crease narrower than that, and ``texture.displacement`` has nothing finer than the mesh to
measure. Real faces fold where the muscles pull the skin (Ekman and Friesen, *Facial Action Coding
System*, 1978: horizontal forehead lines with the brow raisers AU1 and AU2, crow's feet beside the
eyes with the cheek raiser AU6, the nasolabial furrow deepened by the lip corner puller AU12); the
expression-driven wrinkles of Bickel et al., *Multi-scale capture of facial geometry and motion*
(SIGGRAPH 2007), are this detail at this scale.

The model: FOLDS, each a groove along a curve on the skin with a Gaussian cross-section (its
depth at the centre, its width the full width at half depth) that tapers to nothing at the curve's
ends (sin of the arc length's fraction), as deep as its drivers' strongest expression weight (0 to
1) times the fold's depth. The curves are laid out as polylines in the frontal view of the ICT
head's generic neutral (x to the subject's left, y up, mm; figures relative to its landmarks in
docs/sources.md, "Wrinkles") and lifted onto that surface by rays cast from the front, so each fold
is a curve on the skin, carried to any identity and expression by the vertices (the points of the
skin are the same in every frame: the field is a function of the point's place on the generic
neutral). The displacement is along the posed mesh's normal, interpolated from its vertices and
renormalised (as ``texture.displacement`` measures it), negative: a groove goes in.

The geometry: the head's triangles within reach of a fold (2 widths from its curve) are cut into
SUBDIVISIONS^2 triangles each (0.3 mm edges on the face), their points shared along the cut
edges, each point moved along the normal by the field; the other triangles are kept as they are.
Where a cut triangle meets a kept one the field is 0 to well below a micrometre, so the surface
has no crack. Cost: about 96,000 points and 190,000 triangles more
for the rig's ray casts (a tenth of a second a frame to move them).

The residual: the fine triangles are flat between points 0.3 mm apart (a fold of 1 mm width is
sampled by about 3 points across its half depth); the folds do not slide or bunch with the skin
as real ones do (their place on the skin is fixed); the depths are a design choice within the
figures docs/sources.md cites, not a measurement of one face.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from dcsflow import lazy_import
from dcsflow.face import ict
from dcsflow.face.surface import Surface, vertex_normals

sparse = lazy_import("scipy.sparse")
spatial = lazy_import("scipy.spatial")

SUBDIVISIONS = 8        # each triangle within reach of a fold is cut into 8 x 8
REACH_WIDTHS = 2.0      # a fold reaches this many widths (full width at half depth) from its curve: 2e-5 of its depth
STEP_MM = 0.25          # the lifted curves' points lie this far apart
FWHM_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))


@dataclass(frozen=True)
class Fold:
    """A groove: its curve in the frontal view [k, 2] (x, y mm on the generic neutral), its depth
    and width (mm) at full strength, and the expressions that drive it."""
    name: str
    curve: tuple[tuple[float, float], ...]
    depth_mm: float
    width_mm: float
    drivers: tuple[str, ...]


def _side(name: str, sign: int, curve, depth: float, width: float, drivers: tuple[str, ...]) -> Fold:
    """A fold of one side: the curve mirrored to x < 0 and the drivers to ``_R`` for the right."""
    side = "L" if sign > 0 else "R"
    return Fold(f"{name}_{side}", tuple((sign * x, y) for x, y in curve), depth, width,
                tuple(d.replace("_X", f"_{side}") for d in drivers))


def _folds() -> tuple[Fold, ...]:
    brows = ("browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R")
    out = [Fold(f"forehead_{k}", tuple((x, y + 0.03 * x * x / 10.0) for x in np.linspace(-38.0, 38.0, 9)), depth, 2.0,
                brows) for k, (y, depth) in enumerate(((70.0, 0.9), (79.0, 0.7), (88.0, 0.5)))]
    for sign in (1, -1):
        for k, slope in enumerate((-0.45, 0.0, 0.45)):       # crow's feet: three lines fanning out from the eye's corner
            start = (50.0, 34.0 + 3.0 * slope)
            out.append(_side(f"crows_feet_{k}", sign, (start, (start[0] + 11.0, start[1] + 11.0 * slope)), 0.5, 1.2,
                             ("eyeSquint_X", "cheekSquint_X", "mouthSmile_X")))
        out.append(_side("nasolabial", sign, ((17.0, -5.0), (24.0, -18.0), (30.0, -32.0), (34.0, -44.0)), 1.4, 3.5,
                         ("mouthSmile_X",)))
    return tuple(out)


FOLDS = _folds()
NAMES = tuple(f.name for f in FOLDS)


def depths(weights: np.ndarray, expression_names: tuple[str, ...]) -> np.ndarray:
    """Each fold's depth [n, folds] float32 (mm) from expression weights [n, E]: its depth at full
    strength times its strongest driver's weight (clipped to 0..1)."""
    cols = [np.clip(weights[:, [expression_names.index(d) for d in f.drivers]].max(1), 0.0, 1.0) * f.depth_mm
            for f in FOLDS]
    return np.stack(cols, axis=1).astype(np.float32)


@dataclass(frozen=True)
class Curve:
    """A fold's curve on the skin: points [k, 3] STEP_MM apart and each one's fraction of its length."""
    points: np.ndarray
    along: np.ndarray


@functools.lru_cache(maxsize=1)
def curves() -> tuple[Curve, ...]:
    """The folds' curves lifted onto the generic neutral by rays cast along -z from the front."""
    neutral, faces = ict.load().neutral, ict.load().faces
    surface = Surface(neutral, faces)
    out = []
    for f in FOLDS:
        xy = np.asarray(f.curve, np.float64)
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / STEP_MM)) + 1))
        flat = np.stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])], axis=1)
        origins = np.column_stack([flat, np.full(len(flat), 500.0)])
        hit = surface.hit(origins, np.tile([0.0, 0.0, -1.0], (len(flat), 1)))
        if not np.isfinite(hit).all():
            raise ValueError(f"fold {f.name} leaves the head's front")
        points = origins - hit[:, None] * np.array([0.0, 0.0, 1.0])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        out.append(Curve(points, arc / arc[-1]))
    return tuple(out)


def profiles(rest: np.ndarray) -> object:
    """Each fold's displacement at full depth (1 mm) at points of the skin given by their place on
    the generic neutral ``rest`` [n, 3]: CSR [n, folds] (mm per mm of depth, negative inwards), so
    that the field of any depths [folds] is one product."""
    rows, cols, vals = [], [], []
    for k, (fold, curve) in enumerate(zip(FOLDS, curves())):
        reach = REACH_WIDTHS * fold.width_mm
        near = np.flatnonzero(((rest >= curve.points.min(0) - reach) & (rest <= curve.points.max(0) + reach)).all(1))
        if not len(near):
            continue
        distance, along = _to_curve(rest[near], curve)
        sigma = fold.width_mm / FWHM_SIGMA
        rows.append(near)
        cols.append(np.full(len(near), k))
        vals.append(-np.sin(np.pi * along) * np.exp(-0.5 * (distance / sigma) ** 2))
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(len(rest), len(FOLDS)))


def _to_curve(points: np.ndarray, curve: Curve) -> tuple[np.ndarray, np.ndarray]:
    """Each point's distance [n] to a curve's polyline and the fraction of the curve's length [n]
    at its closest point, from the two segments beside its nearest curve point."""
    p = curve.points
    _, i = spatial.cKDTree(p).query(points)
    best_d = np.full(len(points), np.inf)
    best_t = np.zeros(len(points))
    for a in (np.maximum(i - 1, 0), np.minimum(i, len(p) - 2)):
        ab = p[a + 1] - p[a]
        w = np.clip(np.einsum("ij,ij->i", points - p[a], ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        d = np.linalg.norm(points - (p[a] + w[:, None] * ab), axis=1)
        t = curve.along[a] + w * (curve.along[a + 1] - curve.along[a])
        better = d < best_d
        best_d[better], best_t[better] = d[better], t[better]
    return best_d, best_t


@dataclass(frozen=True)
class Wrinkled:
    """The head with its triangles within reach of a fold cut finer: per-vertex values to the fine
    points (``spread``, CSR [V', V]: the head's vertices first, as they are), the fine triangles
    (the kept ones first, in the head's order, then the cut ones), and each fine triangle's corners
    in the head's UV atlas ``uv`` [3 F', 2] (its ``faces_uv`` are 0, 1, 2, 3, ...)."""
    spread: object
    faces: np.ndarray
    uv: np.ndarray
    profiles: object     # CSR [V', folds]: each fold's displacement at full depth at the fine points

    @property
    def topology(self) -> dict:
        return {"faces": self.faces, "uv": self.uv, "faces_uv": np.arange(len(self.uv)).reshape(-1, 3)}

    def surface(self, verts: np.ndarray, normals: np.ndarray, fold_depths: np.ndarray) -> np.ndarray:
        """The fine points [V', 3] float32 of a posed head (verts, its vertex normals [V, 3]),
        each moved along its interpolated normal by the folds' field."""
        points = self.spread @ verts.astype(np.float64)
        n = self.spread @ normals.astype(np.float64)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        moved = self.profiles @ np.asarray(fold_depths, np.float64)
        return (points + moved[:, None] * n).astype(np.float32)


def _within_reach(neutral: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """[F] bool: the triangles with a corner within reach of a fold's curve (plus the triangle's
    longest edge)."""
    corners = neutral[faces]
    longest = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(1)
    out = np.zeros(len(faces), bool)
    centre = corners.mean(1)
    for fold, curve in zip(FOLDS, curves()):
        reach = REACH_WIDTHS * fold.width_mm + longest + STEP_MM
        box = ((centre >= curve.points.min(0) - reach[:, None]) & (centre <= curve.points.max(0) + reach[:, None])).all(1)
        near = np.flatnonzero(box)
        d, _ = spatial.cKDTree(curve.points).query(corners[near].reshape(-1, 3))
        out[near] |= d.reshape(-1, 3).min(1) <= reach[near]
    return out


def _grid(m: int) -> tuple[np.ndarray, np.ndarray]:
    """A triangle cut m x m: the barycentric steps (i, j, k), i + j + k = m, of its points [P, 3]
    and its small triangles [m^2, 3] as indices into them."""
    ijk = np.array([(i, j, m - i - j) for i in range(m + 1) for j in range(m + 1 - i)])
    index = {tuple(b): n for n, b in enumerate(ijk)}
    tris = []
    for i in range(m):
        for j in range(m - i):
            k = m - i - j
            tris.append((index[(i, j, k)], index[(i + 1, j, k - 1)], index[(i, j + 1, k - 1)]))
            if k >= 2:
                tris.append((index[(i + 1, j, k - 1)], index[(i + 1, j + 1, k - 2)], index[(i, j + 1, k - 1)]))
    return ijk, np.array(tris)


@functools.lru_cache(maxsize=2)
def wrinkled(faces_key: bytes, n_vertices: int) -> Wrinkled:
    """The fine head of the ICT topology (its faces as bytes, its vertex count)."""
    model = ict.load()
    faces = np.frombuffer(faces_key, np.int64).reshape(-1, 3)
    if n_vertices != len(model.neutral) or not np.array_equal(faces, model.faces):
        raise ValueError(f"the wrinkles are laid out on the ICT head's {len(model.neutral)} vertices; the mesh has "
                         f"{n_vertices}")
    cut = np.flatnonzero(_within_reach(model.neutral, faces))
    ijk, tris = _grid(SUBDIVISIONS)
    m = SUBDIVISIONS
    corners = faces[cut]                                                  # [C, 3]
    # a point's key: the vertex for a corner, one per (low vertex, high vertex, steps from low) on an
    # edge and one per (triangle, point) inside, so that the triangles cut along one edge share its points
    C, P = len(cut), len(ijk)
    V = n_vertices
    weights = np.broadcast_to(ijk / m, (C, P, 3))
    ids = np.broadcast_to(corners[:, None, :], (C, P, 3))
    zero = ijk == 0
    key = np.zeros((C, P), np.int64)
    for p in range(P):
        nonzero = np.flatnonzero(~zero[p])
        if len(nonzero) == 1:
            key[:, p] = corners[:, nonzero[0]]
        elif len(nonzero) == 2:
            a, b = nonzero
            va, vb = corners[:, a], corners[:, b]
            low, high = np.minimum(va, vb), np.maximum(va, vb)
            key[:, p] = V + (low * V + high) * (m + 1) + np.where(va < vb, ijk[p, a], ijk[p, b])
        else:
            key[:, p] = V + V * V * (m + 1) + np.arange(C) * P + p
    unique, first, point_of = np.unique(key.ravel(), return_index=True, return_inverse=True)
    point_of = point_of.reshape(C, P)
    # the head's own vertices keep their numbers; the new points follow
    is_vertex = unique < V
    number = np.empty(len(unique), np.int64)
    number[is_vertex] = unique[is_vertex]
    number[~is_vertex] = n_vertices + np.arange((~is_vertex).sum())
    new = np.flatnonzero(~is_vertex)
    rows = np.repeat(number[new], 3)
    cols = ids.reshape(-1, 3)[first[new]].ravel()
    vals = weights.reshape(-1, 3)[first[new]].ravel()
    total = n_vertices + len(new)
    spread = sparse.csr_matrix((np.concatenate([np.ones(n_vertices), vals]),
                                (np.concatenate([np.arange(n_vertices), rows]), np.concatenate([np.arange(n_vertices), cols]))),
                               shape=(total, n_vertices))
    spread.eliminate_zeros()
    fine = number[point_of][:, tris].reshape(-1, 3)                      # [C m^2, 3]
    kept = np.setdiff1d(np.arange(len(faces)), cut)
    corner_uv = model.uv[model.faces_uv]                                  # [F, 3, 2]
    fine_uv = np.einsum("pk,ckd->cpd", (ijk / m)[tris].reshape(-1, 3), corner_uv[cut]).reshape(-1, 2)
    return Wrinkled(spread, np.concatenate([faces[kept], fine]).astype(np.int64),
                    np.concatenate([corner_uv[kept].reshape(-1, 2), fine_uv]).astype(np.float32),
                    profiles(spread @ model.neutral.astype(np.float64)))


def of_topology(topology: dict, n_vertices: int) -> Wrinkled:
    """The fine head of a topology (the ICT head's, as synthetic.performance gives it)."""
    return wrinkled(np.ascontiguousarray(topology["faces"], np.int64).tobytes(), n_vertices)


def film(topology: dict, meshes: np.ndarray, fold_depths: np.ndarray, rgb: np.ndarray
         ) -> tuple[np.ndarray, dict, np.ndarray]:
    """What the rig films of a wrinkled head: the fine points of each frame [n, V', 3] float32
    (meshes [n, V, 3], the folds' depths [n, folds]), the fine topology (faces, and UVs per
    corner) and the colours [V, 3] spread to the fine points."""
    fine = of_topology(topology, meshes.shape[1])
    faces = np.asarray(topology["faces"])
    points = np.stack([fine.surface(v, vertex_normals(v, faces), d) for v, d in zip(meshes, fold_depths)])
    return points, fine.topology, np.asarray(fine.spread @ rgb, np.float32)
