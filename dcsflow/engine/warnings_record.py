"""Warnings a node raises (``ctx.warn``), kept with the work item that raised them.

A warning is its text, the frame it concerns (None: the item's frames as a whole) and values (a
JSON object: what a check measured, for a script to sort or plot). The driver writes an item's
warnings into its manifest ``done`` record, beside its digests, so they stand exactly as long as
the record: a rerun of the item records the warnings it raises then (none clears them), and an
item forgotten or reset takes its warnings with it. Every command that reads them reads the
manifest without writing to the store, so they can be read while a run holds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .manifest import STATIC, Manifest, segment_names
from .plan import PlannedItem


@dataclass(frozen=True)
class NodeWarning:
    text: str
    frame: int | None = None
    values: dict = field(default_factory=dict)

    def line(self) -> str:
        return (f"frame {self.frame}: " if self.frame is not None else "") + self.text

    def to_json(self) -> dict:
        """The compact form the manifest keeps."""
        out: dict = {"text": self.text}
        if self.frame is not None:
            out["frame"] = self.frame
        if self.values:
            out["values"] = self.values
        return out

    @classmethod
    def from_json(cls, r: dict) -> "NodeWarning":
        return cls(r["text"], r.get("frame"), r.get("values", {}))


def checked(text, frame, values, n_frames: int) -> NodeWarning:
    """A warning as a node gave it to ``ctx.warn``, checked: text a string, frame one of the take's,
    values a JSON object (numpy numbers and arrays become plain ones, a value that is not finite
    becomes null)."""
    if not isinstance(text, str):
        raise TypeError(f"ctx.warn: the message must be a string, not {type(text).__name__}")
    if frame is not None:
        if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
            raise TypeError(f"ctx.warn: frame {frame!r} must be a frame number")
        frame = int(frame)
        if not 0 <= frame < n_frames:
            raise ValueError(f"ctx.warn: frame {frame} is not one of the take's (0 to {n_frames - 1})")
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise TypeError(f"ctx.warn: values must be a dict of names to values, not {type(values).__name__}")
    return NodeWarning(text, frame, {str(k): _plain(v, str(k)) for k, v in values.items()})


def _plain(value, name: str):
    """A value as JSON holds it (what the manifest, the JSON summaries and the mark-up page read)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [_plain(v, name) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v, f"{name}.{k}") for k, v in value.items()}
    raise TypeError(f"ctx.warn: value '{name}' is a {type(value).__name__}: give numbers, strings, lists or dicts")


def kept(recorded: list[dict], computed: list[tuple[int, int]]) -> list[NodeWarning]:
    """Of an item's recorded warnings, those that still stand when only the runs ``computed`` of
    its frames are computed again: the warnings of the frames it keeps. Those of the whole item
    go (what is computed again raises them anew if their cause stands)."""
    out = []
    for r in recorded:
        w = NodeWarning.from_json(r)
        if w.frame is not None and not any(a <= w.frame < b for a, b in computed):
            out.append(w)
    return out


@dataclass(frozen=True)
class RecordedWarning:
    """A warning with the item that raised it: its node, chunk (-1 for a static item) and frames
    (first, and one past the last)."""

    node: str
    chunk: int
    frames: tuple[int, int]
    warning: NodeWarning

    def item(self) -> str:
        """The item, as run and status name it (``track frames 20-29``, ``place (static)``)."""
        return PlannedItem(self.node, self.chunk, self.frames).label()

    def line(self) -> str:
        return f"{self.item()}: {self.warning.line()}"

    def concerns(self, frame: int) -> bool:
        """The warning names this frame, or names none and its item computed this frame."""
        if self.warning.frame is not None:
            return self.warning.frame == frame
        return self.chunk != STATIC and self.frames[0] <= frame < self.frames[1]

    def to_json(self) -> dict:
        w = self.warning
        return {"node": self.node, "item": self.item(), "chunk": self.chunk, "frames": list(self.frames),
                "frame": w.frame, "text": w.text, "values": w.values}


def of_item(node: str, chunk: int, frames: tuple[int, int], warnings) -> list[RecordedWarning]:
    """An item's warnings (NodeWarning, or the manifest's JSON of them) with the item."""
    return [RecordedWarning(node, chunk, tuple(frames), w if isinstance(w, NodeWarning) else NodeWarning.from_json(w))
            for w in warnings]


def of_manifest(manifest: Manifest, node: str | None = None) -> list[RecordedWarning]:
    """Every warning the manifest holds (or one node's), by node, then item."""
    out = []
    for node_id, st in manifest.nodes.items():
        if node is None or node_id == node:
            for chunk, rec in sorted(st.items.items()):
                out += of_item(node_id, chunk, rec.frames, rec.warnings)
    return out


class StoreWarnings:
    """A store's recorded warnings for a reader that asks again and again (the mark-up page, at
    every frame): the manifest is read again only once a segment of it was written or removed."""

    def __init__(self, engine_dir):
        self._engine_dir = engine_dir
        self._seen: tuple[str, ...] | None = None
        self._warnings: list[RecordedWarning] = []

    def all(self) -> list[RecordedWarning]:
        now = segment_names(self._engine_dir)
        if now != self._seen:
            self._warnings = of_manifest(Manifest(self._engine_dir, read_only=True))
            self._seen = now
        return self._warnings

    def of_frame(self, frame: int) -> list[RecordedWarning]:
        return [w for w in self.all() if w.concerns(frame)]
