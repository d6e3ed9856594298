"""Benchmarks of the conformers and the filter: accuracy against the synthetic
truth on a subject outside the fitters' basis (and, as the best case, on one inside it); on the
real james scan both ways beside trimesh's two non-rigid ICPs; and speed."""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr

from dcsflow import Benchmark, Figure, at_least, at_most, run_graph
from dcsflow.face import ict, landmarks
from dcsflow import Store
from dcsflow.face.surface import Surface
from dcsflow.face.porttypes import named
from dcs_landmarks import accuracy as landmark_accuracy
from dcs_synthetic.benchtakes import IN_BASIS, conformed_take

from . import accuracy, generic

SCAN_FIELDS = named("scan").fields


def _peer(name: str, g: generic.Generic, scan: dict, marks: np.ndarray, ids: tuple[str, ...]):
    """trimesh's nricp_amberg or nricp_sumner from the same landmarks onto the same scan, with its
    defaults as its documentation gives them: its vertices and seconds. (Its match distance, 0.1 by
    default, is in units of the source's bounding-box diagonal, to which it scales both meshes.)"""
    import trimesh
    xyz, vid = g.landmarks_for(ids)
    ok = (vid >= 0) & np.isfinite(marks).all(1)
    src = trimesh.Trimesh(g.vertices, g.faces, process=False)
    tgt = trimesh.Trimesh(scan["vertices"], scan["faces"], process=False)
    t0 = time.perf_counter()
    out = getattr(trimesh.registration, name)(src, tgt, source_landmarks=vid[ok], target_positions=marks[ok])
    return np.asarray(out), time.perf_counter() - t0


def _dense_scan(scan: dict, marks: np.ndarray, ids: tuple[str, ...]) -> list[Figure]:
    """conform.rbf's own time on one scan subdivided (midpoint) to well over 100,000 vertices."""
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


def basis_floor(truth: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Each frame's true mesh [F, V, 3] as closely as the trackers' basis holds it: the fitted head's
    neutral plus its identity and expression shapes, every weight free per frame and unbounded,
    least squares over the face region in the true head pose. No fit of that basis comes closer,
    however good its data: the floor of a start the conformer keeps the correspondence of."""
    from dcs_landmarks.common import fitter
    model = fitter().model
    f = ict.FACE_VERTICES
    deltas = np.concatenate([model.identities, model.expressions]).astype(np.float64)  # [S, V, 3]
    R, t = pose[:, :3, :3], pose[:, :3, 3]
    local = np.einsum("fji,fvj->fvi", R, truth.astype(np.float64) - t[:, None])  # R^T (x - t)
    offsets = (local[:, :f] - model.neutral[:f]).reshape(len(truth), -1).T
    weights, *_ = np.linalg.lstsq(deltas[:, :f].reshape(len(deltas), -1).T, offsets, rcond=None)
    fitted = model.neutral + np.einsum("sf,svi->fvi", weights, deltas)
    return np.einsum("fij,fvj->fvi", R, fitted) + t[:, None]


def _triple(a: accuracy.Accuracy) -> str:
    return f"{a.median:.3f} / {a.p95:.3f} / {a.vertex_rmse:.3f} / {a.whole_rmse:.3f}"


@dataclass
class Gate:
    """A figure and the limit that gates it on the subject the benchmark is a measure of (outside
    the fitters' basis); on the best case the same figure is reported."""
    name: str
    value: float
    limit: float
    unit: str

    def gated(self) -> list[Figure]:
        return [at_most(self.name, self.value, self.limit, self.unit)]

    def reported(self) -> list[Figure]:
        return [Figure(self.name, round(self.value, 4), self.unit, "(for information)", True)]


@dataclass
class Flags:
    """The tracked landmarks' confidence flags against their gates (``flag_figures``), gated or
    reported as a Gate is."""
    label: str
    marks: landmark_accuracy.Accuracy

    def gated(self) -> list[Figure]:
        return landmark_accuracy.flag_figures(self.label, self.marks, gated=True)

    def reported(self) -> list[Figure]:
        return landmark_accuracy.flag_figures(self.label, self.marks, gated=False)


def gated(rows: list) -> list[Figure]:
    """The rows as figures, each Gate and Flags gated."""
    return [f for row in rows for f in (row.gated() if isinstance(row, (Gate, Flags)) else [row])]


def reported(rows: list) -> list[Figure]:
    """The rows as figures, each Gate and Flags reported (the other figures keep their own gates)."""
    return [f for row in rows for f in (row.reported() if isinstance(row, (Gate, Flags)) else [row])]


def _take(frames: int, subject: str, label: str) -> tuple[list, zarr.Group, list[dict]]:
    """A synthetic take through the trackers and both conformers, against the truth: its rows
    (figures, and Gates and Flags for the caller to gate or report), its store's root and its scans."""
    from dcs_landmarks.common import landmark_set
    face = np.arange(len(ict.load().neutral)) < ict.FACE_VERTICES
    faces = ict.load().faces
    store, summary = conformed_take(frames, subject)
    root = zarr.open_group(str(store), mode="r")
    scans = Store.open(str(store), "r").read_ragged("scan", "overlap", range(frames), SCAN_FIELDS)
    surfaces = [Surface(s["vertices"], s["faces"]) for s in scans]
    truth = root["nodes/performance/mesh"][...]
    got = {n: accuracy.measure(root[f"nodes/{n}/{p}"][...], truth, faces, surfaces, face)
           for n, p in (("nicp", "mesh"), ("smooth", "output"), ("rbf", "mesh"), ("track", "head"))}
    floor = basis_floor(truth, root["nodes/performance/pose"][...])
    got["floor"] = accuracy.measure(floor, truth, faces, surfaces, face)
    true_marks = root["nodes/performance/landmarks"][...]
    marks, track, fit_only = (landmark_accuracy.measure(true_marks, root[f"nodes/{n}/landmarks"][...],
                                                        root[f"nodes/{n}/confidence"][...], landmarks.load_set())
                              for n in ("edited", "track", "fit_only"))
    floor_marks = floor[:, landmark_set({"landmark_set": None, "ict_landmarks": None})[1]]
    floor_off = np.linalg.norm(floor_marks[1:] - true_marks[1:], axis=-1)
    per_frame = summary.nodes["nicp"].seconds / frames
    nicp, smooth = got["nicp"], got["smooth"]
    rows = [
        Gate(f"{label}: conform.nicp from the tracked head, vertex to its own true vertex, RMSE over the seen "
             f"face ({frames} frames)", nicp.vertex_rmse, 1.5, "mm"),
        Figure(f"{label}: the same, the part along the surface", round(nicp.along_rmse, 3), "mm",
               "(for information)", True),
        Gate(f"{label}: the same over the whole face region", nicp.whole_rmse, 2.5, "mm"),
        Gate(f"{label}: conform.nicp to the true surface, median (seen face)", nicp.median, 0.3, "mm"),
        Gate(f"{label}: the same, 95th percentile", nicp.p95, 1.0, "mm"),
        Gate(f"{label}: smoothed (filter.gaussian, sigma 1, head pose), to the true surface, median",
             smooth.median, 0.3, "mm"),
        Gate(f"{label}: smoothed, 95th percentile", smooth.p95, 1.0, "mm"),
        Figure(f"{label}: smoothed, vertex RMSE seen / whole face", f"{smooth.vertex_rmse:.3f} / "
               f"{smooth.whole_rmse:.3f}", "mm", "(for information)", True),
        Figure(f"{label}: conform.rbf (spline from the generic): median / p95 / vertex RMSE seen / whole",
               _triple(got["rbf"]), "mm", "(the paper's method)", True),
        Figure(f"{label}: landmarks.track's fitted head (the start): median / p95 / vertex RMSE seen / whole",
               _triple(got["track"]), "mm", "(for information)", True),
        Figure(f"{label}: floor, the fitted basis's least-squares best fit to each frame's true mesh (truth "
               f"known): median / p95 / vertex RMSE seen / whole", _triple(got["floor"]), "mm",
               "(no fit of the basis comes closer)", True),
        Figure(f"{label}: floor: the part of its vertex RMSE (seen face) along the surface",
               round(got["floor"].along_rmse, 3), "mm", "(for information)", True),
        Figure(f"{label}: floor: its landmarks, RMSE / 95th percentile / frames over 2 mm",
               f"{np.sqrt(np.mean(floor_off ** 2)):.2f} / {np.percentile(floor_off, 95):.2f} / "
               f"{100 * np.mean(floor_off > 2.0):.1f}", "mm / mm / %", "(no fit of the basis comes closer)", True),
        Figure(f"{label}: share of the face's vertices the pods see", round(100 * nicp.seen, 1), "%",
               "(for information)", True),
        at_most(f"{label}: conform.nicp seconds a frame (engine items)", per_frame, 1.0, "s"),
        Gate(f"{label}: tracked landmarks, RMSE", marks.rmse, 1.0, "mm"),
        Gate(f"{label}: tracked landmarks, 95th percentile", marks.p95, 2.0, "mm"),
        Gate(f"{label}: tracked landmarks, drift (RMSE last 50 frames / first 50)", marks.drift, 1.3, "ratio"),
        Gate(f"{label}: tracked landmark-frames off by more than 2 mm", 100 * marks.off, 2.0, "%"),
        Flags(f"{label}: tracked landmarks", marks),
        Gate(f"{label}: landmarks.track's RMSE / the fit-only tracker's (flow off: the head fitted to each scan "
             "alone)", track.rmse / fit_only.rmse, 1.0, "ratio"),
        Figure(f"{label}: fit only: RMSE / 95th percentile / drift", f"{fit_only.rmse:.3f} / {fit_only.p95:.3f} / "
               f"{fit_only.drift:.3f}", "mm", "(baseline)", True),
    ]
    return rows, root, scans


def _james(peers: bool) -> list[Figure]:
    """The ICT head onto the real james scan through its iBUG landmarks 17-67, over the face region both
    ways: conform.nicp, conform.rbf and (``peers``) trimesh's two non-rigid ICPs with the same landmarks."""
    from dcs_synthetic.subject import repo_data
    from dcsflow.face import ljson, meshio
    from .nicp import NICP
    from .rbf import RBF
    folder = repo_data("menpo3d-james")
    scan = meshio.read(folder / "james.obj")
    points = ljson.read_ibug68(folder / "james.ljson")[17:]
    ids = landmarks.load_set(landmarks.DATA / "ibug68_landmarks.yaml").ids[17:]
    placement = str(landmarks.DATA / "ict_ibug68.yaml")
    face = np.arange(len(ict.load().neutral)) < ict.FACE_VERTICES
    surface = Surface(scan.vertices, scan.faces)
    runs, conformers = {}, {}
    for node in (NICP(), RBF()):
        conformer = node.conformer({p.name: p.default for p in node.params} | {"generic_landmarks": placement}, ids)
        conformer.conform(points, surface)  # the spline's factorisation, made once per worker
        timed = []
        for _ in range(2):  # the faster of two: one run's time on a shared machine is mostly its load
            t0 = time.perf_counter()
            vertices = conformer.conform(points, surface).vertices
            timed.append(time.perf_counter() - t0)
        runs[node.type] = vertices, min(timed)
        conformers[node.type] = conformer
    R, t = MOVE
    moved = Surface(scan.vertices.astype(np.float64) @ R.T + t, scan.faces)  # stored as float32, as a scan is
    back = (conformers["conform.nicp"].conform(points @ R.T + t, moved).vertices - t) @ R
    if peers:
        g = generic.load(None, 1.0, placement, None)
        for name in ("nricp_amberg", "nricp_sumner"):
            runs[f"trimesh {name}"] = _peer(name, g, {"vertices": scan.vertices, "faces": scan.faces}, points, ids)
    figures = []
    for name, (vertices, seconds) in runs.items():
        to_scan, to_face = accuracy.both_ways(vertices, ict.load().faces, face, scan.vertices, scan.faces)
        line = (f"{np.median(to_scan):.3f} / {np.percentile(to_scan, 95):.2f} / {np.median(to_face):.3f} / "
                f"{np.percentile(to_face, 95):.2f}")
        if name == "conform.nicp":
            figures += [at_most("james: conform.nicp, face region to the scan where it has surface (off its border "
                                "band), median",
                                float(np.median(to_scan)), 0.3, "mm"),
                        *_james_shape("james", vertices, scan, face),
                        *_james_shape("james moved rigidly (35 deg yaw, 300 mm), the result moved back", back, scan,
                                      face),
                        at_most("james: conform.nicp moved back against the unmoved one, RMS over the head",
                                float(np.sqrt(np.mean(np.sum((back - vertices) ** 2, axis=1)))), 0.05, "mm"),
                        Figure("james: the same, largest", round(float(np.linalg.norm(back - vertices, axis=1).max()),
                                                                 2), "mm", "(for information)", True),
                        at_most("james: the scan to the face region where it has surface, median",
                                float(np.median(to_face)), 0.3, "mm"),
                        Figure(f"james: share of the face region graded / of the scan (closest points over "
                               f"{accuracy.BORDER_BAND_MM:g} mm from the other's border)",
                               f"{100 * len(to_scan) / face.sum():.1f} / {100 * len(to_face) / len(scan.vertices):.1f}",
                               "%", "(for information)", True),
                        at_most("james: conform.nicp seconds", seconds, 1.0, "s")]
        figures.append(Figure(f"james: {name}: face to scan median / p95, scan to face median / p95 "
                              f"({seconds:.1f} s)", line, "mm", "(peer)" if "trimesh" in name else "(ours)", True))
    if peers:
        figures.append(at_least("james: trimesh nricp_sumner's seconds / conform.nicp's (the same input)",
                                runs["trimesh nricp_sumner"][1] / runs["conform.nicp"][1], 10.0, "ratio"))
    return figures


#: the rigid move the bench gives james's scan and landmarks: 35 degrees of yaw (about the scan's
#: up axis, y) and 300 mm of translation
MOVE = (np.array([[np.cos(np.deg2rad(35.0)), 0.0, np.sin(np.deg2rad(35.0))], [0.0, 1.0, 0.0],
                  [-np.sin(np.deg2rad(35.0)), 0.0, np.cos(np.deg2rad(35.0))]]), np.array([173.2, 173.2, 173.2]))


def _james_shape(label: str, vertices: np.ndarray, scan, face: np.ndarray) -> list[Figure]:
    """The gated rows of one conformed head on james: both ways over the face region (with the
    ears) where the other has surface, and its folded edges and flipped triangles (the grader's own
    count, against the generic head)."""
    faces = ict.load().faces.astype(np.int64)
    to_scan, to_face = accuracy.both_ways(vertices, faces, face, scan.vertices, scan.faces)
    generic = ict.load().neutral.astype(np.float64)
    facing = accuracy.both_ways(vertices, faces, face, scan.vertices, scan.faces,
                                accuracy.facing_scan(vertices, generic, faces, face, scan.vertices, scan.faces))[0]
    return [at_most(f"{label}: face region to the scan, 95th percentile", float(np.percentile(to_scan, 95)), 1.5,
                    "mm"),
            at_most(f"{label}: face region to the scan, share over 2 mm", 100 * float(np.mean(to_scan > 2.0)), 3.0,
                    "%"),
            Figure(f"{label}: the same over the region's vertices facing the scan's side (accuracy.facing_scan: "
                   f"the mouth's inside, nostrils and far sides of folds left out): 95th percentile / share over "
                   f"2 mm / share of the graded vertices kept", f"{np.percentile(facing, 95):.2f} / "
                   f"{100 * np.mean(facing > 2.0):.2f} / {100 * len(facing) / len(to_scan):.1f}", "mm / % / %",
                   "(for information)", True),
            at_most(f"{label}: the scan to the face region, 95th percentile", float(np.percentile(to_face, 95)), 0.9,
                    "mm"),
            at_most(f"{label}: folded edges of the face region (dihedral turn over 90 degrees; the generic has "
                    f"{accuracy.folded_edges(generic, faces, face)})",
                    accuracy.folded_edges(vertices, faces, face), 40, "edges"),
            at_most(f"{label}: flipped triangles of the face region (against the generic, rigidly fitted)",
                    accuracy.flipped_triangles(vertices, generic, faces, face), 5,
                    "triangles")]


def conformer(quick: bool):
    """The out-of-basis subject's take gated, with conform.rbf's time on a dense scan of it; the best
    case's reported."""
    from dcs_synthetic.subject import out_of_basis
    frames = 15 if quick else 100
    rows, root, scans = _take(frames, out_of_basis(), "out-of-basis subject")
    marks = root["nodes/edited/landmarks"]
    dense = _dense_scan(scans[frames // 2], marks[frames // 2], tuple(marks.attrs["labels"]))
    best, _, _ = _take(15 if quick else 50, IN_BASIS, "best case, a subject of the fitted basis")
    return gated(rows) + dense + reported(best)


def james(quick: bool):
    return _james(peers=not quick)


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
        rate = frames / summary.nodes["smooth"].seconds
        x = zarr.open_group(str(Path(tmp) / "f.dcs"), mode="r")["nodes/performance/mesh"][...]
        t0 = time.perf_counter()
        smooth(x, 1.0)
        alone = frames / (time.perf_counter() - t0)
    return [at_least(f"filter.gaussian, frames a second (sigma 1, {x.shape[1]} vertices, {frames} frames, "
                     "through the engine and the store)", rate, 500, "frames/s"),
            Figure("the same / the convolution alone", round(rate / alone, 3), "ratio", "(for information)", True),
]


#: the take conform.skinflow is measured on: the out-of-basis subject at 10 frames a second (its expressions
#: start half a second in: frame 5), filmed with the skin's detail (synthetic.rig's skin_detail)
SKINFLOW_FPS = 10.0
SKINFLOW = """\
  - id: nicp
    type: conform.nicp
    inputs: {scan: scan.overlap, landmarks: edited.landmarks, start: edited.head}
  - id: skinflow
    type: conform.skinflow
    inputs: {mesh: nicp.mesh, topology: nicp.topology, scan: scan.overlap, colour: rig.colour,
             calibration: rig.calibration}
"""


def anchored_drift(conformed: np.ndarray, truth: np.ndarray, faces: np.ndarray, region: np.ndarray,
                   anchor: int = 0) -> tuple[float, float]:
    """RMSE (mm) over ``region`` [V] bool of each conformed vertex [F, V, 3] from where the true
    surface carries the vertex's place at the anchor frame (its coordinates in the frame of its
    closest true triangle there, two edges and the normal, the same in each frame's true triangle):
    total and the part along the true surface. What a correspondence kept through time is graded
    by, whatever the anchor's own slide."""
    _, _, tri = Surface(truth[anchor], faces).closest_triangles(conformed[anchor][region])
    corners = faces[tri]

    def frames(mesh):
        a, b, c = (mesh[corners[:, k]].astype(np.float64) for k in range(3))
        n = np.cross(b - a, c - a)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
        return a, np.stack([b - a, c - a, n], axis=2)  # columns: the edges and the normal
    origin, basis = frames(truth[anchor])
    coords = np.linalg.solve(basis, (conformed[anchor][region] - origin)[..., None])
    total, along = [], []
    for f in range(len(truth)):
        if f == anchor:
            continue
        origin, basis = frames(truth[f])
        off = conformed[f][region] - origin - (basis @ coords)[..., 0]
        normal = basis[:, :, 2]
        total.append(np.sum(off ** 2, axis=1))
        along.append(np.sum((off - np.einsum("ij,ij->i", off, normal)[:, None] * normal) ** 2, axis=1))
    return float(np.sqrt(np.mean(np.concatenate(total)))), float(np.sqrt(np.mean(np.concatenate(along))))


def skin_flow(quick: bool):
    """conform.skinflow after conform.nicp on the out-of-basis subject filmed with the skin's detail:
    before and after, against each vertex's own true vertex and against the skin point it sat on at
    the anchor frame; and the landmarks read off the mesh (its vertices of the landmark set)."""
    from dcs_landmarks.common import landmark_set
    from dcs_synthetic.benchtakes import cached_take, take_graph
    from dcs_synthetic.subject import out_of_basis
    frames = 20 if quick else 60
    graph = take_graph(frames, subject=f"{out_of_basis()}, fps: {SKINFLOW_FPS}")
    rig = "    type: synthetic.rig\n"
    _, store, summary = cached_take(graph.replace(rig, rig + "    params: {skin_detail: true}\n") + SKINFLOW)
    root = zarr.open_group(str(store), mode="r")
    scans = Store.open(str(store), "r").read_ragged("scan", "overlap", range(frames), SCAN_FIELDS)
    surfaces = [Surface(s["vertices"], s["faces"]) for s in scans]
    truth = root["nodes/performance/mesh"][...]
    faces = ict.load().faces.astype(np.int64)
    face = np.arange(len(truth[0])) < ict.FACE_VERTICES
    true_marks = root["nodes/performance/landmarks"][...]
    vid = landmark_set({"landmark_set": None, "ict_landmarks": None})[1]
    seen = np.zeros(len(face), bool)  # the face's vertices the pods see in any frame after the anchor
    for t, s in zip(truth[1:], surfaces[1:]):
        seen |= accuracy.seen_face(t, s, face)
    rows, graded, drifts = [], {}, {}
    for name in ("nicp", "skinflow"):
        mesh = root[f"nodes/{name}/mesh"][...]
        a = graded[name] = accuracy.measure(mesh[1:], truth[1:], faces, surfaces[1:], face)
        drift, drift_along = drifts[name] = anchored_drift(mesh, truth, faces, seen)
        off = np.linalg.norm(mesh[1:, vid].astype(np.float64) - true_marks[1:], axis=-1)
        rows.append(Figure(f"{name}: vertex to its own true vertex, RMSE seen face / along the surface / whole "
                           f"face; to its anchor-frame skin point, RMSE / along; landmarks off the mesh, RMSE "
                           f"({frames - 1} frames after the anchor)",
                           f"{a.vertex_rmse:.3f} / {a.along_rmse:.3f} / {a.whole_rmse:.3f}; {drift:.3f} / "
                           f"{drift_along:.3f}; {np.sqrt(np.mean(off ** 2)):.3f}", "mm",
                           "(before)" if name == "nicp" else "(after)", True))
    now = graded["skinflow"]
    tracked = root["nodes/skinflow/fit"][1:, 0]
    return rows + [
        at_most("conform.skinflow: along-surface drift from the anchor-frame skin point, after / before",
                drifts["skinflow"][1] / drifts["nicp"][1], 0.8, "ratio"),
        at_most("conform.skinflow: vertex to its own true vertex, RMSE over the seen face", now.vertex_rmse, 1.0,
                "mm"),
        at_most("conform.skinflow: the same, the part along the surface", now.along_rmse, 0.7, "mm"),
        at_most("conform.skinflow: the same over the whole face region", now.whole_rmse, 1.3, "mm"),
        at_most("conform.skinflow: to the true surface, 95th percentile (seen face)", now.p95, 1.0, "mm"),
        Figure("conform.skinflow: share of the mesh's vertices tracked, mean over the frames",
               round(100 * float(np.mean(tracked)), 1), "%", "(for information)", True),
        at_most("conform.skinflow seconds a frame (engine items)", summary.nodes["skinflow"].seconds / frames, 2.0,
                "s"),
    ]


BENCHMARKS = [Benchmark("conform", "the conformers against the truth on a subject outside the fitters' basis (and the "
                        "best case), and their speed", conformer,
              covers=("dcs_filter", "dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_landmarks", "dcsflow.face")),
              Benchmark("conform.james", "the ICT head onto the real james scan, both ways over the face region, "
                        "beside trimesh's two non-rigid ICPs", james,
              covers=("dcsflow.face",)),
              Benchmark("filter.gaussian", "the Gaussian filter's throughput", gaussian,
              covers=("dcs_filter", "dcs_synthetic", "dcsflow.engine")),
              Benchmark("conform.skinflow", "conform.skinflow after conform.nicp on the out-of-basis subject filmed "
                        "with the skin's detail: the slide along the skin before and after", skin_flow,
              covers=("dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcs_landmarks", "dcsflow.face"))]
