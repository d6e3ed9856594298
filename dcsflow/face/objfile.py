"""Wavefront OBJ read as written: vertices in file order (no merging or reordering, which blend-shape
targets depend on) and faces fanned into triangles. Only ``v`` and ``f`` lines are read."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class ObjError(ValueError):
    pass


def _index(token: str, n_vertices: int, where: str) -> int:
    """A face corner's vertex (``7``, ``7/3``, ``7/3/2``, ``-1``) as a 0-based index."""
    try:
        i = int(token.split("/")[0])
    except ValueError:
        raise ObjError(f"{where}: face corner {token!r} is not a vertex number") from None
    i = i - 1 if i > 0 else n_vertices + i
    if not 0 <= i < n_vertices:
        raise ObjError(f"{where}: face corner {token!r} names a vertex that is not defined before it")
    return i


def read(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices [V, 3] float64, triangles [T, 3] int32) of an OBJ; ObjError names the file and line."""
    path = Path(path)
    vertices, faces = [], []
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise ObjError(f"{path}: cannot be read ({e.strerror})") from None
    for number, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        where = f"{path}, line {number}"
        if parts[0] == "v":
            try:
                xyz = [float(p) for p in parts[1:4]]
            except ValueError:
                raise ObjError(f"{where}: vertex {' '.join(parts[1:4])!r} is not three numbers") from None
            if len(xyz) != 3 or not np.isfinite(xyz).all():
                raise ObjError(f"{where}: a vertex needs three finite coordinates")
            vertices.append(xyz)
        elif parts[0] == "f":
            corners = [_index(t, len(vertices), where) for t in parts[1:]]
            if len(corners) < 3:
                raise ObjError(f"{where}: a face needs at least three corners")
            faces += [(corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1)]
    if not vertices:
        raise ObjError(f"{path}: no vertices ('v' lines)")
    return np.array(vertices, np.float64), np.array(faces, np.int32).reshape(-1, 3)


def write(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """An OBJ of vertices [V, 3] and triangles [T, 3] (0-based)."""
    with open(path, "w") as f:
        np.savetxt(f, vertices, fmt="v %.6f %.6f %.6f")
        np.savetxt(f, np.asarray(faces) + 1, fmt="f %d %d %d")
