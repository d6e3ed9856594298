"""Stereo benchmarks: the Middlebury motorcycle pair against plain OpenCV, and speed per frame."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from dcsflow import Benchmark, Figure, at_most

from . import SGBM
from .matching import match_rectified
from .pair import pair, pods


def _defaults() -> dict:
    return {p.name: p.default for p in SGBM.params}


def middlebury(quick: bool):
    """bad-2.0 on the motorcycle pair that scikit-image ships (with its true disparity)."""
    try:
        import skimage.data
    except ImportError:
        return [Figure("needs scikit-image (pip install scikit-image)", 0, "", "skipped", True)]
    left, right, gt = skimage.data.stereo_motorcycle()
    gl, gr = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY), cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    known = np.isfinite(gt)
    p = _defaults()
    num = int(np.ceil((gt[known].max() + 8) / 16) * 16)
    m, rm, wls = SGBM().matchers(p, 0, num)
    plain = m.compute(gl, gr).astype(np.float32) / 16.0
    plain_valid = plain >= 0
    ours, ours_valid, _ = match_rectified(gl, gr, m, rm, wls, p["min_confidence"], 0.0, p["max_lr_px"])

    def bad(disp, valid):
        reported = known & valid
        return (100 * np.mean(np.abs(disp[reported] - gt[reported]) > 2.0), 100 * np.mean(reported[known]),
                100 * np.mean(~valid[known] | (np.abs(np.nan_to_num(disp[known]) - gt[known]) > 2.0)))

    (ob, od, oh), (pb, pd, ph) = bad(ours, ours_valid), bad(plain, plain_valid)
    return [Figure("bad-2.0 of the pixels reported: stereo.sgbm", round(ob, 2), "%", f"< plain {pb:.2f}", ob < pb),
            Figure("bad-2.0 of the pixels reported: plain cv2.StereoSGBM, same params", round(pb, 2), "%", "", True),
            Figure("density: stereo.sgbm / plain", round(od, 1), "%", f"(plain {pd:.1f} %)", True),
            Figure("bad-2.0 counting holes as bad: stereo.sgbm / plain", round(oh, 2), "%",
                   f"(plain {ph:.2f} %; for information)", True)]


def speed(quick: bool):
    """Stereo for the 4 pods of one synthetic frame, against OpenCV's matcher calls alone."""
    import dcsflow
    from dcsflow import Store
    frames = 2 if quick else 4
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "s.yaml").write_text(f"""\
dcsflow: 1
frame_chunk: {frames}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: rig, type: synthetic.rig, inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}}}
""")
        g = dcsflow.load_graph(tmp / "s.yaml")
        dcsflow.run(g, str(tmp / "s.dcs"), str(tmp / "out"), until="rig", progress=False)
        st = Store.open(str(tmp / "s.dcs"))
        mono = st.read_frames("rig", "mono", range(0, frames))
        calib = st.read_static("rig", "calibration")
        p = _defaults()
        pairs = [pair(left, right) for _, left, right, _ in pods(calib)]  # rectification maps, once
        summary = dcsflow.run(g, str(tmp / "s.dcs"), str(tmp / "out"), progress=False)
        ours = summary.nodes["stereo"].seconds / frames
        raw = 0.0
        for f in range(frames):
            for k, pr in enumerate(pairs):
                rl = cv2.remap(mono[f, 2 * k], *pr.maps_left, cv2.INTER_LINEAR)
                rr = cv2.remap(mono[f, 2 * k + 1], *pr.maps_right, cv2.INTER_LINEAR)
                lo, num = pr.disparity_range(p["near_mm"], p["far_mm"])
                m, rm, wls = SGBM().matchers(p, lo, num)
                t1 = time.perf_counter()
                dl, dr = m.compute(rl, rr), rm.compute(rr, rl)
                wls.filter(dl, rl, disparity_map_right=dr)
                raw += time.perf_counter() - t1  # only OpenCV's matching and filtering
        raw /= frames
    return [at_most("stereo.sgbm, 4 pods 640x480, per frame", ours, 1.0, "s"),
            at_most("the same / OpenCV's matcher and WLS calls alone", ours / raw, 1.5, "ratio")]


BENCHMARKS = [Benchmark("stereo.middlebury", "bad-2.0 on the Middlebury motorcycle pair, ours and plain OpenCV", middlebury),
              Benchmark("stereo.speed", "stereo per frame on the synthetic rig", speed)]
