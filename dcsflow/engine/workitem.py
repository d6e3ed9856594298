"""The work-item function: a plain function of (task, store location) that any executor runs.

It loads the plugins itself, opens the store, runs the node's compute over the task's frames,
writes the outputs into the node's own chunk(s) and returns their digests. It never touches the
manifest: the driver records what succeeded. It never raises either: a failure comes back as a
result with the message, so results pickle across processes and Dask workers alike.
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import digest, registry
from .bounds import outside_warning
from .codecs import kept_within
from .context import Context
from .digest import SIZE
from .manifest import STATIC
from .plan import InputRead
from .store import Store, static_digest
from .warnings_record import NodeWarning


@dataclass(frozen=True)
class Task:
    node: str
    type: str
    params: dict
    plugins: tuple[str, ...]
    chunk: int
    frames: tuple[int, int]
    n_frames: int
    frame_chunk: int
    reads: tuple[InputRead, ...]
    static_inputs: tuple[tuple[str, str, str], ...]
    upstream_types: dict
    outputs: dict  # port -> spec json with "type" and "kind"
    static_outputs: tuple[str, ...]
    own_statics: bool
    state: bool
    keyframes: tuple[int, ...]
    edits: dict
    out_dir: str
    #: when only some of the item's frames must be computed again: each run of output frames and
    #: what it reads; the item's other frames are kept as stored
    parts: tuple[tuple[tuple[int, int], tuple[InputRead, ...]], ...] = ()
    kept: dict = field(default_factory=dict)  # with parts: dense output -> the digests of the item's frames
    #: a segmented item whose previous item ended its segment: it reads no keyframe before its frames
    resumed: bool = False
    #: per input, the runs of frames it reads as the item's last run read them (ctx.unchanged_frames)
    unchanged: dict = field(default_factory=dict)
    #: the files the item's last run wrote: name -> [digest, size, mtime] (ctx.keep_file)
    previous_files: dict = field(default_factory=dict)

    def label(self) -> str:
        if self.chunk == STATIC:
            return f"node '{self.node}' (static outputs)"
        return f"node '{self.node}' frames {self.frames[0]}-{self.frames[1] - 1}"


@dataclass
class Result:
    node: str
    chunk: int
    ok: bool
    digests: dict[str, bytes] = field(default_factory=dict)
    files: dict[str, list] = field(default_factory=dict)
    warnings: list[NodeWarning] = field(default_factory=list)  # what the node warned about (ctx.warn)
    error: str = ""
    detail: str = ""
    seconds: float = 0.0
    compute_seconds: float = 0.0
    ended: int | None = None  # where a segmented item ended its segment (ctx.end_segment)


_stores: dict[str, Store] = {}


def _open(location: str) -> Store:
    st = _stores.get(location)
    if st is None:
        st = _stores[location] = Store.open(location)
    return st


def run(task: Task, store_location: str) -> Result:
    t0 = time.perf_counter()
    result = Result(task.node, task.chunk, ok=False)
    ctx = None
    try:
        reg = registry.load(task.plugins)
        cls = reg.node_class(task.type)
        if cls is None:
            raise RuntimeError(f"node type '{task.type}' is not available in this worker "
                               f"(plugins: {', '.join(reg.plugins)})")
        store = _open(store_location)
        ctx = Context(task, store, reg.types)
        t1 = time.perf_counter()
        if task.chunk == STATIC:
            out = cls().compute_static(ctx) or {}
            result.compute_seconds = time.perf_counter() - t1
            _write_statics(task, store, out, result)
        elif task.parts:
            out, warnings = _compute_parts(cls, task, store, ctx, reg.types)
            result.compute_seconds = time.perf_counter() - t1
            _write_frames(task, store, ctx, out, reg.types, result)
            ctx.warnings[:0] = warnings
        else:
            out = cls().compute(ctx) or {}
            result.compute_seconds = time.perf_counter() - t1
            _write_frames(task, store, ctx, out, reg.types, result)
        _finish_files(ctx, result)
        result.warnings = ctx.warnings
        result.ended = ctx.ended
        result.ok = True
    except Exception as e:  # the node's failure is data for the driver, not a crash of the worker
        result.error = f"{type(e).__name__}: {e}"
        result.detail = traceback.format_exc()
        if ctx is not None:
            for tmp in ctx.files.values():
                Path(tmp).unlink(missing_ok=True)
    result.seconds = time.perf_counter() - t0
    return result


def _compute_parts(cls, task: Task, store: Store, ctx: Context, types) -> tuple[dict, list[NodeWarning]]:
    """The item's per-frame outputs with only ``task.parts`` computed again, each part run as an
    item of its own frames. Dense outputs: the parts' frames written now, the others kept with
    their digests (``task.kept``); ragged ones are returned merged over what the store holds, to
    be written whole. The warnings of the parts."""
    a, b = task.frames
    parts_out, warnings = [], []
    for frames, reads in task.parts:
        part = Context(replace(task, frames=frames, reads=reads, parts=()), store, types)
        out = cls().compute(part) or {}
        for port in part.written:  # streamed by the node (ctx.write): in the store already
            ctx.digests.setdefault(port, {}).update(part.digests[port])
            ctx.written.setdefault(port, set()).update(part.written[port])
        parts_out.append((frames, out))
        warnings += part.warnings
    ragged = {}
    for port, spec in task.outputs.items():
        if spec["kind"] == "frames":
            for (pa, _), out in parts_out:
                if port in out:
                    ctx.write(port, pa, out[port])
            kept = [f for f in range(a, b) if not any(pa <= f < pb for (pa, pb), _ in parts_out)]
            blob = task.kept[port]
            ctx.digests.setdefault(port, {}).update({f: blob[(f - a) * SIZE:(f - a + 1) * SIZE] for f in kept})
            ctx.written.setdefault(port, set()).update(kept)
        elif spec["kind"] not in ("static", "file"):
            ragged[port] = store.read_ragged(task.node, port, range(a, b), types.get(spec["type"]).fields)
            for (pa, pb), out in parts_out:
                if port in out:
                    ragged[port][pa - a:pb - a] = list(out[port])
    return ragged, warnings


def _write_statics(task: Task, store: Store, out: dict, result: Result) -> None:
    missing = [p for p in task.static_outputs if p not in out]
    unknown = [p for p in out if p not in task.static_outputs]
    if missing or unknown:
        raise ValueError(f"compute_static returned {sorted(out)}; expected the static outputs {list(task.static_outputs)}")
    for port, value in out.items():
        store.write_static(task.node, port, value)
        result.digests[port] = static_digest(value)


def _write_frames(task: Task, store: Store, ctx: Context, out: dict, types, result: Result) -> None:
    a, b = task.frames
    n = b - a
    fc = task.frame_chunk
    for port, spec in task.outputs.items():
        kind = spec["kind"]
        if kind in ("static", "file"):
            continue
        if port in out:
            if kind == "frames":
                ctx.write(port, a, out[port])
            else:
                frames = list(out[port])
                if len(frames) != n:
                    raise ValueError(f"output '{port}' has {len(frames)} frames, the item covers {n}")
                fields = types.get(spec["type"]).fields
                stored = [_record(port, fields, a + i, fr) for i, fr in enumerate(frames)]
                records = [r for r, _ in stored]
                for f in fields:
                    outside = sum(counts[f.name] for _, counts in stored)
                    if outside:
                        ctx.warn(f"output '{port}' field '{f.name}', frames {a}-{b - 1}: "
                                 f"{outside_warning(outside, f.bounds)}")
                for c in range(a // fc, (b - 1) // fc + 1):
                    lo, hi = max(a, c * fc), min(b, (c + 1) * fc)
                    store.write_ragged(task.node, port, c, records[lo - a:hi - a], fields)
                ctx.digests[port] = {a + i: digest.of_record(r) for i, r in enumerate(records)}
                ctx.written[port] = set(range(a, b))
        written = ctx.written.get(port, set())
        if len(written) != n:
            missing = sorted(set(range(a, b)) - written)
            raise ValueError(f"output '{port}' was not written for frames {missing[0]}..{missing[-1]} "
                             f"({len(missing)} frames)")
        d = ctx.digests[port]
        result.digests[port] = b"".join(d[f] for f in range(a, b))
    unknown = [p for p in out if p not in task.outputs or task.outputs[p]["kind"] in ("static", "file")]
    if unknown:
        raise ValueError(f"compute returned unknown or non per-frame outputs {unknown}")


def _record(port: str, fields, frame: int, data: dict) -> tuple[dict[str, np.ndarray], dict[str, int]]:
    """One frame of a ragged output as the store keeps it: each field in its dtype and shape, to
    its step and within its bounds; and how many values of each field were outside them (clamped
    or made holes)."""
    out, outside = {}, {}
    for f in fields:
        try:
            out[f.name], outside[f.name] = kept_within(
                np.asarray(data[f.name], dtype=f.dtype).reshape((-1, *f.shape)), f.step, f.bounds)
        except ValueError as e:
            raise ValueError(f"output '{port}' field '{f.name}', frame {frame}: {e}") from None
    return out, outside


def _finish_files(ctx: Context, result: Result) -> None:
    for name, tmp in ctx.files.items():
        tmp = Path(tmp)
        if not tmp.exists():
            raise FileNotFoundError(f"output file '{name}' was asked for but not written")
        final = Path(ctx.task.out_dir) / name
        os.replace(tmp, final)
        st = final.stat()
        result.files[name] = [digest.of_file(final).hex(), st.st_size, st.st_mtime_ns]
    result.files.update(ctx.kept_files)
