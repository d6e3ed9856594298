"""Sources for real rigs: a take folder of images or videos with its calibration, and per-frame
models. Each reads back what the synthetic rig wrote out, and bad input gets a clear error naming
the camera and the frame, with nothing partial marked complete."""

import json
import shutil

import cv2
import numpy as np
import pytest
import zarr
from hypothesis import HealthCheck, given, settings, strategies as st

from dcsflow.engine import cli
from dcsflow.face.calibfiles import read_calibration
from dcsflow.face.camera import Camera
from conftest import write_graph

RIG = """\
dcsflow: 1
frame_chunk: 3
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 3, identity_seed: 1}}
  - id: rig
    type: synthetic.rig
    params: {pods: 2}
    inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}
"""


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rig")
    g = write_graph(tmp, RIG)
    assert cli.main(["run", str(g), "--store", str(tmp / "rig.dcs"), "--out", str(tmp / "out")]) == 0
    root = zarr.open_group(str(tmp / "rig.dcs"), mode="r")
    return {"mono": root["nodes/rig/mono"][...], "colour": root["nodes/rig/colour"][...],
            "calibration": root["nodes/rig/calibration"].attrs["value"],
            "mesh": root["nodes/performance/mesh"][...], "faces": root["nodes/performance/topology/faces"][...]}


def camera_names(calib, role=None):
    return [c["name"] for c in calib["cameras"] if role is None or (c["role"] == "colour") == (role == "colour")]


@pytest.fixture
def take_folder(rig, tmp_path):
    """The rig's frames written out as a real rig's take folder."""
    folder = tmp_path / "take"
    folder.mkdir()
    (folder / "calibration.json").write_text(json.dumps({"units": "mm", "cameras": rig["calibration"]["cameras"]}))
    mono = [n for n in camera_names(rig["calibration"]) if not n.endswith("colour")]
    colour = [n for n in camera_names(rig["calibration"]) if n.endswith("colour")]
    for k, name in enumerate(mono):
        (folder / name).mkdir()
        for f in range(3):
            cv2.imwrite(str(folder / name / f"{f:06d}.png"), rig["mono"][f, k])
    for k, name in enumerate(colour):
        (folder / name).mkdir()
        for f in range(3):
            cv2.imwrite(str(folder / name / f"{f:06d}.png"), rig["colour"][f, k][..., ::-1])
    return folder


def graph(tmp_path, node_type, folder, extra=""):
    return write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 3
nodes:
  - {{id: src, type: {node_type}, params: {{folder: {folder}{extra}}}}}
""")


def run(tmp_path, g, capsys):
    code = cli.main(["run", str(g), "--store", str(tmp_path / "t.dcs"), "--out", str(tmp_path / "out")])
    return code, capsys.readouterr().err


def test_images_read_back_exactly(rig, take_folder, tmp_path, capsys):
    code, err = run(tmp_path, graph(tmp_path, "capture.images", take_folder), capsys)
    assert code == 0, err
    root = zarr.open_group(str(tmp_path / "t.dcs"), mode="r")
    assert np.array_equal(root["nodes/src/mono"][...], rig["mono"])
    assert np.array_equal(root["nodes/src/colour"][...], rig["colour"])
    got = root["nodes/src/calibration"].attrs["value"]["cameras"]
    assert [c["name"] for c in got] == camera_names(rig["calibration"])
    assert np.allclose(got[0]["K"], rig["calibration"]["cameras"][0]["K"])
    assert root["nodes/src/mono"].attrs["fps"] == 25.0  # an image folder records no rate: the paper's 25
    code, err = run(tmp_path, graph(tmp_path, "capture.images", take_folder, ", fps: 50"), capsys)
    assert code == 0 and zarr.open_group(str(tmp_path / "t.dcs"), mode="r")["nodes/src/mono"].attrs["fps"] == 50.0


def test_opencv_yaml_calibration(rig, take_folder, tmp_path, capsys):
    (take_folder / "calibration.json").unlink()
    fs = cv2.FileStorage(str(take_folder / "calibration.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.startWriteStruct("cameras", cv2.FileNode_SEQ)
    for c in rig["calibration"]["cameras"]:
        cam = Camera.from_json(c)
        fs.startWriteStruct("", cv2.FileNode_MAP)
        fs.write("name", cam.name)
        fs.write("image_width", cam.width)
        fs.write("image_height", cam.height)
        fs.write("camera_matrix", cam.K)
        fs.write("distortion_coefficients", cam.dist.reshape(1, -1))
        fs.write("rvec", cv2.Rodrigues(cam.R)[0])
        fs.write("tvec", cam.t.reshape(3, 1))
        fs.endWriteStruct()
    fs.endWriteStruct()
    fs.release()
    calib = read_calibration(take_folder / "calibration.yaml")
    for a, b in zip(calib["cameras"], rig["calibration"]["cameras"]):
        assert a["name"] == b["name"] and a["role"] == b["role"] and a["pod"] == b["pod"]
        for k in ("K", "R", "t", "dist"):
            assert np.allclose(a[k], b[k], atol=1e-9), k
    assert run(tmp_path, graph(tmp_path, "capture.images", take_folder), capsys)[0] == 0


def test_missing_image_names_the_camera(take_folder, tmp_path, capsys):
    (take_folder / "pod1.right" / "000001.png").unlink()
    code, err = run(tmp_path, graph(tmp_path, "capture.images", take_folder), capsys)
    assert code == 2 and "cameras have different frame counts: {'pod1.right': 2} against 3" in err
    assert not (tmp_path / "t.dcs").exists()


def test_unreadable_image_names_camera_and_frame_and_marks_nothing(take_folder, tmp_path, capsys):
    (take_folder / "pod0.left" / "000001.png").write_bytes(b"not a png")
    g = graph(tmp_path, "capture.images", take_folder)
    code, err = run(tmp_path, g, capsys)
    assert code == 1 and "camera pod0.left frame 1: cannot read" in err and "Traceback" not in err
    assert cli.main(["status", str(g), "--store", str(tmp_path / "t.dcs"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["src"]["stale"] == 1  # the chunk that failed is not complete (the static item is)


def test_wrong_image_size(take_folder, tmp_path, capsys):
    cv2.imwrite(str(take_folder / "pod1.colour" / "000002.png"), np.zeros((240, 320, 3), np.uint8))
    code, err = run(tmp_path, graph(tmp_path, "capture.images", take_folder), capsys)
    assert code == 1 and "camera pod1.colour frame 2:" in err and "is 320x240, the calibration says 640x480" in err


def test_calibration_without_a_camera_the_layout_has(take_folder, tmp_path, capsys):
    calib = json.loads((take_folder / "calibration.json").read_text())
    calib["cameras"] = [c for c in calib["cameras"] if c["name"] != "pod1.colour"]
    (take_folder / "calibration.json").write_text(json.dumps(calib))
    code, err = run(tmp_path, graph(tmp_path, "capture.images", take_folder), capsys)
    assert code == 2 and "folders ['pod1.colour'] have no camera in the calibration" in err


def test_video_take(rig, take_folder, tmp_path, capsys):
    folder = tmp_path / "video"
    folder.mkdir()
    shutil.copy(take_folder / "calibration.json", folder)
    for name in camera_names(rig["calibration"]):
        frames = sorted((take_folder / name).glob("*.png"))
        first = cv2.imread(str(frames[0]))
        w = cv2.VideoWriter(str(folder / f"{name}.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 30,
                            (first.shape[1], first.shape[0]))
        for f in frames:
            w.write(cv2.imread(str(f)))
        w.release()
    code, err = run(tmp_path, graph(tmp_path, "capture.video", folder), capsys)
    assert code == 0, err
    root = zarr.open_group(str(tmp_path / "t.dcs"), mode="r")
    assert np.array_equal(root["nodes/src/mono"][...], rig["mono"])  # FFV1 is lossless
    assert np.array_equal(root["nodes/src/colour"][...], rig["colour"])
    assert root["nodes/src/colour"].attrs["fps"] == 30.0  # the videos' own rate
    # one camera's video two frames short
    w = cv2.VideoWriter(str(folder / "pod0.right.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 25, (640, 480))
    w.write(np.zeros((480, 640, 3), np.uint8))
    w.release()
    code, err = run(tmp_path / "..", graph(tmp_path, "capture.video", folder), capsys)
    assert code == 2 and "cameras have different frame counts: {'pod0.right': 1} against 3" in err


def write_obj(path, v, f):
    with open(path, "w") as out:
        out.writelines(f"v {x} {y} {z}\n" for x, y, z in v)
        out.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)


def write_vrml(path, v, f, rgb):
    pts = ", ".join(f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in v)
    idx = ", ".join(f"{a}, {b}, {c}, -1" for a, b, c in f)
    col = ", ".join(f"{r / 255:.6f} {g / 255:.6f} {b / 255:.6f}" for r, g, b in rgb)
    path.write_text(f"#VRML V2.0 utf8\nShape {{ geometry IndexedFaceSet {{\n  coord Coordinate {{ point [ {pts} ] }}\n"
                    f"  color Color {{ color [ {col} ] }}\n  coordIndex [ {idx} ]\n}} }}\n")


def test_models_obj_and_vrml(rig, tmp_path, capsys):
    folder = tmp_path / "models"
    folder.mkdir()
    v, f = rig["mesh"], rig["faces"]
    rgb = np.tile(np.array([[10, 128, 250]], np.uint8), (v.shape[1], 1))
    write_obj(folder / "f000.obj", v[0] / 10.0, f)           # the file in cm
    write_vrml(folder / "f001.wrl", v[1] / 10.0, f, rgb)
    write_vrml(folder / "f002.wrl", v[2] / 10.0, f, rgb)
    code, err = run(tmp_path, graph(tmp_path, "capture.models", folder, ", units: cm"), capsys)
    assert code == 0, err
    from dcsflow.engine.store import Store
    from dcsflow.engine.registry import load
    fields = load().types.get("scan").fields
    scans = Store.open(str(tmp_path / "t.dcs")).read_ragged("src", "scan", range(0, 3), fields)
    step = next(f.step for f in fields if f.name == "vertices")  # what the store keeps of them
    for i, s in enumerate(scans):
        assert len(s["vertices"]) == v.shape[1] and len(s["faces"]) == len(f)
        assert np.abs(s["vertices"] - v[i]).max() < step / 2 + 1e-4
        assert np.array_equal(np.sort(s["faces"], axis=1), np.sort(f, axis=1))
    assert np.array_equal(scans[1]["rgb"][0], [10, 128, 250])


def test_vrml_without_geometry(tmp_path, capsys):
    folder = tmp_path / "models"
    folder.mkdir()
    (folder / "f000.wrl").write_text("#VRML V2.0 utf8\nShape { appearance Appearance { } }\n")
    code, err = run(tmp_path, graph(tmp_path, "capture.models", folder), capsys)
    assert code == 1 and "frame 0:" in err and "f000.wrl: no geometry" in err


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(edits=st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(0, 255)), min_size=1, max_size=10),
       cut=st.one_of(st.none(), st.integers(0, 20000)))
def test_damaged_images_fuzzed(take_folder, tmp_path, capsys, edits, cut):
    """Any damage to one image: the frame reads (PNG's checksums may pass) or fails, naming the
    camera and frame; never a traceback, and the store stays consistent."""
    path = take_folder / "pod1.colour" / "000002.png"
    good = path.read_bytes()
    data = bytearray(good)
    for pos, value in edits:
        data[pos % len(data)] = value
    path.write_bytes(bytes(data[:cut] if cut is not None else data))
    store = tmp_path / "t.dcs"
    try:
        g = graph(tmp_path, "capture.images", take_folder)
        code, err = run(tmp_path, g, capsys)
        assert code in (0, 1) and "Traceback" not in err, err
        if code == 1:
            assert "camera pod1.colour frame 2" in err, err
        assert cli.main(["status", str(g), "--store", str(store), "--json"]) == 0
        stale = json.loads(capsys.readouterr().out)["src"]["stale"]
        assert stale == (1 if code == 1 else 0)
    finally:
        path.write_bytes(good)
        shutil.rmtree(store, ignore_errors=True)


@pytest.mark.parametrize("change, said", [
    (lambda c: c["K"][0].__setitem__(0, float("nan")), "camera 'pod0.right': K holds a value that is not a finite"),
    (lambda c: c["K"][1].__setitem__(1, -800.0), "camera 'pod0.right': the focal lengths fx"),
    (lambda c: c.__setitem__("R", [[1, 0, 0], [0, 1, 0], [0, 0, 2]]), "camera 'pod0.right': R is not a rotation"),
    (lambda c: c.__setitem__("dist", [0, float("inf"), 0, 0, 0]), "camera 'pod0.right': the distortion"),
], ids=["nan_in_K", "negative_focal", "not_a_rotation", "inf_distortion"])
def test_a_calibration_that_cannot_project_is_refused_naming_the_camera(take_folder, tmp_path, capsys, change, said):
    calib = json.loads((take_folder / "calibration.json").read_text())
    change(next(c for c in calib["cameras"] if c["name"] == "pod0.right"))
    (take_folder / "calibration.json").write_text(json.dumps(calib))
    code, err = run(tmp_path, graph(tmp_path, "capture.images", take_folder), capsys)
    assert code == 2 and said in err and "calibration.json" in err and "Traceback" not in err, err
    assert not (tmp_path / "t.dcs").exists()


def test_a_pod_without_its_right_camera_is_warned_about(take_folder, tmp_path, capsys):
    calib = json.loads((take_folder / "calibration.json").read_text())
    calib["cameras"] = [c for c in calib["cameras"] if c["name"] != "pod1.right"]
    (take_folder / "calibration.json").write_text(json.dumps(calib))
    shutil.rmtree(take_folder / "pod1.right")
    g = write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 3
nodes:
  - {{id: src, type: capture.images, params: {{folder: {take_folder}}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: src.mono, calibration: src.calibration}}}}
""")
    code, err = run(tmp_path, g, capsys)
    assert code == 0 and "pod 1 has a left camera and no right one in the calibration: no stereo from that pod" in err
