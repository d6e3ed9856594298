"""Stereo on the synthetic rig at its default noise, against the true depth."""

import json

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import seen
from conftest import write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 2
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 2}}
  - id: rig
    type: synthetic.rig
    inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}
  - id: stereo
    type: stereo.sgbm
    inputs: {mono: rig.mono, colour: rig.colour, calibration: rig.calibration}
"""


@pytest.fixture(scope="module")
def stereo_take(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stereo")
    g = write_graph(tmp, GRAPH)
    assert cli.main(["run", str(g), "--store", str(tmp / "s.dcs"), "--out", str(tmp / "out")]) == 0
    return tmp, g, zarr.open_group(str(tmp / "s.dcs"), mode="r")


def depth_errors(root, node="stereo", face_only=True):
    """Errors (mm) on the pixels each pod sees with both its cameras, and the valid fraction. With
    ``face_only``, only pixels whose surface point is on ICT's face region (the face with the ears,
    as the mesh coverage counts it), not the scalp and neck."""
    return seen.depth_errors(root["nodes/rig/calibration"].attrs["value"], root["nodes/rig/depth"][...],
                             root[f"nodes/{node}/depth"][...], root["nodes/performance/mesh"][...], face_only)


def write_take(root, folder, black):
    """The rig's frames as a real rig's take folder; images where black(camera, frame) are black."""
    import cv2
    folder.mkdir()
    calib = root["nodes/rig/calibration"].attrs["value"]
    (folder / "calibration.json").write_text(json.dumps(calib))
    images = {"mono": root["nodes/rig/mono"][...], "colour": root["nodes/rig/colour"][...]}
    count = {"mono": 0, "colour": 0}
    for cam in calib["cameras"]:
        kind = "colour" if cam["role"] == "colour" else "mono"
        (folder / cam["name"]).mkdir()
        for f in range(len(images[kind])):
            img = images[kind][f, count[kind]]
            img = img[..., ::-1] if kind == "colour" else img
            cv2.imwrite(str(folder / cam["name"] / f"{f:06d}.png"), np.zeros_like(img) if black(cam["name"], f) else img)
        count[kind] += 1
    return folder


def test_depth_accuracy_at_default_noise(stereo_take):
    tmp, g, root = stereo_take
    # the depth targets, on the face: median <= 0.4 mm, RMSE <= 0.9 mm and 95 % valid (0.21, 0.84, 95.2 % here)
    err, valid = depth_errors(root)
    assert np.median(np.abs(err)) <= 0.4
    assert np.sqrt(np.mean(err ** 2)) <= 0.9
    assert valid >= 0.95
    # the whole head the pods see, scalp and neck too, where surfaces turn away: 0.22, 0.89, 92.6 %
    err, valid = depth_errors(root, face_only=False)
    assert np.median(np.abs(err)) <= 0.4 and np.sqrt(np.mean(err ** 2)) <= 1.0 and valid >= 0.92


def test_points_are_on_the_true_surface_and_coloured(stereo_take):
    tmp, g, root = stereo_take
    from dcsflow.engine.registry import load
    from dcsflow.engine.store import Store
    import open3d as o3d
    pts = Store.open(str(tmp / "s.dcs")).read_ragged("stereo", "points", range(0, 1), load().types.get("pointcloud").fields)[0]
    assert len(pts["xyz"]) > 200_000 and set(np.unique(pts["pod"])) == {0, 1, 2, 3}
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(root["nodes/performance/mesh"][0], np.float32)),
                        o3d.core.Tensor(root["nodes/performance/topology/faces"][...].astype(np.uint32)))
    d = scene.compute_distance(o3d.core.Tensor(np.ascontiguousarray(pts["xyz"], np.float32))).numpy()
    assert np.median(d) < 0.4  # distance to the surface, not along the ray: 0.34 mm here
    assert np.allclose(np.linalg.norm(pts["normal"], axis=1), 1, atol=1e-3)
    assert pts["rgb"].mean() > 60 and np.all((pts["confidence"] >= 0) & (pts["confidence"] <= 1))


def test_bm_swaps_in_by_overlay(stereo_take, capsys):
    tmp, g, root = stereo_take
    overlay = tmp / "bm.yaml"
    overlay.write_text(f"dcsflow: 1\nextends: {g.name}\noverride:\n  stereo: {{type: stereo.bm}}\n")
    assert cli.main(["run", str(overlay), "--store", str(tmp / "bm.dcs"), "--out", str(tmp / "out"), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["nodes"]["stereo"]["ran"] == 2  # its depth ranges (the static item) and its one chunk
    err, valid = depth_errors(zarr.open_group(str(tmp / "bm.dcs"), mode="r"))
    assert np.median(np.abs(err)) <= 0.5 and valid >= 0.6


def test_a_pod_without_texture_gives_an_empty_cloud_and_a_warning(stereo_take, tmp_path, capsys):
    tmp, g, root = stereo_take
    folder = write_take(root, tmp_path / "take", lambda name, f: name.startswith("pod2."))  # pod 2 black
    g2 = write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 2
nodes:
  - {{id: cap, type: capture.images, params: {{folder: {folder}}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: cap.mono, calibration: cap.calibration}}}}
""")
    assert cli.main(["run", str(g2), "--store", str(tmp_path / "c.dcs"), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "warning: stereo frames 0-1: frame 0: pod 2: images hold no texture" in err
    depth = zarr.open_group(str(tmp_path / "c.dcs"), mode="r")["nodes/stereo/depth"][...]
    assert np.all(depth[:, 2] == 0) and (depth[:, 1] > 0).mean() > 0.2


def test_a_frame_without_points_fails_alone_and_keep_going_runs_the_rest(stereo_take, tmp_path, capsys):
    """Frame 1 black in every camera: stereo warns and gives no points, TSDF fails that frame
    with a message naming it, and --keep-going finishes frame 0."""
    tmp, g, root = stereo_take
    folder = write_take(root, tmp_path / "take", lambda name, f: f == 1)
    g2 = write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 1
nodes:
  - {{id: cap, type: capture.images, params: {{folder: {folder}}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: cap.mono, colour: cap.colour, calibration: cap.calibration}}}}
  - {{id: tsdf, type: mesh.tsdf, inputs: {{points: stereo.points, depth: stereo.depth, calibration: cap.calibration}}}}
""")
    code = cli.main(["run", str(g2), "--store", str(tmp_path / "k.dcs"), "--out", str(tmp_path / "o"),
                     "--keep-going", "--json"])
    out = capsys.readouterr()
    r = json.loads(out.out)
    assert code == 1 and r["nodes"]["tsdf"] == {"ran": 1, "cached": 0, "failed": 1, "seconds": r["nodes"]["tsdf"]["seconds"]}
    assert "failed: tsdf frames 1-1: ValueError: frame 1: only 0 points: nothing to mesh" in out.err
    assert "Traceback" not in out.err


def test_depth_and_points_leave_the_store_as_png_and_ply(stereo_take):
    import cv2
    import open3d as o3d
    from dcsflow import Store
    from dcsflow.face.porttypes import named
    tmp, g, root = stereo_take
    over = write_graph(tmp, f"""\
dcsflow: 1
extends: {g}
nodes:
  - {{id: depth_png, type: export.depth, inputs: {{depth: stereo.depth, calibration: rig.calibration}}}}
  - {{id: true_png, type: export.depth, params: {{step_mm: 0.02}}, inputs: {{depth: rig.depth, calibration: rig.calibration}},
     truth: [depth]}}
  - {{id: clouds, type: export.ply, inputs: {{points: stereo.points}}}}
""", "exports.yaml")
    assert cli.main(["run", str(over), "--store", str(tmp / "s.dcs"), "--out", str(tmp / "out")]) == 0
    out = tmp / "out"
    meta = json.loads((out / "depth_png" / "depth.json").read_text())
    assert meta["units"] == "mm" and [c["role"] for c in meta["cameras"]] == ["left"] * 4
    depth = root["nodes/stereo/depth"][...]
    for k, cam in enumerate(meta["cameras"]):
        png = cv2.imread(str(out / "depth_png" / cam["name"] / "000001.png"), cv2.IMREAD_UNCHANGED)
        assert png.dtype == np.uint16
        assert np.abs(png * meta["step_mm"] - depth[1, k]).max() <= meta["step_mm"] / 2 + 1e-4
    true_meta = json.loads((out / "true_png" / "depth.json").read_text())
    assert len(true_meta["cameras"]) == 8 and true_meta["step_mm"] == 0.02
    ply = o3d.io.read_point_cloud(str(out / "clouds" / "000000.ply"))
    xyz = np.asarray(ply.points)
    stored = Store.open(str(tmp / "s.dcs"), "r").read_ragged("stereo", "points", range(0, 1), named("pointcloud").fields)[0]
    assert len(xyz) == len(stored["xyz"]) > 10_000 and np.allclose(xyz, stored["xyz"], atol=1e-4)
    assert np.allclose(np.asarray(ply.colors) * 255, stored["rgb"], atol=0.51)
    assert np.allclose(np.asarray(ply.normals), stored["normal"], atol=1e-6)


_DEFAULT_DEPTH: dict[tuple, np.ndarray] = {}


def _default_depth(root, node_type: str, **setting) -> np.ndarray:
    """_pod_depth with the defaults (but for ``setting``), once per matcher and setting for the
    module's take."""
    key = (node_type, tuple(sorted(setting.items())))
    if key not in _DEFAULT_DEPTH:
        _DEFAULT_DEPTH[key] = _pod_depth(root, node_type, **setting)
    return _DEFAULT_DEPTH[key]


def _pod_depth(root, node_type: str, **changes) -> np.ndarray:
    """Pod 1's depth in frame 0 through the node's own matchers with these params changed (the
    depth limits not given: those the take's stereo node found)."""
    from dcs_stereo import BM, SGBM
    from dcs_stereo.matching import Checks, match_pod
    from dcs_stereo.pair import pair, pods
    cls = {"stereo.sgbm": SGBM, "stereo.bm": BM}[node_type]
    p = {**{q.name: q.default for q in cls.params}, **changes}
    calib = root["nodes/rig/calibration"].attrs["value"]
    found = root["nodes/stereo/depth_range"].attrs["value"]["pods"][1]
    _, left, right, _ = pods(calib)[1]
    pr = pair(left, right, p["near_mm"] or found["near_mm"], p["far_mm"] or found["far_mm"])
    m, rm, wls = cls().matchers(p, *pr.disparity_range())
    mono = root["nodes/rig/mono"][0]
    return match_pod(pr, mono[2], mono[3], None, None, m, rm, wls, Checks.from_params(p), 1).depth


# each documented param, a value beside its default, and what the docs say it does to the pixels
# with depth: fewer ("<"), more (">") or other depths (a changed output, "!="); the WLS filter's
# smoothing is what is kept only with refine off, as the docs say
PARAM_EFFECTS = [("uniqueness", 15, "<"), ("speckle_window", 1000, "<"), ("near_mm", 850.0, "<"),
                 ("far_mm", 760.0, "<"), ("block_size", 9, "!="), ("wls", False, "!="),
                 ("wls_lambda", 500.0, "!=", {"refine": False}), ("wls_sigma", 0.5, "!=", {"refine": False}),
                 ("max_lr_px", 0.25, "<"), ("min_confidence", 0.9, "<"), ("min_signal", 60.0, "<"),
                 ("fill", True, ">"), ("edge_radius", 4, "<"), ("refine", False, "!="), ("refine_window", 15, "!="),
                 ("refine_iterations", 5, "!="), ("max_refine_px", 0.05, "!="), ("smooth_px", 0.0, "!="),
                 ("backdrop_margin_px", 0, ">")]


@pytest.mark.slow  # 40 cases of two matcher runs each
@pytest.mark.parametrize("node_type", ["stereo.sgbm", "stereo.bm"])
@pytest.mark.parametrize("case", PARAM_EFFECTS, ids=[e[0] for e in PARAM_EFFECTS])
def test_every_matching_param_does_what_its_docs_say(stereo_take, node_type, case):
    root = stereo_take[2]
    name, value, effect, setting = (*case, {})[:4]
    base, changed = _default_depth(root, node_type, **setting), _pod_depth(root, node_type, **setting, **{name: value})
    n_base, n_changed = int((base > 0).sum()), int((changed > 0).sum())
    assert n_base > 20_000
    if effect == "<":
        assert n_changed < n_base, (n_base, n_changed)
    elif effect == ">":
        assert n_changed > n_base, (n_base, n_changed)
    else:
        both = (base > 0) & (changed > 0)
        assert np.abs(base[both] - changed[both]).max() > 0.05 or n_changed != n_base


@pytest.mark.slow
@pytest.mark.parametrize("node_type", ["stereo.sgbm", "stereo.bm"])
def test_the_speckle_range_widens_what_counts_as_one_speckle(stereo_take, node_type):
    root = stereo_take[2]
    tight = _pod_depth(root, node_type, speckle_window=400, speckle_range=1)
    loose = _pod_depth(root, node_type, speckle_window=400, speckle_range=16)
    assert (loose > 0).sum() > (tight > 0).sum()


def test_the_middlebury_measure_counts_holes_as_bad_and_compares_at_equal_density():
    """The Middlebury gate's measure: a hole is a bad pixel, and at a given density only the most
    confident pixels reported count."""
    from dcs_stereo.bench import _at_density, _bad
    gt = np.full((4, 5), 10.0)
    known = np.ones_like(gt, bool)
    disp, valid = gt.copy(), np.ones_like(known)
    valid[0] = False      # a row of holes: 5 of the 20 pixels
    disp[1, 0] = 13.0     # and one match 3 px off
    holes_counted, of_reported = _bad(disp, valid, gt, known, 1.0)
    assert holes_counted == pytest.approx(100 * 6 / 20) and of_reported == pytest.approx(100 / 15)
    conf = np.ones_like(gt)
    conf[1, 0] = 0.1      # the wrong match the least confident
    assert _at_density(disp, conf, valid, gt, known, 14, 1.0) == 0.0
    assert _at_density(disp, conf, valid, gt, known, 15, 1.0) == pytest.approx(100 / 15)
