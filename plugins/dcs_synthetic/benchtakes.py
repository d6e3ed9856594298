"""The synthetic takes the benchmarks and the tests measure: graphs of the synthetic performance
filmed by the synthetic rig through stereo, meshing, the landmark trackers and, for the conformers'
and the blend-shape solve's benchmarks, the conformers, the filter and the solves; and each take run
once per process, so that benchmarks measuring the same take in one ``dcsflow bench`` command share
its run.

The graphs name the other plugins' node types; this module imports none of them.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from dcsflow import RunSummary, run_graph

#: the subject made of the basis the fitters fit: their best case (``subject.out_of_basis()`` is not)
IN_BASIS = "identity_seed: 3"


def scanned_graph(frames: int, frame_chunk: int, performance: str, wrinkles: bool = False) -> str:
    """A graph of a synthetic take up to its fused scans: performance, rig, stereo, scan.
    ``performance``: the performance's params besides its frames (YAML flow mapping entries);
    ``wrinkles``: the subject wrinkled (docs/sources.md, "Wrinkles"), and the rig filming them."""
    wrinkled = (", wrinkles: true", ",\n             wrinkles: performance.wrinkles") if wrinkles else ("", "")
    return f"""\
dcsflow: 1
frame_chunk: {frame_chunk}
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}, {performance}{wrinkled[0]}}}
  - id: rig
    type: synthetic.rig
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo{wrinkled[1]}}}
  - id: stereo
    type: stereo.sgbm
    inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}
  - id: scan
    type: mesh.tsdf
    inputs: {{points: stereo.points, depth: stereo.depth, calibration: rig.calibration}}
"""


def placed_graph(frames: int, frame_chunk: int = 25, expression_seed: int = 0, subject: str = IN_BASIS) -> str:
    """A graph of a synthetic take up to the landmark set placed on frame 0: ``scanned_graph``,
    then place. ``subject``: the performance's params that make the face (YAML flow mapping
    entries)."""
    return scanned_graph(frames, frame_chunk, f"{subject}, expression_seed: {expression_seed}") + """\
  - id: place
    type: landmarks.place
    inputs: {scan: scan.scan, calibration: rig.calibration}
"""


def take_graph(frames: int, frame_chunk: int = 25, expression_seed: int = 0, subject: str = IN_BASIS) -> str:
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


#: the tracker without optical flow: the head fitted to each frame's scan alone
FIT_ONLY = """\
  - id: fit_only
    type: landmarks.track
    params: {flow: false}
    inputs: {colour: rig.colour, calibration: rig.calibration, scan: scan.scan, start: place.keyframe}
"""

#: after ``take_graph`` and FIT_ONLY: both conformers, the filter and the blend-shape solves (from the
#: smoothed mesh, from the landmarks, and the floor's from the truth)
CONFORMED = """\
  - id: rbf
    type: conform.rbf
    inputs: {scan: scan.overlap, landmarks: edited.landmarks}
  - id: nicp
    type: conform.nicp
    inputs: {scan: scan.overlap, landmarks: edited.landmarks, start: edited.head}
  - id: smooth
    type: filter.gaussian
    inputs: {input: nicp.mesh, pose: faps.pose}
  - id: solve
    type: blendshapes.solve
    inputs: {mesh: smooth.output, pose: faps.pose}
  - id: solve_landmarks
    type: blendshapes.solve
    inputs: {landmarks: edited.landmarks, pose: faps.pose}
  - id: solve_truth
    type: blendshapes.solve
    inputs: {mesh: performance.mesh, pose: performance.pose}
    truth: [mesh, pose]   # the floor: the solve given the true surface and head pose
"""

_TAKES: dict[str, tuple[Path, Path, RunSummary]] = {}
_FOLDERS: list[tempfile.TemporaryDirectory] = []


def cached_take(graph_text: str) -> tuple[Path, Path, RunSummary]:
    """(graph, store, run summary) of a graph run once per process. The store lives until the
    process ends."""
    if graph_text not in _TAKES:
        _FOLDERS.append(tempfile.TemporaryDirectory())
        graph = Path(_FOLDERS[-1].name) / "take.yaml"
        graph.write_text(graph_text)
        store = Path(_FOLDERS[-1].name) / "take.dcs"
        _TAKES[graph_text] = graph, store, run_graph(graph, store)
    return _TAKES[graph_text]


def tracked_take(frames: int) -> tuple[Path, Path, RunSummary]:
    """The trackers' take of the best-case subject: ``take_graph`` with the fit-only tracker beside."""
    return cached_take(take_graph(frames) + FIT_ONLY)


def conformed_take(frames: int, subject: str) -> tuple[Path, RunSummary]:
    """The store and run summary of a take through the trackers (the fit-only one beside), both
    conformers, the filter and the blend-shape solves: what the conformers' benchmark and
    ``blendshapes.accuracy`` measure."""
    _, store, summary = cached_take(take_graph(frames, subject=subject) + FIT_ONLY + CONFORMED)
    return store, summary
