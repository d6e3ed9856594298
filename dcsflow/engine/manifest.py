"""The manifest: what is complete in a store, with the cache key and output digests of each item.

It is the only authority on completeness (not the presence of Zarr chunks) and only the driver
writes it. In the store it is a log of small segment files (``_dcsflow/manifest/seg-*.jsonl``),
each written whole (a temporary file renamed, or one object put), so a crash at any point leaves a
readable log whose last records are at worst missing: those items run again. A finished run
compacts the log into one segment. Before it writes a segment it asks its guard (the store lock)
whether it still holds the store: a driver whose lease another took records nothing more.

Fencing (dcsflow.engine.fencing): each segment is named with the generation of the driver that
wrote it, and a driver taking the store first writes a snapshot of the state it read, a segment
whose first record is ``{"t": "snapshot"}``, and removes the older generations' segments. A
reader replays only the newest generation's segments, from its last snapshot on: what a driver
that lost its lease writes late (in the third of a lease before it notices) is ignored, and its
removals touch only its own generation's segments, which the newer snapshot no longer needs. A
store from before generations (``seg-<seq>.jsonl``: generation 0, no snapshot) replays whole.

Records (one JSON object a line):

- ``{"t": "node", "node", "sig", "type", "version", "params"}``: a node's signature as last run.
- ``{"t": "done", "node", "chunk", "key", "frames": [a, b], "out": {port: hex}, "reads": ...}``:
  an item completed; ``out`` holds 32 hex digits of digest per output frame (or one for a static);
  ``"warnings": [{"text", "frame"?, "values"?}]`` what the node warned about (none: no field).
- ``{"t": "invalid", "items": [[node, chunk], ...]}``: items about to be overwritten.
- ``{"t": "reset", "node"}``: a node's arrays were made anew; none of its items stand.
- ``{"t": "snapshot"}``: first in a segment that holds the whole state; nothing before it counts.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import fencing
from .digest import SIZE
from .errors import StoreError
from .folder import as_folder

STATIC = -1  # the chunk number of a node's static item
_ZERO = bytes(SIZE)
_HISTORY = 20
_READ_TRIES = 5  # a reader without the lock lists the segments again this often when a run compacts them away


@dataclass
class ItemRecord:
    key: str
    frames: tuple[int, int]
    reads: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)
    #: a segmented item that ended its segment: the frame from which its outputs no longer depend
    #: on the segment's keyframe (the next item then does not read it)
    ended: int | None = None
    #: what the node warned about when it computed the item: [{"text", "frame"?, "values"?}]
    warnings: list = field(default_factory=list)

    def files_intact(self, out_dir: Path) -> bool:
        """The item's output files are still there as it wrote them (same size and time)."""
        return all(file_intact(out_dir / name, entry) for name, entry in self.files.items())


def file_intact(path: Path, entry) -> bool:
    """A file is still as a record's ``[digest, size, mtime]`` says it was written."""
    try:
        st = path.stat()
    except OSError:
        return False
    return st.st_size == entry[1] and st.st_mtime_ns == entry[2]


@dataclass
class NodeState:
    sig: str = ""
    type: str = ""
    version: int = 0
    params: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)  # port -> "node.port" it reads, as last run
    items: dict[int, ItemRecord] = field(default_factory=dict)
    digests: dict[str, bytearray] = field(default_factory=dict)  # port -> SIZE bytes per frame
    statics: dict[str, bytes] = field(default_factory=dict)
    #: short signature -> {type, version, params} of recent signatures, for explanations
    history: dict[str, dict] = field(default_factory=dict)

    def remember(self, sig: str, type_name: str, version: int, params: dict) -> None:
        self.history.pop(sig[:16], None)
        self.history[sig[:16]] = {"type": type_name, "version": version, "params": params}
        while len(self.history) > _HISTORY:
            self.history.pop(next(iter(self.history)))

    def frame_digests(self, port: str, frames: range) -> bytes:
        buf = self.digests.get(port)
        if buf is None:
            return _ZERO * len(frames)
        out = bytes(buf[frames.start * SIZE:frames.stop * SIZE])
        return out + _ZERO * (len(frames) - len(out) // SIZE)

    def outputs(self, frames: range) -> dict[str, bytes]:
        """Each per-frame output's digests of ``frames``, as ``frame_digests``."""
        return {port: self.frame_digests(port, frames) for port in self.digests}

    def set_frame_digests(self, port: str, start: int, blob: bytes) -> None:
        buf = self.digests.setdefault(port, bytearray())
        end = start * SIZE + len(blob)
        if len(buf) < end:
            buf.extend(bytes(end - len(buf)))
        buf[start * SIZE:end] = blob

    def forget(self, chunk: int) -> None:
        rec = self.items.pop(chunk, None)
        if rec is None:
            return
        if chunk == STATIC:
            self.statics.clear()
            return
        a, b = rec.frames
        for buf in self.digests.values():
            if len(buf) >= a * SIZE:
                stop = min(len(buf), b * SIZE)
                buf[a * SIZE:stop] = bytes(stop - a * SIZE)


def _segments(folder) -> list[str]:
    return [n for n in folder.names() if n.startswith("seg-") and n.endswith(".jsonl")]


def segment_names(engine_dir) -> tuple[str, ...]:
    """The manifest's segment files: every write of the manifest adds or removes one, so a reader
    can tell from them whether it changed."""
    return tuple(_segments(as_folder(engine_dir).child("manifest")))


def _refuse_writes() -> None:
    raise RuntimeError("this manifest was read without the store's lock (read_only): it records nothing")


_SNAPSHOT = {"t": "snapshot"}


def _standing(folder) -> list[tuple[str, str]] | None:
    """(name, text) of the segments that count, in order: the newest generation's from its last
    snapshot on; None when one was gone by the time it was read (compacted away meanwhile)."""
    segs = []
    for name in fencing.of_newest(_segments(folder)):
        try:
            segs.append((name, folder.read(name).decode()))
        except FileNotFoundError:
            return None
    starts = [i for i, (_, text) in enumerate(segs) if text.startswith(_snapshot_line())]
    return segs[starts[-1]:] if starts else segs


def _snapshot_line() -> str:
    return json.dumps(_SNAPSHOT, separators=(",", ":")) + "\n"


class Manifest:
    """The manifest's state, replayed from its log. ``read_only``: read without writing anything
    into the store (no temporary files cleared), for commands that only look, perhaps while a run
    writes it; such a manifest records nothing. ``generation``: the store lock's, whose holder
    writes this manifest (it first snapshots the state it took over); None: the store's newest,
    written on as it stands (for a caller that holds the store otherwise)."""

    def __init__(self, engine_dir, guard: Callable[[], None] = lambda: None, read_only: bool = False,
                 generation: int | None = None):
        self.dir = as_folder(engine_dir).child("manifest")
        self._guard = _refuse_writes if read_only else guard
        self._pending: list[dict] = []
        if not read_only:
            self.dir.remove_temporaries()
        for _ in range(_READ_TRIES):
            if self._load():
                break
        else:
            raise StoreError(f"{self.dir}: the manifest's segments kept changing while it was read; try again")
        if generation is not None and not read_only:
            self._take_over(generation)

    def _take_over(self, generation: int) -> None:
        """Write on as ``generation``: a new one starts with a snapshot of the state read."""
        if generation < self._gen:
            raise StoreError(f"{self.dir}: a newer run (generation {self._gen}) took the store from this one "
                             f"(generation {generation}), so this run records nothing: run again")
        if generation > self._gen:
            self._gen, self._seq = generation, 0
            self._segments = [self._write_segment([_SNAPSHOT] + self._state_records())]
            self._drop_older()

    # -------------------------------------------------------------- reading

    def _load(self) -> bool:
        """Replay the log; False when a segment was gone by the time it was read (a run holding
        the store compacted the log meanwhile: list it again)."""
        self.nodes: dict[str, NodeState] = {}
        segs = _standing(self.dir)
        if segs is None:
            return False
        self._gen = fencing.generation(segs[-1][0]) if segs else 0
        self._seq = fencing.seq(segs[-1][0]) if segs else 0
        for seg, text in segs:
            for n, line in enumerate(text.splitlines(), 1):
                if line.strip():
                    try:
                        self._apply(json.loads(line))
                    except (ValueError, KeyError, TypeError) as e:
                        raise StoreError(f"{self.dir.where(seg)}:{n}: a damaged manifest record "
                                         f"({type(e).__name__}: {e})") from None
        self._segments = [name for name, _ in segs]
        return True

    def node(self, node_id: str) -> NodeState:
        return self.nodes.setdefault(node_id, NodeState())

    def _apply(self, r: dict) -> None:
        t = r["t"]
        if t == "node":
            st = self.node(r["node"])
            st.sig, st.type, st.version, st.params = r["sig"], r["type"], r["version"], r["params"]
            st.inputs = r.get("inputs", {})
            st.remember(r["sig"], r["type"], r["version"], r["params"])
        elif t == "done":
            st = self.node(r["node"])
            chunk = r["chunk"]
            st.items[chunk] = ItemRecord(r["key"], tuple(r["frames"]), r.get("reads", {}), r.get("files", {}),
                                         r.get("ended"), r.get("warnings", []))
            for port, hexd in r["out"].items():
                blob = bytes.fromhex(hexd)
                if chunk == STATIC:
                    st.statics[port] = blob
                else:
                    st.set_frame_digests(port, r["frames"][0], blob)
        elif t == "invalid":
            for node_id, chunk in r["items"]:
                self.node(node_id).forget(chunk)
        elif t == "reset":
            old = self.nodes.pop(r["node"], None)
            if old is not None:
                self.node(r["node"]).history = old.history

    # -------------------------------------------------------------- writing

    def record(self, r: dict) -> None:
        self._apply(r)
        self._pending.append(r)

    def set_node(self, node_id: str, sig: str, type_name: str, version: int, params: dict,
                 inputs: dict[str, str]) -> None:
        st = self.node(node_id)
        if (st.sig, st.type, st.version, st.params, st.inputs) != (sig, type_name, version, params, inputs):
            self.record({"t": "node", "node": node_id, "sig": sig, "type": type_name, "version": version,
                         "params": params, "inputs": inputs})

    def done(self, node_id: str, chunk: int, key: str, frames: tuple[int, int], out: dict[str, bytes],
             reads: dict, files: dict | None = None, ended: int | None = None, warnings: list | None = None) -> None:
        """An item completed; ``warnings``: what its node warned about, as NodeWarning.to_json gives
        them (they replace the item's earlier ones, and none clears them)."""
        rec = ItemRecord(key, tuple(frames), reads, files or {}, ended, warnings or [])
        self.record(_done_record(node_id, chunk, rec, {p: d.hex() for p, d in out.items()}))

    def invalidate(self, items: list[tuple[str, int]]) -> None:
        """Forget items before they are overwritten, and make that durable at once."""
        items = [(n, c) for n, c in items if c in self.node(n).items]
        if items:
            self.record({"t": "invalid", "items": [list(i) for i in items]})
            self.flush()

    def reset(self, node_id: str) -> None:
        self.record({"t": "reset", "node": node_id})

    def flush(self) -> None:
        if not self._pending:
            return
        self._write_segment(self._pending)
        self._pending.clear()

    def _write_segment(self, records: list[dict]) -> str:
        self._guard()
        self._seq += 1
        name = fencing.segment_name(self._gen, self._seq)
        self.dir.write(name, "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records).encode())
        self._segments.append(name)
        return name

    def compact(self) -> None:
        """Rewrite the log as one segment holding only the current state (a snapshot)."""
        self.flush()
        if len(self._segments) > 1:
            old = list(self._segments)
            self._segments = [self._write_segment([_SNAPSHOT] + self._state_records())]
            # Once the snapshot is in place the old segments are redundant; a crash between the
            # two steps leaves both, and replaying from the last snapshot gives the same state.
            for seg in old:
                self.dir.remove(seg)
        self._drop_older()

    def _drop_older(self) -> None:
        """Remove the segments of older generations (a late writer's included): none counts."""
        for seg in _segments(self.dir):
            if fencing.generation(seg) < self._gen:
                self.dir.remove(seg)

    def _state_records(self) -> list[dict]:
        """The records that make the current state, replayed from nothing."""
        records = []
        for node_id, st in self.nodes.items():
            for short, h in st.history.items():
                if short != st.sig[:16]:
                    records.append({"t": "node", "node": node_id, "sig": short, **h})
            if st.sig:
                records.append({"t": "node", "node": node_id, "sig": st.sig, "type": st.type,
                                "version": st.version, "params": st.params, "inputs": st.inputs})
            for chunk, rec in sorted(st.items.items()):
                if chunk == STATIC:
                    out = {p: d.hex() for p, d in st.statics.items()}
                else:
                    out = {p: d.hex() for p, d in st.outputs(range(*rec.frames)).items()}
                records.append(_done_record(node_id, chunk, rec, out))
        return records


def _done_record(node_id: str, chunk: int, rec: ItemRecord, out: dict[str, str]) -> dict:
    """The ``done`` record of an item, its optional fields only where they hold something."""
    r = {"t": "done", "node": node_id, "chunk": chunk, "key": rec.key, "frames": list(rec.frames), "out": out,
         "reads": rec.reads}
    if rec.files:
        r["files"] = rec.files
    if rec.ended is not None:
        r["ended"] = rec.ended
    if rec.warnings:
        r["warnings"] = rec.warnings
    return r


def node_records(engine_dir) -> dict[str, dict]:
    """Node id -> {type, version, params, inputs} as last run, read without touching the manifest
    (for commands that only look at a store, perhaps while a run writes it)."""
    out: dict[str, dict] = {}
    folder = as_folder(engine_dir).child("manifest")
    segs = None
    for _ in range(_READ_TRIES):  # until no segment is compacted away while they are read
        segs = _standing(folder)
        if segs is not None:
            break
    else:
        raise StoreError(f"{folder}: the manifest's segments kept changing while it was read; try again")
    for _, text in segs:
        for line in text.splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            if r.get("t") == "node":
                out[r["node"]] = {k: r.get(k) for k in ("type", "version", "params")} | {"inputs": r.get("inputs", {})}
    return out
