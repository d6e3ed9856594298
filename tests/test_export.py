"""Exporters, each checked by an independent reader: ufbx (strict) for FBX, pxr for USD, our own
readers for the point caches, and Blender (the bpy package, in its own environment) for all."""

import csv
import gzip
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import pointcache
from dcsflow.face import headpose, landmarks
from dcs_export import readback, rigs
from conftest import DATA, ROOT, blender_python, run, write_graph

FRAMES = 40
CHECK = (0, 13, 27, 39)
GRAPH = f"""\
dcsflow: 1
frame_chunk: 10
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {FRAMES}, identity_seed: 3, expression_seed: 2}}
  - id: faps
    type: fap.encode
    inputs: {{landmarks: performance.landmarks}}
    truth: [landmarks]
  - id: skin
    type: export.fbx
    inputs: {{mesh: performance.mesh, topology: performance.topology, landmarks: performance.landmarks,
              pose: faps.pose}}
  - id: shapes
    type: export.fbx
    inputs: {{mesh: performance.mesh, topology: performance.topology, faps: faps.faps, fapu: faps.fapu,
              pose: faps.pose}}
    params: {{rig: blendshapes}}
  - id: cache
    type: export.fbx
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
    params: {{rig: cache}}
  - id: expressions
    type: export.fbx
    inputs: {{mesh: performance.mesh, topology: performance.topology, shapes: performance.shapes,
              weights: performance.weights, pose: performance.pose}}
    params: {{rig: blendshapes}}
  - id: usd
    type: export.usd
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
  - id: clips
    type: export.usd
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
    params: {{clip_frames: 15}}
  - id: pc2
    type: export.pc2
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
    params: {{units: cm}}
  - id: mdd
    type: export.mdd
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
    params: {{units: cm}}
  - id: pc2_mm
    type: export.pc2
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
  - id: head
    type: export.pose
    inputs: {{pose: faps.pose}}
  - id: usd_head
    type: export.usd
    inputs: {{mesh: performance.mesh, topology: performance.topology, pose: faps.pose}}
  - id: frames
    type: export.vrml
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
  - id: frames_wrz
    type: export.vrml
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
    params: {{gzip: true}}
  - id: toon
    type: export.creatoon
    inputs: {{faps: faps.faps, fapu: faps.fapu}}
"""


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export")
    g = write_graph(tmp, GRAPH)
    assert run(g, tmp / "e.dcs", tmp / "out") == 0
    root = zarr.open_group(str(tmp / "e.dcs"), mode="r")
    return tmp / "out", root


def _ours(root, rig: str) -> np.ndarray:
    """Our own evaluation of each FBX rig at the CHECK frames, cm (the rig's arrays, as in the file)."""
    mesh = root["nodes/performance/mesh"][...].astype(np.float64)
    pose = root["nodes/faps/pose"][...]
    rest = headpose.to_head(mesh[:1], pose[:1])[0]
    if rig == "skin":
        joints = headpose.to_head(root["nodes/performance/landmarks"][:1].astype(np.float64), pose[:1])[0]
        skin = rigs.Skin(rest, joints)
        deltas = skin.deltas(headpose.to_head(mesh[list(CHECK)], pose[list(CHECK)]))
        return np.stack([skin.evaluate(d, pose[f]) for d, f in zip(deltas, CHECK)]) * 0.1
    fapu = root["nodes/faps/fapu"].attrs["value"]
    lmset = landmarks.LandmarkSet.from_ids(fapu["labels"])
    vids = landmarks.load_placement().vertex_ids(lmset)
    mask = np.array(fapu["mask"], bool)
    shapes = rigs.fap_shapes(rest, np.asarray(root["nodes/performance/topology/faces"]), lmset, vids, mask, 1000.0)
    faps = root["nodes/faps/faps"][...]
    return np.stack([rigs.evaluate_shapes(rest, shapes, faps[f], 1000.0, pose[f]) for f in CHECK]) * 0.1


@pytest.mark.parametrize("rig", ["skin", "shapes", "cache", "expressions"])
def test_fbx_reads_back_in_ufbx_strict_mode(exported, rig):
    out, root = exported
    info, got = readback.ufbx_positions(out / f"{rig}.fbx", [f / 25.0 for f in CHECK])
    assert info["vertices"] == 11248 and info["faces"] == 22288 and info["fps"] == 25.0
    assert info["unit_m"] == pytest.approx(0.01) and info["uv"]
    uv = np.asarray(root["nodes/performance/topology/uv"])
    assert np.allclose(np.sort(info["uv_values"], axis=0), np.sort(uv, axis=0), atol=1e-6)
    truth = root["nodes/performance/mesh"][list(CHECK)].astype(np.float64) * 0.1  # cm
    if rig in ("cache", "expressions"):  # the exact motion: a point cache, or the take's own blend shapes
        assert info["caches"] == 1 if rig == "cache" else info["channels"] == [57]
        assert np.abs(got - truth).max() <= 1e-4
        return
    expect = _ours(root, "skin" if rig == "skin" else "shapes")
    assert np.abs(got - expect).max() <= 1e-4, np.abs(got - expect).max()
    if rig == "skin":
        labels = list(root["nodes/performance/landmarks"].attrs["labels"])
        assert info["skins"] == [len(labels) + 1]
        pose = root["nodes/faps/pose"][...]
        weights = rigs.Skin(headpose.to_head(root["nodes/performance/mesh"][:1].astype(np.float64), pose[:1])[0],
                            headpose.to_head(root["nodes/performance/landmarks"][:1].astype(np.float64),
                                         pose[:1])[0]).weights
        bound = readback.ufbx_skin_weights(out / "skin.fbx")
        for j, name in enumerate(labels + ["headjoint"]):
            vertices, w = bound[f"skin_{name}"]
            assert np.array_equal(vertices, np.flatnonzero(weights[:, j] > 0))
            assert np.allclose(w, weights[vertices, j], atol=1e-9)
        err = np.sqrt(np.mean(np.sum((got - truth) ** 2, axis=-1), axis=1)) * 10  # mm
        assert err.max() <= 2.5, err  # the skinned rig against the exact vertices
    else:
        mask = np.array(root["nodes/faps/fapu"].attrs["value"]["mask"], bool)
        assert info["channels"][0] == mask.sum() - 3  # every FAP but the head rotation, on the root


def test_usd_reads_back_in_pxr(exported):
    from pxr import Usd, UsdGeom
    out, root = exported
    truth = root["nodes/performance/mesh"][...].astype(np.float64) * 0.1
    for name in ("usd", "clips"):
        stage = Usd.Stage.Open(str(out / f"{name}.usdc"))
        assert stage.GetFramesPerSecond() == 25.0 and UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
        assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, FRAMES - 1)
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/dcsflow/{name}"))
        for f in range(FRAMES):
            assert np.abs(np.array(mesh.GetPointsAttr().Get(f)) - truth[f]).max() <= 1e-4, (name, f)
        st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
        assert len(st.Get()) == root["nodes/performance/topology/uv"].shape[0] and len(st.GetIndices()) == 22288 * 3
    # points are sampled only where they change: the neutral start of the take is one stretch
    stage = Usd.Stage.Open(str(out / "usd.usdc"))
    samples = UsdGeom.Mesh(stage.GetPrimAtPath("/dcsflow/usd")).GetPointsAttr().GetTimeSamples()
    held = [f for f in range(1, FRAMES - 1) if np.array_equal(truth[f - 1], truth[f])
            and np.array_equal(truth[f], truth[f + 1])]
    assert held and len(samples) == FRAMES - len(held) and not set(held) & set(samples)
    assert len(list((out / "clips.usdc.clips").iterdir())) == 3


def test_point_caches_have_exact_headers_and_values(exported):
    out, root = exported
    truth = root["nodes/performance/mesh"][...]
    raw = (out / "pc2.pc2").read_bytes()
    assert raw[:12] == b"POINTCACHE2\x00" and np.frombuffer(raw[12:16], "<i4")[0] == 1
    pc2, start, rate = pointcache.read_pc2(out / "pc2.pc2")
    assert (start, rate) == (0.0, 1.0) and np.abs(pc2 - truth * 0.1).max() <= 1e-5
    mdd, times = pointcache.read_mdd(out / "mdd.mdd")
    assert np.frombuffer((out / "mdd.mdd").read_bytes()[:4], ">i4")[0] == FRAMES
    assert np.allclose(times, np.arange(FRAMES) / 25.0) and np.abs(mdd - truth * 0.1).max() <= 1e-5
    assert len(list((out / "frames").glob("*.wrl"))) == FRAMES
    wrz = sorted((out / "frames_wrz").glob("*.wrz"))  # gzip (RFC 1952), read back by the standard library
    assert [p.stem for p in wrz] == [p.stem for p in sorted((out / "frames").glob("*.wrl"))]
    for packed in wrz:
        assert packed.read_bytes()[:2] == b"\x1f\x8b"
        assert gzip.decompress(packed.read_bytes()) == (out / "frames" / f"{packed.stem}.wrl").read_bytes()
    # with no unit param, a point cache is in mm, as the store (the format records no unit)
    mm, _, _ = pointcache.read_pc2(out / "pc2_mm.pc2")
    assert np.abs(mm - truth).max() <= 1e-4


def _quaternion_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_head_pose_as_csv_json_and_usd_transform(exported):
    from pxr import Usd, UsdGeom
    from scipy.spatial.transform import Rotation
    out, root = exported
    pose = root["nodes/faps/pose"][...]
    with open(out / "head.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    doc = json.loads((out / "head.json").read_text())
    assert len(rows) == len(doc["frames"]) == FRAMES and "Rz(roll) Ry(yaw) Rx(pitch)" in doc["euler_order"]
    for f in CHECK:
        r = {k: float(v) for k, v in rows[f].items()}
        assert [r["tx_mm"], r["ty_mm"], r["tz_mm"]] == pytest.approx(pose[f, :3, 3], abs=1e-5)
        assert np.abs(_quaternion_matrix(r["qx"], r["qy"], r["qz"], r["qw"]) - pose[f, :3, :3]).max() < 1e-5
        euler = Rotation.from_euler("ZYX", [r["roll_z_deg"], r["yaw_y_deg"], r["pitch_x_deg"]], degrees=True)
        assert np.abs(euler.as_matrix() - pose[f, :3, :3]).max() < 1e-5
    stage = Usd.Stage.Open(str(out / "usd_head.usdc"))
    head = UsdGeom.Xformable(stage.GetPrimAtPath("/dcsflow/usd_head_head"))
    for f in CHECK:
        m = np.array(head.ComputeLocalToWorldTransform(f))  # row vectors: the transpose of ours
        assert np.abs(m[:3, :3].T - pose[f, :3, :3]).max() < 1e-9
        assert np.abs(m[3, :3] - pose[f, :3, 3] * 0.1).max() < 1e-9  # cm


def test_creatoon_channel_table(exported):
    out, root = exported
    lines = (out / "toon.channels.csv").read_text().splitlines()
    assert lines[0] == "# dcsflow channel table 1"
    header = json.loads(lines[1][2:])
    names = lines[2].split(",")
    assert header["fps"] == 25.0 and header["frames"] == FRAMES and len(lines) == 3 + FRAMES
    assert names[:2] == ["frame", "time_s"] and len(names) == 2 + len(header["channels"])
    faps = root["nodes/faps/faps"][...]
    jaw = names.index("open_jaw")
    assert [int(r.split(",")[jaw]) for r in lines[3:]] == list(faps[:, 2])
    assert {"MNS", "MW", "ENS", "ES", "IRISD"} <= set(header["fapu_mm"])


def test_blender_imports_every_file(exported, tmp_path):
    py = blender_python()
    out, root = exported
    job = [{"kind": "fbx", "path": str(out / "skin.fbx"), "frames": list(CHECK)},
           {"kind": "fbx", "path": str(out / "shapes.fbx"), "frames": list(CHECK)},
           {"kind": "fbx", "path": str(out / "expressions.fbx"), "frames": list(CHECK)},
           {"kind": "usd", "path": str(out / "usd.usdc"), "frames": list(CHECK)},
           {"kind": "usd", "path": str(out / "clips.usdc"), "frames": list(CHECK)},
           {"kind": "cache", "format": "PC2", "path": str(out / "pc2.pc2"), "rest": str(out / "usd.usdc"),
            "frames": list(CHECK)},
           {"kind": "cache", "format": "MDD", "path": str(out / "mdd.mdd"), "rest": str(out / "usd.usdc"),
            "frames": list(CHECK)}]
    (tmp_path / "job.json").write_text(json.dumps(job))
    done = subprocess.run([str(py), str(ROOT / "tests" / "blender" / "check_imports.py"), str(tmp_path / "job.json"),
                           str(tmp_path / "out.json")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    results = json.loads((tmp_path / "out.json").read_text())
    # Blender: metres, Z up: (x, y, z) in Y-up cm -> (x, -z, y) / 100
    truth = root["nodes/performance/mesh"][list(CHECK)].astype(np.float64) * 0.001
    to_blender = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    for entry, res in zip(job, results):
        assert res["vertices"] == 11248, (entry, res)
        got = np.load(entry["path"] + ".blender.npy")
        if entry["path"].endswith("shapes.fbx"):
            expect = _ours(root, "shapes") * 0.01 @ to_blender.T
        elif entry["path"].endswith("skin.fbx"):
            expect = _ours(root, "skin") * 0.01 @ to_blender.T
        else:
            expect = truth @ to_blender.T
        assert np.abs(got - expect).max() <= 2e-5, (entry["path"], np.abs(got - expect).max())
    skin, shapes = results[0], results[1]
    assert results[2]["shape_keys"] == 57
    assert skin["bones"] == len(root["nodes/performance/landmarks"].attrs["labels"]) + 1 and "ARMATURE" in skin["modifiers"]
    assert shapes["shape_keys"] > 30
    assert all(r["action_ranges"] and r["action_ranges"][0] == [0.0, FRAMES - 1.0] for r in (skin, shapes))
    assert skin["fps"] == 25.0 and skin["uv_layers"] == 1
    assert results[3]["scene_range"] == [0, FRAMES - 1] and "MESH_SEQUENCE_CACHE" in results[3]["modifiers"]


@pytest.mark.parametrize("case", ["topology", "mask"])
def test_bad_input_is_a_clear_error_and_leaves_no_file(tmp_path, capsys, case):
    exporter = {"topology": """\
  - id: bad
    type: test.small_topology
  - id: export
    type: export.pc2
    inputs: {mesh: performance.mesh, topology: bad.topology}
""", "mask": """\
  - id: bad
    type: test.maskless_fapu
  - id: faps
    type: fap.encode
    inputs: {landmarks: performance.landmarks}
    truth: [landmarks]
  - id: export
    type: export.creatoon
    inputs: {faps: faps.faps, fapu: bad.fapu}
"""}[case]
    g = write_graph(tmp_path, f"""\
dcsflow: 1
plugins: [{DATA / 'plugins' / 'broken_statics.py'}]
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: 5}}
""" + exporter)
    capsys.readouterr()
    code = cli.main(["run", str(g), "--store", str(tmp_path / "s.dcs"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and "export" in err, err
    assert {"topology": "99999", "mask": "no FAP mask"}[case] in err, err
    assert not any((tmp_path / "out").rglob("export*")), list((tmp_path / "out").rglob("*"))


def test_an_unwritable_output_folder_is_a_clear_error(tmp_path, capsys):
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 5}
  - id: pc2
    type: export.pc2
    inputs: {mesh: performance.mesh, topology: performance.topology}
""")
    blocked = tmp_path / "out"
    blocked.write_text("a file where the output folder should be")
    capsys.readouterr()
    code = cli.main(["run", str(g), "--store", str(tmp_path / "s.dcs"), "--out", str(blocked)])
    err = capsys.readouterr().err
    assert code != 0 and "pc2" in err, err
    assert blocked.read_text().startswith("a file")



def test_exporters_write_the_rate_the_source_gives(tmp_path):
    """A performance at 30 fps: USD, MDD, FBX and the Live Link CSV are at 30 fps with no fps param;
    a param still says otherwise."""
    from pxr import Usd
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 8, fps: 30}}
  - {id: usd, type: export.usd, inputs: {mesh: performance.mesh, topology: performance.topology}}
  - {id: mdd, type: export.mdd, inputs: {mesh: performance.mesh, topology: performance.topology}}
  - {id: fbx, type: export.fbx, inputs: {mesh: performance.mesh, topology: performance.topology}, params: {rig: cache}}
  - {id: live, type: export.livelink, inputs: {weights: performance.weights}}
  - {id: usd24, type: export.usd, inputs: {mesh: performance.mesh, topology: performance.topology}, params: {fps: 24}}
""")
    assert run(g, tmp_path / "r.dcs", tmp_path / "out") == 0
    out = tmp_path / "out"
    assert Usd.Stage.Open(str(out / "usd.usdc")).GetFramesPerSecond() == 30.0
    assert Usd.Stage.Open(str(out / "usd24.usdc")).GetFramesPerSecond() == 24.0
    _, times = pointcache.read_mdd(out / "mdd.mdd")
    assert np.allclose(times, np.arange(8) / 30.0)
    info, _ = readback.ufbx_positions(out / "fbx.fbx", [0.0])
    assert info["fps"] == 30.0
    rows = (out / "live.csv").read_text().splitlines()
    assert rows[1].startswith("00:00:00:00.000") and rows[8].startswith("00:00:00:07.000")


SHARED_TEXTURES = """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 2}}
  - {id: rig, type: synthetic.rig, inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - {id: bake, type: texture.bake, truth: [mesh], params: {size: 64, tiles: [1001, 1002], camera_colour_space: linear},
     inputs: {mesh: performance.mesh, topology: performance.topology, colour: rig.colour, calibration: rig.calibration}}
  - {id: textures, type: export.texture, inputs: {texture: bake.texture, info: bake.info}}
  - {id: usd, type: export.usd, truth: [mesh], inputs: {mesh: performance.mesh, topology: performance.topology,
     textures: textures.folder}}
  - {id: fbx, type: export.fbx, truth: [mesh], params: {rig: cache, file: rigs/fbx.fbx},
     inputs: {mesh: performance.mesh, topology: performance.topology, textures: textures.folder}}
"""


@pytest.mark.slow
def test_fbx_and_usd_name_the_shared_texture_folder_and_its_files_resolve(tmp_path):
    """With input textures (an export.texture node's folder) the FBX (in a sub-folder) and the USD
    write no PNGs of their own: ufbx, pxr and Blender find each tile's image in textures/, the PNG
    of that tile and frame of the bake."""
    import cv2
    from pxr import Usd, UsdShade
    assert run(write_graph(tmp_path, SHARED_TEXTURES), tmp_path / "s.dcs", tmp_path / "out") == 0
    out, store = tmp_path / "out", zarr.open_group(str(tmp_path / "s.dcs"), mode="r")
    texture, tiles = store["nodes/bake/texture"][...], (1001, 1002)
    pngs = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.png"))
    assert pngs == [f"textures/texture.{t}.{f:06d}.png" for t in tiles for f in range(2)]

    def pixels(path):
        return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1]

    materials = readback.ufbx_materials(out / "rigs" / "fbx.fbx")
    assert [m["diffuse"] for m in materials] == [f"../textures/texture.{t}.000000.png" for t in tiles]
    for k, m in enumerate(materials):
        assert np.array_equal(pixels(out / "rigs" / m["diffuse"]), texture[0, k])
    stage = Usd.Stage.Open(str(out / "usd.usdc"))
    for k, tile in enumerate(tiles):
        image = UsdShade.Shader(stage.GetPrimAtPath(f"/dcsflow/usd_looks/tile{tile}/texture"))
        for f in range(2):
            resolved = image.GetInput("file").GetAttr().Get(f).resolvedPath
            assert resolved and np.array_equal(pixels(resolved), texture[f, k]), (tile, f, resolved)
    job = [{"kind": kind, "path": str(path), "frame": 0, "png": str(tmp_path / f"{kind}.png"), "size": 64,
            "vertex": 2217} for kind, path in (("usd", out / "usd.usdc"), ("fbx", out / "rigs" / "fbx.fbx"))]
    (tmp_path / "job.json").write_text(json.dumps(job))
    done = subprocess.run([str(blender_python()), str(ROOT / "tests" / "blender" / "render_texture.py"),
                           str(tmp_path / "job.json"), str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    for entry, res in zip(job, json.loads((tmp_path / "out.json").read_text())):
        images = [i for i in res["images"] if i["base_color"]]
        files = sorted(str(Path(i["file"]).resolve()) for i in images)
        assert files == [str((out / "textures" / f"texture.{t}.000000.png").resolve()) for t in tiles], (entry, files)
        assert all(i["size"] == [64, 64] for i in images), (entry["kind"], images)  # Blender loaded each file


def test_shared_and_own_textures_together_are_refused_naming_the_node(tmp_path, capsys):
    """Inputs textures and texture together: exit 2 before running, the node and both inputs named."""
    g = write_graph(tmp_path, SHARED_TEXTURES.replace(
        "textures: textures.folder}}\n", "textures: textures.folder, texture: bake.texture, texture_info: bake.info}}\n"))
    capsys.readouterr()
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert "node 'usd'" in err and "input 'textures'" in err and "'texture' and 'texture_info'" in err, err
    assert "Traceback" not in err, err
