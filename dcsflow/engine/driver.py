"""The driver: plans a run, decides per item cached or stale, hands stale items to an executor,
and records what succeeded in the manifest. The only writer of the manifest."""

from __future__ import annotations

import bisect
import heapq
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import executors as executors_mod
from . import front
from . import plan as plan_mod
from . import repair as repair_mod
from . import retention, runrecord, workitem
from . import warnings_record
from .errors import RunError, StoreError
from .graph import Graph
from .journal import Journal
from .lock import store_lock
from .manifest import STATIC, ItemRecord, Manifest
from .node import FrameSpec, RaggedSpec
from .store import Store

_FLUSH_SECONDS = 1.0
#: how often a run reads the journal again for edits made while it runs
_JOURNAL_SECONDS = 0.5
#: the kind of the RunEvent that says the edited frames' outputs are complete (and how the command
#: line's line about it begins)
EDITED_FRAMES_DONE = "edited frames done"
#: the kind of the RunEvent that says a node's edited frames were computed alone ahead of its items
#: (``front``), and how the command line's line about it begins
EDITED_FRAMES_FIRST = "edited frames first"


@dataclass
class NodeSummary:
    ran: int = 0
    cached: int = 0
    failed: int = 0
    seconds: float = 0.0
    recomputed: int = 0  # cached items computed again for what reads them (their outputs were dropped)
    dropped: int = 0     # items whose per-frame outputs this run dropped (keep: false)
    partial: int = 0     # items of those that ran that computed only the frames whose inputs changed
    first: int = 0       # edited frames computed alone ahead of their items (``front``)

    def to_json(self) -> dict:
        out = {"ran": self.ran, "cached": self.cached, "failed": self.failed, "seconds": round(self.seconds, 3)}
        extra = (("recomputed", self.recomputed), ("dropped", self.dropped), ("partial", self.partial),
                 ("first", self.first))
        return out | {k: v for k, v in extra if v}


@dataclass
class RunSummary:
    nodes: dict[str, NodeSummary]
    seconds: float = 0.0
    ran_items: list[tuple[str, int]] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    #: what the nodes warned about in the items this run computed
    warnings: list[warnings_record.RecordedWarning] = field(default_factory=list)
    #: the warnings recorded with the items (or the frames of an item) this run reused
    recorded: list[warnings_record.RecordedWarning] = field(default_factory=list)
    not_run: int = 0
    compute_seconds: float = 0.0
    repaired: list[str] | None = None  # with --repair: the items it found damaged
    skipped: list[str] | None = None  # with --frames: the whole-take nodes it leaves out
    #: the frames whose journal edits changed since the items reading them last ran
    edited_frames: list[int] = field(default_factory=list)
    #: seconds from the run's start until every per-frame item holding one of them had finished
    edited_frames_done_seconds: float | None = None
    #: seconds from the run's start until the last of the edited frames computed alone ahead of their
    #: items was (``front``; None when none was)
    edited_frames_first_seconds: float | None = None
    replanned: int = 0  # how many times an edit made while the run went on took over the work still pending

    @property
    def ran(self) -> int:
        return sum(n.ran for n in self.nodes.values())

    @property
    def cached(self) -> int:
        return sum(n.cached for n in self.nodes.values())

    @property
    def failed(self) -> int:
        return sum(n.failed for n in self.nodes.values())

    def to_json(self) -> dict:
        out = {"ran": self.ran, "cached": self.cached, "failed": self.failed, "seconds": round(self.seconds, 3),
               "nodes": {k: v.to_json() for k, v in self.nodes.items()}}
        if self.repaired is not None:  # the summary of docs/design.md, The command line, plus what --repair found
            out["repaired"] = self.repaired
        if self.skipped is not None:  # and what --frames left out, when asked
            out["skipped"] = self.skipped
        if self.edited_frames:
            out["edited_frames"] = self.edited_frames
        if self.edited_frames_done_seconds is not None:
            out["edited_frames_done_seconds"] = round(self.edited_frames_done_seconds, 3)
        if self.edited_frames_first_seconds is not None:
            out["edited_frames_first_seconds"] = round(self.edited_frames_first_seconds, 3)
        if self.replanned:
            out["replanned"] = self.replanned
        if self.warnings or self.recorded:  # new: raised by this run; else recorded when the item last ran
            out["warnings"] = ([w.to_json() | {"new": True} for w in self.warnings]
                               + [w.to_json() | {"new": False} for w in self.recorded])
        return out


def task_for(plan: plan_mod.Plan, item: plan_mod.PlannedItem, out_dir: str,
             parts: tuple[list[tuple[int, int]], dict] | None = None, last: ItemRecord | None = None,
             reads_now: dict | None = None) -> workitem.Task:
    """The task of an item; ``parts``: the runs of its frames to compute again, and the digests
    of its dense outputs' frames as they are (the rest is kept); ``last``: the record of its last
    run, and ``reads_now`` what it reads now, for what it may keep of that run's files."""
    np_ = plan.nodes[item.node]
    b = np_.node
    outputs, statics = {}, []
    for p in b.cls.outputs:
        spec = b.specs[p.name].to_json()
        spec["type"] = p.type
        outputs[p.name] = spec
        if spec["kind"] == "static":
            statics.append(p.name)
    upstream_types = {}
    for r in item.reads:
        up = plan.graph.nodes[r.node]
        upstream_types[(r.node, r.out_port)] = next(p.type for p in up.cls.outputs if p.name == r.out_port)
    return workitem.Task(
        node=item.node, type=b.cls.type, params=b.params, plugins=plan.graph.plugin_specs, chunk=item.chunk,
        frames=item.frames, n_frames=np_.n_frames, frame_chunk=plan.frame_chunk, reads=item.reads,
        static_inputs=item.static_inputs, upstream_types=upstream_types, outputs=outputs,
        static_outputs=tuple(statics), own_statics=item.own_statics, state=item.state, keyframes=item.keyframes,
        edits={f: np_.journal[f] for f in item.journal_frames}, out_dir=out_dir, resumed=item.resumed,
        parts=tuple((ab, plan_mod.part_reads(plan, item, *ab)) for ab in parts[0]) if parts else (),
        kept=parts[1] if parts else {},
        unchanged=plan_mod.unchanged(item, last.reads, reads_now) if last and reads_now else {},
        previous_files=dict(last.files) if last else {})


def prepare(plan: plan_mod.Plan, store: Store, manifest: Manifest, repair: bool = False, warn=None) -> list[str]:
    """Create or reshape the arrays of every node in the plan (the driver's job, before any item).
    An output whose metadata is damaged is an error naming it, or with ``repair`` is made anew
    (the repaired ones are returned, in words). The records of items reaching past a take that got
    shorter go: the frames they wrote went with the resize, and a take that grows again must
    compute them anew."""
    repaired = []
    for node_id, np_ in plan.nodes.items():
        if not np_.items:
            continue
        b = np_.node
        remade = False
        for mended in store.mend_groups(node_id, damaged=repair):
            repaired.append(f"{node_id}: {mended} was damaged, written anew")
        for p in b.cls.outputs:
            spec = b.specs[p.name]
            damage = store.damaged_metadata(node_id, p.name)
            if damage and not repair:
                raise StoreError(f"{store.location}: node '{node_id}' output '{p.name}': {damage}; "
                                 "`dcsflow run GRAPH --repair` recomputes it")
            if damage:
                repaired.append(f"{node_id} output '{p.name}': {damage}")
                if warn is not None:
                    warn(f"repair: {repaired[-1]}: recomputing it")
                store.drop_output(node_id, p.name)
                remade = True
            if isinstance(spec, FrameSpec):
                remade |= store.ensure_frames(node_id, p.name, spec)
            elif isinstance(spec, RaggedSpec):
                remade |= store.ensure_ragged(node_id, p.name)
        if remade and manifest.node(node_id).items:
            manifest.reset(node_id)
        manifest.invalidate([(node_id, c) for c, rec in manifest.node(node_id).items.items()
                             if c != STATIC and rec.frames[1] > np_.n_frames])
    return repaired


class Progress:
    """How many of each node's items are done: a tqdm bar per node on a terminal; elsewhere (a log
    file, the mark-up page's rerun) a line per item done or found cached,
    ``progress: k/n NODE frames a-b``."""

    def __init__(self, plan: plan_mod.Plan, enabled: bool):
        self.bars, self.done, self.plan = {}, {}, plan
        if not enabled:
            return
        nodes = [(node_id, len(np_.items)) for node_id, np_ in plan.nodes.items() if np_.items]
        if not sys.stderr.isatty():
            self.done = {node_id: [0, n] for node_id, n in nodes}
            return
        from tqdm import tqdm
        for i, (node_id, n) in enumerate(nodes):
            self.bars[node_id] = tqdm(total=n, desc=node_id, unit="item", position=i,
                                      leave=True, file=sys.stderr, dynamic_ncols=True)

    def step(self, item: tuple[str, int], by: int = 1) -> None:
        bar = self.bars.get(item[0])
        if bar is not None:
            bar.update(by)
        count = self.done.get(item[0])
        if count is not None:
            count[0] += by
            planned = self.plan.items.get(item)
            if by > 0 and planned is not None:
                print(f"progress: {count[0]}/{count[1]} {planned.label()}", file=sys.stderr, flush=True)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


def run(graph: Graph, store_location: str, out_dir: str, executor: str = "serial", workers: int | None = None,
        scheduler: str | None = None, frames: tuple[int, int] | None = None, until: str | None = None,
        force: tuple[str, ...] = (), keep_going: bool = False, explain: Callable[[str], None] | None = None,
        progress: bool = True, warn: Callable[[str], None] | None = None, repair: bool = False,
        on_event: Callable[["RunEvent"], None] | None = None) -> RunSummary:
    """Run every stale item of a graph on a store (created if it is not there), its files written
    into ``out_dir``: the run's summary. ``executor``, ``workers`` and ``scheduler`` choose the
    executor (``executors.make``); the other arguments are ``RunRequest``'s. A store that cannot
    be written is a RunError."""
    t0 = time.perf_counter()
    request = RunRequest(graph, store_location, out_dir, frames, until, tuple(force), keep_going, explain, progress,
                         warn, repair, on_event)
    ex = executors_mod.make(executor, workers, scheduler)  # an unreachable cluster is found before the store is touched
    try:
        summary = _run(request, ex, t0)
        summary.seconds = time.perf_counter() - t0
        return summary
    except OSError as e:
        what = f"{e.strerror or e}" + (f": {e.filename}" if e.filename else "")
        raise RunError(f"{store_location}: cannot write the store ({what}). What was recorded before stands and "
                       "the landmark edits are in the journal: free space (or mount the store again) and run "
                       "again") from e
    finally:
        ex.close()


@dataclass(frozen=True)
class RunRequest:
    """What a run is asked to do: ``run``'s arguments but the executor's, which ``run`` makes."""

    graph: Graph
    store_location: str
    out_dir: str
    frames: tuple[int, int] | None = None  # only the items of these frames (``--frames``)
    until: str | None = None  # only this node and the nodes it needs (``--until``)
    force: tuple[str, ...] = ()  # nodes whose items run even when cached (``--force``)
    keep_going: bool = False  # after a failed item, run every item that does not need it
    explain: Callable[[str], None] | None = None  # told why each item that runs is stale
    progress: bool = True  # progress bars on a terminal, else a line per item (``Progress``)
    warn: Callable[[str], None] | None = None  # told the nodes' warnings, retries and repairs
    repair: bool = False  # check every stored output and compute the damaged ones again
    on_event: Callable[["RunEvent"], None] | None = None  # told each item's start and end as they happen (``RunEvent``)


@dataclass(frozen=True)
class RunEvent:
    """What a run tells ``on_event`` as it goes, ``seconds`` after it started. ``kind``:

    - ``"started"``: ``item`` was handed to the executor (again, at a retry);
    - ``"finished"``: ``item`` is done, computed or cached;
    - ``"edited frames first"``: ``frames`` of ``item``'s, of those whose journal edits changed
      since the items reading them last ran (the edited frames), were computed alone ahead of its
      items (``front``: node by node down the graph as far as that is exact, before any item starts);
    - ``"edited frames done"``: every per-frame item holding one of ``frames``, the edited frames,
      has finished: the edited frames' outputs are complete while the rest of the run goes on;
    - ``"replanned"``: an edit made while the run went on changed what items read (on ``frames``);
      the items still pending run on the new plan, and those it already finished that the edit
      reaches run again."""

    kind: str
    seconds: float
    item: tuple[str, int] | None = None
    frames: tuple[int, ...] = ()


def _run(request: RunRequest, ex, started: float) -> RunSummary:
    """The run of ``request`` on the executor ``ex``, under the store's lock (its ``seconds`` are
    the caller's to set; ``started``: its ``time.perf_counter()`` at the start)."""
    graph, warn = request.graph, request.warn
    store = Store.create_or_open(request.store_location, graph.source.frame_chunk)
    out_path = Path(request.out_dir).resolve()
    with store_lock(store.engine_dir) as lock:
        journal = Journal(store.engine_dir)
        manifest = Manifest(store.engine_dir, guard=lock.check, generation=lock.generation)
        plan = plan_mod.build(graph, journal, request.frames, request.until)
        remade = prepare(plan, store, manifest, request.repair, warn)
        for node_id, np_ in plan.nodes.items():
            manifest.set_node(node_id, np_.sig.hex(), np_.node.cls.type, np_.node.cls.version, np_.sig_params,
                              dict(np_.node.decl.inputs))
        manifest.flush()
        lock.check()
        runrecord.write(store.engine_dir, graph.source.path, out_path, lock.generation)
        damaged = _repair(plan, store, manifest, out_path, warn) if request.repair else None
        bars = Progress(plan, request.progress)
        watch = JournalWatch(journal, lambda j: plan_mod.build(graph, j, request.frames, request.until))
        try:
            loop = Loop(plan, store, manifest, ex, str(out_path), set(request.force), request.keep_going,
                        request.explain, bars, warn, graph.source.retries, watch, request.on_event, started)
            summary = loop.run()
            for node, _ in retention.drop(loop.plan, manifest, store):
                summary.nodes[node].dropped += 1
        finally:
            bars.close()
            manifest.compact()
        if damaged is not None:
            summary.repaired = remade + [d.label() for d in damaged]
        if request.frames is not None:
            summary.skipped = list(plan.skipped)
    return summary


def collect(graph: Graph, store_location: str) -> list[tuple[str, int]]:
    """``dcsflow gc``: drop now the per-frame outputs the graph's ``keep: false`` lets go (a run
    does it when it ends; this is for a store run before the graph said so). The items dropped."""
    store = Store.open(store_location)
    with store_lock(store.engine_dir) as lock:
        plan = plan_mod.build(graph, Journal(store.engine_dir))
        return retention.drop(plan, Manifest(store.engine_dir, guard=lock.check, generation=lock.generation), store)


def _repair(plan, store: Store, manifest: Manifest, out_dir: Path, warn) -> list:
    """Check every completed item's stored outputs; forget the damaged ones so the run redoes them."""
    damaged = repair_mod.check(plan, store, manifest, out_dir)
    for d in damaged:
        if warn is not None:
            warn(f"repair: {d.label()}: recomputing it")
    manifest.invalidate([(d.node, d.chunk) for d in damaged])
    return damaged


def _log_failure(store: Store, item, res) -> None:
    """Keep the full traceback for the plugin's author; the user sees the one-line message."""
    folder = store.engine_dir
    try:
        before = folder.read("failures.log")
    except FileNotFoundError:
        before = b""
    entry = f"--- {time.strftime('%Y-%m-%dT%H:%M:%S')} {item.label()}\n{res.error}\n{res.detail}\n"
    folder.write("failures.log", before + entry.encode())


def _result(fut, item) -> workitem.Result:
    """What an item's future gave back: its result, or a failure when the executor lost it (a
    worker died)."""
    try:
        return fut.result()
    except Exception as e:
        return workitem.Result(item.node, item.chunk, ok=False, error=f"worker lost: {type(e).__name__}: {e}")


#: the rank of an item no edited frame needs that holds no frame of its own (whole-take, static)
_LAST = 1 << 62


def ranks(plan: plan_mod.Plan, edited: list[int]) -> tuple[dict, set]:
    """Each item's rank in the queue, and the per-frame items holding an edited frame (sorted
    ``edited``). A per-frame item's rank is how many frames its own lie from the nearest edited
    one; an item an edited frame's chain needs ranks with the nearest item needing it (the window
    halo, the previous segment, the static outputs); whole-take items rank last unless such an item
    needs them. Without edited frames every item ranks 0: the plan's order."""
    if not edited:
        return dict.fromkeys(plan.items, 0), set()
    rank = {i: _LAST if i[1] == STATIC or plan.nodes[i[0]].node.footprint.whole else _distance(it.frames, edited)
            for i, it in plan.items.items()}
    holding = {i for i, r in rank.items() if r == 0}
    for i in reversed(plan.items):  # an item's dependencies are planned before it
        for d in plan.items[i].deps:
            if d in rank and rank[i] < rank[d]:
                rank[d] = rank[i]
    return rank, holding


def _distance(frames: tuple[int, int], edited: list[int]) -> int:
    """How many frames [a, b) lie from the nearest of the sorted ``edited`` (0: it holds one)."""
    a, b = frames
    k = bisect.bisect_left(edited, a)
    after = edited[k] - (b - 1) if k < len(edited) else _LAST
    before = a - edited[k - 1] if k else _LAST
    return max(0, min(after, before))


@dataclass
class Queue:
    """Which planned items may start, and which first: an item is ready once every item it needs
    has finished; the ready ones start by rank (``ranks``: nearest an edited frame first), then in
    plan order (a heap of ``(rank, plan index)``); the items downstream of a failed one never
    become ready."""

    waiting: dict  # item -> how many of its dependencies have not finished
    dependents: dict  # item -> the items that need it
    order: dict  # item -> (its rank, its index in the plan)
    ready: list  # a heap of (rank, plan index, item)
    blocked: set = field(default_factory=set)

    @classmethod
    def of(cls, items: dict, rank: dict | None = None) -> "Queue":
        waiting = {i: sum(1 for d in it.deps if d in items) for i, it in items.items()}
        dependents: dict = {i: [] for i in items}
        for i, it in items.items():
            for d in it.deps:
                if d in items:
                    dependents[d].append(i)
        order = {i: (rank[i] if rank else 0, n) for n, i in enumerate(items)}
        ready = [(*order[i], i) for i, n in waiting.items() if n == 0]
        heapq.heapify(ready)
        return cls(waiting, dependents, order, ready)

    def pop(self):
        """The ready item to start next."""
        return heapq.heappop(self.ready)[-1]

    def finished(self, i) -> None:
        for j in self.dependents[i]:
            self.waiting[j] -= 1
            if self.waiting[j] == 0 and j not in self.blocked:
                heapq.heappush(self.ready, (*self.order[j], j))

    def failed(self, i) -> None:
        stack = list(self.dependents[i])
        while stack:
            j = stack.pop()
            if j not in self.blocked:
                self.blocked.add(j)
                stack.extend(self.dependents[j])


@dataclass
class JournalWatch:
    """The journal read again while a run goes on (at most every ``every`` seconds, or at once when
    asked): a new plan (``build(journal)``) when it took an entry that changes the edits some item
    of the run's plan reads; None when it took none, or none that matters, or the new plan has other
    items (``--frames``, where a new keyframe changes what the frames need: the next run's)."""

    journal: Journal
    build: Callable[[Journal], plan_mod.Plan]
    every: float = _JOURNAL_SECONDS
    checked: float = field(default_factory=time.monotonic)

    def new_plan(self, plan: plan_mod.Plan, at_once: bool = False) -> plan_mod.Plan | None:
        if not at_once and time.monotonic() - self.checked < self.every:
            return None
        self.checked = time.monotonic()
        if not self.journal.read_new():
            return None
        new = self.build(self.journal)
        if new.items.keys() != plan.items.keys() or all(
                new.nodes[n].journal_digests == np_.journal_digests for n, np_ in plan.nodes.items()):
            return None
        return new


@dataclass
class Loop:
    """One run's items through an executor: cached ones skipped, the rest submitted a few more
    than there are workers at a time (``window``), each result recorded (or retried, or its dependents
    blocked) as it comes back. The ready items start nearest the frames the journal changed first
    (``Queue``, ``ranks``). An edit made while the run goes on takes over the work still pending:
    when the journal takes one that changes what items read, the loop starts nothing more, lets
    what is in flight come back, and goes on with a new plan, through which every item passes again
    (those this run finished that the edit does not reach are cached, without counting again).
    Before the items of a plan whose edited frames changed, those frames are computed alone as far
    down the graph as that is exact (``first``, ``front``).

    An item is named by its key in ``plan.items``, ``(node, chunk)``. The state, and who changes it:

    - ``store``, ``ex`` (what ``executors.make`` gives: ``submit(fn, *args)`` and
      ``wait(futures)``), ``out_dir``, ``force``, ``keep_going``, ``explain``, ``bars``, ``warn``,
      ``retries``, ``watch`` (a ``JournalWatch``, or None), ``on_event``, ``started`` (the run's
      ``time.perf_counter()`` at its start): the run's, given and never changed.
    - ``plan``: the plan the items run on; given, and replaced by ``take_over``.
    - ``next_plan``: the plan of an edit made while the run goes on, from ``watch``, set by
      ``drain`` (which then starts nothing more) until ``run`` hands it to ``take_over``.
    - ``counted``: item -> what the summary counts it as (``"cached"`` or ``"ran"``, and whether
      it was computed in part); set by ``start`` and ``settle``, taken back by ``uncount`` when an
      item finished on an earlier plan runs again on the new one.
    - ``holding``: the per-frame items holding an edited frame not yet finished (``ranks``); set
      by ``queued``, ``finished`` removes each and, at the last, notes the time in the summary.
    - ``manifest``: the store's record of completed items; ``start`` forgets the record of an item
      it submits, ``settle`` records each item that succeeded, ``run`` flushes it now and then.
    - ``summary``: the counts the run returns; ``start`` counts the cached and partial items and the
      warnings they recorded, ``settle`` the items that ran, were computed again or failed, their
      seconds, warnings and failures, ``run`` the items never run.
    - ``queue``: which items may start (``Queue``, made by ``queued``); ``drain`` takes the ready
      ones, ``finished`` releases an item's dependents, ``settle`` blocks those of a failed item.
    - ``inflight``: future -> item, for what the executor holds; ``submit`` adds, ``run`` removes
      what the executor gives back.
    - ``keys``: item -> (its cache key, what it read), from ``start`` (or ``submit_when_readable``
      for a dropped item computed again) until ``settle`` records it; ``submit`` sends what it reads.
    - ``attempts``: item -> how many times it was submitted; set to 1 when first submitted, raised
      by ``settle`` at each retry.
    - ``held``: item -> the dropped items it waits on to be computed again; ``submit_when_readable``
      sets it, ``settle`` removes each that comes back (and submits the item when none is left) or
      the whole entry when one fails.
    - ``recomputing``: dropped item computed again -> the items held for it; ``submit_when_readable``
      adds, ``settle`` removes when it comes back or fails.
    - ``parts``: item -> (the runs of its frames computed again, its outputs' digests as stored),
      for an item computed in part; ``start`` sets it, ``kept_warnings`` takes it when it succeeds.
    - ``lasts``: item -> the record of its last run as it was before this one; ``start`` sets it,
      ``settle`` (through ``kept_warnings`` on success) removes it.
    - ``edited``: the frames whose journal edits changed since the items reading them last ran, on
      the plan, and ``chain``: the items holding them and those they need (rank 0, ``ranks``); set
      by ``queued``, read by ``first``.
    - ``firsts``: item -> its frames ``first`` computed alone this run, whose warnings the summary
      counts as new when the item keeps them; set by ``computed_alone``, read by ``kept_warnings``.
    - ``stop``: set by ``settle`` at a failure without ``keep_going``; then ``drain`` starts nothing
      more and waits for what is in flight.
    """

    plan: plan_mod.Plan
    store: Store
    manifest: Manifest
    ex: object
    out_dir: str
    force: set
    keep_going: bool
    explain: Callable[[str], None] | None
    bars: "Progress"
    warn: Callable[[str], None] | None
    retries: int
    watch: JournalWatch | None = None
    on_event: Callable[[RunEvent], None] | None = None
    started: float = field(default_factory=time.perf_counter)
    summary: RunSummary = None
    queue: Queue = None
    next_plan: plan_mod.Plan | None = None
    counted: dict = field(default_factory=dict)
    holding: set = field(default_factory=set)
    inflight: dict = field(default_factory=dict)
    keys: dict = field(default_factory=dict)
    attempts: dict = field(default_factory=dict)
    held: dict = field(default_factory=dict)
    recomputing: dict = field(default_factory=dict)
    parts: dict = field(default_factory=dict)
    lasts: dict = field(default_factory=dict)
    edited: list = field(default_factory=list)
    chain: set = field(default_factory=set)
    firsts: dict = field(default_factory=dict)
    stop: bool = False

    def __post_init__(self):
        self.summary = RunSummary({n: NodeSummary() for n, np_ in self.plan.nodes.items() if np_.items})
        self.queue = self.queued(self.plan)

    def run(self) -> RunSummary:
        while True:
            self.first()
            self.drain()
            if self.stop or self.summary.failures or self.watch is None:
                break
            plan = self.next_plan or self.watch.new_plan(self.plan, at_once=True)
            if plan is None:
                break
            self.take_over(plan)
        self.manifest.flush()
        nodes = self.summary.nodes.values()
        self.summary.not_run = len(self.plan.items) - sum(n.ran + n.cached + n.failed for n in nodes)
        return self.summary

    def drain(self) -> None:
        """Start the ready items, a few more than there are workers at a time, and record what
        comes back, until none is left, or until an edit made meanwhile waits (``next_plan``) and
        nothing is in flight."""
        last_flush = time.monotonic()
        self.next_plan = None
        while self.queue.ready or self.inflight:
            while self.queue.ready and len(self.inflight) < self.window() and not self.stop and self.next_plan is None:
                self.start(self.queue.pop())
            if not self.inflight:
                break
            for fut in self.ex.wait(list(self.inflight)):
                self.settle(self.inflight.pop(fut), fut)
            if time.monotonic() - last_flush > _FLUSH_SECONDS:
                self.manifest.flush()
                last_flush = time.monotonic()
            if self.next_plan is None and self.watch is not None:
                self.next_plan = self.watch.new_plan(self.plan)

    def window(self) -> int:
        """How many items the executor may hold at once. The serial executor computes an item as it
        is handed it: one, so that each item starts by its rank once the one before is recorded. A
        pool: twice its workers, so that none idles while the driver records a result, but only one
        beyond them while items holding an edited frame are pending, so that the next item of their
        chain queues behind no more than one other."""
        if isinstance(self.ex, executors_mod.SerialExecutor):
            return 1
        workers = max(1, getattr(self.ex, "workers", 1))
        return workers + 1 if self.holding else 2 * workers

    def queued(self, plan: plan_mod.Plan) -> Queue:
        """The queue of a plan's items, ranked by the frames whose journal edits changed since the
        items reading them last ran (``edited``, and the items their chain needs: ``chain``); the
        items holding them are what the summary's ``edited_frames_done_seconds`` waits for."""
        edited = plan_mod.edited_frames(plan, self.manifest)
        rank, holding = ranks(plan, edited)
        self.edited, self.chain = edited, {i for i, r in rank.items() if r == 0} if edited else set()
        self.holding |= holding  # with those an earlier plan of this run left pending
        if self.holding:
            self.summary.edited_frames = sorted(set(self.summary.edited_frames) | set(edited))
            self.summary.edited_frames_done_seconds = None
        return Queue.of(plan.items, rank)

    def take_over(self, plan: plan_mod.Plan) -> None:
        """Go on with the plan of an edit made while the run went on (nothing is in flight)."""
        self.plan = plan
        self.queue = self.queued(plan)
        self.summary.replanned += 1
        if self.explain is not None:
            self.explain(f"the journal changed during the run (frames {plan_mod.frame_spans(self.edited)}): the "
                         "items still pending, and those done that the edit reaches, run on a new plan")
        self.event("replanned", frames=tuple(self.edited))

    def first(self) -> None:
        """Compute the edited frames alone ahead of their items, as far down the graph as that is
        exact (``front``), each item's recorded and told to ``on_event`` as it comes back."""
        for it, frames in front.steps(self.plan, self.chain, self.manifest, self.store, Path(self.out_dir),
                                      self.force, self.edited):
            if self.computed_alone(it, frames):
                self.summary.edited_frames_first_seconds = self.event(EDITED_FRAMES_FIRST, it.id, tuple(frames))

    def computed_alone(self, it: plan_mod.PlannedItem, frames: list[int]) -> bool:
        """Compute an item's ``frames`` alone and record the item with them (``front``); False when
        that failed (then the item has no record, and the run computes it whole)."""
        i, st = it.id, self.manifest.node(it.node)
        rec = st.items[it.chunk]
        parts = [(f, f + 1) for f in frames]
        reads = front.first_reads(self.plan, it, rec, frames, self.manifest)
        task = task_for(self.plan, it, self.out_dir, (parts, st.outputs(range(*it.frames))))
        if self.explain is not None:
            self.explain(f"{it.label()}: computing edited frames {plan_mod.frame_spans(frames)} alone first")
        self.manifest.invalidate([i])
        fut = self.ex.submit(workitem.run, task, self.store.location)
        while not self.ex.wait([fut]):
            pass
        res = _result(fut, it)
        if not res.ok:
            _log_failure(self.store, it, res)
            self.say(f"{it.label()}: computing edited frames {plan_mod.frame_spans(frames)} alone failed "
                     f"({res.error}): the run computes the whole item")
            return False
        warnings = warnings_record.kept(rec.warnings, parts) + res.warnings
        self.manifest.done(it.node, it.chunk, front.first_key(reads), it.frames, res.digests, reads, {}, rec.ended,
                           [w.to_json() for w in warnings])
        self.manifest.flush()
        self.summary.nodes[it.node].first += len(frames)
        self.firsts[i] = sorted(set(self.firsts.get(i, ())) | set(frames))
        return True

    def nothing_left(self, i, it: plan_mod.PlannedItem, rec: ItemRecord, key: str, reads: dict) -> None:
        """A stale item whose every frame whose reads changed was computed alone first: recorded
        under its key as the store holds it, with nothing more computed."""
        st = self.manifest.node(it.node)
        if self.explain is not None:
            self.explain(f"{it.label()}: every frame whose reads changed was computed alone first: nothing left")
        self.manifest.done(it.node, it.chunk, key, it.frames, st.outputs(range(*it.frames)), reads, rec.files,
                           rec.ended, rec.warnings)
        new, old = self.raised_first(i, [warnings_record.NodeWarning.from_json(w) for w in rec.warnings])
        self.summary.warnings += warnings_record.of_item(it.node, it.chunk, it.frames, new)
        self.summary.recorded += warnings_record.of_item(it.node, it.chunk, it.frames, old)
        ns = self.summary.nodes[it.node]
        ns.ran += 1
        ns.partial += 1
        self.counted[i] = ("ran", True)
        self.summary.ran_items.append(i)
        self.finished(i)

    def start(self, i) -> None:
        """Count the item as cached if it is fresh (once: an item finished on an earlier plan of
        this run is not counted again); else forget its old record and submit it."""
        it = plan_mod.as_run(self.plan.items[i], self.manifest)
        key, reads = plan_mod.item_key(self.plan, it, self.manifest)
        rec = self.manifest.node(it.node).items.get(it.chunk)
        fresh_key = rec is not None and rec.key == key
        forced = it.node in self.force and i not in self.counted  # forced once a run
        if not forced and fresh_key and rec.files_intact(Path(self.out_dir)):
            if i in self.counted:
                self.finished(i, again=True)
                return
            self.summary.nodes[it.node].cached += 1
            self.summary.recorded += warnings_record.of_item(it.node, it.chunk, rec.frames, rec.warnings)
            self.counted[i] = ("cached", False)
            self.finished(i)
            return
        if i in self.counted:
            self.uncount(i)
        parts = None if forced or fresh_key else self.partial(it, rec, reads)
        if parts == []:
            self.nothing_left(i, it, rec, key, reads)
            return
        if rec is not None and not forced:
            self.lasts[i] = rec
        if self.explain is not None:
            why = ("forced (--force)" if forced else "an output file is missing or was changed" if fresh_key else
                   plan_mod.why_stale(self.plan, it, self.manifest, reads))
            if parts:
                kept = len(range(*it.frames)) - sum(b - a for a, b in parts)
                why += (f"; computing frames {plan_mod.frame_spans(f for a, b in parts for f in range(a, b))} "
                        f"again, keeping the other {kept}")
            self.explain(f"{it.label()}: {why}")
        if parts:
            st = self.manifest.node(it.node)
            self.parts[i] = parts, st.outputs(range(*it.frames))
            self.summary.nodes[it.node].partial += 1
        self.manifest.invalidate([i])
        self.keys[i] = (key, reads)
        self.attempts[i] = 1
        self.submit_when_readable(i)

    def partial(self, it, rec, reads) -> list[tuple[int, int]] | None:
        """The runs of a stale item's frames that must be computed again, when the rest of it can
        be kept as stored (it has a record, writes no files, and its outputs are not dropped)."""
        if rec is None or rec.files or retention.is_dropped(self.store, self.plan, it):
            return None
        return plan_mod.partial(self.plan, it, rec.reads, reads, self.manifest)

    def submit_when_readable(self, i) -> None:
        """Submit an item, or first the dropped items it reads (computed again, each once)."""
        it = self.plan.items[i]
        missing = [d for d in it.deps if d in self.plan.items and d not in self.recomputing
                   and retention.is_dropped(self.store, self.plan, self.plan.items[d])]
        waiting_on = missing + [d for d in it.deps if d in self.recomputing]
        if not waiting_on:
            self.submit(i)
            return
        self.held[i] = set(waiting_on)
        for d in waiting_on:
            self.recomputing.setdefault(d, []).append(i)
        for d in missing:
            if self.explain is not None:
                self.explain(f"{self.plan.items[d].label()}: computed again for {it.label()} (its outputs were "
                             "dropped: keep: false)")
            self.keys[d] = plan_mod.item_key(self.plan, plan_mod.as_run(self.plan.items[d], self.manifest),
                                             self.manifest)
            self.attempts[d] = 1
            self.submit_when_readable(d)

    def uncount(self, i) -> None:
        """Take back what the summary counts for an item finished on an earlier plan of this run,
        which the new one runs again."""
        kind, part = self.counted.pop(i)
        ns = self.summary.nodes[i[0]]
        if kind == "cached":
            ns.cached -= 1
        else:
            ns.ran -= 1
            self.summary.ran_items.remove(i)
        ns.partial -= part
        self.summary.warnings = [w for w in self.summary.warnings if (w.node, w.chunk) != i]
        self.summary.recorded = [w for w in self.summary.recorded if (w.node, w.chunk) != i]
        self.bars.step(i, -1)

    def submit(self, i) -> None:
        task = task_for(self.plan, plan_mod.as_run(self.plan.items[i], self.manifest), self.out_dir,
                        self.parts.get(i), self.lasts.get(i), self.keys[i][1])
        self.event("started", i)
        self.inflight[self.ex.submit(workitem.run, task, self.store.location)] = i

    def finished(self, i, again: bool = False) -> None:
        """An item is done (or, ``again``, found on a later plan as this run left it): release what
        needs it."""
        if not again:
            self.bars.step(i)
        self.queue.finished(i)
        self.event("finished", i)
        if i in self.holding:
            self.holding.discard(i)
            if not self.holding:
                self.summary.edited_frames_done_seconds = self.event(EDITED_FRAMES_DONE,
                                                                     frames=tuple(self.summary.edited_frames))

    def event(self, kind: str, item=None, frames: tuple[int, ...] = ()) -> float:
        """Tell ``on_event`` (if any) what happened now: the seconds since the run started."""
        seconds = time.perf_counter() - self.started
        if self.on_event is not None:
            self.on_event(RunEvent(kind, seconds, item, frames))
        return seconds

    def settle(self, i, fut) -> None:
        """Record what came back: done, run again (a retry), or failed."""
        it = self.plan.items[i]
        ns = self.summary.nodes[it.node]
        res = _result(fut, it)
        ns.seconds += res.seconds
        self.summary.compute_seconds += res.compute_seconds
        for w in res.warnings:
            self.say(f"{it.label()}: {w.line()}")
        if res.ok and i in self.recomputing:
            key, reads = self.keys.pop(i)  # the same record, unless the node is not deterministic
            self.manifest.done(it.node, it.chunk, key, it.frames, res.digests, reads, res.files, res.ended,
                               [w.to_json() for w in res.warnings])
            self.raised_anew(it, res.warnings)
            retention.restored(self.store, self.plan, it)
            ns.recomputed += 1
            for j in self.recomputing.pop(i):
                self.held[j].discard(i)
                if not self.held[j]:
                    del self.held[j]
                    self.submit(j)
        elif res.ok:
            key, reads = self.keys.pop(i)
            self.counted[i] = ("ran", i in self.parts)
            kept_new, kept_old = self.kept_warnings(i)
            for w in kept_new:
                self.say(f"{it.label()}: {w.line()}")
            self.summary.warnings += warnings_record.of_item(it.node, it.chunk, it.frames, kept_new + res.warnings)
            self.summary.recorded += warnings_record.of_item(it.node, it.chunk, it.frames, kept_old)
            self.manifest.done(it.node, it.chunk, key, it.frames, res.digests, reads, res.files, res.ended,
                               [w.to_json() for w in kept_new + kept_old + res.warnings])
            if self.explain is not None and res.ended is not None and res.ended > it.frames[0]:
                self.explain(f"{it.label()}: ended its segment at frame {res.ended}: the items after it read no "
                             "keyframe before them, and are cached where their own frames did not change")
            if retention.is_dropped(self.store, self.plan, it):
                retention.restored(self.store, self.plan, it)
            ns.ran += 1
            self.summary.ran_items.append(i)
            self.finished(i)
        elif self.attempts[i] <= self.retries and not self.stop:
            _log_failure(self.store, it, res)
            self.say(f"{it.label()}: attempt {self.attempts[i]} failed ({res.error}): running it again")
            self.attempts[i] += 1
            self.submit(i)
        else:
            ns.failed += i not in self.recomputing  # a dropped item that failed to come back counted as cached
            tries = f" (after {self.attempts[i]} attempts)" if self.attempts[i] > 1 else ""
            self.summary.failures.append(f"{it.label()}: {res.error}{tries}")
            _log_failure(self.store, it, res)
            self.queue.failed(i)
            self.lasts.pop(i, None)
            for j in self.recomputing.pop(i, ()):  # what waited on a dropped item that failed to come back
                if self.held.pop(j, None) is None:
                    continue  # already failed for another of the items it waited on
                self.summary.nodes[j[0]].failed += 1
                self.summary.failures.append(f"{self.plan.items[j].label()}: reads {it.label()}, whose dropped "
                                             "outputs could not be computed again")
                self.queue.failed(j)
            self.stop = self.stop or not self.keep_going

    def raised_anew(self, it: plan_mod.PlannedItem, warnings: list[warnings_record.NodeWarning]) -> None:
        """A reused item computed again (its outputs had been dropped): the warnings it raised now
        are this run's, in place of those recorded with it that the summary listed as reused."""
        self.summary.recorded = [w for w in self.summary.recorded if (w.node, w.chunk) != (it.node, it.chunk)]
        self.summary.warnings += warnings_record.of_item(it.node, it.chunk, it.frames, warnings)

    def kept_warnings(self, i) -> tuple[list[warnings_record.NodeWarning], list[warnings_record.NodeWarning]]:
        """The warnings of the frames a partly computed item kept (none for an item computed whole):
        those of its frames computed alone first this run (new), and the others."""
        parts = self.parts.pop(i, None)
        last = self.lasts.pop(i, None)
        return self.raised_first(i, warnings_record.kept(last.warnings, parts[0]) if parts and last else [])

    def raised_first(self, i, warnings: list[warnings_record.NodeWarning]) -> tuple[list, list]:
        """Of an item's recorded warnings, those its frames computed alone this run raised (about
        those frames, or about the item when some were: its own record then holds no older ones),
        and the others."""
        firsts = set(self.firsts.get(i, ()))
        new, old = [], []
        for w in warnings:
            (new if w.frame in firsts or (w.frame is None and firsts) else old).append(w)
        return new, old

    def say(self, message: str) -> None:
        if self.warn is not None:
            self.warn(message)
