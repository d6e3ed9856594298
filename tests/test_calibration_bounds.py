"""A calibration is read only where its cameras can be a camera's: a focal length giving a field
of view a lens has, the principal point inside the image, a distortion that maps the image onto
itself, and numbers where the file has numbers. Each refusal names the file, the line or camera,
and the field, and `calibration convert` and `show` exit 2 in well under two seconds, writing
nothing."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.face import calibfiles
from dcsflow.face.camera import Camera, CalibrationError, calibration_json, cameras_of, intrinsics, look_at

IMAGES = "1 1 0 0 0 0 0 1000 1 pod0.left/000000.png\n\n"


def _colmap(folder, camera_line: str, images: str = IMAGES):
    (folder / "cameras.txt").write_text(f"# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]\n{camera_line}\n")
    (folder / "images.txt").write_text(images)
    return folder


def _refused(capsys, command: str, source, *rest) -> str:
    """stderr of a `calibration` command that must exit 2 quickly without a traceback."""
    t0 = time.perf_counter()
    code = cli.main(["calibration", command, str(source), *map(str, rest)])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and elapsed < 2.0, (code, elapsed, err)
    return err


# the COLMAP convention: principal points are given with the top-left pixel's centre at (0.5, 0.5)
BAD_CAMERAS = [
    ("1 PINHOLE 640 480 1e308 1000 320 240", "focal length fx (K[0][0]) 1e+308 px gives a field of view of"),
    ("1 PINHOLE 640 480 1000 0.5 320 240", "focal length fy (K[1][1]) 0.5 px gives a field of view of 180 degrees"),
    ("1 PINHOLE 640 480 1000 1000 5000 240", "principal point cx (K[0][2]) 4999.5 px is outside the image"),
    ("1 PINHOLE 640 480 1000 1000 320 -40", "principal point cy (K[1][2]) -40.5 px is outside the image"),
    ("1 SIMPLE_RADIAL 640 480 800 320 240 -1", "folds the image over itself"),
    ("1 OPENCV 640 480 800 800 320 240 0 0 0.5 0", "folds the image over itself"),
    ("1 SIMPLE_RADIAL 640 480 800 320 240 500", "times the pinhole's radius"),
    ("1 PINHOLE 0 480 1000 1000 320 240", "image size 0x480"),
]
BAD_IDS = ["focal_1e308", "focal_tiny", "cx_outside", "cy_negative", "barrel_folds", "tangential_folds",
           "edge_pulled_in", "no_width"]


@pytest.mark.parametrize("line, said", BAD_CAMERAS, ids=BAD_IDS)
def test_convert_and_show_refuse_a_camera_no_lens_gives(tmp_path, capsys, line, said):
    model = _colmap(tmp_path, line)
    for command, rest in (("show", ()), ("convert", (tmp_path / "c.json",))):
        err = _refused(capsys, command, model, *rest)
        assert f"{tmp_path}: camera 'pod0.left': " in err and said in err, err
    assert not (tmp_path / "c.json").exists()


def test_a_real_lens_is_read(tmp_path, capsys):
    """A wide lens with strong barrel distortion and a decentred principal point: all within bounds."""
    model = _colmap(tmp_path, "1 OPENCV 640 480 420 420 300 260 -0.3 0.1 0.001 -0.0005")
    assert cli.main(["calibration", "convert", str(model), str(tmp_path / "c.json")]) == 0, capsys.readouterr().err
    [cam] = cameras_of(calibfiles.read_calibration(tmp_path / "c.json"))
    assert np.allclose(cam.K[:2, 2], [299.5, 259.5]) and np.allclose(cam.dist, [-0.3, 0.1, 0.001, -0.0005, 0.0])


def test_a_zero_quaternion_is_named(tmp_path, capsys):
    model = _colmap(tmp_path, "1 PINHOLE 640 480 1000 1000 320 240", "1 0 0 0 0 0 0 1000 1 pod0.left/000000.png\n\n")
    err = _refused(capsys, "show", model)
    assert "images.txt: line 1: the quaternion QW QX QY QZ is zero" in err, err


def _rig() -> dict:
    R, t = look_at(np.array([0.0, 0.0, 800.0]), np.zeros(3))
    return calibration_json([Camera("pod0.left", 640, 480, intrinsics(640, 480, 1000.0), R, t, np.zeros(5), 0, "left")])


@pytest.mark.parametrize("field, value, said", [
    ("width", "640", "cameras[0]: camera 'pod0.left': width '640' is not a whole number"),
    ("height", 480.5, "cameras[0]: camera 'pod0.left': height 480.5 is not a whole number"),
    ("height", True, "height True is not a whole number"),
    ("K", [[1000, 0, 319.5], [0, "1_0", 239.5], [0, 0, 1]], "K holds '1_0', which is not a number"),
    ("dist", ["-0.1", 0, 0, 0, 0], "dist holds '-0.1', which is not a number"),
    ("K", [[1e308, 0, 319.5], [0, 1000, 239.5], [0, 0, 1]], "focal length fx (K[0][0]) 1e+308 px"),
])
def test_a_json_calibration_field_that_is_not_a_number_is_named(tmp_path, capsys, field, value, said):
    calib = _rig()
    calib["cameras"][0][field] = value
    (tmp_path / "c.json").write_text(json.dumps(calib))
    err = _refused(capsys, "show", tmp_path / "c.json")
    assert f"{tmp_path / 'c.json'}: " in err and said in err, err


METASHAPE = """<?xml version="1.0" encoding="UTF-8"?>
<document version="1.5.0"><chunk label="c">
  <sensors><sensor id="0" label="XC55" type="frame"><resolution width="{w}" height="480"/>
    <calibration type="frame" class="adjusted"><resolution width="{w}" height="480"/><f>{f}</f></calibration>
  </sensor></sensors>
  <cameras><camera id="0" sensor_id="0" label="pod0.left">
    <transform>1 0 0 0 0 1 0 0 0 0 1 -0.8 0 0 0 1</transform></camera></cameras>
</chunk></document>
"""


@pytest.mark.parametrize("w, f, said", [("640", "1e308", "camera 'pod0.left': focal length fx"),
                                        ("640", "1_600", "sensor 'XC55': <f>: '1_600' is not a number"),
                                        ("６40", "1600", "sensor 'XC55' resolution width: '６40'")])
def test_a_metashape_sensor_out_of_bounds_or_not_numbers_is_named(tmp_path, capsys, w, f, said):
    path = tmp_path / "cameras.xml"
    path.write_text(METASHAPE.format(w=w, f=f))
    err = _refused(capsys, "convert", path, tmp_path / "c.yaml")
    assert f"{path}: " in err and said in err, err
    assert not (tmp_path / "c.yaml").exists()


def test_the_bounds_are_those_of_check_camera(tmp_path):
    """A camera built in code meets the same bounds: a 1 degree field of view is the narrowest read."""
    cam = Camera("c", 640, 480, intrinsics(640, 480, 640 / 2 / np.tan(np.radians(0.49))), np.eye(3), np.zeros(3))
    with pytest.raises(CalibrationError, match="field of view of 0.98 degrees"):
        calibfiles._checked([cam], "rig.json")
