"""The node API: what a plugin declares about a node type, and the compute it provides.

A node type is a class with declarative attributes (readable without running anything, for the
validator, ``dcsflow plugins``, the JSON Schema and a farm) and two methods:

- ``specs(params, inputs, types)``: the shape of every output at plan time, from the params, the
  input specs (see :class:`FrameSpec` and friends) and the table of port types. The default
  handles outputs whose type fixes its shape and takes the frame count from the inputs.
- ``compute(ctx)``: the work of one item, frames ``ctx.frames``; returns ``{port: data}`` for its
  per-frame outputs (or writes them with ``ctx.write``). ``compute_static(ctx)`` produces static
  outputs once per take, before any chunk.

Example::

    class Scale(Node):
        type = "debug.scale"
        version = 1
        doc = "Multiplies a series by a factor."
        inputs = (Port("x", "series"),)
        outputs = (Port("y", "series"),)
        params = (Param("factor", "float", 2.0, min=-1e6, max=1e6),)

        def specs(self, params, inputs, types):
            return {"y": inputs["x"]}

        def compute(self, ctx):
            return {"y": ctx.read("x") * ctx.params["factor"]}
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .footprint import Footprint, Local
from .params import Param


@dataclass(frozen=True)
class Port:
    name: str
    type: str
    doc: str = ""
    optional: bool = False
    accepts: tuple[str, ...] = ()  # other type names an input port takes
    truth: bool = False            # an output that is the synthetic truth: only exporters and evaluators read it

    def takes(self, type_name: str) -> bool:
        return type_name == self.type or type_name in self.accepts


@dataclass(frozen=True)
class FrameSpec:
    """A dense per-frame output: ``n_frames`` frames of ``frame_shape`` and ``dtype``. ``labels``
    name the entries of the first frame dimension where they have names (landmark ids). ``fps``:
    the frame rate, which a source sets and the engine gives every output of the nodes downstream
    that do not set their own (where their per-frame inputs agree on one)."""

    n_frames: int
    frame_shape: tuple[int, ...]
    dtype: str
    labels: tuple[str, ...] = ()
    fps: float | None = None  # frames a second, where the take's source says (the engine passes it on)
    step: float | None = None  # the precision the store keeps, from the port type (the engine sets it)

    def __post_init__(self):
        if self.labels and len(self.labels) != self.frame_shape[0]:
            raise SpecError(f"{len(self.labels)} labels for a first dimension of {self.frame_shape[0]}")

    def to_json(self):
        out = {"kind": "frames", "n_frames": self.n_frames, "frame_shape": list(self.frame_shape), "dtype": self.dtype}
        if self.labels:
            out["labels"] = list(self.labels)
        if self.fps:
            out["fps"] = self.fps
        if self.step:
            out["step"] = self.step
        return out


@dataclass(frozen=True)
class RaggedSpec:
    """A ragged per-frame output: fields from its port type."""

    n_frames: int
    fps: float | None = None

    def to_json(self):
        out = {"kind": "ragged", "n_frames": self.n_frames}
        if self.fps:
            out["fps"] = self.fps
        return out


@dataclass(frozen=True)
class StaticSpec:
    """One value for the take; ``n_frames`` is the take it belongs to. ``labels`` name what it
    describes where that has names (the landmark ids of a neutral face)."""

    n_frames: int
    labels: tuple[str, ...] = ()

    def to_json(self):
        out = {"kind": "static", "n_frames": self.n_frames}
        if self.labels:
            out["labels"] = list(self.labels)
        return out


@dataclass(frozen=True)
class FileSpec:
    n_frames: int

    def to_json(self):
        return {"kind": "file", "n_frames": self.n_frames}


Spec = FrameSpec | RaggedSpec | StaticSpec | FileSpec


#: what ``Node.static_frames`` returns for a ``compute_static`` that reads every frame of the take
ALL_FRAMES = range(0, 2**62)


class SpecError(ValueError):
    """A node cannot say what it will produce from these params and inputs."""


class Node:
    """Base class of node types. Subclasses set the class attributes and implement compute."""

    type: ClassVar[str] = ""
    version: ClassVar[int] = 1
    doc: ClassVar[str] = ""
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    params: ClassVar[tuple[Param, ...]] = ()
    #: the store's edits-journal target this node reads (e.g. "landmarks"), or None
    journal: ClassVar[str | None] = None
    #: True for a node that may read the synthetic truth (a simulator filming it, an evaluator);
    #: a node whose outputs are all files (an exporter) may too
    takes_truth: ClassVar[bool] = False

    def footprint(self, params: dict) -> Footprint:
        """The temporal footprint for these params (override when it depends on them)."""
        return Local()

    def keyframes(self, params: dict) -> list[int]:
        """Extra keyframes from the params (segmented nodes); journal frames are added by the engine."""
        return [0]

    def static_frames(self, params: dict) -> list[int] | range:
        """Frames of per-frame inputs that ``compute_static`` reads: a list of frames, or a range
        (``ALL_FRAMES`` for the whole take), clipped to each input's frames."""
        return []

    def specs(self, params: dict, inputs: dict[str, Spec], types) -> dict[str, Spec]:
        """Output specs at plan time. The default: the frame count shared by the per-frame inputs,
        and shapes that the port type fixes (no named dimensions)."""
        n = common_frame_count(inputs)
        out: dict[str, Spec] = {}
        for port in self.outputs:
            ptype = types.get(port.type)
            if ptype.kind == "frames":
                if ptype.frame_shape is None or any(isinstance(d, str) for d in ptype.frame_shape):
                    raise SpecError(f"output '{port.name}' of type '{port.type}' has named dimensions "
                                    f"{ptype.frame_shape}: the node must say its shape in specs()")
                out[port.name] = FrameSpec(n, tuple(ptype.frame_shape), ptype.dtype)
            elif ptype.kind == "ragged":
                out[port.name] = RaggedSpec(n)
            elif ptype.kind == "static":
                out[port.name] = StaticSpec(n)
            else:
                out[port.name] = FileSpec(n)
        return out

    def compute_static(self, ctx) -> dict[str, Any]:
        """Static outputs, once per take. Nodes with static outputs override this."""
        return {}

    def compute(self, ctx) -> dict[str, Any] | None:
        """The work of one item. Nodes with per-frame or file outputs override this."""
        return {}

    @classmethod
    def describe(cls, types=None) -> dict:
        """A plain description of the node type (``dcsflow plugins --json``)."""
        fp = cls().footprint({p.name: p.default for p in cls.params})
        return {
            "type": cls.type, "version": cls.version, "doc": cls.doc.strip(),
            "footprint": fp.describe(), "journal": cls.journal,
            "inputs": [{"name": p.name, "type": p.type, "optional": p.optional, "doc": p.doc,
                        **({"accepts": list(p.accepts)} if p.accepts else {})} for p in cls.inputs],
            "outputs": [{"name": p.name, "type": p.type, "doc": p.doc, **({"truth": True} if p.truth else {})}
                        for p in cls.outputs],
            "params": [p.describe() for p in cls.params],
        }


def common_frame_count(inputs: dict[str, Spec]) -> int:
    """The one frame count of the inputs; SpecError if they disagree or there are none."""
    counts = {name: s.n_frames for name, s in inputs.items() if s is not None}
    if not counts:
        raise SpecError("a node without inputs must say its frame count in specs()")
    distinct = set(counts.values())
    if len(distinct) > 1:
        listing = ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
        raise SpecError(f"inputs have different frame counts ({listing})")
    return distinct.pop()
