"""Work items, their dependencies, cache keys and the reasons an item is stale.

A work item is (node, chunk): chunk ``c`` covers output frames [c * chunk, (c + 1) * chunk)
clipped to the take; chunk ``STATIC`` (-1) produces the node's static outputs; a whole-footprint
node has the single chunk 0 over every frame. The plan is a value: plain dataclasses that can be
printed, pickled and sent to a worker.

The cache key of an item (docs/design.md, Cache keys) hashes the node's signature (type, version, the params
that affect output, with files standing for their content), the item's frames, and the digests of
exactly what it reads: the input frames of its footprint with halo, static inputs, its own static
outputs, the journal edits of the frames it reads, and for a segmented node its own output at
the frame before. Keys are computed when an item's inputs are complete, from the digests its
upstream items reported, so an upstream rerun that reproduces its old output stops there.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import digest
from .errors import UserError
from .footprint import Segmented
from .graph import BoundNode, Graph
from .manifest import STATIC, Manifest

ItemId = tuple[str, int]


@dataclass(frozen=True)
class InputRead:
    port: str
    node: str
    out_port: str
    kind: str  # frames | ragged
    ranges: tuple[tuple[int, int], ...]


@dataclass
class PlannedItem:
    node: str
    chunk: int
    frames: tuple[int, int]
    reads: tuple[InputRead, ...] = ()
    static_inputs: tuple[tuple[str, str, str], ...] = ()  # (port, node, out_port)
    own_statics: bool = False
    state: bool = False
    keyframes: tuple[int, ...] = ()
    journal_frames: tuple[int, ...] = ()
    deps: list[ItemId] = field(default_factory=list)
    resumed: bool = False  # a segmented item after one that ended its segment: it reads no keyframe before it

    @property
    def id(self) -> ItemId:
        return (self.node, self.chunk)

    def label(self) -> str:
        if self.chunk == STATIC:
            return f"{self.node} (static)"
        a, b = self.frames
        return f"{self.node} frames {a}-{b - 1}"


@dataclass
class NodePlan:
    node: BoundNode
    sig: bytes
    sig_params: dict
    n_frames: int
    items: list[PlannedItem]
    journal: dict[int, dict] = field(default_factory=dict)
    journal_digests: dict[int, bytes] = field(default_factory=dict)


@dataclass
class Plan:
    graph: Graph
    frame_chunk: int
    nodes: dict[str, NodePlan]
    items: dict[ItemId, PlannedItem]
    skipped: tuple[str, ...] = ()  # whole-take nodes that --frames leaves out

    def order(self) -> list[PlannedItem]:
        return list(self.items.values())

    def to_json(self) -> dict:
        """The plan as plain data: per node its items, each with its frames, what it reads and the
        items it waits for (as "node:chunk", the static item's chunk being -1)."""
        return {"frame_chunk": self.frame_chunk, "nodes": {
            node_id: {"type": np_.node.cls.type, "version": np_.node.cls.version, "frames": np_.n_frames,
                      "items": [{"chunk": it.chunk, "frames": list(it.frames),
                                 "reads": [{"port": r.port, "from": f"{r.node}.{r.out_port}",
                                            "frames": [list(x) for x in r.ranges]} for r in it.reads],
                                 "needs": [f"{n}:{c}" for n, c in it.deps]} for it in np_.items]}
            for node_id, np_ in self.nodes.items()}}


# ------------------------------------------------------------------------- signatures

def _path_digest(path: str) -> str:
    """The digest of a file's content (a folder's listing and contents), read again only when its
    size or time changes."""
    p = Path(path)
    st = p.stat()
    return _content_digest(str(p.resolve()), st.st_size, st.st_mtime_ns, p.is_dir())


@functools.lru_cache(maxsize=1024)
def _content_digest(path: str, size: int, mtime_ns: int, is_dir: bool) -> str:
    return (digest.of_tree(Path(path)) if is_dir else digest.of_file(Path(path))).hex()


def signature(b: BoundNode) -> tuple[bytes, dict]:
    """The node's part of every cache key, and the params as they enter it."""
    keyed: dict[str, Any] = {}
    for p in b.cls.params:
        if not p.affects_output:
            continue
        v = b.params.get(p.name)
        keyed[p.name] = {"content": _path_digest(v)} if p.kind == "path" and v is not None and Path(v).exists() else v
    if b.input_rates:  # an exporter writes the rate its inputs come at
        keyed["input fps"] = dict(sorted(b.input_rates.items()))
    return digest.of_json([b.cls.type, b.cls.version, keyed]), keyed


# ------------------------------------------------------------------------- building


def _kind(graph: Graph, node_id: str, port: str) -> str:
    b = graph.nodes[node_id]
    ptype = next(p.type for p in b.cls.outputs if p.name == port)
    return graph.registry.types.get(ptype).kind


def _n_frames(b: BoundNode) -> int:
    counts = {s.n_frames for s in b.specs.values()}
    if not counts:
        return 0
    return max(counts)


def check_frames(graph: Graph, frames: tuple[int, int]) -> None:
    """A UserError unless ``frames`` [A, B) overlaps the take (the longest node output)."""
    n = max((_n_frames(b) for b in graph.nodes.values()), default=0)
    lo, hi = frames
    if lo >= n:
        shown = f"{lo}:{hi}" if hi < 1 << 62 else f"{lo}:"
        raise UserError(f"--frames {shown}: the take has frames 0 to {n - 1}" if n else
                        f"--frames {shown}: the graph makes no per-frame output")


def _covering(nodeplan: NodePlan, r: range, fc: int) -> list[ItemId]:
    if nodeplan.node.footprint.whole:
        return [(nodeplan.node.id, 0)]
    if not len(r):
        return []
    return [(nodeplan.node.id, c) for c in range(r.start // fc, (r.stop - 1) // fc + 1)
            if any(it.chunk == c for it in nodeplan.items)]


def build(graph: Graph, journal=None, frames: tuple[int, int] | None = None, until: str | None = None) -> Plan:
    """Every work item of the graph (or of ``until`` and its upstream, or of ``frames``)."""
    fc = graph.source.frame_chunk
    nodes: dict[str, NodePlan] = {}
    for node_id, b in graph.nodes.items():  # in order: an item's upstream is planned before it
        nodes[node_id] = _node_plan(graph, b, journal, nodes, fc)
    items = {it.id: it for np_ in nodes.values() for it in np_.items}
    selected = _selected(graph, nodes, items, frames, until)
    unframed = _selected(graph, nodes, items, None, until)
    skipped = tuple(sorted({i[0] for i in unframed - selected if nodes[i[0]].node.footprint.whole}))
    items = {i: it for i, it in items.items() if i in selected}
    for np_ in nodes.values():
        np_.items = [it for it in np_.items if it.id in items]
    return Plan(graph, fc, nodes, items, skipped)


@dataclass(frozen=True)
class _NodeInputs:
    """What a node's items read, and what their keys and dependencies follow from."""

    per_frame: tuple[tuple[str, str, str, str], ...]  # (port, upstream node, its port, kind)
    static: tuple[tuple[str, str, str], ...]  # (port, upstream node, its port)
    has_static: bool  # the node has static outputs (its per-frame items read them)
    keyframes: tuple[int, ...]


def _node_plan(graph: Graph, b: BoundNode, journal, nodes: dict[str, NodePlan], fc: int) -> NodePlan:
    """A node's signature, journal edits and items: a static item where it has static outputs,
    one per frame chunk (or one for the whole take) where it has per-frame outputs."""
    sig, sig_params = signature(b)
    n = _n_frames(b)
    edits = journal.edits(b.cls.journal) if (journal is not None and b.cls.journal) else {}
    edits = {f: kv for f, kv in edits.items() if 0 <= f < n}
    np_ = NodePlan(b, sig, sig_params, n, [], edits, {f: digest.of_json(kv) for f, kv in edits.items()})
    kinds = {graph.registry.types.get(p.type).kind for p in b.cls.outputs}
    per_frame, static = [], []
    for port, ref in b.decl.inputs.items():
        up, up_port = ref.split(".")
        k = _kind(graph, up, up_port)
        if k == "static":
            static.append((port, up, up_port))
        else:
            per_frame.append((port, up, up_port, k))
    keyframes = tuple(sorted({k for k in b.node.keyframes(b.params) if 0 <= k < n} | set(edits)))
    inputs = _NodeInputs(tuple(per_frame), tuple(static), "static" in kinds, keyframes)
    if inputs.has_static:
        np_.items.append(_item(np_, inputs, nodes, fc, STATIC, 0, n,
                               functools.partial(_static_reads, b.node.static_frames(b.params))))
    if kinds - {"static"}:
        spans = [(0, 0, n)] if b.footprint.whole else \
            [(c, c * fc, min(n, (c + 1) * fc)) for c in range((n + fc - 1) // fc)]
        for c, a, bb in spans:
            np_.items.append(_item(np_, inputs, nodes, fc, c, a, bb,
                                   lambda m, a=a, bb=bb: b.footprint.reads(a, bb, m, keyframes)))
    return np_


def _static_reads(frames: list[int] | range, n_frames: int) -> list[range]:
    """The frame ranges of an input of ``n_frames`` that a static item reads."""
    if isinstance(frames, range):
        return [range(max(frames.start, 0), min(frames.stop, n_frames))]
    return [range(f, f + 1) for f in frames if 0 <= f < n_frames]


def _item(np_: NodePlan, inputs: _NodeInputs, nodes: dict[str, NodePlan], fc: int, chunk: int, a: int, bb: int,
          ranges_of) -> PlannedItem:
    """One work item: output frames [a, bb) of ``chunk`` (or the static item), what it reads
    (``ranges_of(n_frames of an input)`` gives the frame ranges) and the items it waits for."""
    b, keyframes = np_.node, inputs.keyframes
    # An item sees only the keyframes that shape its own frames: the one that starts the segment
    # holding its first frame and those inside it; static outputs are once per take, shaped by none.
    own_keys = () if chunk == STATIC or not keyframes else \
        tuple(sorted(({Segmented.segment_start(a, keyframes)} & set(keyframes)) | {k for k in keyframes if a <= k < bb}))
    reads, deps, frames_read = [], [], set()
    for port, up, up_port, kind in inputs.per_frame:
        ranges = ranges_of(nodes[up].n_frames)
        reads.append(InputRead(port, up, up_port, kind, tuple((r.start, r.stop) for r in ranges)))
        for r in ranges:
            deps.extend(_covering(nodes[up], r, fc))
            frames_read.update(r)
    deps.extend((up, STATIC) for _, up, _ in inputs.static)
    own_statics = chunk != STATIC and inputs.has_static
    if own_statics:
        deps.append((b.id, STATIC))
    state = chunk != STATIC and b.footprint.carries_state(a, keyframes)
    if state:
        deps.append((b.id, chunk - 1))
    if not inputs.per_frame and chunk != STATIC:
        frames_read.update(range(a, bb))
    journal_frames = tuple(sorted(f for f in frames_read if f in np_.journal)) if b.cls.journal else ()
    return PlannedItem(b.id, chunk, (a, bb), tuple(reads), inputs.static, own_statics, state, own_keys,
                       journal_frames, list(dict.fromkeys(deps)))


def _selected(graph: Graph, nodes: dict[str, NodePlan], items: dict[ItemId, PlannedItem],
              frames: tuple[int, int] | None, until: str | None) -> set[ItemId]:
    """The items ``until`` (a node and its upstream) and ``frames`` ask for, with what they need."""
    selected = set(items)
    if until is not None:
        keep = graph.upstream(until)
        selected = {i for i in selected if i[0] in keep}
    if frames is None:
        return selected
    lo, hi = frames
    wanted = set()
    for i in selected:
        it = items[i]
        whole = nodes[i[0]].node.footprint.whole
        if i[1] == STATIC or (not whole and it.frames[0] < hi and it.frames[1] > lo) \
                or (whole and lo <= 0 and hi >= nodes[i[0]].n_frames):
            wanted.add(i)
    stack = list(wanted)
    while stack:
        for d in items[stack.pop()].deps:
            if d not in wanted:
                wanted.add(d)
                stack.append(d)
    return selected & wanted


def as_run(item: PlannedItem, manifest: Manifest) -> PlannedItem:
    """The item as it runs now: a segmented item whose previous item ended its segment
    (``ctx.end_segment``) reads only its own frames and knows only the keyframes among them;
    others as planned. Known once the previous item is recorded, which it waits for."""
    if not item.state:
        return item
    prev = manifest.node(item.node).items.get(item.chunk - 1)
    if prev is None or prev.ended is None:
        return item
    a, b = item.frames
    reads = tuple(replace(r, ranges=((a, b),)) for r in item.reads)
    return replace(item, reads=reads, keyframes=tuple(k for k in item.keyframes if a <= k < b),
                   journal_frames=tuple(f for f in item.journal_frames if a <= f < b), resumed=True)


# ------------------------------------------------------------------------- keys


#: bytes of each input frame's digest an item's record keeps: enough to tell which frames changed
_SHORT_BYTES = 8


def _short(blob: bytes) -> str:
    from .digest import SIZE
    return "".join(blob[i:i + _SHORT_BYTES].hex() for i in range(0, len(blob), SIZE))


def _frame_shorts(spans: list) -> dict[int, str]:
    """Frame -> its short digest, from a record's ``[[first frame, shorts], ...]`` of one input."""
    w = 2 * _SHORT_BYTES
    return {a + i // w: short[i:i + w] for a, short in spans for i in range(0, len(short), w)}


def changed_frames(before: dict, now: dict, port: str) -> list[int]:
    """The frames of input ``port`` read now whose digests differ from those of the last run."""
    old = _frame_shorts(before.get("inputs", {}).get(port, []))
    return sorted(f for f, d in _frame_shorts(now.get("inputs", {}).get(port, [])).items() if old.get(f) != d)


def _runs(frames: list[int]) -> list[tuple[int, int]]:
    """Sorted frames as [start, stop) runs."""
    out: list[tuple[int, int]] = []
    for f in frames:
        if out and out[-1][1] == f:
            out[-1] = (out[-1][0], f + 1)
        else:
            out.append((f, f + 1))
    return out


#: what an item reads besides its inputs' frames: when any of it changed since the last run, no
#: frame of the last run can be kept
_BESIDE_FRAMES = ("sig", "frames", "statics", "own_statics", "state", "keyframes")


def unchanged(item: PlannedItem, before: dict, now: dict) -> dict[str, tuple[tuple[int, int], ...]]:
    """Per input, the runs of the frames an item reads now whose digests are those its last run
    read (``before``, its record's reads) and whose journal edits are the same; none when anything
    else it reads has changed."""
    if item.chunk == STATIC or any(before.get(k) != now.get(k) for k in _BESIDE_FRAMES):
        return {}
    edited = _edited_frames(before, now)
    out = {}
    for r in item.reads:
        old = _frame_shorts(before.get("inputs", {}).get(r.port, []))
        same = [f for f, d in _frame_shorts(now.get("inputs", {}).get(r.port, [])).items()
                if old.get(f) == d and f not in edited]
        if same:
            out[r.port] = tuple(_runs(sorted(same)))
    return out


def _edited_frames(before: dict, now: dict) -> set[int]:
    """The frames whose journal edits an item reads differ from those its last run read."""
    old_j, new_j = before.get("journal", {}), now.get("journal", {})
    return {int(f) for f in set(old_j) | set(new_j) if old_j.get(f) != new_j.get(f)}


def edited_frames(plan: Plan, manifest: Manifest) -> list[int]:
    """The frames whose journal edits changed since the items reading them last ran (an edit, an
    undo or a redo): per item of a node that reads a journal, the edits its record read against
    those it reads now. Items never run count none: all their work is new."""
    out: set[int] = set()
    for node_id, np_ in plan.nodes.items():
        if not np_.node.cls.journal:
            continue
        records = manifest.node(node_id).items
        for it in np_.items:
            rec = records.get(it.chunk)
            if rec is not None:
                now = journal_reads(np_, as_run(it, manifest).journal_frames)
                out |= _edited_frames(rec.reads, {"journal": now})
    return sorted(out)


def journal_reads(np_: NodePlan, frames) -> dict[str, str]:
    """How an item's record says which journal edits it read: frame -> the edit's short digest."""
    return {str(f): np_.journal_digests[f].hex()[:8] for f in frames}


def partial(plan: Plan, item: PlannedItem, before: dict, now: dict,
            manifest: Manifest) -> list[tuple[int, int]] | None:
    """The runs of an item's output frames to compute again when only some input frames (or
    journal edits) changed since its last run (``before``, its record's reads) and its footprint
    is separable; None when the whole item must run; none (an empty list) when every frame whose
    reads changed was computed alone since from what it reads now (``FRONT``)."""
    np_ = plan.nodes[item.node]
    fp = np_.node.footprint
    if item.chunk == STATIC or not fp.separable or any(before.get(k) != now.get(k) for k in _BESIDE_FRAMES):
        return None
    old_in, new_in = before.get("inputs", {}), now.get("inputs", {})
    if set(old_in) != set(new_in):
        return None
    frames, affected = range(*item.frames), set()
    for r in item.reads:
        if [[a, len(s)] for a, s in old_in[r.port]] != [[a, len(s)] for a, s in new_in[r.port]]:
            return None
        changed = set(changed_frames(before, now, r.port))
        if changed:
            affected.update(fp.affected(frames, changed, plan.nodes[r.node].n_frames, list(item.keyframes)))
    edited = _edited_frames(before, now)
    if edited:
        affected.update(fp.affected(frames, edited, np_.n_frames, list(item.keyframes)))
    if not affected:
        return None
    alone = before.get(FRONT, {})
    affected -= {f for f in affected if str(f) in alone and alone[str(f)] == frame_key(plan, item, f, manifest)}
    if len(affected) == len(frames):
        return None
    return _runs(sorted(affected))


#: the field of an item's record that holds, per output frame computed alone since the item last
#: ran whole (the edited frames first), that frame's own key: {str(frame): key}
FRONT = "front"


def frame_item(plan: Plan, item: PlannedItem, f: int) -> PlannedItem:
    """Output frame ``f`` of an item as an item of its own: what that frame alone reads (for a
    frame its footprint computes alone, ``Footprint.alone``), with the item's keyframes."""
    reads = part_reads(plan, item, f, f + 1)
    read = {g for r in reads for a, b in r.ranges for g in range(a, b)} if reads else {f}
    return replace(item, frames=(f, f + 1), reads=reads, state=False, resumed=False,
                   journal_frames=tuple(g for g in item.journal_frames if g in read))


def frame_key(plan: Plan, item: PlannedItem, f: int, manifest: Manifest) -> str:
    """The cache key of an item's output frame ``f`` computed alone (``frame_item``), from the
    digests its inputs have now."""
    return item_key(plan, frame_item(plan, item, f), manifest)[0]


def part_reads(plan: Plan, item: PlannedItem, a: int, b: int) -> tuple[InputRead, ...]:
    """What output frames [a, b) of an item read, by its footprint."""
    fp = plan.nodes[item.node].node.footprint
    return tuple(InputRead(r.port, r.node, r.out_port, r.kind,
                           tuple((x.start, x.stop) for x in fp.reads(a, b, plan.nodes[r.node].n_frames,
                                                                      list(item.keyframes))))
                 for r in item.reads)


def item_key(plan: Plan, item: PlannedItem, manifest: Manifest) -> tuple[str, dict]:
    """The cache key of an item from the digests its inputs have now, and what went into it
    (kept in the manifest so that ``explain`` can say what changed)."""
    np_ = plan.nodes[item.node]
    parts = [np_.sig, f"{item.chunk}:{item.frames[0]}:{item.frames[1]}".encode()]
    reads: dict[str, Any] = {"sig": np_.sig.hex()[:16], "frames": list(item.frames)}
    for r in item.reads:
        st = manifest.node(r.node)
        blobs = [st.frame_digests(r.out_port, range(a, b)) for a, b in r.ranges]
        parts.append(f"in:{r.port}:{r.ranges}".encode())
        labels = getattr(plan.nodes[r.node].node.specs.get(r.out_port), "labels", ())
        if labels:
            parts.append(("labels:" + "\x1f".join(labels)).encode())
        parts.extend(blobs)
        reads.setdefault("inputs", {})[r.port] = [[a, _short(bl)] for (a, _), bl in zip(r.ranges, blobs)]
    for port, up, up_port in item.static_inputs:
        d = manifest.node(up).statics.get(up_port, b"")
        parts.append(f"static:{port}:".encode() + d)
        reads.setdefault("statics", {})[port] = d.hex()[:8]
    if item.own_statics:
        own = manifest.node(item.node).statics
        for port in sorted(own):
            parts.append(f"own:{port}:".encode() + own[port])
        reads["own_statics"] = digest.combine(own[p] for p in sorted(own)).hex()[:8]
    if item.journal_frames:
        jd = {f: np_.journal_digests[f] for f in item.journal_frames}
        parts.append(b"journal:" + b"".join(f.to_bytes(8, "little") + d for f, d in jd.items()))
        reads["journal"] = journal_reads(np_, item.journal_frames)
    if item.state:
        st = manifest.node(item.node)
        prev = item.frames[0] - 1
        blob = b"".join(st.frame_digests(p, range(prev, prev + 1)) for p in sorted(st.digests))
        parts.append(b"state:" + blob)
        reads["state"] = blob.hex()[:8]
    if item.keyframes and plan.nodes[item.node].node.footprint.name == "segmented":
        parts.append(f"keyframes:{list(item.keyframes)}".encode())
        reads["keyframes"] = list(item.keyframes)
    if item.resumed:
        parts.append(b"resumed")
        reads["resumed"] = True
    return digest.combine(parts).hex(), reads


# ------------------------------------------------------------------------- explanations


def frame_spans(frames) -> str:
    """Frames in words: "3, 7-9"."""
    return ", ".join(f"{a}" if b == a + 1 else f"{a}-{b - 1}" for a, b in _runs(sorted(set(frames))))


def why_stale(plan: Plan, item: PlannedItem, manifest: Manifest, reads_now: dict) -> str:
    """Why an item must run, in words, by comparing what it reads now with its last run."""
    st = manifest.node(item.node)
    rec = st.items.get(item.chunk)
    np_ = plan.nodes[item.node]
    b = np_.node
    if rec is None:
        return "never run (or its output was lost)"
    before = rec.reads
    reasons = []
    if before.get("sig") != reads_now.get("sig"):
        was = st.history.get(before.get("sig", ""), {})
        if was.get("type") and was["type"] != b.cls.type:
            reasons.append(f"node type changed {was['type']} -> {b.cls.type}")
        elif was.get("version") and was["version"] != b.cls.version:
            reasons.append(f"node version changed {was['version']} -> {b.cls.version}")
        elif was:
            old_params = was.get("params", {})
            changed = [f"{k} {old_params.get(k)!r} -> {v!r}" for k, v in np_.sig_params.items()
                       if old_params.get(k) != v]
            reasons.append("params changed: " + (", ".join(changed) if changed else "(content of a file param)"))
        else:
            reasons.append("node type, version or params changed")
    if list(before.get("frames", [])) != list(reads_now.get("frames", [])):
        reasons.append(f"frames changed {before.get('frames')} -> {reads_now.get('frames')}")
    old_in, new_in = before.get("inputs", {}), reads_now.get("inputs", {})
    for port, spans in new_in.items():
        if old_in.get(port) == spans:
            continue
        changed = changed_frames(before, reads_now, port)
        ref = next(r for r in item.reads if r.port == port)
        where = f" on frames {frame_spans(changed)}" if changed else " (frames read changed)"
        reasons.append(f"input '{port}' ({ref.node}.{ref.out_port}) changed{where}")
    for key, words in (("statics", "static input"), ):
        if before.get(key) != reads_now.get(key):
            reasons.append(f"{words} changed")
    if before.get("own_statics") != reads_now.get("own_statics"):
        reasons.append("its own static output changed")
    if before.get("journal") != reads_now.get("journal"):
        old_j, new_j = before.get("journal", {}), reads_now.get("journal", {})
        frames = sorted({int(f) for f in set(old_j) | set(new_j) if old_j.get(f) != new_j.get(f)})
        reasons.append(f"journal edits changed on frames {frame_spans(frames)}")
    if before.get("state") != reads_now.get("state"):
        reasons.append(f"its state at frame {item.frames[0] - 1} changed")
    if before.get("keyframes") != reads_now.get("keyframes"):
        reasons.append(f"keyframes changed {before.get('keyframes')} -> {reads_now.get('keyframes')}")
    if not reasons:
        reasons.append("its inputs changed")
    return "; ".join(reasons)
