"""A camera of the rig that serves several pods (a converging rig's middle camera): the
calibration's shared form (each camera once, pods naming them) read and written, its errors, a
take folder whose middle camera's images serve two pods read once per frame by capture.images, and
dcsflow calibrate solving each camera of a board take once, and synthetic.rig's row of cameras
shared between pods, each rendered once, through stereo."""

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import calibfiles
from dcsflow.face.camera import cameras_of, shared_form
from dcs_calibrate import accuracy
from dcs_calibrate.bench import SHARED_PODS, converging_rig, write_board_take
from dcs_calibrate.commands import write
from dcs_synthetic import rig as synthetic_rig
from conftest import write_graph

SIZE, FRAMES = 320, 8   # small images, few frames: each camera must see the board in 5


@pytest.fixture(scope="module")
def board_take(tmp_path_factory):
    """A converging rig's board take folder (left, middle, right, pods.json) and its calibration
    by dcsflow calibrate."""
    tmp = tmp_path_factory.mktemp("shared")
    take = tmp / "take"
    write_board_take(take, converging_rig(SIZE), SHARED_PODS, FRAMES)
    assert cli.main(["calibrate", str(take), "-o", str(tmp / "cal" / "calibration.json")]) == 0
    return take, tmp / "cal"


def _shared_file(tmp_path, pods) -> Path:
    """A calibration file in the shared form: the converging rig's cameras once, and ``pods``."""
    cams = [{k: v for k, v in c.to_json().items() if k not in ("pod", "role")} for c in converging_rig(SIZE)]
    path = tmp_path / "calibration.json"
    path.write_text(json.dumps({"units": "mm", "cameras": cams, "pods": pods}))
    return path


def test_the_shared_form_reads_as_every_pods_cameras_and_round_trips(tmp_path):
    calib = calibfiles.read_calibration(_shared_file(tmp_path, SHARED_PODS))
    got = [(c.name, c.rig_camera) for c in cameras_of(calib)]
    assert got == [("pod0.left", "left"), ("pod0.right", "middle"), ("pod0.colour", "left"),
                   ("pod1.left", "middle"), ("pod1.right", "right"), ("pod1.colour", "right"),
                   ("pod2.colour", "middle")]
    by_name = {c.name: c for c in cameras_of(calib)}
    assert np.array_equal(by_name["pod0.right"].R, by_name["pod1.left"].R)
    assert (by_name["pod1.left"].pod, by_name["pod1.left"].role) == (1, "left")
    for suffix, fmt in ((".json", "json"), (".yaml", "opencv")):
        out = write(calib, tmp_path / f"again{suffix}", fmt)
        assert calibfiles.read_calibration(out) == calib, fmt
    written = json.loads((tmp_path / "again.json").read_text())
    assert [c["name"] for c in written["cameras"]] == ["left", "middle", "right"] and written["pods"] == SHARED_PODS
    colmap = (write(calib, tmp_path / "colmap", "colmap") / "images.txt").read_text()
    assert [line.split()[-1] for line in colmap.splitlines() if line.endswith(".png")] == \
        ["left/000000.png", "middle/000000.png", "right/000000.png"]   # each camera once


def test_a_calibration_without_shared_cameras_is_written_as_before(tmp_path):
    calib = calibfiles.read_calibration(_shared_file(tmp_path, SHARED_PODS))
    own = {"units": "mm", "cameras": [c.to_json() for c in converging_rig(SIZE)], "projectors": []}
    assert shared_form(own) is own and "rig_camera" not in json.dumps(own)
    assert shared_form(calib) != calib


@pytest.mark.parametrize("pods, said", [
    ([{"left": "left", "right": "midle"}, {"colour": "middle"}, {"colour": "right"}],
     "pods[0].right: camera 'midle' is not one of the rig's cameras (left, middle, right)"),
    ([{"left": "middle", "right": "middle"}, {"colour": "left"}, {"colour": "right"}],
     "pods[0]: camera 'middle' is both left and right"),
    ([{"left": "left"}, {"colour": "middle"}, {"colour": "right"}],
     "pods[0]: camera 'left' is left of a stereo pair that has no right camera"),
    ([{"left": "left", "right": "middle", "mono": "right"}], "pods[0]: ['mono'] are not roles"),
    ([{"left": "left", "right": "middle"}], "camera(s) ['right'] are in no pod"),
])
def test_a_bad_pod_is_exit_2_naming_the_file_the_field_and_the_camera(tmp_path, capsys, pods, said):
    path = _shared_file(tmp_path, pods)
    assert cli.main(["calibration", "show", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {said}" in err and "Traceback" not in err


def test_a_pods_file_naming_a_camera_the_take_lacks_is_exit_2(board_take, tmp_path, capsys):
    take = tmp_path / "take"
    shutil.copytree(board_take[0], take)
    (take / "pods.json").write_text(json.dumps({"pods": [{"left": "left", "right": "centre"}]}))
    assert cli.main(["calibrate", str(take), "-o", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert f"{take / 'pods.json'}: pods[0].right: camera 'centre' is not one of the rig's cameras" in err
    assert not (tmp_path / "c.json").exists()


def test_calibrate_solves_each_camera_once_and_writes_it_once(board_take):
    _, cal = board_take
    written = json.loads((cal / "calibration.json").read_text())
    assert [c["name"] for c in written["cameras"]] == ["left", "middle", "right"]
    assert written["pods"] == SHARED_PODS
    report = json.loads((cal / "calibration.report.json").read_text())
    assert [c["name"] for c in report["cameras"]] == ["left", "middle", "right"]
    assert [p["pod"] for p in report["pods"]] == [0, 1]
    found = cameras_of(shared_form(calibfiles.read_calibration(cal / "calibration.json")))
    for row in accuracy.compare(found, converging_rig(SIZE)):
        assert row["position_mm"] < 1.0 and row["rotation_deg"] < 0.1 and row["focal_pct"] < 0.5, row


def test_capture_images_reads_a_shared_cameras_file_once_per_frame(board_take, tmp_path, capsys, monkeypatch):
    take = tmp_path / "take"
    shutil.copytree(board_take[0], take)
    shutil.copy(board_take[1] / "calibration.json", take / "calibration.json")
    from dcs_capture import imagefile
    reads, read_checked = [], imagefile.read_checked
    monkeypatch.setattr(imagefile, "read_checked", lambda path: reads.append(path) or read_checked(path))
    g = write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 2
nodes:
  - {{id: src, type: capture.images, params: {{folder: {take}, frames: 2}}}}
  - {{id: stereo, type: stereo.sgbm, inputs: {{mono: src.mono, colour: src.colour, calibration: src.calibration}}}}
""")
    code = cli.main(["run", str(g), "--store", str(tmp_path / "t.dcs"), "--out", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    expected = sorted(take / name / f"{f:06d}.png" for name in ("left", "middle", "right") for f in range(2))
    assert sorted(reads) == expected   # each file once, though the middle camera is in three pods
    root = zarr.open_group(str(tmp_path / "t.dcs"), mode="r")
    mono, colour = root["nodes/src/mono"][...], root["nodes/src/colour"][...]
    assert mono.shape == (2, 4, SIZE, SIZE) and colour.shape == (2, 3, SIZE, SIZE, 3)
    assert np.array_equal(mono[:, 1], mono[:, 2])   # pod 0's right is pod 1's left
    middle = np.stack([cv2.imread(str(take / "middle" / f"{f:06d}.png"))[..., ::-1] for f in range(2)])
    assert np.array_equal(colour[:, 2], middle)   # the colour-only pod is the middle camera
    assert np.array_equal(mono[:, 1], np.stack([cv2.cvtColor(m[..., ::-1], cv2.COLOR_BGR2GRAY) for m in middle]))
    depth = root["nodes/stereo/depth"][...]
    assert depth.shape == (2, 2, SIZE, SIZE) and all((depth[:, p] > 0).mean() > 0.05 for p in range(2))


#: a small row of three cameras 115 mm apart, the side ones turned in 20 degrees, 500 mm from the
#: face (benchmark stereo.real_rig's rig at a quarter of its pixels, a wall 2 m behind)
ROW = ("layout: row, pods: 2, distance_mm: 500.0, baseline_mm: 115.0, toe_in_deg: 20.0, width: 256, height: 256, "
       "focal_mm: 8.0, pixel_um: 22.0, background_mm: 2000.0, projector_power: 0.0, ambient: 0.8")
ROW_PODS = [{"left": "camera0", "right": "camera1", "colour": "camera0"},
            {"left": "camera1", "right": "camera2", "colour": "camera1"}, {"colour": "camera2"}]


@pytest.fixture(scope="module")
def row_take(tmp_path_factory):
    """One frame of the synthetic row rig and stereo on it: (store root, the cameras each render
    cast rays from, in order)."""
    tmp = tmp_path_factory.mktemp("row")
    g = write_graph(tmp, f"""\
dcsflow: 1
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: 1}}}}
  - {{id: rig, type: synthetic.rig, params: {{{ROW}}},
     inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
  - {{id: stereo, type: stereo.sgbm, params: {{block_size: 7, near_mm: 350, far_mm: 750}},
     inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}}}
""")
    cast, hits = [], synthetic_rig.Renderer.hits
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(synthetic_rig.Renderer, "hits", lambda self, cam: cast.append(cam.name) or hits(self, cam))
        assert cli.main(["run", str(g), "--store", str(tmp / "t.dcs"), "--out", str(tmp / "out")]) == 0
    return zarr.open_group(str(tmp / "t.dcs"), mode="r"), cast


def test_the_row_rig_writes_each_camera_once_and_its_pods_naming_them(row_take, tmp_path):
    from dcsflow import Store
    calib = Store.open(str(row_take[0].store.root)).read_static("rig", "calibration")
    shared = shared_form(calib)
    assert [c["name"] for c in shared["cameras"]] == ["camera0", "camera1", "camera2"]
    assert shared["pods"] == ROW_PODS
    again = calibfiles.read_calibration(write(calib, tmp_path / "calibration.json", "json"))
    assert again["cameras"] == calib["cameras"]   # as capture.images would read it from a take folder
    middle = {c.name: c for c in cameras_of(calib)}
    assert np.array_equal(middle["pod0.right"].R, middle["pod1.left"].R) and middle["pod1.left"].rig_camera == "camera1"
    turned = [np.degrees(np.arccos(c["R"][2][2] * -1)) for c in shared["cameras"]]   # each axis against -z
    assert np.allclose(turned, [20.0, 0.0, 20.0], atol=1e-6)


def test_the_row_rig_renders_each_camera_once_a_frame_and_shares_its_images(row_take):
    root, cast = row_take
    assert sorted(cast) == ["camera0", "camera1", "camera2"]   # one frame: one render each, the middle's too
    mono, colour, depth = (root[f"nodes/rig/{k}"][...] for k in ("mono", "colour", "depth"))
    assert mono.shape == (1, 4, 256, 256) and colour.shape == (1, 3, 256, 256, 3)
    assert np.array_equal(mono[:, 1], mono[:, 2]) and np.array_equal(depth[:, 1], depth[:, 2])
    assert not np.array_equal(mono[:, 0], mono[:, 1])
    for k, cam in enumerate((0, 1, 1, 2)):   # each pod's mono image is its camera's colour image's grey
        assert np.array_equal(mono[0, k], cv2.cvtColor(colour[0, cam], cv2.COLOR_RGB2GRAY)), k


def test_a_pair_sharing_the_middle_camera_gives_depth_near_the_truth(row_take):
    from dcsflow.face import seen
    from dcsflow import Store
    root, _ = row_take
    st = Store.open(str(root.store.root))
    err, valid = seen.depth_errors(st.read_static("rig", "calibration"), st.read_frames("rig", "depth", range(1)),
                                   st.read_frames("stereo", "depth", range(1)), st.read_frames("performance", "mesh",
                                                                                                range(1)))
    assert valid > 0.7 and np.median(np.abs(err)) < 1.0, (valid, np.median(np.abs(err)))


def test_the_row_rig_films_no_board(tmp_path, capsys):
    g = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - {{id: board, type: synthetic.board, params: {{frames: 1}}}}
  - {{id: rig, type: synthetic.rig, params: {{{ROW}}}, inputs: {{board: board.board, board_pose: board.pose}}}}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "t.dcs")]) == 2
    err = capsys.readouterr().err
    assert "layout 'row' films a subject" in err and "Traceback" not in err
