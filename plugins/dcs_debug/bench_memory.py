"""Benchmark of memory on a ten-minute take: the post-capture pipeline of the built-in plugins,
each run in a fresh process, on the take and on a tenth of it."""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import Benchmark, Figure, Store, at_most, run_measured

from .benchlib import per_frame_mb


#: after capture: a mesh sequence (the synthetic performance's) as scans, landmarks placed and
#: tracked, edits, FAPs, the conformer, the filter and every exporter
POST_CAPTURE = """\
dcsflow: 1
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: {frames}}}}}
  - {{id: scan, type: mesh.from_sequence, inputs: {{mesh: performance.mesh, topology: performance.topology,
     colours: performance.albedo}}, truth: [mesh]}}
  - {{id: place, type: landmarks.place, inputs: {{scan: scan.scan}}}}
  - {{id: track, type: landmarks.project, inputs: {{scan: scan.scan, start: place.keyframe}}}}
  - {{id: landmarks, type: landmarks.edits, inputs: {{landmarks: track.landmarks, confidence: track.confidence}}}}
  - {{id: faps, type: fap.encode, inputs: {{landmarks: landmarks.landmarks}}}}
  - {{id: conform, type: conform.rbf, inputs: {{scan: scan.scan, landmarks: landmarks.landmarks}}}}
  - {{id: smooth, type: filter.gaussian, inputs: {{input: conform.mesh}}}}
  - {{id: fap_file, type: export.fap, inputs: {{faps: faps.faps, fapu: faps.fapu}}}}
  - {{id: creatoon, type: export.creatoon, inputs: {{faps: faps.faps, fapu: faps.fapu}}}}
  - {{id: table, type: export.landmarks, inputs: {{landmarks: landmarks.landmarks, confidence: landmarks.confidence}}}}
  - {{id: fbx, type: export.fbx, inputs: {{mesh: smooth.output, topology: conform.topology,
     landmarks: landmarks.landmarks, pose: faps.pose}}}}
  - {{id: usd, type: export.usd, inputs: {{mesh: smooth.output, topology: conform.topology}}}}
  - {{id: pc2, type: export.pc2, inputs: {{mesh: smooth.output, topology: conform.topology}}}}
"""


def long_take(quick: bool):
    """The post-capture graph on a ten-minute take (15,000 frames) and on a tenth of it, each in
    a fresh process: peak resident memory, and how it grows with the take."""
    short, long = (60, 600) if quick else (1500, 15_000)
    runs, store_mb = {}, {}
    with tempfile.TemporaryDirectory() as d:
        for frames in (short, long):
            folder = Path(d) / str(frames)
            folder.mkdir()
            (folder / "take.yaml").write_text(POST_CAPTURE.format(frames=frames))
            runs[frames] = run_measured(folder / "take.yaml", folder / "take.dcs")
            store_mb[frames] = sum(per_frame_mb(Store.open(str(folder / "take.dcs"), "r"), frames).values())
    a, b = runs[short], runs[long]
    return [
        at_most(f"post-capture graph, {long} frames: peak resident memory", b.peak_mb, 1536.0, "MB"),
        at_most(f"peak memory on {long} frames / on {short}", b.peak_mb / a.peak_mb, 1.3, "ratio"),
        Figure(f"peak resident memory on {short} frames", round(a.peak_mb), "MB", "(for information)", True),
        Figure(f"its store on {long} frames, a frame (in all)",
               f"{store_mb[long]:.3f} ({store_mb[long] * long / 1e3:.1f} GB)", "MB", "(for information)", True),
        Figure(f"seconds a frame on {long} frames", round(b.summary.seconds / long, 3), "s",
               "(for information)", True),
    ]


BENCHMARKS = [
    Benchmark("engine.long_take", "memory of the post-capture graph on a ten-minute take", long_take,
              covers=("dcsflow.engine", "dcs_fap", "dcs_conform", "dcs_filter", "dcs_export")),
]
