"""Benchmarks of the exporters: seconds to write a take of the 11k-vertex ICT skin, and
whether their memory grows with the take (the same exporter on a take four times as long)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import Benchmark, Figure, at_most, run_measured

EXPORTERS = {
    "fbx_skin": ("export.fbx", "{mesh: performance.mesh, topology: performance.topology, "
                               "landmarks: performance.landmarks, pose: faps.pose}", "{rig: skin}"),
    "fbx_shapes": ("export.fbx", "{mesh: performance.mesh, topology: performance.topology, faps: faps.faps, "
                                 "fapu: faps.fapu, pose: faps.pose}", "{rig: blendshapes}"),
    "fbx_cache": ("export.fbx", "{mesh: performance.mesh, topology: performance.topology}", "{rig: cache}"),
    "usd": ("export.usd", "{mesh: performance.mesh, topology: performance.topology}", "{}"),
    "pc2": ("export.pc2", "{mesh: performance.mesh, topology: performance.topology}", "{}"),
    "mdd": ("export.mdd", "{mesh: performance.mesh, topology: performance.topology}", "{}"),
    "creatoon": ("export.creatoon", "{faps: faps.faps, fapu: faps.fapu}", "{}"),
}



def _graph(frames: int) -> str:
    text = f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}}}
  - id: faps
    type: fap.encode
    inputs: {{landmarks: performance.landmarks}}
    truth: [landmarks]
"""
    for node, (kind, inputs, params) in EXPORTERS.items():
        text += f"  - id: {node}\n    type: {kind}\n    inputs: {inputs}\n    params: {params}\n"
    return text


def _measure(graph: Path, store: Path, node: str) -> dict:
    """One exporter, forced, in a fresh process: its seconds and the process's peak memory."""
    done = run_measured(graph, store, until=node, force=(node,))
    return {"seconds": done.summary.nodes[node].seconds, "peak_mb": done.peak_mb}


def _skin_error(store: Path) -> Figure:
    """The skinned rig of export.fbx (as rigs.Skin evaluates it) against the exact vertices."""
    import numpy as np
    import zarr
    from dcsflow.face import headpose
    from . import rigs
    root = zarr.open_group(str(store), mode="r")
    mesh, pose = root["nodes/performance/mesh"], root["nodes/faps/pose"][...]
    rest = headpose.to_head(mesh[:1].astype(np.float64), pose[:1])[0]
    skin = rigs.Skin(rest, headpose.to_head(root["nodes/performance/landmarks"][:1].astype(np.float64), pose[:1])[0])
    err = []
    for a in range(0, mesh.shape[0], 100):
        exact = mesh[a:a + 100].astype(np.float64)
        deltas = skin.deltas(headpose.to_head(exact, pose[a:a + 100]))
        got = np.stack([skin.evaluate(d, pose[a + i]) for i, d in enumerate(deltas)])
        err.append(np.sum((got - exact) ** 2, axis=-1).ravel())
    e = np.sqrt(np.concatenate(err))
    return Figure(f"fbx_skin: skinned rig against the exact vertices, RMS / 95th pct ({mesh.shape[0]} frames)",
                  f"{np.sqrt(np.mean(e ** 2)):.2f} / {np.percentile(e, 95):.2f}", "mm", "(for information)", True)


def _round_trip(store: Path, frames: int) -> Figure:
    """The exact-motion files read back by independent readers at the first, middle and last
    frames, each in its exporter's default unit (FBX and USD cm, the point caches mm, as the store)."""
    import numpy as np
    import zarr
    from dcsflow.face import pointcache
    from . import readback
    out = store.parent / "out"
    pick = [0, frames // 2, frames - 1]
    truth = zarr.open_group(str(store), mode="r")["nodes/performance/mesh"].get_orthogonal_selection(
        (pick, slice(None), slice(None))).astype(np.float64)
    _, fbx = readback.ufbx_positions(out / "fbx_cache.fbx", [f / 25.0 for f in pick])
    _, usd = readback.usd_points(out / "usd.usdc", "/dcsflow/usd", pick)
    read_mm = (fbx * 10, usd * 10, pointcache.read_pc2(out / "pc2.pc2")[0][pick],
               pointcache.read_mdd(out / "mdd.mdd")[0][pick])
    worst = max(float(np.abs(x - truth).max()) for x in read_mm)
    return at_most(f"round trip of {frames} frames (FBX cache via ufbx, USD via pxr, PC2, MDD): largest error",
                   worst, 1e-3, "mm")


def exporters(quick: bool):
    short, long = (250, 1000) if quick else (1000, 4000)
    figures = []
    with tempfile.TemporaryDirectory() as tmp:
        runs = {}
        for frames in (short, long):
            graph = Path(tmp) / f"g{frames}.yaml"
            graph.write_text(_graph(frames))
            store = Path(tmp) / f"s{frames}.dcs"
            _measure(graph, store, "faps")  # the take itself, once
            runs[frames] = {node: _measure(graph, store, node) for node in EXPORTERS}
            if frames == short:
                figures += [_skin_error(store), _round_trip(store, frames)]
    for node in EXPORTERS:
        a, b = runs[short][node], runs[long][node]
        seconds = a["seconds"] * 1000 / short
        figures.append(at_most(f"{node}: seconds for 1,000 frames of the ICT skin (from {short})", seconds, 10.0,
                               "s"))
        figures.append(at_most(f"{node}: peak memory on {long} frames / on {short}", b["peak_mb"] / a["peak_mb"],
                               1.1, "ratio"))
        figures.append(Figure(f"{node}: peak memory on {long} frames", round(b["peak_mb"]), "MB",
                              "(for information)", True))
    return figures


BENCHMARKS = [Benchmark("export", "exporters: speed and memory on long takes", exporters,
              covers=("dcsflow.face",))]
