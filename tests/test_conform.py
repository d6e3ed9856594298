"""The conformer and the Gaussian filter: against the synthetic truth, on a real scan, and bad input."""

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import conform
from dcsflow.face import meshio
from dcsflow.face import ict, landmarks, ljson
from dcsflow.engine.store import Store
from dcsflow.face.surface import Surface
from dcsflow.face.porttypes import named
from dcs_conform import accuracy, generic
from dcs_filter.gaussian import smooth
from dcs_synthetic.benchtakes import take_graph
from conftest import REPO_DATA, TAKE_FRAMES, run, write_graph

SCAN_FIELDS = named("scan").fields
FACE = np.arange(11248) < ict.FACE_VERTICES


def _scans(store, frames):
    st = Store.open(str(store), "r")
    scans = [st.read_ragged("scan", "overlap", range(f, f + 1), SCAN_FIELDS)[0] for f in frames]
    return [Surface(s["vertices"], s["faces"]) for s in scans]


def test_conformed_mesh_meets_the_truth_on_the_synthetic_rig(tracked_take):
    """Generic = the ICT neutral head, subject outside the fitters' basis; tracked landmarks and
    stereo scans. conform.rbf (the paper's method) is reported, not gated, by the conformers'
    benchmark: docs/performance.md, "Conformers and filter", gives it on this subject as median 0.262,
    95th percentile 1.569 and vertex RMSE over the seen face 3.628 mm, which the test holds it to."""
    tmp, _ = tracked_take
    root = zarr.open_group(str(tmp / "t.dcs"), mode="r")
    frames = range(0, TAKE_FRAMES, 3)
    got = root["nodes/conform/mesh"][frames.start:frames.stop:frames.step]
    truth = root["nodes/performance/mesh"][frames.start:frames.stop:frames.step]
    acc = accuracy.measure(got, truth, ict.load().faces, _scans(tmp / "t.dcs", frames), FACE)
    assert acc.median <= 0.3 and acc.p95 <= 1.6 and acc.vertex_rmse <= 3.7, acc
    assert acc.seen >= 0.5, acc
    fit = root["nodes/conform/fit"][...]
    assert (fit[:, 0] > 0.4).all() and (fit[:, 1] < 0.6).all(), fit
    topo = root["nodes/conform/topology"]
    assert topo["faces"].shape == (22288, 3) and topo["uv"].shape[1] == 2 and topo["faces_uv"].shape == (22288, 3)


def test_the_mesh_moves_with_the_face(tracked_take):
    root = zarr.open_group(str(tracked_take[0] / "t.dcs"), mode="r")
    mesh = root["nodes/conform/mesh"]
    truth = root["nodes/performance/mesh"]
    last = TAKE_FRAMES - 1
    moved = np.linalg.norm(mesh[last] - mesh[0], axis=1)[FACE].mean()
    assert moved > 3.0 and abs(moved - np.linalg.norm(truth[last] - truth[0], axis=1)[FACE].mean()) < 1.0


@pytest.fixture(scope="module")
def truth(tmp_path_factory):
    """A synthetic performance alone: its true meshes serve as scans, its true landmarks as input."""
    tmp = tmp_path_factory.mktemp("truth")
    g = write_graph(tmp, "dcsflow: 1\nnodes:\n  - id: performance\n    type: synthetic.performance\n"
                         "    params: {frames: 60, identity_seed: 3, expression_seed: 2}\n")
    assert run(g, tmp / "p.dcs", tmp / "out") == 0
    root = zarr.open_group(str(tmp / "p.dcs"), mode="r")
    return root["nodes/performance/mesh"][::6].astype(np.float64), root["nodes/performance/landmarks"][::6]


def test_true_scans_and_true_landmarks_give_a_tenth_of_a_millimetre(truth):
    meshes, marks = truth
    g = generic.load(None, 1.0, None, None)
    xyz, vid = g.landmarks_for(landmarks.load_set().ids)
    c = conform.Conformer(g.vertices, g.faces, xyz, vid, g.snap)
    surfaces = [Surface(m, g.faces) for m in meshes]
    got = np.stack([c.conform(lm, s).vertices for lm, s in zip(marks, surfaces)])
    acc = accuracy.measure(got, meshes, g.faces, surfaces, FACE)
    assert acc.median <= 0.1, acc
    # the paper's spline through space drags the lips together on an open mouth: the surface spline does not
    space = conform.Conformer(g.vertices, g.faces, xyz, vid, g.snap, spline="space")
    worse = accuracy.measure(np.stack([space.conform(lm, s).vertices for lm, s in zip(marks, surfaces)]), meshes,
                             g.faces, surfaces, FACE)
    assert acc.vertex_rmse < worse.vertex_rmse, (acc, worse)


def test_the_ict_head_conformed_to_a_real_scan():
    """menpo3d's 'james' scan with its 68 landmarks (the jaw contour left out: annotators put it elsewhere)."""
    scan, points = _james()
    ids = landmarks.load_set(landmarks.DATA / "ibug68_landmarks.yaml").ids[17:]
    g = generic.load(None, 1.0, str(landmarks.DATA / "ict_ibug68.yaml"), None)
    xyz, vid = g.landmarks_for(ids)
    surface = Surface(scan.vertices, scan.faces)
    result = conform.Conformer(g.vertices, g.faces, xyz, vid, g.snap).conform(points[17:], surface)
    closest, _, tri = surface.closest_triangles(result.vertices)
    covered = g.snap & ~conform.border_triangles(surface)[tri]
    d = np.linalg.norm(closest - result.vertices, axis=1)[covered]
    assert covered.sum() > 5000 and np.median(d) <= 0.5, (covered.sum(), np.median(d))


def _james():
    folder = REPO_DATA / "menpo3d-james"
    scan = meshio.read(folder / "james.obj")
    return scan, ljson.read_ibug68(folder / "james.ljson")


def test_nicp_covers_the_real_scan_both_ways_where_the_spline_stage_does_not():
    """conform.nicp (spline, then non-rigid ICP both ways) and conform.rbf on james, through the
    iBUG landmarks 17-67: the whole face region, not only what snapped."""
    from dcs_conform.nicp import NICP
    from dcs_conform.rbf import RBF
    scan, points = _james()
    ids = landmarks.load_set(landmarks.DATA / "ibug68_landmarks.yaml").ids[17:]
    surface = Surface(scan.vertices, scan.faces)
    got = {}
    for node in (NICP(), RBF()):
        p = {q.name: q.default for q in node.params} | {"generic_landmarks": str(landmarks.DATA / "ict_ibug68.yaml")}
        got[node.type] = accuracy.both_ways(node.conformer(p, ids).conform(points[17:], surface).vertices,
                                            ict.load().faces, FACE, scan.vertices, scan.faces)
    to_scan, to_face = got["conform.nicp"]
    assert np.median(to_scan) <= 0.3 and np.percentile(to_scan, 90) <= 2.0, np.percentile(to_scan, [50, 90, 95])
    assert np.median(to_face) <= 0.3 and np.percentile(to_face, 95) <= 2.0, np.percentile(to_face, [50, 95])
    rbf_scan, rbf_face = got["conform.rbf"]
    assert np.percentile(rbf_scan, 90) > 3 * np.percentile(to_scan, 90)
    assert np.percentile(rbf_face, 95) > 3 * np.percentile(to_face, 95)


def test_nicp_from_the_tracked_head_meets_the_truth(tracked_take):
    """conform.nicp started from landmarks.track's fitted head: closer to the true vertices than
    conform.rbf, and on the true surface."""
    tmp, _ = tracked_take
    root = zarr.open_group(str(tmp / "t.dcs"), mode="r")
    frames = range(0, TAKE_FRAMES, 3)
    truth = root["nodes/performance/mesh"][frames.start:frames.stop:frames.step]
    scans = _scans(tmp / "t.dcs", frames)
    got = {n: accuracy.measure(root[f"nodes/{n}/mesh"][frames.start:frames.stop:frames.step], truth,
                               ict.load().faces, scans, FACE) for n in ("nicp", "conform")}
    assert got["nicp"].median <= 0.3 and got["nicp"].p95 <= 1.0, got
    assert got["nicp"].vertex_rmse <= 0.8 * got["conform"].vertex_rmse, got


def test_filter_chunks_equal_the_whole_take_and_smooth_jitter(tmp_path):
    """filter.gaussian over 10-frame chunks against one pass over the whole take; a mask and a
    sigma map; landmarks filtered in the head's frame."""
    np.save(tmp_path / "mouth.npy", np.arange(5000, 7000))
    sigmas = np.zeros(11248)
    sigmas[:3000], sigmas[3000:6000] = 0.5, 2.0
    np.savetxt(tmp_path / "sigmas.txt", sigmas)
    g = write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 10
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: 75, identity_seed: 3, expression_seed: 1}}
  - id: smooth
    type: filter.gaussian
    inputs: {{input: performance.mesh}}
    truth: [input]
    params: {{sigma: 1.5}}
  - id: masked
    type: filter.gaussian
    inputs: {{input: performance.mesh}}
    truth: [input]
    params: {{mask: {tmp_path / 'mouth.npy'}}}
  - id: mapped
    type: filter.gaussian
    inputs: {{input: performance.mesh}}
    truth: [input]
    params: {{sigma_map: {tmp_path / 'sigmas.txt'}}}
  - id: smooth_landmarks
    type: filter.gaussian_landmarks
    inputs: {{input: performance.landmarks, pose: performance.pose}}
    truth: [input, pose]
""")
    assert run(g, tmp_path / "s.dcs", tmp_path / "out") == 0
    root = zarr.open_group(str(tmp_path / "s.dcs"), mode="r")
    mesh = root["nodes/performance/mesh"][...]
    assert np.array_equal(root["nodes/smooth/output"][...], smooth(mesh, 1.5).astype(np.float32))
    masked = root["nodes/masked/output"][...]
    assert np.array_equal(masked[:, :5000], mesh[:, :5000]) and np.array_equal(masked[:, 7000:], mesh[:, 7000:])
    assert np.array_equal(masked[:, 5000:7000], smooth(mesh[:, 5000:7000], 1.0))
    mapped = root["nodes/mapped/output"][...]
    assert np.array_equal(mapped[:, :3000], smooth(mesh[:, :3000], 0.5))
    assert np.array_equal(mapped[:, 3000:6000], smooth(mesh[:, 3000:6000], 2.0))
    assert np.array_equal(mapped[:, 6000:], mesh[:, 6000:])
    marks, pose = root["nodes/performance/landmarks"][...], root["nodes/performance/pose"][...]
    R, t = pose[:, :3, :3], pose[:, :3, 3]
    head = np.einsum("fji,fnj->fni", R, marks - t[:, None])
    back = np.einsum("fij,fnj->fni", R, smooth(head, 1.0)) + t[:, None]
    assert np.allclose(root["nodes/smooth_landmarks/output"][...], back, atol=1e-4)


def test_filter_takes_out_jitter_and_keeps_the_peaks():
    """sigma = 1 frame on the truth plus 0.3 mm of noise per vertex and frame: jitter (RMS second
    difference where the truth is still) falls 3 times or more; jaw and blink peaks keep 90%."""
    model = ict.load()
    rng = np.random.default_rng(5)
    # a still stretch, a blink of 8 frames (320 ms) and a jaw opening, on the ICT head with identity 0
    n = 60
    w = np.zeros((n, len(model.expression_names)))
    w[30:50, model.expression("jawOpen")] = np.sin(np.linspace(0, np.pi, 20)) * 0.6
    w[10:18, model.expression("eyeBlink_L")] = np.sin(np.linspace(0, np.pi, 8))
    clean = model.pose(model.neutral, w).astype(np.float64)
    noisy = clean + rng.normal(0, 0.3, clean.shape)
    out = smooth(noisy, 1.0)

    def jitter(x):
        return np.sqrt(np.mean(np.diff(x[0:8], 2, axis=0) ** 2))
    assert jitter(noisy) / jitter(out) >= 3.0
    for name, frames in (("jawOpen", slice(30, 50)), ("eyeBlink_L", slice(10, 18))):
        v = int(np.argmax(np.linalg.norm(model.expressions[model.expression(name)], axis=1)))
        peak = np.linalg.norm(clean[frames, v] - clean[0, v], axis=1).max()
        got = np.linalg.norm(smooth(clean, 1.0)[frames, v] - clean[0, v], axis=1).max()
        assert got >= 0.9 * peak, (name, got, peak)


def _validate(tmp_path, params: str, capsys):
    """Validate (nothing runs) a synthetic take's graph ending in a conformer with these params."""
    g = write_graph(tmp_path, take_graph(5) + f"""\
  - id: conform
    type: conform.rbf
    inputs: {{scan: scan.overlap, landmarks: edited.landmarks}}
    params: {params}
""")
    capsys.readouterr()
    code = cli.main(["validate", str(g)])
    return code, capsys.readouterr().err


def _obj(path, vertices, faces):
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices) +
                    "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    return path


def test_bad_generic_meshes_are_refused_before_running(tmp_path, capsys):
    model = ict.load()
    placement = tmp_path / "marks.yaml"
    placement.write_text('model: x\nset: mpeg4-dcs\nvertices:\n  "2.1": 999999\n')
    code, err = _validate(tmp_path, f"{{generic_landmarks: {placement}}}", capsys)
    assert code == 2 and "999999" in err and "marks.yaml" in err, err

    # too few landmarks for the spline: a placement naming three
    few = tmp_path / "few.yaml"
    few.write_text('model: x\nset: mpeg4-dcs\nvertices:\n  "2.1": 966\n  "2.2": 5533\n  "2.3": 5517\n')
    code, err = _validate(tmp_path, f"{{generic_landmarks: {few}}}", capsys)
    assert code == 2 and "at least 6" in err, err

    # a degenerate face (no area: three points on a line) and a non-manifold edge, in copies of the ICT skin
    # (a face repeating a vertex cannot be tried: pymeshlab drops those as it reads)
    line = model.neutral[0] + np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    faces = np.vstack([model.faces, [[11248, 11249, 11250]]])
    code, err = _validate(tmp_path, f"{{generic: {_obj(tmp_path / 'degenerate.obj', np.vstack([model.neutral, line]), faces)}, "
                                    f"generic_landmarks: {landmarks.ICT_PLACEMENT}}}", capsys)
    assert code == 2 and "degenerate" in err and "degenerate.obj" in err, err
    a, b = model.faces[0][:2]
    faces = np.vstack([model.faces, [[a, b, 5000], [a, b, 6000]]])
    code, err = _validate(tmp_path, f"{{generic: {_obj(tmp_path / 'fan.obj', model.neutral, faces)}, "
                                    f"generic_landmarks: {landmarks.ICT_PLACEMENT}}}", capsys)
    assert code == 2 and "non-manifold" in err, err


def test_plot_trajectory(tracked_take, tmp_path, capsys):
    import cv2
    out = tmp_path / "v.png"
    capsys.readouterr()
    assert cli.main(["plot", "trajectory", str(tracked_take[0] / "t.dcs"), "--node", "smooth", "--vertex", "5523",
                     "-o", str(out)]) == 0
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] >= 400 and img.shape[1] >= 600
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 8  # lines drawn in colours, not a blank page
    assert cli.main(["plot", "trajectory", str(tracked_take[0] / "t.dcs"), "--node", "smooth", "--vertex", "99999"]) == 2
    assert "99999" in capsys.readouterr().err


def test_a_generic_mesh_from_a_file_conforms_as_the_built_in_one(tmp_path, truth):
    """The ICT head written as an OBJ with its UVs, and its landmarks as positions (not vertex
    ids): the conformer reads both and gives what the built-in head gives."""
    model = ict.load()
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in model.neutral]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in model.uv]
    lines += [f"f {a + 1}/{ta + 1} {b + 1}/{tb + 1} {c + 1}/{tc + 1}"
              for (a, b, c), (ta, tb, tc) in zip(model.faces, model.faces_uv)]
    (tmp_path / "head.obj").write_text("\n".join(lines) + "\n")
    lmset = landmarks.load_set()
    xyz = landmarks.load_placement().positions(lmset, model.neutral.astype(np.float64))
    (tmp_path / "head.yaml").write_text("model: head\nset: mpeg4-dcs\npoints:\n" + "".join(
        f'  "{pid}": [{x:.6f}, {y:.6f}, {z:.6f}]\n' for pid, (x, y, z) in zip(lmset.ids, xyz)))
    from_file = generic.load(str(tmp_path / "head.obj"), 1.0, str(tmp_path / "head.yaml"), None)
    built_in = generic.load(None, 1.0, None, None)
    assert from_file.faces_uv.shape == (22288, 3)  # the same UV at every face corner (ids may differ)
    assert np.allclose(from_file.uv[from_file.faces_uv], built_in.uv[built_in.faces_uv], atol=1e-6)
    meshes, marks = truth
    surface = Surface(meshes[4], built_in.faces)
    got = []
    for g in (from_file, built_in):
        gx, gv = g.landmarks_for(lmset.ids)
        got.append(conform.Conformer(g.vertices, g.faces, gx, gv, FACE).conform(marks[4], surface).vertices)
    d = np.linalg.norm(got[0] - got[1], axis=1)
    # the file's 6 decimals tip a few matches either side of a rejection threshold
    assert np.percentile(d, 99) < 1e-3 and d.max() < 0.5, (np.percentile(d, 99), d.max())


def test_plot_fit_draws_the_james_example_both_ways(tmp_path, capsys):
    """docs/examples/james.yaml (the ICT head onto james through its iBUG 17-67), then `dcsflow
    plot fit`: six panels, coloured by distance where there is surface to measure to."""
    import cv2
    from conftest import ROOT
    assert run(ROOT / "docs" / "examples" / "james.yaml", tmp_path / "j.dcs", tmp_path / "out") == 0
    root = zarr.open_group(str(tmp_path / "j.dcs"), mode="r")
    given = root["nodes/landmarks/landmarks"][0]
    assert np.isnan(given[:17]).all() and np.isfinite(given[17:]).all()  # the jaw contour dropped
    out = tmp_path / "fit.png"
    capsys.readouterr()
    assert cli.main(["plot", "fit", str(tmp_path / "j.dcs"), "--node", "conform", "-o", str(out)]) == 0
    img = cv2.imread(str(out))
    assert img.shape[0] > 800 and img.shape[1] >= 1200
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    blue = (np.abs(hsv[..., 0].astype(int) - 120) < 8) & (hsv[..., 1] > 150)
    red = ((hsv[..., 0] < 6) | (hsv[..., 0] > 174)) & (hsv[..., 1] > 150)
    assert blue.mean() > 10 * red.mean() > 0  # mostly on the scan, and what is not, shown
    assert cli.main(["plot", "fit", str(tmp_path / "j.dcs"), "--node", "scan"]) == 2
    assert "conformers: conform" in capsys.readouterr().err


def test_the_graders_fold_and_flip_counts():
    """accuracy.folded_edges and flipped_triangles on a 3 x 3 grid of squares: none flat, the
    centre's edges fold when a vertex goes through, and a triangle turned over is one flip."""
    xs, ys = np.meshgrid(np.arange(4.0), np.arange(4.0))
    flat = np.c_[xs.ravel(), ys.ravel(), np.zeros(16)]
    quads = [(4 * r + c, 4 * r + c + 1, 4 * r + c + 5, 4 * r + c + 4) for r in range(3) for c in range(3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    every = np.ones(16, bool)
    assert accuracy.folded_edges(flat, faces, every) == 0 and accuracy.flipped_triangles(flat, flat, faces, every) == 0
    through = flat.copy()
    through[5] = [2.6, 2.4, 0.0]  # vertex (1, 1) pushed past its neighbours: its fan overlaps itself
    assert accuracy.folded_edges(through, faces, every) > 0
    assert accuracy.flipped_triangles(through, flat, faces, every) > 0
    # only edges with both ends in the region count: those of vertex 5 left out, fewer
    assert 0 < accuracy.folded_edges(through, faces, np.arange(16) != 5) < accuracy.folded_edges(through, faces, every)


@pytest.mark.slow
def test_nicp_on_james_does_not_depend_on_where_the_scan_is():
    """conform.nicp solves in the landmarks' frame: james's scan and landmarks turned 35 degrees and
    moved 300 mm give the same head moved back, within a tenth of a millimetre RMS (the frame left
    out: 0.21 mm)."""
    from dcs_conform.bench import MOVE
    from dcs_conform.nicp import NICP
    scan, points = _james()
    ids = landmarks.load_set(landmarks.DATA / "ibug68_landmarks.yaml").ids[17:]
    node = NICP()
    c = node.conformer({q.name: q.default for q in node.params} | {"generic_landmarks": str(landmarks.DATA / "ict_ibug68.yaml")}, ids)
    R, t = MOVE
    here = c.conform(points[17:], Surface(scan.vertices, scan.faces)).vertices
    there = c.conform(points[17:] @ R.T + t, Surface(scan.vertices.astype(np.float64) @ R.T + t, scan.faces)).vertices
    d = np.linalg.norm((there - t) @ R - here, axis=1)
    assert np.sqrt(np.mean(d ** 2)) <= 0.12, (np.sqrt(np.mean(d ** 2)), d.max())
