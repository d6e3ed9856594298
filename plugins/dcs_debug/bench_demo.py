"""Benchmark of the README's demo from scratch: its time and memory, what its store and exports
take a frame, ``dcsflow gc``, and the edit loop after a touch-up and a correction."""

from __future__ import annotations

import tempfile
from pathlib import Path

import dcsflow
from dcsflow import Benchmark, Figure, Journal, Store, at_most, run_measured

from .benchlib import DEMO, KEEPING_DEMO, per_frame_mb


def _edit_loop(graph: Path, store: Path, frames: int, frame: int, mm: float) -> dict:
    """Move landmark 2.1 by ``mm`` along x at ``frame`` (a journal edit, as dcsflow landmarks edit
    makes) and run the graph again in a fresh process: its seconds, items run, and how many frames
    after the edited one landmarks.retrack tracked again (its status: not the track's own). The
    edit is undone after, and the store run back to the track."""
    st = Store.open(str(store))
    labels = list(st.labels("landmarks", "landmarks"))
    xyz = st.read_frames("landmarks", "landmarks", range(frame, frame + 1))[0][labels.index("2.1")]
    Journal(st.engine_dir).set("landmarks", frame, "2.1", [float(xyz[0]) + mm, float(xyz[1]), float(xyz[2])])
    summary = run_measured(graph, store).summary
    status = Store.open(str(store), "r").read_frames("landmarks", "status", range(frame + 1, frames))
    Journal(st.engine_dir).undo()
    run_measured(graph, store)  # back to the track, for the next edit
    partial = sum(n.partial for n in summary.nodes.values())
    return {"frame": frame, "mm": mm, "seconds": summary.seconds, "ran": summary.ran, "partial": partial,
            "retracked": int((status[:, 0] != 0).sum())}


def demo(quick: bool):
    """The README's demo from scratch in a fresh process, its intermediates kept: its seconds, peak
    memory, the bytes its store and exports take a frame (and which nodes take the most bytes and
    the most seconds); then ``dcsflow gc`` by the demo's own graph, and the store a frame without
    its intermediates; then the edit loop: a touch-up (0.3 mm) and a correction (2 mm), each run
    again."""
    if not DEMO.exists():
        raise RuntimeError(f"{DEMO}: the demo graph is not there (a source checkout has it)")
    frames = 10 if quick else 50
    dropping = [n for n, b in dcsflow.load_graph(DEMO).nodes.items() if not b.decl.keep]
    with tempfile.TemporaryDirectory() as d:
        graph = Path(d) / "demo.yaml"
        graph.write_text(KEEPING_DEMO.format(demo=DEMO, frames=frames,
                                             keep="".join(f"  {n}:\n    keep: true\n" for n in dropping)))
        got = run_measured(graph, Path(d) / "demo.dcs")
        kept = per_frame_mb(Store.open(str(Path(d) / "demo.dcs"), "r"), frames)
        exported: dict[str, float] = {}  # MB a frame by the output folder's entry (a file or an exporter's folder)
        for f in (Path(d) / "out").rglob("*"):
            if f.is_file():
                top = f.relative_to(Path(d) / "out").parts[0]
                exported[top] = exported.get(top, 0.0) + f.stat().st_size / frames / 1e6
        exports = sum(exported.values())
        graph.write_text(graph.read_text().replace("keep: true", "keep: false"))
        dcsflow.collect(dcsflow.load_graph(graph), str(Path(d) / "demo.dcs"))
        dropped = per_frame_mb(Store.open(str(Path(d) / "demo.dcs"), "r"), frames)
        touch_up = _edit_loop(graph, Path(d) / "demo.dcs", frames, min(30, frames - 5), 0.3)
        correction = _edit_loop(graph, Path(d) / "demo.dcs", frames, min(10, frames - 5), 2.0)
    largest = sorted(kept.items(), key=lambda kv: -kv[1])[:6]
    slowest = sorted(got.summary.nodes.items(), key=lambda kv: -kv[1].seconds)[:6]
    items = got.summary.ran
    return [
        at_most(f"a {touch_up['mm']} mm edit of landmark 2.1 at frame {touch_up['frame']}: the run after it",
                touch_up["seconds"], 10.0, "s"),
        at_most("  frames tracked again after the edited one", touch_up["retracked"], 5, "frames"),
        Figure(f"  items run ({touch_up['ran']} of {items}), of them computing only some frames", touch_up["partial"],
               "items", "(for information)", True),
        Figure(f"a {correction['mm']} mm correction at frame {correction['frame']}: the run after it",
               round(correction["seconds"], 1), "s", "(for information)", True),
        Figure("  frames tracked again after the edited one", correction["retracked"], "frames", "(for information)",
               True),
        at_most(f"demo, {frames} frames from scratch", got.summary.seconds, 120.0 * frames / 50, "s"),
        at_most("its store a frame, intermediates kept", sum(kept.values()), 5.0, "MB"),
        at_most(f"its store a frame, {', '.join(dropping) or 'nothing'} dropped (keep: false)", sum(dropped.values()),
                2.0, "MB"),
        Figure("its exports a frame", round(exports, 2), "MB", "(for information)", True),
        *(Figure(f"  exports a frame: {name}", round(mb, 2), "MB", "(for information)", True)
          for name, mb in sorted(exported.items(), key=lambda kv: -kv[1])[:6]),
        Figure("its peak resident memory", round(got.peak_mb), "MB", "(for information)", True),
        *(Figure(f"store a frame: {n}", round(mb, 2), "MB", "(for information)", True) for n, mb in largest),
        *(Figure(f"seconds a frame: {n}", round(s.seconds / frames, 3), "s", "(for information)", True)
          for n, s in slowest),
    ]


BENCHMARKS = [
    Benchmark("engine.demo", "the README's demo from scratch: its time and what its store takes a frame", demo,
              covers=("dcsflow", "dcs_capture", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_texture",
                      "dcs_landmarks", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_blendshapes", "dcs_export",
                      "dcs_markup")),
]
