"""Reading per-frame models: VRML 2.0 (the 3D-DCS's format), OBJ and PLY, as triangle meshes.

OBJ and PLY go through pymeshlab, run in a child process (dcsflow.meshlab_loader) as some damaged
files crash it. VRML goes first through dcsflow's own reader of the subset the
3D-DCS wrote, which keeps vertex order and colours exactly: ``Shape``s holding an
``IndexedFaceSet`` with ``Coordinate { point [...] }``, ``coordIndex [...]`` (polygons fanned
into triangles) and an optional per-vertex ``Color { color [...] }``. A VRML file outside that
subset (``DEF``/``USE``, ``Transform``, ...) goes to pymeshlab. Texture coordinates are not read.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dcsflow import RefusedPath, check_regular_file, read_regular_file

from . import meshlab_loader, plyheader

SUFFIXES = (".wrl", ".vrml", ".obj", ".ply")
#: the largest model file read: a scan of tens of millions of vertices
MAX_MESH_BYTES = 2 << 30


class MeshReadError(ValueError):
    pass


@dataclass
class Mesh:
    vertices: np.ndarray  # [N, 3] float32
    faces: np.ndarray     # [M, 3] int32
    rgb: np.ndarray       # [N, 3] uint8
    corner_uv: np.ndarray | None = None  # [M * 3, 2] float32 texture coordinates per face corner, if any

    def record(self) -> dict:
        return {"vertices": self.vertices, "faces": self.faces, "rgb": self.rgb}

    def uv_per_corner(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct texture coordinates [U, 2] and the uv id of each face corner [M, 3]
        (both empty when the file had none)."""
        if self.corner_uv is None:
            return np.zeros((0, 2), np.float32), np.zeros((0, 3), np.int32)
        uv, inverse = np.unique(self.corner_uv, axis=0, return_inverse=True)
        return uv.astype(np.float32), inverse.reshape(-1, 3).astype(np.int32)


def read(path: Path, scale: float = 1.0) -> Mesh:
    """A triangle mesh in mm (``scale`` converts the file's units). MeshReadError names the file,
    also where it is not a regular file (a FIFO, a device) or holds more than MAX_MESH_BYTES."""
    path = Path(path)
    try:
        check_regular_file(path, MAX_MESH_BYTES, "a model file")
    except RefusedPath as e:
        raise MeshReadError(str(e)) from None
    except OSError as e:
        raise MeshReadError(f"{path}: cannot read: {e.strerror or e}") from None
    if path.suffix.lower() in (".wrl", ".vrml"):
        try:
            mesh = _read_vrml(path)
        except MeshReadError as own:
            try:
                mesh = _read_meshlab(path)
            except MeshReadError:
                raise own from None
            if len(mesh.vertices) == 0:
                raise own
    else:
        _check_counts(path)
        mesh = _read_meshlab(path)
    if len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise MeshReadError(f"{path}: no geometry (no vertices or no faces)")
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise MeshReadError(f"{path}: faces name vertices that do not exist")
    mesh.vertices = (mesh.vertices * scale).astype(np.float32)
    return mesh


def _check_counts(path: Path) -> None:
    """MeshReadError where a PLY file's body does not hold the records its header claims."""
    if path.suffix.lower() != ".ply":
        return
    try:
        problem = plyheader.count_problem(read_regular_file(path, MAX_MESH_BYTES, "a model file"), path)
    except (plyheader.PlyHeaderError, RefusedPath) as e:  # RefusedPath: the file swapped since read() looked
        raise MeshReadError(str(e)) from None
    except OSError as e:
        raise MeshReadError(f"{path}: cannot read: {e.strerror or e}") from None
    if problem:
        raise MeshReadError(problem)


def _read_meshlab(path: Path) -> Mesh:
    try:
        got = meshlab_loader.load(str(path))
    except meshlab_loader.LoaderCrashed as e:
        raise MeshReadError(f"{path}: cannot read: {e}; the file is damaged or in a form it does not know") from None
    if "error" in got:
        raise MeshReadError(f"{path}: cannot read: {got['error']}")
    v = got["vertices"]
    rgb = got["rgb"] if "rgb" in got else np.full((len(v), 3), 200, np.uint8)
    return Mesh(v, got["faces"], rgb, got.get("corner_uv"))


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _block(text: str, start: int) -> str:
    """The text inside the brackets [ ... ] that open after ``start``."""
    i = text.index("[", start)
    j = text.index("]", i)
    return text[i + 1:j]


def _read_vrml(path: Path) -> Mesh:
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise MeshReadError(f"{path}: cannot read: {e}")
    if not text.startswith("#VRML V2.0"):
        raise MeshReadError(f"{path}: not a VRML 2.0 file (no '#VRML V2.0' header)")
    text = re.sub(r"#[^\n]*", "", text)
    verts, faces, colours = [], [], []
    offset = 0
    for m in re.finditer(r"IndexedFaceSet\s*\{", text):
        body_start = m.end()
        nxt = text.find("IndexedFaceSet", body_start)
        body = text[body_start:nxt if nxt >= 0 else len(text)]
        pm = re.search(r"Coordinate\s*\{\s*point", body)
        cm = re.search(r"coordIndex", body)
        if not pm or not cm:
            continue
        colm = re.search(r"Color\s*\{\s*color", body)
        try:
            pts = np.array(re.findall(_NUMBER, _block(body, pm.end())), float).reshape(-1, 3)
            idx = np.array(re.findall(r"-?\d+", _block(body, cm.end())), int)
            c = np.array(re.findall(_NUMBER, _block(body, colm.end())), float).reshape(-1, 3) if colm else None
        except ValueError as e:
            raise MeshReadError(f"{path}: malformed IndexedFaceSet: {e}")
        if not np.isfinite(pts).all():
            raise MeshReadError(f"{path}: an IndexedFaceSet has coordinates that are not finite numbers")
        if len(idx) and idx.max() >= len(pts):
            raise MeshReadError(f"{path}: coordIndex {idx.max()} refers past the {len(pts)} points of its IndexedFaceSet")
        tris = []
        poly: list[int] = []
        for k in list(idx) + [-1]:
            if k < 0:
                tris.extend([poly[0], poly[i], poly[i + 1]] for i in range(1, len(poly) - 1))
                poly = []
            else:
                poly.append(k)
        col = np.full((len(pts), 3), 200, np.uint8)
        if c is not None and len(c) == len(pts):
            col = np.clip(np.nan_to_num(c) * 255 + 0.5, 0, 255).astype(np.uint8)
        verts.append(pts)
        faces.append(np.array(tris, int).reshape(-1, 3) + offset)
        colours.append(col)
        offset += len(pts)
    if not verts:
        raise MeshReadError(f"{path}: no geometry (no IndexedFaceSet with Coordinate and coordIndex)")
    return Mesh(np.concatenate(verts).astype(np.float32), np.concatenate(faces).astype(np.int32),
                np.concatenate(colours))


def write_vrml(path: Path, vertices: np.ndarray, faces: np.ndarray, rgb: np.ndarray | None = None,
               comment: str = "") -> None:
    """A VRML 2.0 file of one triangle mesh (mm), as the 3D-DCS wrote its per-frame models.

    Coordinates are written with 9 significant digits, so float32 values read back exactly."""
    with open(path, "w", encoding="utf-8") as f:
        f.write("#VRML V2.0 utf8\n")
        if comment:
            f.write(f"# {comment}\n")
        f.write("Shape {\n  appearance Appearance { material Material { } }\n  geometry IndexedFaceSet {\n")
        f.write("    solid FALSE\n    coord Coordinate { point [\n")
        _rows(f, np.asarray(vertices, np.float32), "%.9g %.9g %.9g,\n")
        f.write("    ] }\n")
        if rgb is not None and len(rgb):
            f.write("    colorPerVertex TRUE\n    color Color { color [\n")
            _rows(f, np.asarray(rgb, np.float64) / 255.0, "%.6f %.6f %.6f,\n")
            f.write("    ] }\n")
        f.write("    coordIndex [\n")
        _rows(f, np.asarray(faces, np.int64), "%d, %d, %d, -1,\n")
        f.write("    ]\n  }\n}\n")


def write_vrml_textured(path: Path, vertices: np.ndarray, parts: list[tuple[np.ndarray, np.ndarray, str]],
                        uv: np.ndarray, comment: str = "") -> None:
    """A VRML 2.0 file of one triangle mesh (mm) with image textures: a Shape per part, each
    (faces [M, 3], their UV ids per corner [M, 3], the image's URL relative to the file), sharing
    one Coordinate (DEF/USE) and the UVs [U, 2] as TextureCoordinate; images repeat, so a part
    whose UVs lie in 1..2 reads its own image as 0..1 (a UDIM tile)."""
    with open(path, "w", encoding="utf-8") as f:
        f.write("#VRML V2.0 utf8\n")
        if comment:
            f.write(f"# {comment}\n")
        for k, (faces, faces_uv, url) in enumerate(parts):
            f.write(f'Shape {{\n  appearance Appearance {{ material Material {{ }} texture ImageTexture {{ url "{url}" }} }}\n')
            f.write("  geometry IndexedFaceSet {\n    solid FALSE\n")
            if k == 0:
                f.write("    coord DEF points Coordinate { point [\n")
                _rows(f, np.asarray(vertices, np.float32), "%.9g %.9g %.9g,\n")
                f.write("    ] }\n    texCoord DEF uv TextureCoordinate { point [\n")
                _rows(f, np.asarray(uv, np.float32), "%.9g %.9g,\n")
                f.write("    ] }\n")
            else:
                f.write("    coord USE points\n    texCoord USE uv\n")
            f.write("    coordIndex [\n")
            _rows(f, np.asarray(faces, np.int64), "%d, %d, %d, -1,\n")
            f.write("    ]\n    texCoordIndex [\n")
            _rows(f, np.asarray(faces_uv, np.int64), "%d, %d, %d, -1,\n")
            f.write("    ]\n  }\n}\n")


def _rows(f, values: np.ndarray, row_format: str, batch: int = 20000) -> None:
    """Write rows with one format (a single % over many rows is several times faster than savetxt)."""
    for i in range(0, len(values), batch):
        part = values[i:i + batch]
        f.write((row_format * len(part)) % tuple(part.ravel().tolist()))
