"""Stereo benchmarks: the Middlebury motorcycle pair against plain OpenCV, the synthetic rig's
depth against its truth, and speed per frame."""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from dcsflow import Benchmark, Figure, at_least, at_most

from . import SGBM
from .matching import Checks, match_rectified
from .pair import pair, pods


def _defaults() -> dict:
    return {p.name: p.default for p in SGBM.params}


def _bad(disp: np.ndarray, valid: np.ndarray, gt: np.ndarray, known: np.ndarray, px: float) -> tuple[float, float]:
    """(% of the pixels with ground truth that are a hole or off by more than px, % of the
    reported pixels off by more than px)."""
    reported = known & valid
    wrong = np.abs(np.nan_to_num(disp) - gt) > px
    return 100 * np.mean(~valid[known] | wrong[known]), 100 * np.mean(wrong[reported])


def _at_density(disp: np.ndarray, conf: np.ndarray, valid: np.ndarray, gt: np.ndarray, known: np.ndarray,
                count: int, px: float) -> float:
    """% off by more than px among the ``count`` most confident pixels with a disparity."""
    order = np.argsort(-np.where(valid & known, conf, -1.0), axis=None)[:count]
    return 100 * float(np.mean(np.abs(disp.ravel()[order] - gt.ravel()[order]) > px))


def motorcycle() -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The Middlebury motorcycle pair that scikit-image ships, grey: (left, right, true disparity),
    or None without scikit-image."""
    try:
        import skimage.data
    except ImportError:
        return None
    left, right, gt = skimage.data.stereo_motorcycle()
    return cv2.cvtColor(left, cv2.COLOR_RGB2GRAY), cv2.cvtColor(right, cv2.COLOR_RGB2GRAY), gt


UNIQUENESS = (0, 2, 5, 10, 15, 20, 30, 40, 50)  # plain SGBM's knob for fewer, surer matches (OpenCV: 5-15)


def density_curves(num: int, px: float) -> tuple[np.ndarray, np.ndarray]:
    """Bad-px (%) of the pixels reported against their density (% of the pixels with a true
    disparity in 0..num), as rows (density, bad): stereo.sgbm with its holes filled, cut at
    ever lower thresholds of its confidence; plain cv2.StereoSGBM at the uniqueness ratios
    UNIQUENESS, its own way to report fewer and surer matches."""
    gl, gr, gt = motorcycle()
    p = _defaults()
    known = np.isfinite(gt) & (gt >= 0) & (gt < num)
    m, rm, wls = SGBM().matchers(p, 0, num)
    disp, valid, conf = match_rectified(gl, gr, m, rm, wls, dataclasses.replace(Checks.from_params(p), min_signal=0.0,
                                                                                fill=True))
    have = known & valid
    order = np.argsort(-conf[have], kind="stable")
    wrong = (np.abs(disp[have] - gt[have]) > px)[order]
    counts = np.arange(1, len(order) + 1)
    ours = np.stack([100 * counts / known.sum(), 100 * np.cumsum(wrong) / counts], 1)[len(order) // 5:]
    plain = []
    for u in UNIQUENESS:
        d = SGBM().matchers({**p, "uniqueness": u}, 0, num)[0].compute(gl, gr).astype(np.float32) / 16.0
        reported = known & (d >= 0)
        plain.append((100 * reported.sum() / known.sum(), 100 * np.mean(np.abs(d[reported] - gt[reported]) > px)))
    return ours, np.array(sorted(plain))


def middlebury(quick: bool):
    """The motorcycle pair that scikit-image ships, with its true disparity, for disparity ranges
    0-64 and 0-96, against plain cv2.StereoSGBM with the same params (the matcher stereo.sgbm
    makes, without its checks and filter): bad-1.0 and bad-2.0 with holes counted as bad, with
    stereo.sgbm's holes left (its default) and filled (fill: true); and, at plain SGBM's
    density, the bad pixels among the most confident that stereo.sgbm reports. Only pixels whose
    true disparity lies in the range count."""
    pair = motorcycle()
    if pair is None:
        return [Figure("needs scikit-image (pip install scikit-image)", 0, "", "skipped", False)]
    gl, gr, gt = pair
    p = _defaults()
    figures = []
    for num in (64, 96):
        known = np.isfinite(gt) & (gt >= 0) & (gt < num)
        m, rm, wls = SGBM().matchers(p, 0, num)
        plain = m.compute(gl, gr).astype(np.float32) / 16.0
        checks = dataclasses.replace(Checks.from_params(p), min_signal=0.0)  # no unlit backdrop to leave out
        held = match_rectified(gl, gr, m, rm, wls, checks)
        filled = match_rectified(gl, gr, m, rm, wls, dataclasses.replace(checks, fill=True))
        plain_count = int((known & (plain >= 0)).sum())
        for px in (1.0, 2.0):
            ph, prep = _bad(plain, plain >= 0, gt, known, px)
            hh, hrep = _bad(held[0], held[1], gt, known, px)
            fh, _ = _bad(filled[0], filled[1], gt, known, px)
            dense = _at_density(filled[0], filled[2], filled[1], gt, known, plain_count, px)
            figures += [
                Figure(f"0-{num}: bad-{px:.1f} holes counted, stereo.sgbm (holes left, the default)", round(hh, 2),
                       "%", f"(plain {ph:.2f})", True),
                Figure(f"0-{num}: bad-{px:.1f} holes counted, stereo.sgbm with holes filled", round(fh, 2), "%",
                       f"< plain {ph:.2f}", fh < ph),
                Figure(f"0-{num}: bad-{px:.1f} of the pixels reported, stereo.sgbm (holes left)", round(hrep, 2), "%",
                       f"(plain {prep:.2f})", True),
                Figure(f"0-{num}: bad-{px:.1f} of the most confident at plain's density, stereo.sgbm",
                       round(dense, 2), "%", f"< plain {prep:.2f}", dense < prep)]
        figures.append(Figure(f"0-{num}: density, stereo.sgbm (holes left) / filled",
                              round(100 * np.mean(held[1][known]), 1), "%",
                              f"(filled {100 * np.mean(filled[1][known]):.1f}, plain {100 * np.mean((plain >= 0)[known]):.1f})",
                              True))
    return figures


def _synthetic_graph(path: Path, frames: int, matchers: dict[str, str]):
    """The synthetic rig at its defaults filming ``frames`` frames, and the stereo nodes
    {id: type} on it, written to ``path``: the loaded graph."""
    import dcsflow
    stereo = "".join(f"  - {{id: {nid}, type: {t}, inputs: {{mono: rig.mono, colour: rig.colour, "
                     f"calibration: rig.calibration}}}}\n" for nid, t in matchers.items())
    path.write_text(f"""\
dcsflow: 1
frame_chunk: {frames}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: rig, type: synthetic.rig, inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
""" + stereo)
    return dcsflow.load_graph(path)


def _synthetic_take(tmp: Path, frames: int) -> Path:
    """A take of the synthetic rig at its defaults, with both matchers: its store."""
    import dcsflow
    g = _synthetic_graph(tmp / "t.yaml", frames, {"sgbm": "stereo.sgbm", "bm": "stereo.bm"})
    dcsflow.run(g, str(tmp / "t.dcs"), str(tmp / "out"), progress=False)
    return tmp / "t.dcs"


def synthetic(quick: bool):
    """Depth against the synthetic rig's true depth at its default noise, on the pixels each pod
    sees with both its cameras: on ICT's face region (the face with the ears) and on all the head
    the pods see (scalp and neck too, where surfaces turn away); stereo.sgbm gated, stereo.bm for
    comparison."""
    from dcsflow import Store
    from dcsflow.face import seen
    frames = 1 if quick else 2
    figures = []
    with tempfile.TemporaryDirectory() as d:
        st = Store.open(str(_synthetic_take(Path(d), frames)))
        calib = st.read_static("rig", "calibration")
        true, meshes = st.read_frames("rig", "depth", range(0, frames)), st.read_frames("performance", "mesh", range(0, frames))
        for node in ("sgbm", "bm"):
            depth = st.read_frames(node, "depth", range(0, frames))
            for region, face_only in (("face", True), ("whole head", False)):
                err, valid = seen.depth_errors(calib, true, depth, meshes, face_only)
                median, rmse = float(np.median(np.abs(err))), float(np.sqrt(np.mean(err ** 2)))
                label = f"stereo.{node}, {region}"
                if node == "sgbm" and face_only:
                    figures += [at_most(f"{label}: median abs. depth error", median, 0.4, "mm"),
                                at_most(f"{label}: RMSE", rmse, 0.9, "mm"),
                                at_least(f"{label}: pixels both cameras see with a depth", 100 * valid, 95.0, "%")]
                else:
                    figures.append(Figure(f"{label}: median / RMSE / valid",
                                          f"{median:.3f} mm / {rmse:.3f} mm / {100 * valid:.1f} %", "", "", True))
    return figures


def speed(quick: bool):
    """Stereo for the 4 pods of one synthetic frame, against OpenCV's matcher calls alone."""
    import dcsflow
    from dcsflow import Store
    frames = 2 if quick else 4
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        g = _synthetic_graph(tmp / "s.yaml", frames, {"stereo": "stereo.sgbm"})
        dcsflow.run(g, str(tmp / "s.dcs"), str(tmp / "out"), until="rig", progress=False)
        st = Store.open(str(tmp / "s.dcs"))
        mono = st.read_frames("rig", "mono", range(0, frames))
        calib = st.read_static("rig", "calibration")
        p = _defaults()
        summary = dcsflow.run(g, str(tmp / "s.dcs"), str(tmp / "out"), progress=False)
        ours = summary.nodes["stereo"].seconds / frames
        ranges = Store.open(str(tmp / "s.dcs")).read_static("stereo", "depth_range")["pods"]
        pairs = [pair(left, right, r["near_mm"], r["far_mm"])  # rectification maps, once
                 for (_, left, right, _), r in zip(pods(calib), ranges)]
        raw = 0.0
        for f in range(frames):
            for k, pr in enumerate(pairs):
                rl = cv2.remap(mono[f, 2 * k], *pr.maps_left, cv2.INTER_LINEAR)
                rr = cv2.remap(mono[f, 2 * k + 1], *pr.maps_right, cv2.INTER_LINEAR)
                m, rm, wls = SGBM().matchers(p, *pr.disparity_range())
                t1 = time.perf_counter()
                dl, dr = m.compute(rl, rr), rm.compute(rr, rl)
                wls.filter(dl, rl, disparity_map_right=dr)
                raw += time.perf_counter() - t1  # only OpenCV's matching and filtering
        raw /= frames
    return [at_most("stereo.sgbm, 4 pods 640x480, per frame", ours, 1.0, "s"),
            at_most("the same / OpenCV's matcher and WLS calls alone", ours / raw, 1.5, "ratio")]


#: a real studio's passive rig, as synthetic.rig params: three 1024x1024 colour cameras in a row 115 mm
#: apart (layout 'row'), the side ones turned in 20 degrees, the face 500 mm away, a wall 2 m behind
#: it, no projector, even room light; each neighbouring pair a pod, so the middle camera is the right
#: camera of one pod and the left of the other. The lens (8 mm on 5.5 um pixels, a field of 39
#: degrees) is one such a rig might have: the studio's own is not known.
REAL_RIG = ("layout: row, pods: 2, distance_mm: 500.0, baseline_mm: 115.0, toe_in_deg: 20.0, "
            "width: 1024, height: 1024, focal_mm: 8.0, pixel_um: 5.5, background_mm: 2000.0, "
            "projector_power: 0.0, ambient: 0.8, skin_detail: true")
CONVERGING_PASSIVE = Path(__file__).resolve().parents[2] / "graphs" / "converging_passive.yaml"


def _real_rig_graph(frames: int) -> str:
    """graphs/converging_passive.yaml on a synthetic take of REAL_RIG (as tests/data/graphs/passive_synthetic.yaml
    puts graphs/passive.yaml on the 3D-DCS's): the rig node filming the synthetic performance."""
    return f"""\
dcsflow: 1
extends: {CONVERGING_PASSIVE}
frame_chunk: {frames}
override:
  rig:
    type: synthetic.rig
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
    params: {{{REAL_RIG}}}
  texture: {{params: {{camera_colour_space: linear}}}}
  coloured: {{params: {{camera_colour_space: linear}}}}
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}, identity_seed: 3, expression_seed: 0}}
"""


def real_rig(quick: bool):
    """A take of REAL_RIG through capture.yaml with graphs/converging_passive.yaml, up to the tracked
    landmarks, against the synthetic truth: the scans' distance to the true head and the share of
    the face's vertices some pod sees that they cover (dcsflow.face.scanfigures, as mesh.accuracy),
    and the landmarks' RMSE after the placed frame (dcs_landmarks.accuracy, as landmarks.trackers)."""
    from dcsflow import Store, run_graph
    from dcsflow.face import landmarks
    from dcsflow.face.porttypes import named
    from dcsflow.face.scanfigures import scan_figures
    from dcs_landmarks import accuracy
    frames = 3 if quick else 10
    with tempfile.TemporaryDirectory() as d:
        graph, store_path = Path(d) / "take.yaml", Path(d) / "take.dcs"
        graph.write_text(_real_rig_graph(frames))
        summary = run_graph(graph, store_path, until="landmarks")
        st = Store.open(str(store_path))
        every = range(0, frames)
        meshes, faces = st.read_frames("performance", "mesh", every), st.read_static("performance", "topology")["faces"]
        calib, true_depth = st.read_static("rig", "calibration"), st.read_frames("rig", "depth", every)
        scans = st.read_ragged("scan", "scan", every, named("scan").fields)
        got = [scan_figures(scans[f], meshes[f], faces, calib, true_depth[f]) for f in every]
        marks = accuracy.measure(st.read_frames("performance", "landmarks", every),
                                 st.read_frames("landmarks", "landmarks", every),
                                 st.read_frames("landmarks", "confidence", every), landmarks.load_set())
    seconds = sum(summary.nodes[n].seconds for n in ("stereo", "scan")) / frames
    return [at_most(f"3 converging passive cameras 1024x1024 in 2 pods, face at 500 mm, wall 2 m behind "
                    f"({frames} frames): scan's median distance to the true head",
                    float(np.median([g.median_mm for g in got])), 0.5, "mm"),
            Figure("the same: 95th percentile", round(float(np.median([g.p95_mm for g in got])), 3), "mm",
                   "(for information)", True),
            at_least("the same: seen face vertices within 2 mm of the scan", 100 * float(np.mean([g.coverage for g in got])),
                     85.0, "%"),
            at_most("the same: tracked landmarks' RMSE", marks.rmse, 1.5, "mm"),
            Figure("the same: stereo + mesh.tsdf seconds a frame", round(seconds, 2), "s", "(for information)", True)]


BENCHMARKS = [Benchmark("stereo.middlebury", "bad-1.0 and bad-2.0 on the Middlebury motorcycle pair, holes counted, ours and "
                        "plain OpenCV with the same params", middlebury),
              Benchmark("stereo.synthetic", "depth against the synthetic rig's truth on the face and the whole head, "
                        "both matchers", synthetic,
              covers=("dcs_synthetic", "dcsflow.face.camera")),
              Benchmark("stereo.speed", "stereo per frame on the synthetic rig", speed,
              covers=("dcs_synthetic",)),
              Benchmark("stereo.real_rig", "a real studio's passive rig near the face, three converging cameras in a row "
                        "whose middle one serves both pods, through capture.yaml with graphs/converging_passive.yaml, "
                        "against the truth", real_rig,
              covers=("dcs_synthetic", "dcs_mesh", "dcs_landmarks", "dcsflow.face"))]
