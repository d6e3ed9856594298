"""Mesher benchmarks: each mesher's scan against the true surface, seconds a frame of each on the
synthetic rig's stereo points, and what the rig's layout does to the face the scans cover (the
paper's corners against the arc)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import Benchmark, Figure, at_least, at_most

MESHERS = {"poisson": "mesh.poisson", "screened": "mesh.screened_poisson", "tsdf": "mesh.tsdf"}
#: the scans the accuracy bench measures, (node, output): mesh.tsdf gives what two pods see as 'overlap'
SCANS = {**{(nid, "scan"): t for nid, t in MESHERS.items()}, ("tsdf", "overlap"): "mesh.tsdf (overlap_views 2)"}


def _run(tmp: Path, frames: int, meshers: dict) -> dict:
    """Seconds a frame of each mesher {id: type} on a take of the synthetic rig, in the store
    ``tmp / f"m{frames}.dcs"``."""
    import dcsflow
    nodes = "\n".join(
        f"  - {{id: {nid}, type: {t}, inputs: {{points: stereo.points"
        + (", depth: stereo.depth, calibration: rig.calibration" if t == "mesh.tsdf" else "") + "}}"
        for nid, t in meshers.items())
    (tmp / "m.yaml").write_text(f"""\
dcsflow: 1
frame_chunk: {frames}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: rig, type: synthetic.rig, inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}}}
{nodes}
""")
    summary = dcsflow.run(dcsflow.load_graph(tmp / "m.yaml"), str(tmp / f"m{frames}.dcs"), str(tmp / "out"), progress=False)
    return {nid: summary.nodes[nid].seconds / frames for nid in meshers}


def speed(quick: bool):
    """The fastest mesher over a few frames (one work item: per-process setup shared as in a take);
    the Poisson meshers on one frame, for comparison."""
    with tempfile.TemporaryDirectory() as d:
        fast = _run(Path(d), 3 if quick else 6, {"tsdf": MESHERS["tsdf"]})
        slow = _run(Path(d), 1, {k: v for k, v in MESHERS.items() if k != "tsdf"})
    figures = [Figure(f"{MESHERS[nid]} per frame (1 frame)", round(s, 2), "s", "", True) for nid, s in slow.items()]
    return figures + [at_most("mesh.tsdf per frame, the fastest", fast["tsdf"], 2.0, "s")]


def accuracy(quick: bool):
    """Each mesher's scan of one synthetic frame against the true surface: the scan's distance to
    it (median, 95th percentile) and the share of the face's vertices some pod sees that lie within
    2 mm of the scan; the fastest (mesh.tsdf) gated on the meshing targets (median 0.3 mm, 95th
    percentile 1.5 mm, 98 % within 2 mm)."""
    from dcsflow import Store
    from dcsflow.face.porttypes import named
    from dcsflow.face.scanfigures import scan_figures
    meshers = {"tsdf": "mesh.tsdf"} if quick else MESHERS
    figures = []
    with tempfile.TemporaryDirectory() as d:
        _run(Path(d), 1, meshers)
        store = Store.open(str(Path(d) / "m1.dcs"))
        truth = (store.read_frames("performance", "mesh", range(0, 1))[0], store.read_static("performance", "topology")["faces"],
                 store.read_static("rig", "calibration"), store.read_frames("rig", "depth", range(0, 1))[0])
        for (nid, port), label in SCANS.items():
            if nid not in meshers:
                continue
            got = scan_figures(store.read_ragged(nid, port, range(0, 1), named("scan").fields)[0], *truth)
            if (nid, port) == ("tsdf", "scan"):
                figures += [at_most(f"{label}: median distance to the true surface", got.median_mm, 0.3, "mm"),
                            at_most(f"{label}: 95th percentile", got.p95_mm, 1.5, "mm"),
                            at_least(f"{label}: seen face vertices within 2 mm", 100 * got.coverage, 98.0, "%")]
            else:
                figures.append(Figure(f"{label}: median / 95th percentile / seen face within 2 mm",
                                      f"{got.median_mm:.3f} mm / {got.p95_mm:.3f} mm / {100 * got.coverage:.1f} %", "",
                                      "", True))
    return figures


def _layout_take(tmp: Path, frames: int, pods: int, layout: str) -> tuple[dict, Path]:
    import dcsflow
    name = f"{layout}{pods}"
    (tmp / f"{name}.yaml").write_text(f"""\
dcsflow: 1
frame_chunk: {frames}
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: rig, type: synthetic.rig, params: {{pods: {pods}, layout: {layout}}},
     inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}}}
  - {{id: scan, type: mesh.tsdf, inputs: {{points: stereo.points, depth: stereo.depth, calibration: rig.calibration}}}}
""")
    summary = dcsflow.run(dcsflow.load_graph(tmp / f"{name}.yaml"), str(tmp / f"{name}.dcs"), str(tmp / "out"),
                          progress=False)
    return {n: summary.nodes[n].seconds / frames for n in ("rig", "stereo", "scan")}, tmp / f"{name}.dcs"


def _covered(store_path: Path, frames: int) -> tuple[float, float, float]:
    """(the share of all the face's vertices within 2 mm of the scan, the same under the jaw: face
    vertices whose neutral normal points down, the same of the face's vertices some pod sees with
    both its cameras), over the frames."""
    import numpy as np
    from dcsflow import Store
    from dcsflow.face import ict, seen
    from dcsflow.face.porttypes import named
    from dcsflow.face.scanfigures import NEAR_MM
    from dcsflow.face.surface import Surface, vertex_normals
    store = Store.open(str(store_path))
    faces = store.read_static("performance", "topology")["faces"]
    meshes = store.read_frames("performance", "mesh", range(0, frames))
    calib, true_depth = store.read_static("rig", "calibration"), store.read_frames("rig", "depth", range(0, frames))
    under = vertex_normals(meshes[0], faces)[:ict.FACE_VERTICES, 1] < -0.5
    near, visible = [], []
    for f, scan in enumerate(store.read_ragged("scan", "scan", range(0, frames), named("scan").fields)):
        face = meshes[f][:ict.FACE_VERTICES]
        near.append(Surface(scan["vertices"], scan["faces"]).distance(face) < NEAR_MM)
        visible.append(seen.seen_vertices(face, calib, true_depth[f]))
    near, visible = np.array(near), np.array(visible)
    return float(near.mean()), float(near[:, under].mean()), float(near[visible].mean())


def layouts(quick: bool):
    """The default 4-pod arc against the paper's 8 pods on the corners of a square (two on each,
    one high, one low): the face's vertices the scan covers (of those some pod sees with both its
    cameras, gated for the arc; of all; under the jaw), and the cost."""
    frames = 1 if quick else 2
    figures = []
    with tempfile.TemporaryDirectory() as d:
        for pods, layout in ((4, "arc"), (8, "corners")):
            seconds, store = _layout_take(Path(d), frames, pods, layout)
            whole, jaw, visible = _covered(store, frames)
            label = f"{pods} pods, {layout}"
            name = f"{label}: face vertices some pod sees, within 2 mm of the scan"
            seen_figure = (at_least(name, 100 * visible, 98.0, "%") if layout == "arc"
                           else Figure(name, round(100 * visible, 1), "%", "", True))
            figures += [seen_figure,
                        Figure(f"{label}: face vertices within 2 mm of the scan", round(100 * whole, 1), "%", "", True),
                        Figure(f"{label}: the same under the jaw", round(100 * jaw, 1), "%", "", True),
                        Figure(f"{label}: stereo + mesh.tsdf seconds a frame", round(seconds["stereo"] + seconds["scan"], 2),
                               "s", "", True)]
    return figures


BENCHMARKS = [Benchmark("mesh.accuracy", "each mesher's scan of one synthetic frame against the true surface, both ways",
                        accuracy,
              covers=("dcs_synthetic", "dcs_stereo")),
              Benchmark("mesh.speed", "seconds a frame of each mesher, on one synthetic frame's points", speed,
              covers=("dcs_synthetic", "dcs_stereo")),
              Benchmark("mesh.layouts", "the face the scans cover with the rig's 4-pod arc and the paper's 8 pods on "
                        "the corners of a square, and what it costs", layouts,
              covers=("dcs_synthetic", "dcs_stereo"))]
