"""The ICT generic head (skin only), shipped with dcsflow: see data/ICT-FaceKit-SOURCE.txt.

Millimetres, +y up, +z forward. 11,248 vertices, 22,288 triangles, 57 expression blendshapes,
30 identity shapes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA = Path(__file__).parent / "data" / "ict_skin.npz"
FACE_VERTICES = 9409  # vertices 0..9408 are the face with the ears; the rest is head and neck


@dataclass(frozen=True)
class HeadModel:
    neutral: np.ndarray          # [V, 3] float32, mm
    faces: np.ndarray            # [T, 3] int32
    expression_names: tuple[str, ...]
    expressions: np.ndarray      # [E, V, 3] float32 deltas, mm
    identities: np.ndarray       # [I, V, 3] float32 deltas, mm
    landmarks68: np.ndarray      # [68] vertex ids (iBUG 68-point order)
    uv: np.ndarray               # [U, 2] float32 texture coordinates (the face in u 0..1, the head in 1..2)
    faces_uv: np.ndarray         # [T, 3] int32 uv ids per face corner

    def expression(self, name: str) -> int:
        try:
            return self.expression_names.index(name)
        except ValueError:
            raise KeyError(f"the head model has no expression '{name}'") from None

    def shape(self, identity: np.ndarray) -> np.ndarray:
        """The neutral face of an identity: neutral + sum_i w_i identity_i, [V, 3] float32."""
        w = np.asarray(identity, dtype=np.float32)
        return self.neutral + np.tensordot(w, self.identities[:len(w)], axes=1)

    def pose(self, base: np.ndarray, weights: np.ndarray, expressions: np.ndarray | None = None) -> np.ndarray:
        """Expressions applied to a neutral face: base + sum_e w_e expression_e, for each row of
        weights [F, E]; returns [F, V, 3] float32. ``expressions`` replaces the model's deltas."""
        w = np.asarray(weights, dtype=np.float32)
        deltas = self.expressions if expressions is None else expressions
        flat = deltas.reshape(len(self.expression_names), -1)
        # row by row: BLAS may sum a matrix product's rows in an order that depends on how many
        # rows there are, and a frame must not depend on which others share its work item
        return base[None] + np.stack([row @ flat for row in w]).reshape(len(w), *base.shape)


@functools.lru_cache(maxsize=1)
def outline() -> tuple[int, tuple[str, ...]]:
    """(vertex count, expression names) of the head, read without the shapes (what a node's specs
    need, at a tenth of the cost of load())."""
    with np.load(DATA) as d:
        return len(d["neutral"]), tuple(str(n) for n in d["expression_names"])


@functools.lru_cache(maxsize=1)
def identity_count() -> int:
    """How many identity shapes the head has, read without the shapes (for a node's specs)."""
    with np.load(DATA) as d:
        return len(d["identity_names"])


@functools.lru_cache(maxsize=1)
def mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(neutral [V, 3], faces, uv, faces_uv) of the head, read without the shapes: the mesh alone,
    at a fraction of the cost of load()."""
    with np.load(DATA) as d:
        return (d["neutral"].astype(np.float32), d["faces"].astype(np.int32), d["uv"].astype(np.float32),
                d["faces_uv"].astype(np.int32))


@functools.lru_cache(maxsize=1)
def load() -> HeadModel:
    neutral, faces, uv, faces_uv = mesh()
    with np.load(DATA) as d:
        return HeadModel(
            neutral=neutral,
            faces=faces,
            expression_names=tuple(str(n) for n in d["expression_names"]),
            expressions=d["expressions"].astype(np.float32),
            identities=d["identities"].astype(np.float32),
            landmarks68=d["landmarks68"].astype(np.int64),
            uv=uv,
            faces_uv=faces_uv,
        )


@functools.lru_cache(maxsize=4)
def snap_mask(rim_rings: int = 2, head: bool = False) -> np.ndarray:
    """[V] bool: the vertices a conformer may draw onto a scan: the face with the ears, less
    ``rim_rings`` rings of vertices around the eye and mouth openings (the scan bridges them or
    sees into them); with ``head``, the head and neck behind too (a full-head scan has them; a
    rig's pods in front do not see them)."""
    from .conform import border_loops, rings
    model = load()
    openings = [loop for loop in border_loops(model.faces) if loop.max() < FACE_VERTICES]
    mask = np.ones(len(model.neutral), bool) if head else np.arange(len(model.neutral)) < FACE_VERTICES
    return mask & ~rings(model.faces, len(model.neutral), np.concatenate(openings), rim_rings)
