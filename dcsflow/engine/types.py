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

A float type or field may give a ``step``: the store keeps it in fixed point (dcsflow.engine.codecs),
and then it must declare ``bounds``, the values its data can take and what the store does with
others (dcsflow.engine.bounds); a type that gives one without the other is refused when it is
registered.

Plugins add types through the ``dcsflow_port_types`` hook.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .bounds import Bounds, problem as bounds_problem

Kind = Literal["frames", "ragged", "static", "file"]


@dataclass(frozen=True)
class Field:
    """One field of a ragged type: each element has ``shape`` of ``dtype``; a float field with a
    ``step`` is kept to multiples of it in the store (dcsflow.engine.codecs), within its ``bounds``."""

    name: str
    dtype: str
    shape: tuple[int, ...] = ()
    step: float | None = None
    bounds: Bounds | None = None

    def describe(self) -> dict:
        out: dict = {"dtype": self.dtype, "shape": list(self.shape)}
        if self.step:
            out["step"] = self.step
        if self.bounds:
            out["bounds"] = self.bounds.describe()
        return out


@dataclass(frozen=True)
class PortType:
    name: str
    kind: Kind
    doc: str
    dtype: str | None = None
    frame_shape: tuple[int | str, ...] | None = None
    fields: tuple[Field, ...] = ()
    units: str | None = None
    step: float | None = None  # a frames type's precision in the store, in its units (dcsflow.engine.codecs)
    bounds: Bounds | None = None  # with a step: the values a frames type's data can take (dcsflow.engine.bounds)

    def describe(self) -> dict:
        out: dict = {"name": self.name, "kind": self.kind, "doc": self.doc}
        if self.dtype:
            out["dtype"] = self.dtype
        if self.frame_shape is not None:
            out["frame_shape"] = list(self.frame_shape)
        if self.fields:
            out["fields"] = {f.name: f.describe() for f in self.fields}
        if self.units:
            out["units"] = self.units
        if self.step:
            out["step"] = self.step
        if self.bounds:
            out["bounds"] = self.bounds.describe()
        return out

    def fixed_point_problem(self) -> str | None:
        """Why the store could not keep this type's fixed-point values (or field's) within bounds, or None."""
        for what, step, bounds in (("it", self.step, self.bounds),
                                   *((f"field '{f.name}'", f.step, f.bounds) for f in self.fields)):
            problem = bounds_problem(step, bounds)
            if problem:
                return f"{what} {problem}"
        return None


#: the one type the engine itself knows: any per-frame vector (the debug nodes use it); the
#: capture and face types come from plugins (``dcsflow.face.porttypes``)
SERIES = PortType("series", "frames", "a generic per-frame float vector", "float64", ("N",))


class TypeTable:
    """The port types known to this process: ``series`` plus what plugins registered."""

    def __init__(self) -> None:
        self._types: dict[str, PortType] = {SERIES.name: SERIES}

    def add(self, ptype: PortType, source: str) -> None:
        problem = ptype.fixed_point_problem()
        if problem:
            raise ValueError(f"port type '{ptype.name}' from {source}: {problem}")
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
