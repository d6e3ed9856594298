"""Benchmarks of the conformer and the filter (issue 7): accuracy against the synthetic truth, a
peer (trimesh's Amberg non-rigid ICP) on the same frames, and speed."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import zarr

from dcsflow import Benchmark, Figure, at_least, at_most, run_graph
from dcsflow.face import ict
from dcsflow import Store
from dcsflow.face.surface import Surface
from dcsflow.face.porttypes import named

from . import accuracy, generic

SCAN_FIELDS = named("scan").fields


def _graph(frames: int) -> str:
    from dcs_landmarks.bench import take_graph
    return take_graph(frames, overlap_scan=True) + """\
  - id: conform
    type: conform.rbf
    inputs: {scan: overlap.scan, landmarks: edited.landmarks}
"""


def _amberg(g: generic.Generic, scan: dict, marks: np.ndarray, ids: tuple[str, ...]) -> tuple[np.ndarray, float]:
    import trimesh
    xyz, vid = g.landmarks_for(ids)
    ok = (vid >= 0) & np.isfinite(marks).all(1)
    src = trimesh.Trimesh(g.vertices, g.faces, process=False)
    tgt = trimesh.Trimesh(scan["vertices"], scan["faces"], process=False)
    t0 = time.perf_counter()
    out = trimesh.registration.nricp_amberg(src, tgt, source_landmarks=vid[ok], target_positions=marks[ok],
                                            distance_threshold=5.0)
    return np.asarray(out), time.perf_counter() - t0


def _dense_scan(scan: dict, marks: np.ndarray, ids: tuple[str, ...]) -> list[Figure]:
    """The conformer's own time on one scan subdivided (midpoint) to well over 100,000 vertices."""
    import open3d as o3d
    from .rbf import RBF
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(scan["vertices"].astype(np.float64)),
                                     o3d.utility.Vector3iVector(scan["faces"].astype(np.int32)))
    mesh = mesh.subdivide_midpoint(1)
    dense = Surface(np.asarray(mesh.vertices), np.asarray(mesh.triangles))
    defaults = {p.name: p.default for p in RBF.params}
    conformer = RBF().conformer(defaults, ids)
    conformer.conform(marks, dense)  # the spline's factorisation is made once per worker: leave it out
    t0 = time.perf_counter()
    conformer.conform(marks, dense)
    return [at_most(f"conform.rbf: seconds for one frame onto a scan of {len(dense.vertices)} vertices (the "
                    f"ICT skin, {len(conformer.vertices)} vertices)", time.perf_counter() - t0, 0.5, "s")]


def conformer(quick: bool):
    frames, peer_frames = (15, (10,)) if quick else (100, (30, 60, 90))
    face = np.arange(len(ict.load().neutral)) < ict.FACE_VERTICES
    faces = ict.load().faces
    with tempfile.TemporaryDirectory() as tmp:
        graph = Path(tmp) / "take.yaml"
        graph.write_text(_graph(frames))
        store = Path(tmp) / "take.dcs"
        summary = run_graph(graph, store)
        root = zarr.open_group(str(store), mode="r")
        st = Store.open(str(store), "r")
        scans = st.read_ragged("overlap", "scan", range(frames), SCAN_FIELDS)
        surfaces = [Surface(s["vertices"], s["faces"]) for s in scans]
        got, truth = root["nodes/conform/mesh"][...], root["nodes/performance/mesh"][...]
        ours = accuracy.measure(got, truth, faces, surfaces, face)
        per_frame = summary["nodes"]["conform"]["seconds"] / frames
        figures = [
            at_most(f"conform.rbf: conformed to the true surface, median ({frames} frames, seen face)", ours.median,
                    0.3, "mm"),
            at_most("conform.rbf: the same, 95th percentile", ours.p95, 1.0, "mm"),
            at_most("conform.rbf: each vertex against its own true vertex, RMSE", ours.vertex_rmse, 2.0, "mm"),
            Figure("share of the face's vertices the pods see", round(100 * ours.seen, 1), "%", "(for information)",
                   True),
            at_most("conform.rbf: seconds a frame (engine items, reading the scan included)", per_frame, 0.5, "s"),
            Figure("scan vertices a frame, mean", int(np.mean([len(s["vertices"]) for s in scans])), "vertices",
                   "(for information)", True),
        ]
        figures += _dense_scan(scans[frames // 2], root["nodes/edited/landmarks"][frames // 2],
                               tuple(root["nodes/edited/landmarks"].attrs["labels"]))
        # the peer on a few frames, from the same landmarks onto the same scans
        g = generic.load(None, 1.0, None, None)
        ids = tuple(root["nodes/edited/landmarks"].attrs["labels"])
        marks = root["nodes/edited/landmarks"]
        peer, peer_s = [], 0.0
        for f in peer_frames:
            out, s = _amberg(g, scans[f], marks[f].astype(np.float64), ids)
            peer.append(out)
            peer_s += s
        pick = list(peer_frames)
        theirs = accuracy.measure(np.stack(peer), truth[pick], faces, [surfaces[f] for f in pick], face)
        same = accuracy.measure(got[pick], truth[pick], faces, [surfaces[f] for f in pick], face)
        figures += [
            Figure(f"trimesh nricp_amberg on frames {pick}: median / 95th pct / vertex RMSE",
                   f"{theirs.median:.3f} / {theirs.p95:.3f} / {theirs.vertex_rmse:.3f}", "mm", "(peer)", True),
            Figure("conform.rbf on the same frames: median / 95th pct / vertex RMSE",
                   f"{same.median:.3f} / {same.p95:.3f} / {same.vertex_rmse:.3f}", "mm", "(ours)", True),
            at_least("nricp_amberg's seconds a frame / conform.rbf's", peer_s / len(pick) / per_frame, 3.0, "ratio"),
            Figure("ours no worse than the peer (median, 95th pct and vertex RMSE)",
                   int(same.median <= theirs.median and same.p95 <= theirs.p95
                       and same.vertex_rmse <= theirs.vertex_rmse), "bool", "== 1",
                   same.median <= theirs.median and same.p95 <= theirs.p95 and same.vertex_rmse <= theirs.vertex_rmse),
        ]
    return figures


def gaussian(quick: bool):
    """filter.gaussian through the engine on the ICT head's sequence, against the convolution alone."""
    from dcs_filter.gaussian import smooth
    frames = 250 if quick else 1000
    with tempfile.TemporaryDirectory() as tmp:
        graph = Path(tmp) / "f.yaml"
        graph.write_text(f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}}}
  - id: smooth
    type: filter.gaussian
    inputs: {{input: performance.mesh}}
    truth: [input]
""")
        summary = run_graph(graph, Path(tmp) / "f.dcs")
        rate = frames / summary["nodes"]["smooth"]["seconds"]
        x = zarr.open_group(str(Path(tmp) / "f.dcs"), mode="r")["nodes/performance/mesh"][...]
        t0 = time.perf_counter()
        smooth(x, 1.0)
        alone = frames / (time.perf_counter() - t0)
    return [at_least(f"filter.gaussian, frames a second (sigma 1, {x.shape[1]} vertices, {frames} frames, "
                     "through the engine and the store)", rate, 500, "frames/s"),
            Figure("the same / the convolution alone", round(rate / alone, 3), "ratio", "(for information)", True),
]


BENCHMARKS = [Benchmark("conform", "the conformer against the truth and a peer, and its speed", conformer),
              Benchmark("filter.gaussian", "the Gaussian filter's throughput", gaussian)]
