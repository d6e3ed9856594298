"""Benchmarks of the engine itself on the debug nodes: a no-op rerun, the time a work item costs
beyond its compute, and what a one-frame journal edit reruns."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import dcsflow
from dcsflow import Benchmark, Journal, Store, at_most


SIX_NODES = """\
dcsflow: 1
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 3}}}}
  - {{id: scaled, type: debug.scale, inputs: {{x: src.y}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 3}}, inputs: {{x: scaled.y}}}}
  - {{id: rel, type: debug.relative, inputs: {{x: smooth.y}}}}
  - {{id: acc, type: debug.cumulative, params: {{keyframes: {keyframes}}}, inputs: {{x: rel.y}}}}
  - {{id: both, type: debug.add, inputs: {{a: acc.y, b: scaled.y}}}}
"""


def _graph(tmp: Path, frames: int):
    path = tmp / "bench.yaml"
    # keyframes every 2 s, as a tracker segmented by a person's mark-up cadence would have
    path.write_text(SIX_NODES.format(frames=frames, keyframes=list(range(0, frames, 50))))
    return dcsflow.load_graph(path)


def _run(g, tmp: Path):
    return dcsflow.run(g, str(tmp / "bench.dcs"), str(tmp / "out"), progress=False)


def noop_rerun(quick: bool):
    frames = 2000 if quick else 10_000
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        g = _graph(tmp, frames)
        t0 = time.perf_counter()
        first = _run(g, tmp)
        full = time.perf_counter() - t0
        t0 = time.perf_counter()
        g = _graph(tmp, frames)  # a rerun starts from the file, as the CLI does
        again = _run(g, tmp)
        rerun = time.perf_counter() - t0
    assert again.ran == 0 and again.cached == first.ran
    return [at_most(f"no-op rerun, 6 nodes x {frames} frames ({first.ran} items)", rerun, 2.0, "s"),
            at_most("no-op rerun / full run", rerun / full, 1.0, "ratio")]


def overhead(quick: bool):
    frames = 2500 if quick else 10_000
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        g = _graph(tmp, frames)
        t0 = time.perf_counter()
        s = _run(g, tmp)
        wall = time.perf_counter() - t0
    per_item = (wall - s.compute_seconds) / s.ran * 1000
    return [at_most(f"engine overhead per work item ({s.ran} items, serial)", per_item, 5.0, "ms")]


#: a correction that rejoins what it corrects (debug.decay: a segmented node that ends its
#: segment), between a source and a window, as landmarks.retrack sits between a tracker and a filter
REJOINING = """\
dcsflow: 1
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 3}}}}
  - {{id: scaled, type: debug.scale, params: {{factor: 2.0}}, inputs: {{x: src.y}}}}
  - {{id: corrected, type: debug.decay, inputs: {{x: scaled.y}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 3}}, inputs: {{x: corrected.y}}}}
  - {{id: both, type: debug.add, inputs: {{a: smooth.y, b: scaled.y}}}}
"""


def _edited_share(tmp: Path, graph_text: str, frame: int) -> tuple[float, int, int]:
    """Percent of a graph's items a journal edit at ``frame`` reruns (and the two counts)."""
    path = tmp / "bench.yaml"
    path.write_text(graph_text)
    full = _run(dcsflow.load_graph(path), tmp)
    Journal(Store.open(str(tmp / "bench.dcs")).engine_dir).set("debug", frame, "y", [9.0, 9.0, 9.0])
    again = _run(dcsflow.load_graph(path), tmp)
    return 100.0 * again.ran / full.ran, again.ran, full.ran


def edit_one_frame(quick: bool):
    frames = 1000
    with tempfile.TemporaryDirectory() as d:
        share, ran, items = _edited_share(Path(d), SIX_NODES.format(frames=frames,
                                                                   keyframes=list(range(0, frames, 50))), 510)
    with tempfile.TemporaryDirectory() as d:
        rejoin, ran2, items2 = _edited_share(Path(d), REJOINING.format(frames=frames), 100)
    return [at_most(f"items rerun after editing frame 510 of {frames} ({ran} of {items})", share, 5.0, "%"),
            at_most(f"items rerun after editing frame 100 of {frames}, the correction rejoining ({ran2} of {items2})",
                    rejoin, 5.0, "%")]


BENCHMARKS = [
    Benchmark("engine.noop_rerun", "a rerun with nothing changed plans and finishes quickly", noop_rerun,
              covers=("dcsflow.engine",)),
    Benchmark("engine.overhead", "engine time per work item beyond the nodes' own compute", overhead,
              covers=("dcsflow.engine",)),
    Benchmark("engine.edit_one_frame", "a one-frame journal edit reruns only what reads that frame", edit_one_frame,
              covers=("dcsflow.engine",)),
]
