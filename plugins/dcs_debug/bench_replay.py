"""The farm past this machine, by replay: a long take's work items on hundreds of Dask workers.

A real farm of 256 workers cannot be had here, but most of what limits one is the engine's, not
the nodes': planning, cache checks, the manifest, the store's metadata, the driver's loop and the
Dask scheduler. So the replay keeps all of those and drops only the compute:

1. The demo graph (graphs/demo.yaml: the capture graph filmed by the synthetic rig) runs on two
   short takes (each node one item on either), and each node's item is given a fixed cost and a
   cost a frame, the straight line through its two runs' seconds (a node whose outputs are all
   static, the placement, costs its seconds once).
2. The farm's graph is the demo with graphs/farm.yaml's overrides (the tracker restarting every
   10 s of take, so that its segments run in parallel). Each of its nodes becomes a ``debug.stand_in`` with its footprint, its keyframes
   and its edges (per-frame or static as the real edge is), whose item sleeps its fixed cost and
   the cost of the frames it computes, divided by ``compression`` (the take played faster than life).
3. That graph runs on a long take through ``dcsflow.run`` on a LocalCluster of many threads (the
   workers: sleeping threads need no cores), with the driver in a fresh process.

What it reports: the engine's own cost per item (the driver's CPU time, and the worker's time
beyond the sleep, per item), the workers' idle share (one less the slept time over workers times
wall time), the critical path (the longest chain of items through the dependencies: no farm is
faster), the driver's peak memory, and the wall time a real farm of that size would take
(the replay's wall times ``compression``: an over-estimate, as the engine's costs do not shrink
with the sleeps).

What it assumes: items cost what the demo's items cost (capture.images reading a take folder is
cheaper than the synthetic rig's rendering, which is what the replay's source costs); the store's
traffic is a float a frame per node (the engine's metadata and manifest traffic is real, the bulk
data's is not); an item's time is a fixed part and a part that grows with its frames, as on the two
short takes (whole-take exporters' with the take's length).
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path

import yaml

import dcsflow
from dcsflow import Benchmark, Figure, StaticSpec, at_most, run_measured

from .standin import FRAME_INPUTS, STATIC_INPUTS

#: the key of a node's static item
STATIC = -1

DEMO = Path(__file__).resolve().parents[2] / "graphs" / "demo.yaml"
#: what a farm changes in the capture graph (the tracker's restarts), applied to the demo
FARM = DEMO.with_name("farm.yaml")

#: frames an item: the engine's default (a second of a take at 25 fps)
FRAME_CHUNK = 25

#: the synthetic performance: the demo's subject, which a real take does not have
SUBJECT = "performance"


def measured_costs(takes: tuple[int, int], folder: Path) -> dict[str, float]:
    """Seconds of each node of the demo on takes of ``takes`` frames (serial, each in a process of
    its own; both shorter than a chunk, so that each node runs one item): a frame, under the node's
    id, and an item's fixed part, under ``'<id>:item'`` (the line through the two, neither below 0);
    a node whose outputs are all static: its seconds on the longer take, under ``'<id>:static'``."""
    short, long = takes
    seconds = [_seconds(frames, folder / f"demo{frames}") for frames in takes]
    g = dcsflow.load_graph(DEMO)
    costs = {}
    for node, s_long in seconds[1].items():
        if _all_static(g.nodes[node]):
            costs[f"{node}:static"] = s_long
            continue
        costs[node] = max(0.0, (s_long - seconds[0][node]) / (long - short))
        costs[f"{node}:item"] = max(0.0, s_long - costs[node] * long)
    return costs


def _seconds(frames: int, folder: Path) -> dict[str, float]:
    """Each node's seconds in the demo on a ``frames``-frame take."""
    folder.mkdir()
    graph = folder / "demo.yaml"
    graph.write_text(yaml.safe_dump({"dcsflow": 1, "extends": str(DEMO),
                                     "override": {SUBJECT: {"params": {"frames": frames}}}}))
    return {node: s.seconds for node, s in run_measured(graph, folder / "demo.dcs").summary.nodes.items()}


def farm_demo(folder: Path) -> Path:
    """The demo graph with the farm's overrides, as an overlay written into ``folder``."""
    path = folder / "farm_demo.yaml"
    override = yaml.safe_load(FARM.read_text())["override"]
    path.write_text(yaml.safe_dump({"dcsflow": 1, "extends": str(DEMO), "override": override}))
    return path


def _all_static(bound) -> bool:
    return all(isinstance(spec, StaticSpec) for spec in bound.specs.values())


def _edges(graph, node: str) -> tuple[list[str], list[str]]:
    """The nodes ``node`` reads per frame, and those it reads a static output of (a node can be in both)."""
    framed, static = [], []
    for ref in graph.nodes[node].decl.inputs.values():
        up, port = ref.split(".", 1)
        if up == SUBJECT:
            continue
        target = static if isinstance(graph.nodes[up].specs[port], StaticSpec) else framed
        if up not in target:
            target.append(up)
    return framed, static


def _footprint_params(bound, frames: int) -> dict:
    fp = bound.footprint
    params = {"footprint": fp.name}
    if fp.name == "window":
        params["halo"] = fp.halo
    elif fp.name == "reference":
        params["reference"] = list(fp.frames)
    elif fp.name in ("segmented", "outward"):
        if fp.name == "outward" and fp.anchor != 0:  # outward from frame 0 is segmented; from another frame is not
            raise ValueError(f"{bound.id}: the replay stands in for an outward footprint from frame 0 only "
                             f"(its anchor is frame {fp.anchor})")
        params["footprint"] = "segmented"
        params["keyframes"] = [k for k in bound.node.keyframes(bound.params) if k < frames]
    return params


def replay_graph(g, costs: dict[str, float], frames: int, compression: float, frame_chunk: int) -> dict:
    """A graph's shape (the loaded demo or farm demo) as a graph of stand-ins (plain data for YAML):
    every node but the synthetic subject, its item sleeping its measured time over ``compression``."""
    nodes = []
    for node, bound in g.nodes.items():
        if node == SUBJECT:
            continue
        framed, static = _edges(g, node)
        if len(framed) > FRAME_INPUTS or len(static) > STATIC_INPUTS:
            raise ValueError(f"node '{node}' reads more nodes than a stand-in takes")
        params = _footprint_params(bound, frames) | {
            "frames": frames,
            "ms_per_frame": 1000 * costs.get(node, 0.0) / compression,
            "ms_per_item": 1000 * costs.get(f"{node}:item", 0.0) / compression,
            "static_ms": 1000 * costs.get(f"{node}:static", 0.0) / compression}
        inputs = {f"x{i}": f"{up}.y" for i, up in enumerate(framed)}
        inputs |= {f"s{i}": f"{up}.static" for i, up in enumerate(static)}
        nodes.append({"id": node, "type": "debug.stand_in", "params": params, "inputs": inputs})
    return {"dcsflow": 1, "frame_chunk": frame_chunk, "nodes": nodes}


def critical_path(graph: dict) -> tuple[float, float]:
    """The longest chain of a replay graph's item sleeps through what each item needs, and the sum
    of every item's sleep, in seconds: the items and their needs as the footprints define them
    (docs/graphs.md), worked out here from the graph's plain data, not by the engine's planner."""
    chunk, costs, needs = graph["frame_chunk"], {}, {}
    for node in graph["nodes"]:
        p, n = node["params"], node["params"]["frames"]
        framed = [ref.split(".")[0] for port, ref in node["inputs"].items() if port.startswith("x")]
        static = [ref.split(".")[0] for port, ref in node["inputs"].items() if port.startswith("s")]
        costs[(node["id"], STATIC)] = p["static_ms"] / 1000
        needs[(node["id"], STATIC)] = [(u, p.get("static_frame", 0) // chunk) for u in framed] + [(u, STATIC) for u in static]
        whole = p["footprint"] == "whole"
        for a in ([0] if whole else range(0, n, chunk)):
            b = n if whole else min(n, a + chunk)
            key = (node["id"], a // chunk)
            costs[key] = (p["ms_per_item"] + p["ms_per_frame"] * (b - a)) / 1000
            needs[key] = [(node["id"], STATIC)] + [(u, STATIC) for u in static] + [
                (u, c) for u in framed for c in _chunks_read(p, a, b, n, chunk)]
            if p["footprint"] == "segmented" and a not in p["keyframes"] and a > 0:
                needs[key].append((node["id"], a // chunk - 1))
    finish: dict = {}
    for key in _dependency_order(needs):
        finish[key] = costs[key] + max((finish[d] for d in needs[key]), default=0.0)
    return max(finish.values(), default=0.0), sum(costs.values())


def _chunks_read(params: dict, a: int, b: int, n: int, chunk: int) -> list[int]:
    """The chunks of a per-frame input that an item over frames [a, b) reads, by its footprint."""
    kind = params["footprint"]
    if kind == "whole":
        return list(range(0, (n + chunk - 1) // chunk))
    frames = {a, b - 1}
    if kind == "window":
        frames = {max(0, a - params["halo"]), min(n - 1, b - 1 + params["halo"])}
    elif kind == "reference":
        frames |= set(params["reference"])
    elif kind == "segmented":
        frames |= {max([k for k in params["keyframes"] if k <= a], default=0)}
    lo, hi = min(frames) // chunk, max(frames) // chunk
    return sorted(set(range(a // chunk, (b - 1) // chunk + 1)) | {f // chunk for f in frames}
                  | (set(range(lo, hi + 1)) if kind == "window" else set()))


def _dependency_order(needs: dict) -> list:
    """The keys of ``needs`` (key -> the keys it needs), each after all it needs (Kahn's algorithm)."""
    waiting = {k: len(v) for k, v in needs.items()}
    dependents: dict = {k: [] for k in needs}
    for k, v in needs.items():
        for d in v:
            dependents[d].append(k)
    ready = [k for k, n in waiting.items() if n == 0]
    order = []
    while ready:
        k = ready.pop()
        order.append(k)
        for j in dependents[k]:
            waiting[j] -= 1
            if waiting[j] == 0:
                ready.append(j)
    return order


def replay(graph_path: Path, store: Path, threads: int, processes: int) -> dict:
    """The graph run by the driver in a fresh process on a LocalCluster of ``processes`` worker
    processes with ``threads`` threads in all: its figures."""
    from dask import distributed
    per_process = max(1, threads // processes)
    with distributed.LocalCluster(n_workers=processes, threads_per_worker=per_process, processes=True,
                                  dashboard_address=None) as cluster, _PeakMemory() as workers_memory:
        t0 = time.perf_counter()
        got = run_measured(graph_path, store, executor="dask", scheduler=cluster.scheduler_address)
        wall = time.perf_counter() - t0
    path, slept = critical_path(yaml.safe_load(graph_path.read_text()))
    items = got.summary.ran
    workers = per_process * processes
    return {"workers": workers, "items": items, "wall": wall, "driver_seconds": got.summary.seconds,
            "driver_cpu_ms": 1000 * got.cpu_seconds / items,
            "worker_overhead_ms": 1000 * max(0.0, got.summary.compute_seconds - slept) / items,
            "idle": 1 - slept / (workers * got.summary.seconds), "critical": path, "slept": slept,
            "peak_mb": got.peak_mb, "processes": processes, "workers_peak_gb": workers_memory.peak / 2**30}


class _PeakMemory:
    """The peak, in bytes, of the resident memory of this process's children (the cluster's worker
    processes and their nannies; the driver's own process is measured apart), sampled twice a second."""

    def __init__(self):
        self.peak, self._done = 0, threading.Event()

    def __enter__(self):
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._done.set()
        self._thread.join()

    def _sample(self):
        import psutil  # Dask's own dependency, as the cluster is
        me = psutil.Process()
        while not self._done.wait(0.5):
            total = 0
            for child in me.children(recursive=True):
                try:
                    total += child.memory_info().rss
                except psutil.Error:  # gone meanwhile
                    pass
            self.peak = max(self.peak, total)


#: item threads a worker process at most: Dask workers' threads share their process's GIL, so the
#: fewer a process the nearer the replay comes to a farm's one thread a process (memory permitting:
#: each process holds the engine and the plugins)
THREADS_A_PROCESS = 16

#: the take is played this many times faster than life at least, and faster still where its critical
#: path, or its work over the fewer workers, would last longer than REPLAY_SECONDS (the faster, the more the engine's costs weigh: the
#: idle share measured is an upper bound of a real farm's; much faster, and the engine's work for
#: 256 workers' items would no longer fit in this machine's cores within the sleeps)
MIN_COMPRESSION = 4.0
REPLAY_SECONDS = 240.0

#: the farms replayed: their workers
WORKERS = (64, 256)


def farm(quick: bool):
    frames, measured_takes = (1500, (2, 4)) if quick else (15_000, (5, 10))
    figures = []
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        costs = measured_costs(measured_takes, folder)
        farm_graph = dcsflow.load_graph(farm_demo(folder))
        real_path, real_work = critical_path(replay_graph(farm_graph, costs, frames, 1.0, FRAME_CHUNK))
        compression = max(MIN_COMPRESSION, max(real_path, real_work / min(WORKERS)) / REPLAY_SECONDS)
        graph = folder / "replay.yaml"
        graph.write_text(yaml.safe_dump(replay_graph(farm_graph, costs, frames, compression, FRAME_CHUNK)))
        for threads in WORKERS:
            got = replay(graph, folder / f"replay{threads}.dcs", threads,
                         processes=max(min(8, threads), threads // THREADS_A_PROCESS))
            least_idle = 1 - (real_work / threads) / max(real_path, real_work / threads)
            name = f"{threads} workers, {frames} frames ({got['items']} items)"
            figures += [
                at_most(f"{name}: the engine's own cost an item (driver CPU + worker beyond its sleep)",
                        got["driver_cpu_ms"] + got["worker_overhead_ms"], 20.0, "ms"),
                Figure("  of it the driver's CPU / the worker's", f"{got['driver_cpu_ms']:.2f} / "
                       f"{got['worker_overhead_ms']:.2f}", "ms", "(for information)", True),
                at_most(f"{name}: the workers' idle share", 100 * got["idle"], 5.0, "%"),
                Figure("  the least any schedule leaves: the critical path / the work over the workers",
                       f"{100 * least_idle:.1f} % ({real_path:.0f} / {real_work / threads:.0f} s)", "",
                       "(for information)", True),
                at_most(f"{name}: the driver's peak memory", got["peak_mb"], 1536.0, "MB"),
                Figure(f"  the workers' peak memory ({got['processes']} processes of {threads // got['processes']} "
                       "threads, with their nannies)", round(got["workers_peak_gb"], 2), "GB", "(for information)", True),
                Figure(f"{name}: a real farm's wall time (the replay's, played {compression:.0f} times faster)",
                       round(got["driver_seconds"] * compression / 3600, 2), "h", "(projected)", True),
            ]
    return figures


BENCHMARKS = [
    Benchmark("engine.farm_replay", "a 15,000-frame take of the capture graph replayed on 64 and 256 Dask workers, "
              "each item's compute a sleep of its measured time", farm, covers=("dcsflow.engine",)),
]
