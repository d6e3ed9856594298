"""Per-vertex maps read from files: which vertices (flags) or how much (values), for params."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class VertexMapError(ValueError):
    """A per-vertex file that does not fit the mesh; the message names the param and the file."""


def _load(path: str | Path, param: str, dtype) -> np.ndarray:
    p = Path(path)
    try:
        return np.load(p) if p.suffix == ".npy" else np.loadtxt(p, dtype=dtype, ndmin=1)
    except (OSError, ValueError) as e:
        raise VertexMapError(f"param '{param}': {p}: cannot read: {e}") from None


def flags(path: str | Path, n_vertices: int, param: str) -> np.ndarray:
    """[V] bool from a .npy of V flags or of vertex ids, or a text file of vertex ids."""
    raw = _load(path, param, np.int64)
    if raw.dtype == bool:
        if raw.shape != (n_vertices,):
            raise VertexMapError(f"param '{param}': {path}: {raw.size} flags for a mesh of {n_vertices} vertices")
        return raw
    if not np.issubdtype(raw.dtype, np.integer):
        raise VertexMapError(f"param '{param}': {path}: expected vertex ids (integers) or flags, got {raw.dtype}")
    ids = raw.ravel()
    if len(ids) and (ids.min() < 0 or ids.max() >= n_vertices):
        raise VertexMapError(f"param '{param}': {path}: vertex ids outside 0..{n_vertices - 1}")
    out = np.zeros(n_vertices, bool)
    out[ids] = True
    return out


def values(path: str | Path, n_vertices: int | None, param: str, low: float, high: float) -> np.ndarray:
    """[V] float64 from a .npy or a text file of one number per vertex, each in [low, high]
    (any count when n_vertices is None)."""
    raw = _load(path, param, np.float64).astype(np.float64).ravel()
    if n_vertices is not None and raw.shape != (n_vertices,):
        raise VertexMapError(f"param '{param}': {path}: {raw.size} values for a mesh of {n_vertices} vertices")
    if not np.isfinite(raw).all() or raw.min() < low or raw.max() > high:
        raise VertexMapError(f"param '{param}': {path}: values must lie in [{low}, {high}]")
    return raw
