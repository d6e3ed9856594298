"""Blend-shape weights: the bounded solve against scipy and its optimality conditions, the solve
node against the synthetic truth, the exports read back by readers of their own (a Live Link Face
CSV reader written from the published column list, ufbx, pxr's UsdSkel, Blender), the retarget,
and bad input."""

import csv
import json
import subprocess
import time

import numpy as np
import pytest
import zarr
from scipy.optimize import lsq_linear
from scipy.spatial.transform import Rotation

from dcsflow.engine import cli
from dcsflow.face import arkit, bounded, ict, objfile, shapeset
from dcs_export import readback
from conftest import ROOT, run, write_graph

FRAMES = 40
CHECK = (0, 17, 33)

# Epic's Live Link Face CSV, as the app exports a take: the columns written out here by hand
LLF_COLUMNS = """Timecode BlendShapeCount EyeBlinkLeft EyeLookDownLeft EyeLookInLeft EyeLookOutLeft EyeLookUpLeft
EyeSquintLeft EyeWideLeft EyeBlinkRight EyeLookDownRight EyeLookInRight EyeLookOutRight EyeLookUpRight EyeSquintRight
EyeWideRight JawForward JawRight JawLeft JawOpen MouthClose MouthFunnel MouthPucker MouthRight MouthLeft MouthSmileLeft
MouthSmileRight MouthFrownLeft MouthFrownRight MouthDimpleLeft MouthDimpleRight MouthStretchLeft MouthStretchRight
MouthRollLower MouthRollUpper MouthShrugLower MouthShrugUpper MouthPressLeft MouthPressRight MouthLowerDownLeft
MouthLowerDownRight MouthUpperUpLeft MouthUpperUpRight BrowDownLeft BrowDownRight BrowInnerUp BrowOuterUpLeft
BrowOuterUpRight CheekPuff CheekSquintLeft CheekSquintRight NoseSneerLeft NoseSneerRight TongueOut HeadYaw HeadPitch
HeadRoll LeftEyeYaw LeftEyePitch LeftEyeRoll RightEyeYaw RightEyePitch RightEyeRoll""".split()

GRAPH = f"""\
dcsflow: 1
frame_chunk: 10
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {FRAMES}, identity_seed: 3, expression_seed: 2}}
  - id: solve
    type: blendshapes.solve
    inputs: {{mesh: performance.mesh}}
    truth: [mesh]   # the true mesh, on purpose: the solve's best case, exact
  - id: from_landmarks
    type: blendshapes.solve
    inputs: {{landmarks: performance.landmarks}}
    truth: [landmarks]
  - id: fbx
    type: export.fbx
    inputs: {{mesh: performance.mesh, topology: performance.topology, shapes: solve.shapes, weights: solve.weights,
              pose: solve.pose}}
    params: {{rig: blendshapes}}
  - id: usd
    type: export.usdskel
    inputs: {{shapes: solve.shapes, weights: solve.weights, topology: performance.topology, pose: solve.pose}}
  - id: livelink
    type: export.livelink
    inputs: {{weights: solve.weights, pose: solve.pose}}
    params: {{timecode: "01:02:03:04"}}
  - id: table
    type: export.weights
    inputs: {{weights: solve.weights}}
  - id: other
    type: blendshapes.retarget
    inputs: {{weights: solve.weights, pose: solve.pose}}
    params: {{identity_weights: [1.0, -1.0, 0.5]}}
  - id: other_usd
    type: export.usdskel
    inputs: {{shapes: other.shapes, weights: other.weights, topology: other.topology, pose: solve.pose}}
  - id: arkit_rig
    type: blendshapes.retarget
    inputs: {{weights: solve.weights}}
    params: {{shapes: ARKIT_FOLDER}}
  - id: reread
    type: blendshapes.read
    params: {{file: TABLE_FILE, frames: {FRAMES}}}
"""


def _arkit_folder(folder):
    """A rig named after ARKit on the ICT head's topology: ARKit's shapes from the ICT ones (halves
    summed where ARKit has one shape), written as OBJ targets in mm."""
    s = shapeset.ict_set()
    folder.mkdir()
    objfile.write(folder / "neutral.obj", s.neutral, s.faces)
    index = {n: i for i, n in enumerate(s.names)}
    for name in ("EyeBlinkLeft", "JawOpen", "BrowInnerUp", "MouthSmileRight", "TongueOut"):
        parts = {"EyeBlinkLeft": ["eyeBlink_L"], "JawOpen": ["jawOpen"], "BrowInnerUp": ["browInnerUp_L", "browInnerUp_R"],
                 "MouthSmileRight": ["mouthSmile_R"], "TongueOut": []}[name]
        delta = sum((s.deltas[index[p]].astype(np.float64) for p in parts), np.zeros_like(s.neutral))
        objfile.write(folder / f"{name}.obj", s.neutral + delta, s.faces)
    return folder


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("blendshapes")
    folder = _arkit_folder(tmp / "arkit")
    # the reader reads the table the first run writes
    first = GRAPH.split("  - id: reread")[0].replace("ARKIT_FOLDER", str(folder))
    assert run(write_graph(tmp, first, "first.yaml"), tmp / "b.dcs", tmp / "out") == 0
    whole = GRAPH.replace("ARKIT_FOLDER", str(folder)).replace("TABLE_FILE", str(tmp / "out" / "table.csv"))
    assert run(write_graph(tmp, whole), tmp / "b.dcs", tmp / "out") == 0
    return tmp, zarr.open_group(str(tmp / "b.dcs"), mode="r")


def _remade(root, node: str) -> np.ndarray:
    """neutral + weights x deltas, posed: the rig's face per frame (mm), written here from the arrays."""
    shapes = root[f"nodes/{node}/shapes"]
    local = shapes["neutral"][...][None] + np.tensordot(root[f"nodes/{node}/weights"][...].astype(np.float64),
                                                        shapes["deltas"][...].astype(np.float64), axes=1)
    pose = root[f"nodes/{node}/pose"][...]
    return np.einsum("fij,fvj->fvi", pose[:, :3, :3], local) + pose[:, None, :3, 3]


# ---------------------------------------------------------------- the solver

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bounded_solve_equals_lsq_linear(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(300, 20)) @ np.diag(np.geomspace(1, 300, 20))  # badly scaled columns
    truth = np.clip(rng.uniform(-0.5, 1.5, (6, 20)), 0, 1)
    x = truth @ a.T + rng.normal(0, 0.5, (6, 300))
    ours = bounded.solve(a.T @ a, x @ a).weights
    for f in range(6):
        ref = lsq_linear(a, x[f], bounds=(0, 1), tol=1e-12).x
        cost = lambda w: 0.5 * np.sum((a @ w - x[f]) ** 2)
        assert cost(ours[f]) <= cost(ref) * (1 + 1e-9)
        assert np.abs(ours[f] - ref).max() < 1e-5


def test_bounded_solve_meets_the_optimality_conditions_with_l1_and_free_columns():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(200, 15))
    x = rng.normal(size=(10, 200)) * 2
    l1 = 3.0
    w = bounded.solve(a.T @ a, x @ a, l1=l1, free=2).weights
    grad = w @ (a.T @ a) - x @ a + np.r_[0.0, 0.0, np.full(13, l1)]  # written from the objective
    inside = (w[:, 2:] > 1e-9) & (w[:, 2:] < 1 - 1e-9)
    assert np.abs(grad[:, :2]).max() < 1e-6                       # unbounded: gradient zero
    assert np.abs(grad[:, 2:][inside]).max() < 1e-6
    assert (grad[:, 2:][w[:, 2:] <= 1e-9] >= -1e-6).all()           # at 0: pushing up costs
    assert (grad[:, 2:][w[:, 2:] >= 1 - 1e-9] <= 1e-6).all()        # at 1: pushing down costs
    assert (w[:, 2:] == 0).sum() > (bounded.solve(a.T @ a, x @ a, free=2).weights[:, 2:] == 0).sum()


def test_time_coupling_solves_the_coupled_problem():
    """Against lsq_linear on all frames stacked into one problem, the coupling as rows of its own."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(100, 8))
    n, s, mu = 30, 8, 40.0
    x = (np.sin(np.arange(n) / 5)[:, None] * 0.5 + 0.5) * a.sum(1) + rng.normal(0, 2, (n, 100))
    big = np.zeros((n * 100 + (n - 1) * s, n * s))
    for f in range(n):
        big[f * 100:(f + 1) * 100, f * s:(f + 1) * s] = a
    for f in range(n - 1):
        rows = slice(n * 100 + f * s, n * 100 + (f + 1) * s)
        big[rows, f * s:(f + 1) * s] = -np.sqrt(mu) * np.eye(s)
        big[rows, (f + 1) * s:(f + 2) * s] = np.sqrt(mu) * np.eye(s)
    ref = lsq_linear(big, np.r_[x.ravel(), np.zeros((n - 1) * s)], bounds=(0, 1), tol=1e-12).x.reshape(n, s)
    smooth = bounded.solve(a.T @ a, x @ a, smooth=mu, tol=1e-9).weights
    assert np.abs(smooth - ref).max() < 1e-4
    plain = bounded.solve(a.T @ a, x @ a).weights
    assert np.abs(np.diff(smooth, axis=0)).mean() < np.abs(np.diff(plain, axis=0)).mean()


def test_per_frame_gram_matrices_with_free_columns_equal_lsq_linear():
    rng = np.random.default_rng(11)
    a = rng.normal(size=(5, 80, 10)) * np.geomspace(1, 50, 10)
    x = rng.normal(size=(5, 80)) * 3
    w = bounded.solve(np.einsum("fri,frj->fij", a, a), np.einsum("fri,fr->fi", a, x), free=1).weights
    lower, upper = np.r_[-np.inf, np.zeros(9)], np.r_[np.inf, np.ones(9)]
    ref = [lsq_linear(a[f], x[f], bounds=(lower, upper), tol=1e-12).x for f in range(5)]
    assert np.abs(w - np.array(ref)).max() < 1e-6


def test_a_surface_fit_ignores_sliding_that_a_point_fit_takes_for_expression(solved):
    """The true mesh with each vertex slid along the surface (smoothly, up to 2 mm): the fit along
    the normals, with the landmark vertices in 3D, keeps the weights; a fit of every vertex in 3D
    does not."""
    from dcsflow.face import blendfit, headpose, landmarks
    from dcsflow.face.surface import vertex_normals
    _, root = solved
    mesh = root["nodes/performance/mesh"][...].astype(np.float64)
    truth = root["nodes/performance/weights"][...]
    s = shapeset.ict_set()
    rows = np.flatnonzero(s.region)
    normals = vertex_normals(mesh, s.faces)
    rng = np.random.default_rng(2)
    wave = np.sin(s.neutral[None, :, :1] / 9.0 + rng.uniform(0, 6, (len(mesh), 1, 3)))  # smooth in space
    slide = wave - np.einsum("fvc,fvc->fv", wave, normals)[..., None] * normals
    slid = mesh + 2.0 * slide * (np.arange(len(mesh)) > 0)[:, None, None]
    marks_ids = landmarks.set_on_model(landmarks.DEFAULT_SET, landmarks.ICT_PLACEMENT, len(s.neutral))[1]
    slid[:, marks_ids] = mesh[:, marks_ids]  # the landmarks were tracked where they are
    basis = blendfit.make_basis(s, rows, slid[0, rows])
    rot = blendfit.orientation(s, rows, slid[0, rows])
    marks = blendfit.Marks(blendfit.from_rotated(s.deltas[:, marks_ids] @ rot.T, slid[0, marks_ids], like=basis),
                           slid[:, marks_ids], 15.0)
    point, _, _ = blendfit.fit(basis, slid[:, rows])
    along, _, _ = blendfit.fit_surface(basis, slid[:, rows], normals[:, rows], marks)
    assert np.abs(along - truth).mean() < 0.4 * np.abs(point - truth).mean(), (np.abs(along - truth).mean(),
                                                                              np.abs(point - truth).mean())


# ---------------------------------------------------------------- names

def test_arkit_names_match_the_ict_expressions():
    names = ict.outline()[1]
    m, unmatched = arkit.matrix(names, arkit.ARKIT_52)
    assert unmatched == ["TongueOut"] and list(arkit.ARKIT_52) == LLF_COLUMNS[2:54]
    inner = arkit.ARKIT_52.index("BrowInnerUp")
    assert m[names.index("browInnerUp_L"), inner] == m[names.index("browInnerUp_R"), inner] == 0.5
    # _L is the subject's left: +x in the head's frame (the ICT eye blink moves the left lid)
    s = shapeset.ict_set()
    moved = np.linalg.norm(s.deltas[names.index("eyeBlink_L")], axis=1) > 1.0
    assert (s.neutral[moved, 0] > 0).all()
    assert m[names.index("eyeBlink_L"), arkit.ARKIT_52.index("EyeBlinkLeft")] == 1


# ---------------------------------------------------------------- the solve against the truth

def test_weights_from_the_true_mesh_and_landmarks_are_the_true_weights(solved):
    _, root = solved
    truth = root["nodes/performance/weights"][...]
    for node, limit in (("solve", 0.002), ("from_landmarks", 0.005)):
        err = np.abs(root[f"nodes/{node}/weights"][...] - truth)
        assert err.mean() <= limit, (node, err.mean())
        assert root[f"nodes/{node}/fit_mm"][...].max() < 0.1
    # the face re-made from the weights is the mesh they came from
    mesh = root["nodes/performance/mesh"][...].astype(np.float64)
    assert np.abs(_remade(root, "solve") - mesh).max() < 0.5
    assert np.sqrt(np.mean(np.sum((_remade(root, "solve") - mesh) ** 2, axis=-1))) < 0.05


# ---------------------------------------------------------------- the exports, read back

def _read_live_link(path):
    """Our own reader of the published layout: header, one row per frame."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def test_live_link_csv_reads_back(solved):
    tmp, root = solved
    rows = _read_live_link(tmp / "out" / "livelink.csv")
    with open(tmp / "out" / "livelink.csv") as f:
        assert f.readline().strip().split(",") == LLF_COLUMNS
    assert len(rows) == FRAMES
    assert [r["Timecode"] for r in rows[:2]] == ["01:02:03:04.000", "01:02:03:05.000"]
    assert rows[21]["Timecode"] == "01:02:04:00.000"  # 25 fps: frame 21 after :04 is the next second
    assert all(r["BlendShapeCount"] == "61" for r in rows)
    w = root["nodes/solve/weights"][...].astype(np.float64)
    names = ict.outline()[1]
    for f in CHECK:
        assert float(rows[f]["JawOpen"]) == pytest.approx(w[f, names.index("jawOpen")], abs=1e-6)
        assert float(rows[f]["EyeBlinkLeft"]) == pytest.approx(w[f, names.index("eyeBlink_L")], abs=1e-6)
        inner = 0.5 * (w[f, names.index("browInnerUp_L")] + w[f, names.index("browInnerUp_R")])
        assert float(rows[f]["BrowInnerUp"]) == pytest.approx(inner, abs=1e-6)
        assert float(rows[f]["TongueOut"]) == 0.0
        roll, yaw, pitch = Rotation.from_matrix(root["nodes/solve/pose"][f, :3, :3]).as_euler("ZYX")
        assert [float(rows[f][k]) for k in ("HeadYaw", "HeadPitch", "HeadRoll")] == pytest.approx(
            [yaw, pitch, roll], abs=1e-6)


def test_weights_table_reads_back_and_feeds_the_reader(solved):
    tmp, root = solved
    w = root["nodes/solve/weights"][...]
    with open(tmp / "out" / "table.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][:2] == ["frame", "time_s"] and tuple(rows[0][2:]) == ict.outline()[1]
    assert np.abs(np.array(rows[1:], float)[:, 2:] - w).max() <= 1e-6
    doc = json.loads((tmp / "out" / "table.json").read_text())
    assert doc["fps"] == 25.0 and np.abs(np.array(doc["weights"]) - w).max() <= 1e-6
    assert np.abs(root["nodes/reread/weights"][...] - w).max() <= 1e-6


def test_fbx_reads_back_in_ufbx_with_named_animated_shapes(solved):
    tmp, root = solved
    info, got = readback.ufbx_positions(tmp / "out" / "fbx.fbx", [f / 25.0 for f in CHECK])
    assert info["channels"] == [57]
    expect = _remade(root, "solve")[list(CHECK)] * 0.1  # cm
    assert np.abs(got - expect).max() <= 1e-4
    read = shapeset.fbx_file(tmp / "out" / "fbx.fbx")
    assert read.names == ict.outline()[1]
    assert np.abs(read.deltas - root["nodes/solve/shapes/deltas"][...]).max() <= 1e-4


def _usd_points(path, frames):
    """The UsdSkel rig evaluated from what pxr's UsdSkel API reads of it: rest points plus the
    animation's weighted blend-shape offsets, moved by the joint's skinning transform."""
    rig = readback.usdskel_rig(path, list(frames))
    assert rig["names"] == rig["order"]
    points = rig["rest"] + np.einsum("ts,svc->tvc", rig["weights"], rig["offsets"])
    joints = rig["joints"]
    return (np.einsum("tvc,tcd->tvd", points, joints[:, :3, :3]) + joints[:, None, 3, :3], rig["names"], rig["fps"],
            rig["meters_per_unit"])


def test_usdskel_reads_back_in_pxr(solved):
    tmp, root = solved
    got, names, fps, metres = _usd_points(tmp / "out" / "usd.usdc", CHECK)
    assert names == list(ict.outline()[1]) and fps == 25.0 and metres == pytest.approx(0.01)
    assert np.abs(got - _remade(root, "solve")[list(CHECK)] * 0.1).max() <= 1e-4


def test_retarget_plays_the_weights_on_other_shapes(solved):
    tmp, root = solved
    w = root["nodes/solve/weights"][...].astype(np.float64)
    names = ict.outline()[1]
    # a second ICT identity: the same shapes on another neutral, in the solved pose
    s = shapeset.ict_set(np.array([1.0, -1.0, 0.5], np.float32))
    pose = root["nodes/solve/pose"][...]
    local = s.neutral[None] + np.tensordot(w, s.deltas.astype(np.float64), axes=1)
    expect = np.einsum("fij,fvj->fvi", pose[:, :3, :3], local) + pose[:, None, :3, 3]
    assert np.abs(root["nodes/other/mesh"][...] - expect).max() < 1e-3
    got, names, _, _ = _usd_points(tmp / "out" / "other_usd.usdc", CHECK)  # exported the same ways
    assert names == list(ict.outline()[1]) and np.abs(got - expect[list(CHECK)] * 0.1).max() <= 1e-4
    # an ARKit-named OBJ rig: names matched, halves averaged, a shape no source drives stays 0
    got = root["nodes/arkit_rig/weights"]
    labels = list(got.attrs["labels"])
    got = got[...]
    assert sorted(labels) == sorted(["EyeBlinkLeft", "JawOpen", "BrowInnerUp", "MouthSmileRight", "TongueOut"])
    assert np.abs(got[:, labels.index("JawOpen")] - w[:, names.index("jawOpen")]).max() < 1e-6
    inner = 0.5 * (w[:, names.index("browInnerUp_L")] + w[:, names.index("browInnerUp_R")])
    assert np.abs(got[:, labels.index("BrowInnerUp")] - inner).max() < 1e-6
    assert (got[:, labels.index("TongueOut")] == 0).all()


@pytest.mark.slow
def test_blender_imports_the_shapes_and_their_animation(solved, tmp_path):
    tmp, root = solved
    py = ROOT / ".venv-blender" / "bin" / "python"
    if not py.exists():
        pytest.skip("no .venv-blender (bash .ci/install makes it)")
    job = [{"kind": k, "path": str(tmp / "out" / f), "frames": list(CHECK), "shape_values": True}
           for k, f in (("fbx", "fbx.fbx"), ("usd", "usd.usdc"))]
    (tmp_path / "job.json").write_text(json.dumps(job))
    done = subprocess.run([str(py), str(ROOT / "tests" / "blender" / "check_imports.py"), str(tmp_path / "job.json"),
                           str(tmp_path / "out.json")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    w = root["nodes/solve/weights"][...]
    names = list(ict.outline()[1])
    for entry, res in zip(job, json.loads((tmp_path / "out.json").read_text())):
        assert res["shape_key_names"] == names, entry["path"]
        values = np.array(res["shape_values"])  # [frames, shapes] as Blender evaluates them
        assert np.abs(values - w[list(CHECK)]).max() <= 1e-4, entry["path"]


# ---------------------------------------------------------------- bad input

def _base(tmp, extra: str) -> str:
    return f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: 5}}
{extra}"""


@pytest.mark.parametrize("case", ["vertex_count", "duplicate_names", "short_weights"])
def test_bad_shape_sets_and_weights_files_exit_2_naming_the_file(tmp_path, capsys, case):
    s = shapeset.ict_set()
    folder = tmp_path / "rig"
    folder.mkdir()
    objfile.write(folder / "neutral.obj", s.neutral, s.faces)
    objfile.write(folder / "jawOpen.obj", s.neutral + s.deltas[s.names.index("jawOpen")], s.faces)
    if case == "vertex_count":
        bad = folder / "mouthClose.obj"
        objfile.write(bad, s.neutral[:-10], s.faces[:100])
        extra = f"""  - id: solve
    type: blendshapes.solve
    inputs: {{mesh: performance.mesh}}
    truth: [mesh]
    params: {{shapes: {folder}}}"""
    elif case == "duplicate_names":
        bad = folder / "JawOpen.obj"
        objfile.write(bad, s.neutral, s.faces)
        extra = f"""  - id: solve
    type: blendshapes.solve
    inputs: {{mesh: performance.mesh}}
    truth: [mesh]
    params: {{shapes: {folder}}}"""
    else:
        bad = tmp_path / "weights.csv"
        bad.write_text("frame,time_s,jawOpen\n0,0.0,0.5\n1,0.04,0.25\n")
        extra = f"""  - id: weights
    type: blendshapes.read
    params: {{file: {bad}, frames: 5}}"""
    g = write_graph(tmp_path, _base(tmp_path, extra))
    t0 = time.perf_counter()
    assert cli.main(["validate", str(g)]) == 2
    assert time.perf_counter() - t0 < 2.0
    err = capsys.readouterr().err
    assert bad.name in err, err
    assert {"vertex_count": "vertices", "duplicate_names": "same shape", "short_weights": "2 frames"}[case] in err, err


def test_a_mesh_not_on_the_sets_topology_is_an_error(tmp_path, capsys):
    folder = tmp_path / "small"
    folder.mkdir()
    tri = np.array([[0, 1, 2]])
    objfile.write(folder / "neutral.obj", np.eye(3), tri)
    objfile.write(folder / "a.obj", np.eye(3) * 2, tri)
    g = write_graph(tmp_path, _base(tmp_path, f"""  - id: solve
    type: blendshapes.solve
    inputs: {{mesh: performance.mesh}}
    truth: [mesh]
    params: {{shapes: {folder}}}"""))
    assert cli.main(["validate", str(g)]) == 2
    assert "11248 vertices" in capsys.readouterr().err
