"""Blend-shape sets: a neutral mesh and named target deltas on its topology, in mm.

Three sources (``load``'s ``spec``):

- ``ict``: the ICT head's 57 expressions (as dcsflow.face.anchored holds them to the skull), on
  the generic neutral or on an identity of it, with its identity shapes; the solve's region is the
  face with the ears;
- a folder of OBJ files: ``neutral.obj`` and one file per shape, the shape named after the file
  (``jawOpen.obj``), every file with the neutral's vertex count in the same order; lengths in the
  ``units`` given (OBJ carries none);
- an ``.fbx`` file: the first mesh that has blend shapes, its channels' full-weight targets as the
  shapes, read with ufbx (in a child process) converted to millimetres and Y up.

The region a solver fits over is, for files, every vertex some shape moves.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import arkit, ict, objfile

UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
MOVES_MM = 0.01  # a shape moves a vertex when it moves it further than this


class ShapeSetError(ValueError):
    pass


@dataclass(frozen=True)
class ShapeSet:
    names: tuple[str, ...]
    neutral: np.ndarray      # [V, 3] float64 mm
    deltas: np.ndarray       # [S, V, 3] float32 mm
    faces: np.ndarray        # [T, 3] int32
    region: np.ndarray       # [V] bool: the vertices a solve fits
    source: str
    uv: np.ndarray | None = None        # [U, 2] and faces_uv [T, 3], where the set has them
    faces_uv: np.ndarray | None = None
    identities: np.ndarray | None = None  # [I, V, 3] identity deltas of the neutral, where the set has them

    def topology(self) -> dict:
        topo = {"faces": self.faces}
        if self.uv is not None:
            topo.update(uv=self.uv, faces_uv=self.faces_uv)
        return topo


def _checked(names: list[str], neutral, deltas, faces, region, source, **extra) -> ShapeSet:
    twice = arkit.duplicates(tuple(names))
    if twice:
        raise ShapeSetError(f"{source}: shape names {twice} repeat others of the set (names match ignoring case, "
                            f"separators and _L/Left): each shape needs a name of its own")
    if not names:
        raise ShapeSetError(f"{source}: no shapes")
    return ShapeSet(tuple(names), np.asarray(neutral, np.float64), np.asarray(deltas, np.float32),
                    np.asarray(faces, np.int32), region, source, **extra)


def ict_set(identity: np.ndarray | None = None) -> ShapeSet:
    from . import anchored  # the landmark files it reads: only when the set is made
    model = ict.load()
    neutral = model.neutral if identity is None else model.shape(identity)
    region = np.arange(len(model.neutral)) < ict.FACE_VERTICES
    return _checked(list(model.expression_names), neutral, anchored.expressions(), model.faces, region, "ict",
                    uv=model.uv, faces_uv=model.faces_uv, identities=model.identities)


def _moved(deltas: np.ndarray) -> np.ndarray:
    return (np.linalg.norm(deltas, axis=2) > MOVES_MM).any(0)


def obj_folder(folder: Path, units: str = "mm") -> ShapeSet:
    folder = Path(folder)
    scale = UNITS_MM[units]
    neutral_file = folder / "neutral.obj"
    if not neutral_file.is_file():
        raise ShapeSetError(f"{folder}: no neutral.obj (a shape folder holds neutral.obj and one OBJ per shape)")
    try:
        neutral, faces = objfile.read(neutral_file)
        names, deltas, files = [], [], {}
        for path in sorted(p for p in folder.iterdir() if p.suffix.lower() == ".obj" and p.name != "neutral.obj"):
            if arkit.key(path.stem) in files:
                raise ShapeSetError(f"{path} and {files[arkit.key(path.stem)].name} name the same shape (names match "
                                    f"ignoring case, separators and _L/Left): keep one")
            files[arkit.key(path.stem)] = path
            target, _ = objfile.read(path)
            if target.shape != neutral.shape:
                raise ShapeSetError(f"{path}: {len(target)} vertices, but neutral.obj has {len(neutral)}: a target "
                                    f"must have the neutral's vertices in the same order")
            names.append(path.stem)
            deltas.append((target - neutral) * scale)
    except objfile.ObjError as e:
        raise ShapeSetError(str(e)) from None
    deltas = np.array(deltas).reshape(-1, len(neutral), 3)
    return _checked(names, neutral * scale, deltas, faces, _moved(deltas), str(folder))


def _fbx_triangles(mesh) -> np.ndarray:
    corners = np.array([mesh.vertex_indices[i] for i in range(mesh.num_indices)])
    faces = mesh.faces
    tris = []
    for k in range(mesh.num_faces):
        a, n = faces[k].index_begin, faces[k].num_indices
        tris += [(corners[a], corners[a + j], corners[a + j + 1]) for j in range(1, n - 1)]
    return np.array(tris, np.int32).reshape(-1, 3)


def _fbx_target(channel, n_vertices: int) -> np.ndarray:
    """A channel's full-weight target as deltas [V, 3]."""
    delta = np.zeros((n_vertices, 3))
    shape = channel.target_shape
    if shape is not None and shape.num_offsets:
        where, off = shape.offset_vertices, shape.position_offsets
        idx = np.array([where[i] for i in range(shape.num_offsets)])
        delta[idx] = [[off[i].x, off[i].y, off[i].z] for i in range(shape.num_offsets)]
    return delta


def _fbx_channels(mesh) -> tuple[list[str], np.ndarray]:
    """Every channel's name and target. The bindings free an object whose parent wrapper is
    gone, so each level (deformers, deformer, channels, channel) is held while used."""
    names, deltas = [], []
    deformers = mesh.blend_deformers
    for d in range(len(deformers)):
        deformer = deformers[d]
        channels = deformer.channels
        for c in range(len(channels)):
            channel = channels[c]
            names.append(channel.name)
            deltas.append(_fbx_target(channel, mesh.num_vertices))
    return names, np.array(deltas).reshape(-1, mesh.num_vertices, 3)


def _fbx_shapes(path: str) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """(names, neutral [V, 3] mm, deltas [S, V, 3] mm, triangles) of the first mesh with blend shapes.
    The helpers return plain arrays; the scene and its meshes are never freed (``isolated.keep``)."""
    import ufbx
    from .isolated import keep
    scene = ufbx.load_file(path, target_axes=ufbx.axes_right_handed_y_up, target_unit_meters=0.001,
                           space_conversion=ufbx.SpaceConversion.MODIFY_GEOMETRY)
    with_shapes = [m for m in scene.meshes if len(m.blend_deformers)]
    if not with_shapes:
        return [], np.zeros((0, 3)), np.zeros((0, 0, 3)), np.zeros((0, 3), np.int32)
    mesh = with_shapes[0]
    neutral = np.array([[v.x, v.y, v.z] for v in mesh.vertices])
    names, deltas = _fbx_channels(mesh)
    tris = _fbx_triangles(mesh)
    keep(scene, with_shapes, mesh)
    return names, neutral, deltas, tris


def fbx_file(path: Path) -> ShapeSet:
    from .isolated import in_child
    try:
        names, neutral, deltas, faces = in_child(_fbx_shapes, str(path))
    except RuntimeError as e:
        raise ShapeSetError(str(e)) from None
    except Exception as e:  # ufbx's own errors: a damaged or unsupported file
        raise ShapeSetError(f"{path}: ufbx cannot read it ({e})") from None
    if not names:
        raise ShapeSetError(f"{path}: no mesh in it has blend shapes")
    return _checked(names, neutral, deltas, faces, _moved(deltas), str(path))


def load(spec: str, units: str = "mm", identity: np.ndarray | None = None) -> ShapeSet:
    """The set a node's param names: ``ict``, a folder of OBJs or an FBX file (see the module)."""
    if spec == "ict":
        return ict_set(identity)
    path = Path(spec)
    if path.is_dir():
        return obj_folder(path, units)
    if path.suffix.lower() == ".fbx" and path.is_file():
        return fbx_file(path)
    raise ShapeSetError(f"{spec}: not a shape set: give 'ict', a folder of OBJ targets (neutral.obj and one file per "
                        f"shape) or an .fbx file with blend shapes")
