"""Mesher benchmark: seconds a frame of each mesher on the synthetic rig's stereo points."""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import Benchmark, Figure, at_most

MESHERS = {"poisson": "mesh.poisson", "screened": "mesh.screened_poisson", "tsdf": "mesh.tsdf"}


def _run(tmp: Path, frames: int, meshers: dict) -> dict:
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


BENCHMARKS = [Benchmark("mesh.speed", "seconds a frame of each mesher, on one synthetic frame's points", speed)]
