"""Port data types and how each is laid out in the store.

A port type has a name (what the graph checks when one node's output feeds another's input) and a
kind, which fixes its Zarr layout (see docs/store.md):

- ``frames``: one fixed-shape array per frame, stored dense and frame-first ``[F, *frame_shape]``.
  The frame shape may hold named dimensions (``("L", 3)``) that a node fixes at plan time.
- ``ragged``: a variable number of elements per frame (point clouds, scan meshes), several named
  fields each with a fixed element shape; stored per frame chunk as flat buffers plus offsets.
- ``static``: one value for the whole take (a calibration, the generic mesh, FAP units): an
  array, or a JSON-compatible value.
- ``file``: files an exporter writes into the run's output folder.

Plugins add types through the ``dcsflow_port_types`` hook.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Kind = Literal["frames", "ragged", "static", "file"]


@dataclass(frozen=True)
class Field:
    """One field of a ragged type: each element has ``shape`` of ``dtype``."""

    name: str
    dtype: str
    shape: tuple[int, ...] = ()


@dataclass(frozen=True)
class PortType:
    name: str
    kind: Kind
    doc: str
    dtype: str | None = None
    frame_shape: tuple[int | str, ...] | None = None
    fields: tuple[Field, ...] = ()
    units: str | None = None

    def describe(self) -> dict:
        out: dict = {"name": self.name, "kind": self.kind, "doc": self.doc}
        if self.dtype:
            out["dtype"] = self.dtype
        if self.frame_shape is not None:
            out["frame_shape"] = list(self.frame_shape)
        if self.fields:
            out["fields"] = {f.name: {"dtype": f.dtype, "shape": list(f.shape)} for f in self.fields}
        if self.units:
            out["units"] = self.units
        return out


BUILTIN_TYPES: tuple[PortType, ...] = (
    PortType("series", "frames", "a generic per-frame float vector", "float64", ("N",)),
    PortType("table", "static", "a generic JSON value for the whole take"),
    PortType("files", "file", "files written into the run's output folder"),
    PortType("mesh.sequence", "frames", "vertex positions of a fixed-topology mesh per frame",
             "float32", ("V", 3), units="mm"),
    PortType("mesh.topology", "static", "faces (and UVs) of a fixed-topology mesh: a dict of arrays"),
    PortType("mesh.shapes", "static", "blend shapes of a fixed-topology mesh: {deltas: [S, V, 3] float32 mm} (their "
             "names are the labels of the weights that drive them)"),
    PortType("mesh.colours", "static", "an RGB colour per vertex of a fixed-topology mesh: [V, 3] uint8"),
    PortType("landmarks", "frames", "3D landmark positions per frame (NaN where unknown)",
             "float32", ("L", 3), units="mm"),
    PortType("landmarks.frame", "static", "the landmarks of one frame: JSON {frame, labels, xyz [L][3] mm}"),
    PortType("landmarks.confidence", "frames", "confidence in [0, 1] of each landmark per frame",
             "float32", ("L",)),
    PortType("pose", "frames", "rigid head pose per frame: 4x4 matrix, head to rig", "float64", (4, 4), units="mm"),
    PortType("faps", "frames", "MPEG-4 facial animation parameter values per frame (68)", "int32", (68,)),
    PortType("fapu", "static", "the neutral face FAPs are measured against: FAP units (mm), pivot, head axes "
             "and the mask of FAPs given (JSON)"),
    PortType("images.mono", "frames", "monochrome camera images per frame [cameras, H, W]", "uint8", ("C", "H", "W")),
    PortType("images.colour", "frames", "colour camera images per frame [cameras, H, W, 3]", "uint8", ("C", "H", "W", 3)),
    PortType("depth", "frames", "depth maps per frame [cameras, H, W], 0 where unknown", "float32", ("C", "H", "W"), units="mm"),
    PortType("calibration", "static", "camera intrinsics, distortion and extrinsics (docs/sources.md)"),
    PortType("pointcloud", "ragged", "points per frame with colour, normal and confidence", fields=(
        Field("xyz", "float32", (3,)), Field("rgb", "uint8", (3,)),
        Field("normal", "float32", (3,)), Field("confidence", "float32"), Field("pod", "uint8"))),
    PortType("scan", "ragged", "a triangle mesh per frame with vertex colours", fields=(
        Field("vertices", "float32", (3,)), Field("faces", "int32", (3,)), Field("rgb", "uint8", (3,)))),
)


class TypeTable:
    """The port types known to this process: the built-ins plus what plugins registered."""

    def __init__(self) -> None:
        self._types: dict[str, PortType] = {t.name: t for t in BUILTIN_TYPES}

    def add(self, ptype: PortType, source: str) -> None:
        old = self._types.get(ptype.name)
        if old is not None and old != ptype:
            raise ValueError(f"port type '{ptype.name}' from {source} differs from the one already registered")
        self._types[ptype.name] = ptype

    def get(self, name: str) -> PortType | None:
        return self._types.get(name)

    def names(self) -> list[str]:
        return sorted(self._types)

    def __iter__(self):
        return iter(self._types.values())
