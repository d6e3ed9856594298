"""Benchmark of the landmark trackers on the synthetic rig at its default noise.

A take through performance, rig, stereo and TSDF meshing; the set placed on frame 0; then
``landmarks.track`` and, as the baseline, ``landmarks.project``, both against the true landmarks.
The full run also edits one landmark at frame 120 and checks what reruns, and that undo gives the
same store back.

The mark-up page's benchmark opens a take of the demo's length in headless Chromium and times
frame switches.
"""

from __future__ import annotations

import io
import tempfile
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import zarr

from dcsflow import Benchmark, Figure, RunSummary, at_most, run_graph
from dcsflow.face import landmarks

from . import accuracy


def placed_graph(frames: int, frame_chunk: int = 25, expression_seed: int = 0,
                 subject: str = "identity_seed: 3") -> str:
    """A graph of a synthetic take up to the landmark set placed on frame 0: performance, rig,
    stereo, scans, place. ``subject``: the performance's params that make the face (YAML flow
    mapping entries)."""
    return f"""\
dcsflow: 1
frame_chunk: {frame_chunk}
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}, {subject}, expression_seed: {expression_seed}}}
  - id: rig
    type: synthetic.rig
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - id: stereo
    type: stereo.sgbm
    inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}
  - id: scan
    type: mesh.tsdf
    inputs: {{points: stereo.points, depth: stereo.depth, calibration: rig.calibration}}
  - id: place
    type: landmarks.place
    inputs: {{scan: scan.scan, calibration: rig.calibration}}
"""


def take_graph(frames: int, frame_chunk: int = 25, expression_seed: int = 0,
               subject: str = "identity_seed: 3") -> str:
    """``placed_graph``, then both trackers, the re-tracking of edits and FAPs of the edited
    landmarks (a conformer reads what two pods see as 'scan.overlap')."""
    return placed_graph(frames, frame_chunk, expression_seed, subject) + """\
  - id: track
    type: landmarks.track
    inputs: {colour: rig.colour, calibration: rig.calibration, scan: scan.scan, start: place.keyframe}
  - id: project
    type: landmarks.project
    inputs: {scan: scan.scan, start: place.keyframe}
  - id: edited
    type: landmarks.retrack
    inputs: {colour: rig.colour, calibration: rig.calibration, scan: scan.scan, landmarks: track.landmarks,
             confidence: track.confidence, fit: track.fit, tracks: track.tracks, head: track.head,
             subject: track.subject}
  - id: faps
    type: fap.encode
    inputs: {landmarks: edited.landmarks}
"""


def _arrays(store: Path) -> dict:
    root = zarr.open_group(str(store), mode="r")
    return {f"{n}/{p}": root[f"nodes/{n}/{p}"][...] for n in ("track", "project", "edited")
            for p in ("landmarks", "confidence")}


#: the tracker without optical flow: the head fitted to each frame's scan alone
FIT_ONLY = """\
  - id: fit_only
    type: landmarks.track
    params: {flow: false}
    inputs: {colour: rig.colour, calibration: rig.calibration, scan: scan.scan, start: place.keyframe}
"""

_TAKES: dict[str, tuple[Path, Path, RunSummary]] = {}
_TMP: list[tempfile.TemporaryDirectory] = []


def cached_take(graph_text: str) -> tuple[Path, Path, RunSummary]:
    """(graph, store, run summary) of a graph run once per process: benchmarks that measure the same
    take in one ``dcsflow bench`` command share its run. The store lives until the process ends."""
    if graph_text not in _TAKES:
        _TMP.append(tempfile.TemporaryDirectory())
        graph = Path(_TMP[-1].name) / "take.yaml"
        graph.write_text(graph_text)
        store = Path(_TMP[-1].name) / "take.dcs"
        _TAKES[graph_text] = graph, store, run_graph(graph, store)
    return _TAKES[graph_text]


def _take(frames: int) -> tuple[Path, Path, RunSummary]:
    """The trackers' take: ``take_graph`` with the fit-only tracker beside."""
    return cached_take(take_graph(frames) + FIT_ONLY)


def trackers(quick: bool):
    frames = 50 if quick else 250
    lmset = landmarks.load_set()
    graph, store, summary = _take(frames)
    root = zarr.open_group(str(store), mode="r")
    truth = root["nodes/performance/landmarks"][...]
    got = {node: accuracy.measure(truth, root[f"nodes/{node}/landmarks"][...],
                                  root[f"nodes/{node}/confidence"][...], lmset) for node in ("track", "project", "fit_only")}
    t, p, fit_only = got["track"], got["project"], got["fit_only"]
    per_frame = summary.nodes["track"].seconds / frames
    figures = [
        at_most(f"track: RMSE over {frames} frames", t.rmse, 1.0, "mm"),
        at_most("track: 95th percentile", t.p95, 2.0, "mm"),
        at_most("track: RMSE of the rigid set (eye corners, ear top joins)", t.rigid_rmse, 0.8, "mm"),
        at_most("track: RMSE last 50 frames / first 50", t.drift, 1.3, "ratio"),
        at_most("track: landmark-frames off by more than 2 mm", 100 * t.off, 2.0, "%"),
        *accuracy.flag_figures("track", t),
        at_most("track: RMSE / the fit-only tracker's (flow off: the head fitted to each scan alone)",
                t.rmse / fit_only.rmse, 1.0, "ratio"),
        Figure("fit only: RMSE / 95th percentile / drift", f"{fit_only.rmse:.3f} / {fit_only.p95:.3f} / "
               f"{fit_only.drift:.3f}", "mm", "(baseline)", True),
        at_most("track: RMSE / project's RMSE (the geometric tracker)", t.rmse / p.rmse, 1.0, "ratio"),
        Figure("project: RMSE", round(p.rmse, 3), "mm", "(baseline)", True),
        Figure("project: 95th percentile", round(p.p95, 3), "mm", "(baseline)", True),
        Figure("project: RMSE of the rigid set", round(p.rigid_rmse, 3), "mm", "(baseline)", True),
        Figure("project: drift ratio", round(p.drift, 3), "ratio", "(baseline)", True),
        Figure("project: landmark-frames off by more than 2 mm", round(100 * p.off, 1), "%", "(baseline)", True),
        Figure("track: seconds a frame", round(per_frame, 3), "s", "(for information)", True),
    ]
    figures += _faps(root)
    if not quick:
        figures += _edit_at_120(graph, store, frames)
    return figures


def _faps(root) -> list[Figure]:
    """FAPs of the tracked landmarks against the reference FAPs (from the true landmarks and pose)."""
    mask = np.array(root["nodes/faps/fapu"].attrs["value"]["mask"], bool)
    lip_jaw, rotation = accuracy.fap_errors(root["nodes/faps/faps"][...], root["nodes/performance/faps"][...], mask)
    return [at_most("FAPs of tracked landmarks: lip and jaw FAPs, median abs. error", lip_jaw, 20.0, "units"),
            at_most("FAPs of tracked landmarks: head rotation error, max", rotation, 0.5, "deg")]


def _edit_at_120(graph: Path, store: Path, frames: int) -> list[Figure]:
    import dcsflow
    before = _arrays(store)
    root = zarr.open_group(str(store), mode="r")
    i = list(root["nodes/edited/landmarks"].attrs["labels"]).index("2.1")
    xyz = root["nodes/edited/landmarks"][120, i] + np.array([1.0, -1.0, 0.5])
    with redirect_stdout(io.StringIO()):
        dcsflow.main(["landmarks", "edit", str(store), "--frame", "120", "--landmark", "2.1", "--xyz", *map(str, xyz)])
    after = run_graph(graph, store)
    changed = [f for f in range(frames) if not np.array_equal(_arrays(store)["edited/landmarks"][f],
                                                              before["edited/landmarks"][f])]
    with redirect_stdout(io.StringIO()):
        dcsflow.main(["landmarks", "undo", str(store)])
    run_graph(graph, store)
    restored = all(np.array_equal(v, before[k]) for k, v in _arrays(store).items())
    upstream = ("performance", "rig", "stereo", "scan", "place", "track")
    return [
        Figure("edit at frame 120 (1.5 mm, a correction): landmarks.retrack items rerun", after.nodes["edited"].ran,
               "items", "(for information)", True),
        Figure("edit at frame 120: frames whose landmarks changed", len(changed), "frames", "(for information)", True),
        Figure("edit at frame 120: first frame that changed", min(changed) if changed else -1, "frame",
               ">= 120", bool(changed) and min(changed) >= 120),
        Figure("edit at frame 120: upstream items rerun (the tracker among them)",
               sum(after.nodes[n].ran for n in upstream), "items", "== 0",
               all(after.nodes[n].ran == 0 for n in upstream)),
        Figure("undo: every landmark output byte for byte as before", int(restored), "bool", "== 1", restored),
    ]


def markup(quick: bool):
    """Frame switches on the mark-up page: stepping to the next frame as a person does (a moment
    on each frame, so the page and the server can read ahead) and jumping to frames far away."""
    import random
    import threading
    import time

    from dcs_markup import browser
    from dcs_markup.server import MarkupServer
    from dcs_markup.take import MarkupTake
    frames = 50  # the demo's take
    _, store, _ = _take(frames)
    server = MarkupServer(MarkupTake(str(store)), port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    steps = 10 if quick else 40
    try:
        with browser.page(server.url) as pg:
            first = pg.evaluate("window.markup.lastFrameMs")
            for f in range(1, steps + 1):
                time.sleep(0.5)
                pg.keyboard.press("ArrowRight")
                browser.wait_loaded(pg, f % frames)
            stepped = [s["ms"] for s in pg.evaluate("window.markup.switches")[1:]]
            rng = random.Random(0)
            for f in rng.sample(range(frames), 5 if quick else 15):
                time.sleep(0.5)
                pg.evaluate(f"window.markup.goto({f}, false)")
                browser.wait_loaded(pg, f)
            jumped = [s["ms"] for s in pg.evaluate("window.markup.switches")[1 + len(stepped):]]
    finally:
        server.shutdown()
        server.server_close()
    return [
        at_most(f"mark-up: next frame, median of {len(stepped)} (projected landmarks, software WebGL)",
                float(np.median(stepped)), 200.0, "ms"),
        Figure("mark-up: next frame, 90th percentile", round(float(np.percentile(stepped, 90)), 1), "ms",
               "(for information)", True),
        Figure(f"mark-up: jump to a frame far away, median of {len(jumped)}", round(float(np.median(jumped)), 1),
               "ms", "(for information)", True),
        Figure("mark-up: page open to first frame drawn", round(first, 1), "ms", "(for information)", True),
    ]


BENCHMARKS = [Benchmark("landmarks.trackers", "landmark tracking against the truth on the synthetic rig", trackers,
              covers=("dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_landmarks", "dcsflow.face")),
              Benchmark("landmarks.markup", "frame switches on the mark-up page in headless Chromium", markup,
              covers=("dcs_markup", "dcsflow.engine"))]
