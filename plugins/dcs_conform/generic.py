"""The generic mesh a conformer fits: the ICT head by default, or any mesh with its landmark file."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np

from dcsflow import SpecError
from dcsflow.face import meshio
from dcsflow.face import vertexmap
from dcsflow.face.conform import ConformError, check_mesh
from dcsflow.face import ict, landmarks


@dataclass(frozen=True)
class Generic:
    vertices: np.ndarray        # [V, 3] float64, mm
    faces: np.ndarray           # [T, 3] int32
    uv: np.ndarray              # [U, 2] float32 (empty when the mesh has none)
    faces_uv: np.ndarray        # [T, 3] int32 (empty when the mesh has none)
    placement: landmarks.Placement
    snap_of: Callable[[], np.ndarray]  # the snap mask [V] bool, made when first needed

    @functools.cached_property
    def snap(self) -> np.ndarray:
        """The vertices the local stage may snap onto a scan (the ICT head's mask costs a third
        of a second to make: not at validation)."""
        return self.snap_of()

    def topology(self) -> dict[str, np.ndarray]:
        out = {"faces": self.faces}
        if len(self.uv):
            out |= {"uv": self.uv, "faces_uv": self.faces_uv}
        return out

    def landmarks_for(self, ids: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The generic's landmarks [L, 3] in the order of ``ids`` (NaN where it has none) and the
        vertex each sits on (-1 where it is a free position or absent)."""
        xyz = np.full((len(ids), 3), np.nan)
        vid = np.full(len(ids), -1, np.int64)
        for i, pid in enumerate(ids):
            p = self.placement.points.get(pid)
            if isinstance(p, int):
                xyz[i], vid[i] = self.vertices[p], p
            elif p is not None:
                xyz[i] = p
        return xyz, vid


@functools.lru_cache(maxsize=4)
def load(mesh_path: str | None, scale: float, landmark_path: str | None, snap_path: str | None,
         whole_head: bool = False) -> Generic:
    """The generic mesh from params; SpecError naming the file and what is wrong. ``whole_head``:
    the ICT head's default snap mask takes in its head and neck."""
    if mesh_path is None:
        neutral, faces, uv, faces_uv = ict.mesh()
        vertices = neutral.astype(np.float64)
        default_snap = functools.partial(ict.snap_mask, head=whole_head)
        source = "the built-in ICT head"
    else:
        try:
            mesh = meshio.read(mesh_path, scale)
        except meshio.MeshReadError as e:
            raise SpecError(str(e)) from None
        if landmark_path is None:
            raise SpecError("param 'generic_landmarks' is required with 'generic': the mesh's landmark file")
        vertices, faces = mesh.vertices.astype(np.float64), mesh.faces
        uv, faces_uv = mesh.uv_per_corner()
        default_snap = functools.partial(np.ones, len(vertices), bool)
        source = mesh_path
    try:
        if mesh_path is not None:  # the built-in head is checked by the tests, not at every validation
            check_mesh(vertices, faces, source)
        placement = landmarks.load_placement(landmark_path or landmarks.ICT_PLACEMENT, len(vertices))
    except (ConformError, landmarks.LandmarkFileError) as e:
        raise SpecError(str(e)) from None
    try:
        snap = default_snap if snap_path is None else _given(vertexmap.flags(snap_path, len(vertices), "snap_mask"))
    except vertexmap.VertexMapError as e:
        raise SpecError(str(e)) from None
    return Generic(vertices, faces, uv, faces_uv, placement, snap)


def _given(mask: np.ndarray) -> Callable[[], np.ndarray]:
    """A snap mask read (and checked) at once, as the Generic holds it."""
    return lambda: mask
