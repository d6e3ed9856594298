"""A camera of the rig that serves several pods (a converging rig's middle camera): the
calibration's shared form (each camera once, pods naming them) read and written, its errors, a
take folder whose middle camera's images serve two pods read once per frame by capture.images, and
dcsflow calibrate solving each camera of a board take once."""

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
