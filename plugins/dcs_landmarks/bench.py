"""Benchmark of the landmark trackers on the synthetic rig at its default noise.

A take through performance, rig, stereo and TSDF meshing; the set placed on frame 0; then
``landmarks.track`` and, as the baseline, ``landmarks.project``, both against the true landmarks.
The same tracker restarting every
RESTART_FRAMES frames (param 'segment_frames', what graphs/farm.yaml sets for a farm) is graded
beside it: what a restart costs the landmarks. The full run also edits one landmark at frame 120 and checks what reruns, and that undo gives the
same store back.

The mark-up page's benchmark opens a take of the demo's length in headless Chromium and times
frame switches.
"""

from __future__ import annotations

import io
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import zarr

from dcsflow import Benchmark, Figure, at_most, run_graph
from dcsflow.face import landmarks

from dcs_synthetic.benchtakes import tracked_take

from . import accuracy


#: the restarted tracker's segments: one an item of the engine's default chunk, the most a farm could split
RESTART_FRAMES = 25
RESTARTED = f"""\
  - id: restarted
    type: landmarks.track
    params: {{segment_frames: {RESTART_FRAMES}}}
    inputs: {{colour: rig.colour, calibration: rig.calibration, scan: scan.scan, start: place.keyframe}}
"""


def _arrays(store: Path) -> dict:
    root = zarr.open_group(str(store), mode="r")
    return {f"{n}/{p}": root[f"nodes/{n}/{p}"][...] for n in ("track", "project", "edited")
            for p in ("landmarks", "confidence")}


def trackers(quick: bool):
    frames = 50 if quick else 250
    lmset = landmarks.load_set()
    graph, store, summary = tracked_take(frames)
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
    figures += _faps(root) + _restarted(graph, store, truth, t, lmset)
    if not quick:
        figures += _edit_at_120(graph, store, frames)
    return figures


def _faps(root) -> list[Figure]:
    """FAPs of the tracked landmarks against the reference FAPs (from the true landmarks and pose)."""
    mask = np.array(root["nodes/faps/fapu"].attrs["value"]["mask"], bool)
    lip_jaw, rotation = accuracy.fap_errors(root["nodes/faps/faps"][...], root["nodes/performance/faps"][...], mask)
    return [at_most("FAPs of tracked landmarks: lip and jaw FAPs, median abs. error", lip_jaw, 20.0, "units"),
            at_most("FAPs of tracked landmarks: head rotation error, max", rotation, 0.5, "deg")]


def _restarted(graph: Path, store: Path, truth: np.ndarray, track: accuracy.Accuracy, lmset) -> list[Figure]:
    """The tracker restarting every RESTART_FRAMES frames, run into the take's store beside the
    others, against the truth and against the tracker tracking from the neutral frame alone."""
    restarted = graph.with_name("restarted.yaml")
    restarted.write_text(graph.read_text() + RESTARTED)
    run_graph(restarted, store)
    root = zarr.open_group(str(store), mode="r")
    r = accuracy.measure(truth, root["nodes/restarted/landmarks"][...], root["nodes/restarted/confidence"][...], lmset)
    return [at_most(f"track restarting every {RESTART_FRAMES} frames: RMSE / the track's from the neutral frame alone",
                    r.rmse / track.rmse, 1.1, "ratio"),
            Figure("  its RMSE / 95th percentile / landmark-frames off by more than 2 mm",
                   f"{r.rmse:.3f} / {r.p95:.3f} / {100 * r.off:.1f} %", "mm", "(for information)", True)]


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
    _, store, _ = tracked_take(frames)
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
              covers=("dcs_markup", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcsflow.engine"))]
