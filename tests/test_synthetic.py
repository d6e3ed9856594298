"""The synthetic 3D-DCS: its truth is consistent with itself and with its calibration."""


import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face.camera import Camera, cameras_of
from dcsflow.face import ict, landmarks
from conftest import write_graph

PERFORMANCE = """\
dcsflow: 1
frame_chunk: {chunk}
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}, identity_seed: 5, expression_seed: 2}}
"""

RIG = PERFORMANCE + """\
  - id: rig
    type: synthetic.rig
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
"""


def run(tmp_path, text, name="g.yaml"):
    g = write_graph(tmp_path, text, name)
    store = tmp_path / (g.stem + ".dcs")
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(tmp_path / "out")]) == 0
    return zarr.open_group(str(store), mode="r")


@pytest.fixture(scope="module")
def long_take(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("perf")
    return run(tmp, PERFORMANCE.format(frames=500, chunk=25))


def rotation_angle_deg(R):
    return np.rad2deg(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))


def test_frame_0_is_neutral_and_faces_forward(long_take):
    pose = long_take["nodes/performance/pose"][...]
    mesh0 = long_take["nodes/performance/mesh"][0]
    w = long_take["nodes/performance/weights"][...]
    assert np.array_equal(pose[0], np.eye(4))
    assert np.all(w[0] == 0)
    from dcs_synthetic.performance import _identity, Performance
    params = {p.name: p.default for p in Performance.params} | {"identity_seed": 5}
    assert np.allclose(mesh0, ict.load().shape(_identity(params)), atol=1e-4)


def test_head_motion_is_within_bounds_and_real(long_take):
    pose = long_take["nodes/performance/pose"][...]
    angles = rotation_angle_deg(pose[:, :3, :3])
    assert angles.max() <= 15.0 * np.sqrt(3) and angles.max() > 3.0
    # each axis angle within 15 degrees: recover the Euler angles of R = Rz Ry Rx
    R = pose[:, :3, :3]
    yaw = np.rad2deg(np.arcsin(-R[:, 2, 0]))
    pitch = np.rad2deg(np.arctan2(R[:, 2, 1], R[:, 2, 2]))
    roll = np.rad2deg(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    assert max(np.abs(yaw).max(), np.abs(pitch).max(), np.abs(roll).max()) <= 15.0 + 1e-9
    # translation of the pivot within 20 mm per axis
    from dcs_synthetic.performance import pivot
    lmset = landmarks.load_set()
    mesh0 = long_take["nodes/performance/mesh"][0]
    c = pivot(mesh0, lmset, landmarks.load_placement().vertex_ids(lmset))
    moved = np.einsum("fij,j->fi", pose[:, :3, :3], c) + pose[:, :3, 3] - c
    assert np.abs(moved).max() <= 20.0 + 1e-6 and np.abs(moved).max() > 2.0
    # smooth: no frame-to-frame jump over 1 degree
    step = rotation_angle_deg(np.einsum("fji,fjk->fik", R[:-1], R[1:]))
    assert step.max() < 1.0


def test_the_face_performs(long_take):
    names = ict.load().expression_names
    w = long_take["nodes/performance/weights"][...]
    peak = dict(zip(names, w.max(0)))
    assert peak["eyeBlink_L"] > 0.85 and peak["eyeBlink_R"] > 0.85
    assert peak["jawOpen"] > 0.15 and peak["browInnerUp_L"] > 0.2 and peak["mouthSmile_L"] > 0.2
    blinks = np.sum(np.diff((w[:, names.index("eyeBlink_L")] > 0.5).astype(int)) == 1)
    assert 2 <= blinks <= 12  # a blink every 2 to 6 s over 20 s
    assert np.all((w >= 0) & (w <= 1))


def test_landmarks_are_mesh_vertices(long_take):
    lmset = landmarks.load_set()
    mesh = long_take["nodes/performance/mesh"][100:125]
    lm = long_take["nodes/performance/landmarks"][100:125]
    assert np.array_equal(lm, mesh[:, landmarks.load_placement().vertex_ids(lmset)])
    assert tuple(long_take["nodes/performance/landmarks"].attrs["labels"]) == lmset.ids


def test_the_skull_holds_the_ears_and_eye_corners(long_take):
    """The pivot and the six rigid landmarks move only with the head (the paper's head pose rests on it),
    while the face around them performs."""
    from dcsflow.face import fap
    lmset = landmarks.load_set()
    lm = long_take["nodes/performance/landmarks"][...].astype(np.float64)
    pose = long_take["nodes/performance/pose"][...]
    local = np.einsum("fji,flj->fli", pose[:, :3, :3], lm - pose[:, None, :3, 3])
    moved = np.linalg.norm(local - local[:1], axis=-1)
    held = lmset.indices(fap.RIGID + fap.EARS_LEFT + fap.EARS_RIGHT)
    assert moved[:, held].max() < 1e-3
    assert moved[:, lmset.index("2.1")].max() > 5.0 and moved[:, lmset.index("3.1")].max() > 5.0


def test_same_params_same_bytes_whatever_the_chunking(tmp_path):
    a = run(tmp_path, PERFORMANCE.format(frames=60, chunk=25), "a.yaml")
    b = run(tmp_path, PERFORMANCE.format(frames=60, chunk=7), "b.yaml")
    for port in ("mesh", "landmarks", "pose", "weights", "faps"):
        assert np.array_equal(a[f"nodes/performance/{port}"][...], b[f"nodes/performance/{port}"][...]), port


# ------------------------------------------------------------------------------------ the rig


@pytest.fixture(scope="module")
def rig_take(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rig")
    root = run(tmp, RIG.format(frames=2, chunk=2))
    return tmp, root


def _intersect(origin, dirs, tris):
    """Nearest hit distance of rays with triangles (Moller-Trumbore), inf where none; and whether
    the nearest hit faces the ray (front)."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    out, front = np.full(len(dirs), np.inf), np.zeros(len(dirs), bool)
    n = np.cross(e1, e2)
    for i, d in enumerate(dirs):
        p = np.cross(d, e2)
        det = (e1 * p).sum(1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1), 0)
        s = origin - v0
        u = (s * p).sum(1) * inv
        q = np.cross(s, e1)
        v = (q * d).sum(1) * inv
        t = (q * e2).sum(1) * inv
        good = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        if good.any():
            j = np.flatnonzero(good)[np.argmin(t[good])]
            out[i], front[i] = t[j], (n[j] @ d) < 0
    return out, front


def test_true_depth_is_the_ray_distance_to_the_true_mesh(rig_take):
    tmp, root = rig_take
    calib = root["nodes/rig/calibration"].attrs["value"]
    cam = next(c for c in cameras_of(calib) if c.name == "pod1.left")  # mono camera 2
    mesh = root["nodes/performance/mesh"][1].astype(np.float64)
    faces = root["nodes/performance/topology/faces"][...]
    depth = root["nodes/rig/depth"][1, 2]
    rng = np.random.default_rng(0)
    seen = np.flatnonzero(depth.ravel() > 0)
    unseen = np.flatnonzero(depth.ravel() == 0)
    pick = np.concatenate([rng.choice(seen, 60, replace=False), rng.choice(unseen, 20, replace=False)])
    px = np.stack([pick % cam.width, pick // cam.width], 1).astype(float)
    dirs = cam.rays(px)
    t, front = _intersect(cam.centre, dirs, mesh[faces])
    want = np.where(np.isfinite(t) & front, t * (dirs @ cam.R[2]), 0.0)
    assert np.allclose(depth.ravel()[pick], want, atol=2e-3)
    assert (depth > 0).mean() > 0.3


def test_landmarks_project_where_the_renderer_draws_them(rig_take):
    tmp, root = rig_take
    calib = root["nodes/rig/calibration"].attrs["value"]
    lm = root["nodes/performance/landmarks"][0].astype(np.float64)
    checked = 0
    for k, cam in enumerate(cameras_of(calib, None)):
        if cam.role == "colour":
            continue
        depth = root["nodes/rig/depth"][0, [c.name for c in cameras_of(calib) if c.role != "colour"].index(cam.name)]
        px = cam.project(lm)
        for p, X in zip(px, lm):
            x0, y0 = np.floor(p).astype(int)
            if not (0 <= x0 < cam.width - 1 and 0 <= y0 < cam.height - 1):
                continue
            d4 = depth[y0:y0 + 2, x0:x0 + 2]
            if (d4 == 0).any() or abs(cam.depth_of(X[None])[0] - d4.mean()) > 1.0:
                continue  # hidden from this camera
            # the renderer's surface points at the 4 pixels around, interpolated at the projection
            grid = np.array([[x0, y0], [x0 + 1, y0], [x0, y0 + 1], [x0 + 1, y0 + 1]], float)
            rays = cam.rays(grid)
            pts = cam.centre + rays * (d4.ravel()[:, None] / (rays @ cam.R[2])[:, None])
            fx, fy = p - [x0, y0]
            P = (pts[0] * (1 - fx) * (1 - fy) + pts[1] * fx * (1 - fy) + pts[2] * (1 - fx) * fy + pts[3] * fx * fy)
            assert np.linalg.norm(cam.project(P[None])[0] - p) < 0.5
            checked += 1
    assert checked > 40


def test_mono_sees_dots_and_colour_does_not(rig_take):
    tmp, root = rig_take
    mono = root["nodes/rig/mono"][0, 2].astype(float)
    colour = root["nodes/rig/colour"][0, 1].astype(float).mean(axis=2)
    depth = root["nodes/rig/depth"][0, 2]
    face = depth > 0
    def texture(img):
        lap = np.abs(img[1:-1, 1:-1] * 4 - img[:-2, 1:-1] - img[2:, 1:-1] - img[1:-1, :-2] - img[1:-1, 2:])
        return lap[face[1:-1, 1:-1]].mean()
    assert texture(mono) > 3 * texture(colour)
    assert mono[face].mean() > 40 and mono[~face].mean() < 10


def test_rig_is_deterministic_on_any_executor(rig_take, tmp_path):
    tmp, root = rig_take
    g = write_graph(tmp_path, RIG.format(frames=2, chunk=1))
    store = tmp_path / "p.dcs"
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(tmp_path / "o"),
                     "--executor", "processes", "--workers", "2"]) == 0
    again = zarr.open_group(str(store), mode="r")
    for port in ("mono", "colour", "depth"):
        assert np.array_equal(again[f"nodes/rig/{port}"][...], root[f"nodes/rig/{port}"][...]), port
    assert again["nodes/rig/calibration"].attrs["value"] == root["nodes/rig/calibration"].attrs["value"]


def test_calibration_has_every_camera_of_the_layout(rig_take):
    tmp, root = rig_take
    calib = root["nodes/rig/calibration"].attrs["value"]
    names = [c["name"] for c in calib["cameras"]]
    assert names == [f"pod{i}.{r}" for i in range(4) for r in ("left", "right", "colour")]
    cam = Camera.from_json(calib["cameras"][0])
    assert cam.width == 640 and cam.height == 480 and abs(cam.K[0, 0] - 12 / 0.0074) < 1e-6
    left, right = (Camera.from_json(c) for c in calib["cameras"][:2])
    assert abs(np.linalg.norm(left.centre - right.centre) - 120.0) < 1e-6


def test_subjects_outside_the_fitted_basis(tmp_path):
    """An identity over all 100 of ICT-FaceKit's shapes, relief and bent expressions: each puts the
    subject outside what the fitters (30 identities, 57 expressions) can represent, by a measured
    amount; frame 0 stays neutral."""
    from conftest import REPO_DATA
    from dcs_synthetic import subject
    model = REPO_DATA / "ict-facekit" / "ict_identities.npz"
    head = ict.load()
    root = run(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: inside
    type: synthetic.performance
    params: {{frames: 30, identity_seed: 7, identity_sigma: 1.0}}
  - id: outside
    type: synthetic.performance
    params: {{frames: 30, identity_seed: 7, identity_sigma: 1.0, identity_model: {model}}}
  - id: relief
    type: synthetic.performance
    params: {{frames: 30, identity_seed: 7, identity_sigma: 1.0, detail_mm: 1.0}}
  - id: bent
    type: synthetic.performance
    params: {{frames: 30, identity_seed: 7, identity_sigma: 1.0, expression_warp: 0.3}}
""")
    neutral = {n: root[f"nodes/{n}/mesh"][0] for n in ("inside", "outside", "relief", "bent")}
    residual = {n: subject.basis_residual(m, head.identities, head.neutral) for n, m in neutral.items()}
    assert residual["inside"] < 0.01 and residual["bent"] < 0.01, residual
    assert 0.5 < residual["outside"] < 3.0, residual
    # the relief: 1 mm RMS over the face, along the normals, most of it outside the identity span
    relief = np.linalg.norm(neutral["relief"] - neutral["inside"], axis=1)[:ict.FACE_VERTICES]
    assert abs(np.sqrt(np.mean(relief ** 2)) - 1.0) < 0.01 and residual["relief"] > 0.8, residual
    # bent expressions: the same weights, other deltas, no longer in the span of the model's expressions
    assert np.array_equal(root["nodes/bent/weights"][...], root["nodes/inside/weights"][...])
    from dcsflow.engine.store import Store
    store = Store.open(str(tmp_path / "g.dcs"), "r")
    fitted = store.read_static("inside", "shapes")["deltas"].reshape(57, -1).astype(np.float64)
    bent = store.read_static("bent", "shapes")["deltas"].reshape(57, -1).astype(np.float64)
    coef, *_ = np.linalg.lstsq(fitted.T, bent.T, rcond=None)
    outside_span = np.linalg.norm(bent.T - fitted.T @ coef, axis=0) / np.maximum(np.linalg.norm(bent, axis=1), 1e-9)
    assert np.median(outside_span) > 0.15, np.median(outside_span)


def test_a_bad_identity_model_is_refused_naming_the_file(tmp_path, capsys):
    np.savez(tmp_path / "not_ict.npz", neutral=np.zeros((10, 3)), identities=np.zeros((2, 10, 3)))
    g = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{identity_model: {tmp_path / 'not_ict.npz'}}}
""")
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert "not_ict.npz" in err and "identity_model" in err, err


def test_a_real_scan_conformed_to_the_head_is_a_subject(tmp_path):
    """identity_mesh: the ICT head conformed to james (docs/examples/james.yaml), turned and moved
    off the head, as the subject's neutral face: put back onto the head rigidly, far outside the
    fitted identities; a mesh of another topology is refused naming the file."""
    from conftest import ROOT
    from dcs_synthetic import subject
    from conftest import run as run_graph
    assert run_graph(ROOT / "docs" / "examples" / "james.yaml", tmp_path / "j.dcs", tmp_path / "out") == 0
    james = zarr.open_group(str(tmp_path / "j.dcs"), mode="r")["nodes/conform/mesh"][0].astype(np.float64)
    a = np.deg2rad(20)
    turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    np.save(tmp_path / "james.npy", james @ turn.T + [40.0, -10.0, 5.0])
    root = run(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: 2, identity_mesh: {tmp_path / 'james.npy'}}}
""", "p.yaml")
    head = ict.load()
    neutral = root["nodes/performance/mesh"][0]
    assert subject.basis_residual(neutral, head.identities, head.neutral) > 3.0
    # the same shape as james, up to the rigid move
    from dcsflow.face.align import kabsch
    R, t = kabsch(james, neutral.astype(np.float64))
    assert np.abs(james @ R.T + t - neutral).max() < 0.01
    np.save(tmp_path / "small.npy", np.zeros((100, 3)))
    g = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{identity_mesh: {tmp_path / 'small.npy'}}}
""", "bad.yaml")
    assert cli.main(["validate", str(g)]) == 2


def test_the_corners_layout_puts_two_pods_on_each_corner_one_high_one_low(tmp_path, capsys):
    from dcs_synthetic import rig as rig_module
    params = {p.name: p.default for p in rig_module.Rig.params} | {"pods": 8, "layout": "corners"}
    cams, _ = rig_module.build_rig(params)
    centres = np.array([c.centre for c in cams if c.role == "left"]) - rig_module.TARGET
    azimuth = np.degrees(np.arctan2(centres[:, 0], centres[:, 2]))
    elevation = np.degrees(np.arcsin(centres[:, 1] / np.linalg.norm(centres, axis=1)))
    assert np.allclose(np.sort(np.round(azimuth / 45)), [-3, -3, -1, -1, 1, 1, 3, 3], atol=0.2)
    assert (elevation[0::2] > 15).all() and (elevation[1::2] < -15).all()
    for c in cams:  # every camera looks at the head
        to_target = rig_module.TARGET - c.centre
        assert to_target @ c.R[2] / np.linalg.norm(to_target) > 0.99
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 1}}
  - {id: rig, type: synthetic.rig, params: {pods: 6, layout: corners},
     inputs: {mesh: performance.mesh, topology: performance.topology}}
""")
    assert cli.main(["validate", str(g)]) == 2
    assert "layout 'corners'" in capsys.readouterr().err


def test_the_rig_benchmark_runs(capsys):
    """`dcsflow bench --quick --only synthetic.rig` calls the rig's compute directly, with a context
    of its own: it must give what a work item's does."""
    from dcsflow.engine import cli
    cli.main(["bench", "--quick", "--only", "synthetic.rig"])
    out = capsys.readouterr().out
    assert "FAIL" not in out and "synthetic rig, 12 cameras 640x480, per frame" in out


CONVERGING = {"pods": 2, "arc_deg": 26.4, "distance_mm": 500.0, "baseline_mm": 115.0, "toe_in_deg": 10.0,
              "colour_at": "left", "background_mm": 2000.0, "width": 256, "height": 256, "focal_mm": 8.0,
              "pixel_um": 22.0, "projector_power": 0.0, "ambient": 0.8}


def test_a_converging_rig_turns_its_cameras_in_and_films_the_wall_behind_the_head(tmp_path):
    """Pods of cameras turned in 10 degrees from the pod's axis (20 between them, their axes
    crossing 57.5 / tan(10 degrees) along it), colour from the left camera, and a wall 2 m behind
    the head: in the true depth, the wall's points at their distance along each camera's axis."""
    from scipy.ndimage import map_coordinates
    from dcs_synthetic import rig as rig_module
    params = ", ".join(f"{k}: {v}" for k, v in CONVERGING.items())
    root = run(tmp_path, RIG.format(frames=1, chunk=1).replace(
        "    inputs: {mesh", f"    params: {{{params}}}\n    inputs: {{mesh"))
    cams = cameras_of(root["nodes/rig/calibration"].attrs["value"])
    crossing = 57.5 / np.tan(np.deg2rad(10.0))
    for pod in (0, 1):
        left, right, colour = (next(c for c in cams if c.name == f"pod{pod}.{r}") for r in ("left", "right", "colour"))
        assert np.degrees(np.arccos(left.R[2] @ right.R[2])) == pytest.approx(20.0, abs=1e-6)
        middle = (left.centre + right.centre) / 2
        axis = (rig_module.TARGET - middle) / np.linalg.norm(rig_module.TARGET - middle)
        for c in (left, right):
            assert np.degrees(np.arccos(c.R[2] @ axis)) == pytest.approx(10.0, abs=1e-6)
            along = c.centre + c.R[2] * (crossing / np.cos(np.deg2rad(10.0)))
            assert np.linalg.norm(along - (middle + crossing * axis)) < 1e-6
        assert np.allclose(colour.R, left.R) and np.allclose(colour.t, left.t) and np.allclose(colour.dist, left.dist)
    depth = root["nodes/rig/depth"][0]
    wall_z = rig_module.TARGET[2] - 2000.0
    grid = np.stack(np.meshgrid(np.arange(-1500.0, 1501.0, 25.0), np.arange(-1500.0, 1501.0, 25.0)), -1).reshape(-1, 2)
    wall = np.column_stack([grid, np.full(len(grid), wall_z)])
    for k, cam in enumerate(c for c in cams if c.role != "colour"):
        px = cam.project(wall)
        inside = (px > 1).all(1) & (px[:, 0] < cam.width - 2) & (px[:, 1] < cam.height - 2)
        px, points = px[inside], wall[inside]
        near = np.stack([depth[k][np.floor(px[:, 1]).astype(int) + dy, np.floor(px[:, 0]).astype(int) + dx]
                         for dy in (0, 1) for dx in (0, 1)])
        clear = (near > 1500).all(0)  # not behind the head
        assert clear.sum() > 200 and (depth[k][(depth[k] > 0) & (depth[k] < 1500)] < 800).all()
        seen = map_coordinates(depth[k], [px[clear, 1], px[clear, 0]], order=1)
        expected = (points[clear] - cam.centre) @ cam.R[2]
        assert np.abs(seen - expected).max() < 0.5, cam.name


# ------------------------------------------------------------------------------------ the skin's detail


#: the rig_take's images before the skin's detail existed (mono and colour bytes, both frames):
#: the default rig must film them unchanged
DEFAULT_RIG_SHA256 = "8bbd4df6b38c2a49fbe275e612edcdc5f1f182a6918d5c48c6c5c5c114979399"


def test_the_default_rig_films_the_images_it_filmed_before_the_skin_had_detail(rig_take):
    import hashlib
    tmp, root = rig_take
    images = root["nodes/rig/mono"][...].tobytes() + root["nodes/rig/colour"][...].tobytes()
    assert hashlib.sha256(images).hexdigest() == DEFAULT_RIG_SHA256


SKIN_TAKE = """\
dcsflow: 1
frame_chunk: 2
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: 2, fps: 1.0, identity_seed: 5, expression_seed: 2}}
  - id: plain
    type: synthetic.rig
    params: {{{params}}}
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - id: detailed
    type: synthetic.rig
    params: {{{params}, skin_detail: true}}
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
"""


@pytest.fixture(scope="module")
def skin_take(tmp_path_factory):
    """A passive converging rig filming a moving head (frames 1 s apart) without the skin's
    detail (node 'plain') and with it ('detailed'), on noiseless sensors: what they see is the
    skin's alone."""
    rig = {**CONVERGING, "background_mm": 0.0, "width": 256, "height": 256, "pixel_um": 11.0, "shot_noise": 0.0,
           "read_noise_dn": 0.0}
    return run(tmp_path_factory.mktemp("skin"), SKIN_TAKE.format(params=", ".join(f"{k}: {v}" for k, v in rig.items())))


def _skin_points(root, count=4000, seed=0):
    """Seeded points of the face's skin (a triangle and barycentric coordinates each) that pod 0's
    left camera (its colour camera too) sees in both frames: their pixels in each."""
    faces = root["nodes/performance/topology/faces"][...]
    face = np.flatnonzero((faces < ict.FACE_VERTICES).all(1))
    rng = np.random.default_rng(seed)
    tri = faces[rng.choice(face, count)]
    b = rng.dirichlet(np.ones(3), count)
    cam = next(c for c in cameras_of(root["nodes/detailed/calibration"].attrs["value"]) if c.name == "pod0.left")
    pixels, seen = [], np.ones(count, bool)
    for f in (0, 1):
        mesh = root["nodes/performance/mesh"][f].astype(np.float64)
        points = np.einsum("nk,nkd->nd", b, mesh[tri])
        px = cam.project(points)
        ij = np.rint(px).astype(int)
        inside = (ij >= 2).all(1) & (ij[:, 0] < cam.width - 2) & (ij[:, 1] < cam.height - 2)
        ij = np.clip(ij, 0, cam.width - 1)
        depth = root["nodes/detailed/depth"][f, 0][ij[:, 1], ij[:, 0]]
        seen &= inside & (np.abs(depth - cam.depth_of(points)) < 0.3)
        pixels.append(px)
    return [px[seen] for px in pixels]


def test_the_skins_detail_is_fine_and_moves_with_the_skin(skin_take):
    """With skin_detail the colour and mono cameras see detail at the scale of pixels on the face
    (a Laplacian well above the plain albedo's), and it is the skin's: the same skin point has
    the same detail a second later, after the head moved, where a point 2 mm (3 pixels) away
    has not."""
    from dcsflow.face.sampling import sample
    face = skin_take["nodes/detailed/depth"][1, 0] > 0

    def lap(img):
        img = img.astype(float)
        out = np.abs(img[1:-1, 1:-1] * 4 - img[:-2, 1:-1] - img[2:, 1:-1] - img[1:-1, :-2] - img[1:-1, 2:])
        return out[face[1:-1, 1:-1]].mean()

    for port in ("colour", "mono"):
        plain, detailed = (skin_take[f"nodes/{node}/{port}"][1, 0] for node in ("plain", "detailed"))
        plain, detailed = (x.mean(axis=2) if port == "colour" else x for x in (plain, detailed))
        assert lap(detailed) > 1.5 * lap(plain), port
    first, later = _skin_points(skin_take)
    moved = np.linalg.norm(later - first, axis=1)
    assert len(first) > 500 and np.median(moved) > 2.0  # the head moved by pixels
    grey = {node: [skin_take[f"nodes/{node}/colour"][f, 0].astype(np.float32).mean(axis=2) for f in (0, 1)]
            for node in ("plain", "detailed")}

    def detail(frame, px):  # the detail alone: the detailed image less the plain one
        return sample(grey["detailed"][frame], px) - sample(grey["plain"][frame], px)

    then = detail(0, first)
    same, stayed, beside = (np.corrcoef(then, detail(1, px))[0, 1] for px in (later, first, later + [3.0, 0.0]))
    # the skin point's detail, not the pixel's, and none of it 2 mm away
    assert same > 0.9 and stayed < same - 0.2 and beside < 0.5, (same, stayed, beside)
