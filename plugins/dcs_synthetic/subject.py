"""Subjects the face fitters cannot represent exactly: identity shapes beyond the shipped basis,
seeded surface detail, and expressions bent out of the basis's span.

dcsflow's fitters (``landmarks.place``, ``landmarks.track``) fit the ICT head's first 30 identity
shapes and its 57 expressions. A subject made of those alone is their best case; these make the
synthetic subject lie outside that span by a known, seeded amount.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from dcsflow import SpecError
from dcsflow.face import ict
from dcsflow.face.surface import vertex_normals

#: the repository's data folder (data/ in the checkout): ICT-FaceKit's 100 identities and the james scan
REPO_DATA = Path(__file__).resolve().parents[2] / "data"
CM_TO_MM = 10.0  # ICT-FaceKit's files are in centimetres (data/ict-facekit/SOURCE.txt)
DETAIL_WAVELENGTHS_MM = (5.0, 30.0)
DETAIL_WAVES = 64


def repo_data(*parts: str) -> Path:
    """A file of the repository's data folder (for benchmarks); FileNotFoundError saying where it was looked for."""
    p = REPO_DATA.joinpath(*parts)
    if not p.exists():
        raise FileNotFoundError(f"the benchmark needs {p} (the data folder of a dcsflow checkout)")
    return p


def out_of_basis(seed: int = 9137) -> str:
    """synthetic.performance params (YAML flow mapping entries) of a subject outside the fitters'
    basis: an identity over all 100 of ICT-FaceKit's shapes (sigma 1.0), 0.5 mm RMS of relief and
    expressions bent by 15 %."""
    model = repo_data("ict-facekit", "ict_identities.npz")
    return (f"identity_model: {model}, identity_seed: {seed}, identity_sigma: 1.0, detail_mm: 0.5, "
            f"expression_warp: 0.15, subject_seed: {seed}")


@functools.lru_cache(maxsize=2)
def identity_shapes(path: str | None) -> np.ndarray:
    """The identity shape deltas [I, V, 3] (mm) on the shipped head's skin: the shipped 30, or
    every identity of an ICT-FaceKit model file: its neutral skin and its identities (cm), all of
    them (``identities``) or those after the shipped 30 (``extra_identities``, as
    ``data/ict-facekit/ict_identities.npz`` holds them: the first 30 are the package's)."""
    model = ict.load()
    if path is None:
        return model.identities
    try:
        with np.load(path) as d:
            neutral = d["neutral"]
            shapes = d["identities"] if "identities" in d else d["extra_identities"]
            extra = "identities" not in d
    except (OSError, ValueError, KeyError) as e:
        raise SpecError(f"param 'identity_model': {path} is not an ICT-FaceKit model file with 'neutral' and "
                        f"'identities' or 'extra_identities' ({e})") from None
    v = len(model.neutral)
    if shapes.ndim != 3 or shapes.shape[1] < v or shapes.shape[2] != 3 or len(neutral) < v:
        raise SpecError(f"param 'identity_model': {path} holds identities of shape {shapes.shape}, not "
                        f"[I, >= {v}, 3] over the head's skin")
    if np.abs(neutral[:v] * CM_TO_MM - model.neutral).max() > 0.01:
        raise SpecError(f"param 'identity_model': {path}'s neutral head is not the shipped ICT head (in cm)")
    loaded = (shapes[:, :v].astype(np.float32) * CM_TO_MM).astype(np.float32)
    return np.concatenate([model.identities, loaded]) if extra else loaded


@functools.lru_cache(maxsize=2)
def identity_mesh(path: str) -> np.ndarray:
    """A neutral face given as a mesh in the shipped head's topology (an OBJ, PLY or VRML of its
    11,248 vertices, or a .npy [V, 3]; mm), e.g. the head conformed to a real scan, moved rigidly
    onto the head (Kabsch over the face): [V, 3] float32."""
    from dcsflow.face import meshio
    from dcsflow.face.align import kabsch
    head = ict.load()
    try:
        vertices = (np.load(path, allow_pickle=False) if path.lower().endswith(".npy")
                    else meshio.read(path).vertices)
    except (OSError, ValueError, meshio.MeshReadError) as e:
        raise SpecError(f"param 'identity_mesh': {path}: cannot read it ({e})") from None
    vertices = np.asarray(vertices, np.float64)
    if vertices.shape != head.neutral.shape:
        raise SpecError(f"param 'identity_mesh': {path} has {len(vertices)} vertices ({vertices.shape}), not the head's "
                        f"{len(head.neutral)}: give a mesh in its topology (a conformer's output)")
    f = ict.FACE_VERTICES
    R, t = kabsch(vertices[:f], head.neutral[:f].astype(np.float64))
    return (vertices @ R.T + t).astype(np.float32)


def surface_detail(neutral: np.ndarray, faces: np.ndarray, rms_mm: float, seed: int) -> np.ndarray:
    """Seeded relief [V, 3] along the surface normals: a sum of plane waves through space with
    wavelengths spread evenly over DETAIL_WAVELENGTHS_MM, scaled to ``rms_mm`` over the face."""
    if rms_mm <= 0:
        return np.zeros_like(neutral)
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(DETAIL_WAVES, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    wavelength = rng.uniform(*DETAIL_WAVELENGTHS_MM, DETAIL_WAVES)
    phase = rng.uniform(0, 2 * np.pi, DETAIL_WAVES)
    x = neutral.astype(np.float64)
    height = np.sin(x @ (direction.T * (2 * np.pi / wavelength)) + phase).sum(1)
    height *= rms_mm / np.sqrt(np.mean(height[:ict.FACE_VERTICES] ** 2))
    return (height[:, None] * vertex_normals(x, faces)).astype(np.float32)


def warp_expressions(deltas: np.ndarray, amount: float, seed: int) -> np.ndarray:
    """The expression deltas [E, V, 3] each bent by a seeded smooth field: delta + amount * |delta|
    * u_e(x), u_e a unit-scale random vector field varying over 20-60 mm. ``amount`` 0 leaves them."""
    if amount <= 0:
        return deltas
    rng = np.random.default_rng(seed)
    x = ict.load().neutral.astype(np.float64)
    out = np.empty_like(deltas)
    for e, d in enumerate(deltas):
        k = rng.normal(size=(3, 4, 3)) * (2 * np.pi / rng.uniform(20.0, 60.0, (3, 4, 1)))
        phase = rng.uniform(0, 2 * np.pi, (3, 4))
        field = np.stack([np.sin(x @ k[c].T + phase[c]).sum(1) for c in range(3)], axis=1) / 2.0
        out[e] = d + amount * np.linalg.norm(d, axis=1, keepdims=True) * field
    return out.astype(np.float32)


def best_fit(subject: np.ndarray, basis: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """The subject's neutral [V, 3] as closely as neutral + span(basis [I, V, 3]) holds it (least
    squares over the face), [V, 3]: what a fit of the basis could at best find, vertex for vertex."""
    f = ict.FACE_VERTICES
    B = basis[:, :f].reshape(len(basis), -1).T.astype(np.float64)
    c, *_ = np.linalg.lstsq(B, (subject[:f] - neutral[:f]).ravel().astype(np.float64), rcond=None)
    return neutral.astype(np.float64) + np.tensordot(c, basis.astype(np.float64), 1)


def basis_residual(subject: np.ndarray, basis: np.ndarray, neutral: np.ndarray) -> float:
    """RMS distance (mm) over the face from a subject's neutral [V, 3] to its best fit in the
    basis: how far it lies outside it."""
    f = ict.FACE_VERTICES
    off = best_fit(subject, basis, neutral)[:f] - subject[:f]
    return float(np.sqrt(np.mean(np.sum(off ** 2, axis=1))))


WALL_SIDE_MM = 6000.0     # the background wall's side: past every camera's view at a few metres
WALL_SPACING_MM = 20.0    # its grid, each vertex a seeded grey: blobs of about this size


@functools.lru_cache(maxsize=2)
def background_wall(centre: tuple[float, float, float], seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A square wall WALL_SIDE_MM a side centred on ``centre`` (mm), across the z axis and facing +z
    (the rig): vertices [V, 3] float32, faces [F, 3] int32 wound towards +z, and a grey per vertex
    [V] float32 in [0.15, 0.85], seeded (a texture for stereo to match, of WALL_SPACING_MM blobs)."""
    n = int(WALL_SIDE_MM / WALL_SPACING_MM) + 1
    u = np.linspace(-WALL_SIDE_MM / 2, WALL_SIDE_MM / 2, n)
    x, y = np.meshgrid(u + centre[0], u + centre[1])
    vertices = np.stack([x.ravel(), y.ravel(), np.full(n * n, centre[2])], axis=1).astype(np.float32)
    corner = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None]).ravel()   # each cell's lower left
    faces = np.concatenate([np.stack([corner, corner + 1, corner + n + 1], 1),
                            np.stack([corner, corner + n + 1, corner + n], 1)]).astype(np.int32)
    grey = np.random.default_rng(seed).uniform(0.15, 0.85, n * n).astype(np.float32)
    return vertices, faces, grey
