"""What a node's compute sees: its frames, params, and reads limited to its footprint."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from . import digest
from .bounds import OutOfBounds, outside_warning
from .codecs import kept_within
from .manifest import file_intact
from .warnings_record import NodeWarning, checked


class FootprintViolation(RuntimeError):
    """A node read frames its footprint does not declare: a plugin bug that would break caching."""


class Context:
    def __init__(self, task, store, types):
        self.task = task
        self.node: str = task.node
        self._store = store
        self._types = types
        self.params: dict[str, Any] = task.params
        self.n_frames: int = task.n_frames
        self.frames = range(*task.frames)
        self.chunk: int = task.chunk
        self.frame_chunk: int = task.frame_chunk
        self.keyframes: tuple[int, ...] = task.keyframes
        self.warnings: list[NodeWarning] = []
        self.written: dict[str, set[int]] = {}
        self.digests: dict[str, dict[int, bytes]] = {}
        self.files: dict[str, Path] = {}
        self.kept_files: dict[str, list] = {}
        self._unchanged = {port: frozenset(f for a, b in runs for f in range(a, b))
                           for port, runs in task.unchanged.items()}
        self.ended: int | None = None
        self._reads = {r.port: r for r in task.reads}
        self._statics = {port: (node, out) for port, node, out in task.static_inputs}

    # -------------------------------------------------------------- reading

    def connected(self, port: str) -> bool:
        return port in self._reads or port in self._statics

    def allowed(self, port: str) -> list[range]:
        r = self._reads.get(port)
        return [range(a, b) for a, b in r.ranges] if r else []

    def read(self, port: str, frames: range | None = None):
        """Frames of a per-frame input: an array [n, ...] (dense) or a list of dicts (ragged).

        By default the frames the footprint gives (with halo, clipped to the take); any other
        range must lie inside it.
        """
        r = self._reads.get(port)
        if r is None:
            if port in self._statics:
                raise FootprintViolation(f"input '{port}' is static: use ctx.static('{port}')")
            return None
        allowed = self.allowed(port)
        if frames is None:
            if len(allowed) != 1:
                raise FootprintViolation(f"input '{port}' is read in several ranges {allowed}: name the frames")
            frames = allowed[0]
        if len(frames) and not any(frames.start >= a.start and frames.stop <= a.stop for a in allowed):
            raise FootprintViolation(f"node read frames {frames.start}-{frames.stop - 1} of input '{port}' "
                                     f"outside its footprint {[(a.start, a.stop - 1) for a in allowed]}")
        if r.kind == "ragged":
            ptype = self._ragged_fields(r.node, r.out_port)
            return self._store.read_ragged(r.node, r.out_port, frames, ptype)
        return self._store.read_frames(r.node, r.out_port, frames)

    def _ragged_fields(self, node: str, port: str):
        return self._types.get(self.task.upstream_types[(node, port)]).fields

    def labels(self, port: str) -> tuple[str, ...]:
        """The names of the first frame dimension of a dense input (the landmark ids), or ()."""
        r = self._reads.get(port)
        return self._store.labels(r.node, r.out_port) if r is not None else ()

    def rate(self, port: str) -> float | None:
        """The frame rate of a dense input, where its source gave one (FrameSpec.fps), else None."""
        r = self._reads.get(port)
        return self._store.rate(r.node, r.out_port) if r is not None and r.kind != "ragged" else None

    def static(self, port: str):
        """A static input, or one of this node's own static outputs (in chunk items)."""
        if port in self._statics:
            node, out = self._statics[port]
            return self._store.read_static(node, out)
        if self.task.own_statics and port in self.task.static_outputs:
            return self._store.read_static(self.task.node, port)
        return None

    def state(self, port: str) -> np.ndarray | None:
        """A segmented node's own output at the frame before its first (None at a segment start)."""
        if not self.task.state:
            return None
        prev = self.frames.start - 1
        return self._store.read_frames(self.task.node, port, range(prev, prev + 1))[0]

    @property
    def segment_start(self) -> int | None:
        """A segmented node's keyframe that starts the segment holding its first frame, or None
        when the previous item ended its segment (ctx.end_segment) and no keyframe starts one here."""
        keys = [k for k in self.keyframes if k <= self.frames.start]
        if self.task.resumed:
            return keys[-1] if keys else None
        return keys[-1] if keys else 0

    def end_segment(self, frame: int) -> None:
        """Say that from ``frame`` (up to the item's end, or the end itself) the outputs no longer
        depend on the segment's keyframe (a correction that rejoined the track it corrects): the next item
        then reads no keyframe, and is cached unless its own frames or this item's last changed."""
        if not self.frames.start <= frame <= self.frames.stop:
            raise ValueError(f"end_segment({frame}): the item holds frames {self.frames.start}-{self.frames.stop - 1}")
        self.ended = frame

    def edits(self, frame: int) -> dict[str, Any]:
        """The journal edits of a frame this item reads (empty if none)."""
        return self.task.edits.get(frame, {})

    # -------------------------------------------------------------- writing

    def write(self, port: str, start: int, data) -> None:
        """Write some of this item's frames of a per-frame output (for nodes that stream)."""
        spec = self.task.outputs[port]
        n = len(data)
        if start < self.frames.start or start + n > self.frames.stop:
            raise ValueError(f"write to frames {start}-{start + n - 1} of '{port}' outside the item's frames")
        if spec["kind"] == "frames":
            arr = np.asarray(data)
            shape = (n, *spec["frame_shape"])
            if arr.shape != shape:
                raise ValueError(f"output '{port}' got shape {arr.shape}, expected {shape}")
            where = f"output '{port}', frames {start}-{start + n - 1}"
            bounds = self._types.get(spec["type"]).bounds if spec.get("step") else None
            try:
                arr, outside = kept_within(arr.astype(spec["dtype"], copy=False), spec.get("step"), bounds)
            except OutOfBounds as e:
                raise ValueError(f"{where}: frame {start + e.at[0]} {e}") from None
            except ValueError as e:
                raise ValueError(f"{where}: {e}") from None
            if outside:
                self.warn(f"{where}: {outside_warning(outside, bounds)}")
            self._store.write_frames(self.task.node, port, start, arr)
            d = self.digests.setdefault(port, {})
            for i, frame in enumerate(arr):
                d[start + i] = digest.of_array(frame)
        else:
            raise ValueError(f"output '{port}' is ragged: return it from compute() as a list of frames")
        self.written.setdefault(port, set()).update(range(start, start + n))

    def output_file(self, name: str) -> Path:
        """A path to write an output file to; it gets its final name only if compute succeeds."""
        final = self._in_output_folder(name)
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".{final.name}.{os.getpid()}.part")
        self.files[name] = tmp
        self.kept_files.pop(name, None)
        return tmp

    def unchanged_frames(self, port: str) -> frozenset[int]:
        """The frames of input ``port`` that hold what this item's last run read from them, its
        code, params and static inputs unchanged too: what it wrote from them then would be
        written again (ctx.keep_file). Empty when the item never ran or anything else changed."""
        return self._unchanged.get(port, frozenset())

    def keep_file(self, name: str) -> bool:
        """Keep an output file as this item's last run wrote it, untouched: True when it is still
        there as written (same size and modification time), and it stays one of the item's files;
        False, and the item must write it (ctx.output_file)."""
        entry = self.task.previous_files.get(name)
        if entry is None or not file_intact(self._in_output_folder(name), entry):
            return False
        self.kept_files[name] = list(entry)
        return True

    def previous_file(self, name: str) -> Path | None:
        """An output file as a run left it in the output folder (to keep what has not changed), or
        None. What the item writes replaces it only if the item succeeds."""
        final = self._in_output_folder(name)
        return final if final.is_file() else None

    def _in_output_folder(self, name: str) -> Path:
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise ValueError(f"output file name {name!r} must be relative to the output folder")
        return Path(self.task.out_dir) / name

    def warn(self, message: str, frame: int | None = None, values: dict | None = None) -> None:
        """Tell the user something about this item's result (a check that failed, a value held):
        printed with the node and frames, and kept with the item in the store, so that every run
        that reuses the item, ``dcsflow status`` and ``dcsflow warnings`` show it again, until a
        run of the item no longer raises it. ``frame``: the frame it concerns; ``values``: what a
        check measured, as a dict of numbers, strings, lists or dicts (numpy's too)."""
        self.warnings.append(checked(message, frame, values, self.n_frames))
