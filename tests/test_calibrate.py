"""Calibration: a synthetic board take written as a take folder and calibrated by
``dcsflow calibrate`` against the rig's true calibration; the node in a graph giving the same; bad
takes and bad files named; and the calibration files of other tools read and written, checked by
projections written out here from each format's published description."""

import json
import shutil
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dcsflow import Store
from dcsflow.engine import cli
from dcsflow.face import calibfiles
from dcsflow.face.board import Board, BoardError
from dcsflow.face.camera import CalibrationError, Camera, calibration_json, cameras_of, intrinsics, look_at
from conftest import write_graph

TAKE = """\
dcsflow: 1
nodes:
  - {id: board, type: synthetic.board, params: {frames: 16}}
  - {id: rig, type: synthetic.rig, params: {pods: 2}, inputs: {board: board.board, board_pose: board.pose}}
  - {id: take, type: export.take, inputs: {mono: rig.mono, colour: rig.colour, board: board.board}}
  - {id: calibrate, type: calibrate.board, inputs: {mono: rig.mono, colour: rig.colour, board: board.board}}
"""


@pytest.fixture(scope="module")
def board_take(tmp_path_factory):
    """A 2-pod rig's 16-frame ChArUco take: the store (with the true calibration) and its take folder."""
    tmp = tmp_path_factory.mktemp("board")
    g = write_graph(tmp, TAKE)
    assert cli.main(["run", str(g), "--store", str(tmp / "b.dcs"), "--out", str(tmp / "out")]) == 0
    return {"store": Store.open(str(tmp / "b.dcs"), "r"), "folder": tmp / "out" / "take"}


@pytest.fixture(scope="module")
def calibrated(board_take, tmp_path_factory):
    """``dcsflow calibrate`` of the board take: (the calibration file, what the command printed)."""
    import contextlib
    import io
    out = tmp_path_factory.mktemp("calibrated") / "cal" / "calibration.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(["calibrate", str(board_take["folder"]), "-o", str(out)]) == 0
    return out, printed.getvalue()


def _truth(board_take):
    return {c.name: c for c in cameras_of(board_take["store"].read_static("rig", "calibration"))}


def _aligned_errors(found: list[Camera], truth: dict[str, Camera]):
    """Per camera: focal error (fraction), principal point error (px), and position (mm) and
    rotation (degrees) after the rig frame that best lays the found cameras on the true ones."""
    u, _, vt = np.linalg.svd(sum(truth[c.name].R.T @ c.R for c in found))
    A = u @ vt
    b = np.mean([truth[c.name].centre - A @ c.centre for c in found], axis=0)
    out = {}
    for c in found:
        t = truth[c.name]
        angle = np.degrees(Rotation.from_matrix(c.R @ A.T @ t.R.T).magnitude())
        out[c.name] = (abs(c.K[0, 0] / t.K[0, 0] - 1), np.hypot(*(c.K[:2, 2] - t.K[:2, 2])),
                       np.linalg.norm(A @ c.centre + b - t.centre), angle)
    return out


@pytest.mark.slow
def test_calibrate_command_finds_the_true_rig(board_take, calibrated):
    out, printed = calibrated
    found = cameras_of(calibfiles.read_calibration(out))
    truth = _truth(board_take)
    assert sorted(c.name for c in found) == sorted(truth)
    for name, (focal, pp, pos, rot) in _aligned_errors(found, truth).items():
        assert focal < 0.002 and pp < 2.0 and pos < 1.0 and rot < 0.1, (name, focal, pp, pos, rot)
    report = json.loads((out.parent / "calibration.report.json").read_text())
    assert all(0 < c["rms_px"] < 0.3 and len(c["frames_used"]) >= 5 for c in report["cameras"])
    for pod in report["pods"]:   # each pair as the rig has it, from the true cameras' own geometry
        left, right = truth[f"pod{pod['pod']}.left"], truth[f"pod{pod['pod']}.right"]
        assert abs(pod["baseline_mm"] - np.linalg.norm(left.centre - right.centre)) < 0.5
        true_angle = np.degrees(np.arccos(np.clip(left.R[2] @ right.R[2], -1, 1)))
        assert abs(pod["convergence_deg"] - true_angle) < 0.05
    picture = cv2.imread(str(out.parent / "calibration.coverage.png"))
    assert picture is not None and picture.shape[1] == 960 and picture.std() > 10
    assert "RMS" in printed and "pod1.colour" in printed
    # the node in the graph saw the same images (PNG is lossless) and solved the same
    node = cameras_of(board_take["store"].read_static("calibrate", "calibration"))
    by_name = {c.name: c for c in found}
    for c in node:
        assert np.allclose(c.K, by_name[c.name].K, atol=1e-6) and np.allclose(c.t, by_name[c.name].t, atol=1e-6)


@pytest.mark.slow
def test_a_camera_that_saw_the_board_in_few_frames_is_warned_about(board_take, tmp_path, capsys):
    assert cli.main(["calibrate", str(board_take["folder"]), "-o", str(tmp_path / "c.yaml"), "--min-frames", "7"]) == 0
    out = capsys.readouterr().out
    assert "warning: camera 'pod" in out and "frames of the board kept (under 14)" in out
    report = json.loads((tmp_path / "c.report.json").read_text())
    warned = [c["name"] for c in report["cameras"] if c["warnings"]]
    assert warned and all(len(c["frames_used"]) < 14 for c in report["cameras"] if c["name"] in warned)
    assert len(cameras_of(calibfiles.read_calibration(tmp_path / "c.yaml"))) == 6


@pytest.mark.slow
def test_a_camera_that_never_sees_the_board_is_named(board_take, tmp_path, capsys):
    take = tmp_path / "take"
    shutil.copytree(board_take["folder"], take)
    for png in (take / "pod1.right").iterdir():
        cv2.imwrite(str(png), np.zeros((480, 640), np.uint8))
    assert cli.main(["calibrate", str(take), "-o", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "pod1.right" in err and "never saw the board" in err
    assert not (tmp_path / "c.json").exists()


@pytest.mark.slow
def test_a_camera_that_sees_the_board_once_is_named(board_take, tmp_path, capsys):
    take = tmp_path / "take"
    shutil.copytree(board_take["folder"], take)
    pngs = sorted((take / "pod0.colour").iterdir())
    kept = next(p for p in pngs if len(Board.read(take / "board.json").detect(cv2.imread(str(p), 0))[0]) > 10)
    for png in pngs:
        if png != kept:
            cv2.imwrite(str(png), np.zeros((480, 640, 3), np.uint8))
    assert cli.main(["calibrate", str(take), "-o", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "pod0.colour" in err and "1 frame" in err


def test_a_take_without_a_board_file_says_which_file(tmp_path, capsys):
    (tmp_path / "take" / "pod0.left").mkdir(parents=True)
    cv2.imwrite(str(tmp_path / "take" / "pod0.left" / "000000.png"), np.zeros((48, 64), np.uint8))
    assert cli.main(["calibrate", str(tmp_path / "take"), "-o", str(tmp_path / "c.json")]) == 2
    assert "board.json" in capsys.readouterr().err


@pytest.mark.parametrize("fields, said", [({"kind": "charuco", "marker_mm": 30.0, "square_mm": 25.0}, "marker_mm"),
                                          ({"dictionary": "DICT_9X9_7"}, "DICT_9X9_7"),
                                          ({"kind": "checkerboard", "squares": [6, 6]}, "quarter turn"),
                                          ({"squares": [8, 6], "colour": 1}, "colour")])
def test_bad_board_files_are_named(tmp_path, fields, said):
    path = tmp_path / "board.json"
    path.write_text(json.dumps(fields))
    with pytest.raises(BoardError, match=said) as e:
        Board.read(path)
    assert str(path) in str(e.value)


@pytest.mark.parametrize("legacy", [False, True])
def test_a_printed_charuco_board_is_found_whole(legacy):
    board = Board("charuco", (8, 6), 20.0, 15.0, "DICT_4X4_50", legacy)
    img = cv2.copyMakeBorder(board.image(4.0), 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255)
    ids, px = board.detect(cv2.GaussianBlur(img, (0, 0), 0.8))
    assert sorted(ids) == list(range(board.corner_count))
    # corner id k at its place on the print: 4 px a mm, 40 px of margin
    expected = board.corners()[ids, :2] * 4.0 + 40 - 0.5
    assert np.abs(px - expected).max() < 0.3
    other = Board("charuco", (8, 6), 20.0, 15.0, "DICT_4X4_50", not legacy)  # even rows: the layouts differ
    assert len(other.detect(img)[0]) < board.corner_count


def test_checkerboard_corners_are_numbered_from_the_image_top_left():
    board = Board("checkerboard", (9, 6), 20.0)
    img = cv2.copyMakeBorder(board.image(4.0), 40, 40, 40, 40, cv2.BORDER_CONSTANT, value=255)
    for turned in (img, cv2.rotate(img, cv2.ROTATE_180)):
        ids, px = board.detect(cv2.GaussianBlur(turned, (0, 0), 1.0))
        assert len(ids) == board.corner_count
        assert px[0].sum() < px[-1].sum()


# ------------------------------------------------------------------------------ calibration files

def _rig_with_lenses() -> dict:
    """Three cameras with every term of the distortion model in use (and one with OpenCV's rational terms)."""
    cams = []
    for i, (dist, x) in enumerate([([-0.08, 0.03, 0.0012, -0.0008, 0.01], -150.0),
                                   ([0.05, -0.02, -0.0005, 0.0011, 0.0], 0.0),
                                   ([-0.1, 0.04, 0.001, 0.0005, 0.002, 0.01, -0.005, 0.001], 150.0)]):
        R, t = look_at(np.array([x, 20.0, 800.0]), np.array([0.0, 10.0, 60.0]))
        K = intrinsics(640, 480, 1600.0 + 10 * i)
        K[0, 2] += 3.3 * i
        cams.append(Camera(f"pod{i}.left", 640, 480, K, R, t, np.array(dist), i, "left"))
    return calibration_json(cams)


def _pixel_projection_error(a: dict, b: dict) -> float:
    """The most any pixel of any camera moves: each pixel's ray through camera a at 500 and 900 mm,
    projected by a and by b."""
    worst = 0.0
    for ca, cb in zip(cameras_of(a), cameras_of(b)):
        assert ca.name == cb.name
        px = ca.pixel_grid()[::7]
        pts = np.concatenate([ca.centre + d * ca.rays(px) for d in (500.0, 900.0)])
        worst = max(worst, float(np.abs(ca.project(pts) - cb.project(pts)).max()))
    return worst


@pytest.mark.parametrize("suffix", [".yaml", ".xml"])
def test_opencv_round_trip_projects_every_pixel_the_same(tmp_path, suffix):
    calib = _rig_with_lenses()
    back = calibfiles.read_calibration(calibfiles.write_opencv(calib, tmp_path / f"c{suffix}"))
    assert _pixel_projection_error(calib, back) < 1e-6


def test_colmap_round_trip_projects_every_pixel_the_same(tmp_path):
    calib = _rig_with_lenses()
    folder = calibfiles.write_colmap(calib, tmp_path / "sparse")
    assert "FULL_OPENCV" in (folder / "cameras.txt").read_text() and " OPENCV " in (folder / "cameras.txt").read_text()
    back = calibfiles.read_calibration(folder)
    assert _pixel_projection_error(calib, back) < 1e-6


def test_calibration_convert_and_show_commands(tmp_path, capsys):
    src = tmp_path / "c.json"
    src.write_text(json.dumps(_rig_with_lenses()))
    assert cli.main(["calibration", "convert", str(src), str(tmp_path / "c.yaml")]) == 0
    assert cli.main(["calibration", "convert", str(tmp_path / "c.yaml"), str(tmp_path / "colmap")]) == 0
    assert cli.main(["calibration", "show", str(tmp_path / "colmap")]) == 0
    out = capsys.readouterr().out
    assert "pod2.left" in out and "f 1620.00" in out
    assert _pixel_projection_error(_rig_with_lenses(), calibfiles.read_calibration(tmp_path / "colmap")) < 1e-6


COLMAP_CAMERAS = """\
# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
1 PINHOLE 640 480 1000.0 1010.0 320.5 240.5
2 SIMPLE_RADIAL 640 480 1200.0 300.0 200.0 -0.05
"""
COLMAP_IMAGES = """\
# IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME
#   POINTS2D[] as (X, Y, POINT3D_ID)
1 1.0 0.0 0.0 0.0 0.0 0.0 1000.0 1 pod0.left/000000.png

2 0.7071067811865476 0.0 0.7071067811865476 0.0 10.0 -20.0 900.0 2 pod0.right/000000.png
100.0 200.0 -1 110.0 210.0 7 120.0 220.0 8 130.0 230.0 -1
3 1.0 0.0 0.0 0.0 5.0 0.0 1000.0 1 pod0.left/000001.png
1.0 2.0 3 4.0 5.0 6 7.0 8.0 9 10.0 11.0 -1
"""


def test_a_colmap_model_written_by_hand_imports_to_its_cameras(tmp_path):
    (tmp_path / "cameras.txt").write_text(COLMAP_CAMERAS)
    (tmp_path / "images.txt").write_text(COLMAP_IMAGES)
    cams = {c.name: c for c in cameras_of(calibfiles.read_calibration(tmp_path))}
    left, right = cams["pod0.left"], cams["pod0.right"]
    assert (left.role, right.role, left.pod) == ("left", "right", 0)
    # COLMAP's (320.5, 240.5) is the centre of the image in its convention: OpenCV's (319.5, 239.5)
    assert np.allclose(left.K, [[1000, 0, 320.0], [0, 1010, 240.0], [0, 0, 1]])
    assert np.allclose(left.project(np.array([[0.0, 0.0, 0.0]])), [[320.0, 240.0]])
    # a quarter turn about y (w = cos 45, y = sin 45): the world's +x axis is the camera's -z
    assert np.allclose(right.R, [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)
    x = np.array([[0.0, 30.0, 0.0]])          # camera frame: (10, 10, 900)
    xn, yn = 10.0 / 900.0, 10.0 / 900.0
    radial = 1 - 0.05 * (xn * xn + yn * yn)
    assert np.allclose(right.project(x), [[1200 * xn * radial + 299.5, 1200 * yn * radial + 199.5]])


@pytest.mark.parametrize("cameras, said", [("1 PINHOLE 640 480 1000.0 1010.0 320.5\n", "line 1"),
                                           ("1 KANNALA 640 480 1 2 3 4\n", "MODEL one of"),
                                           ("1 PINHOLE 640 480 -5 1010 320.5 240.5\n", "focal lengths")])
def test_bad_colmap_files_are_named(tmp_path, cameras, said):
    (tmp_path / "cameras.txt").write_text(cameras)
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 1000 1 pod0.left.png\n\n")
    with pytest.raises(CalibrationError, match=said):
        calibfiles.read_calibration(tmp_path)


METASHAPE = """<?xml version="1.0" encoding="UTF-8"?>
<document version="1.5.0">
  <chunk label="Chunk 1" enabled="true">
    <sensors next_id="1">
      <sensor id="0" label="XC55" type="frame">
        <resolution width="640" height="480"/>
        <calibration type="frame" class="adjusted">
          <resolution width="640" height="480"/>
          <f>1600</f><cx>4.5</cx><cy>-2.5</cy><b1>3</b1><b2>0.5</b2>
          <k1>-0.07</k1><k2>0.02</k2><k3>0.005</k3><p1>0.001</p1><p2>-0.0007</p2>
        </calibration>
      </sensor>
    </sensors>
    <cameras next_id="2">
      <camera id="0" sensor_id="0" label="pod0.left.png">
        <transform>1 0 0 -0.06 0 1 0 0 0 0 1 -0.8 0 0 0 1</transform>
      </camera>
      <camera id="1" sensor_id="0" label="pod0.right"/>
    </cameras>
  </chunk>
</document>
"""


def _metashape_pixel(xyz_mm, centre_mm):
    """Agisoft's frame-camera projection (Metashape manual, appendix on camera models) of a point
    seen by a camera at centre_mm with the chunk's axes: the image's top-left corner is (0, 0)."""
    x, y, z = (np.asarray(xyz_mm, float) - centre_mm)
    x, y = x / z, y / z
    r2 = x * x + y * y
    k1, k2, k3, p1, p2 = -0.07, 0.02, 0.005, 0.001, -0.0007
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = x * radial + p1 * (r2 + 2 * x * x) + 2 * p2 * x * y
    yd = y * radial + p2 * (r2 + 2 * y * y) + 2 * p1 * x * y
    u = 640 * 0.5 + 4.5 + xd * 1600 + xd * 3 + yd * 0.5
    v = 480 * 0.5 - 2.5 + yd * 1600
    return np.array([u, v]) - 0.5     # to OpenCV's pixel centres


def test_a_metashape_file_written_by_hand_imports_to_its_cameras(tmp_path):
    path = tmp_path / "cameras.xml"
    root = ET.fromstring(METASHAPE)
    root.find("chunk/cameras").remove(root.find("chunk/cameras/camera[@id='1']"))
    path.write_bytes(ET.tostring(root))
    cam = cameras_of(calibfiles.read_calibration(path))[0]
    assert cam.name == "pod0.left" and np.allclose(cam.centre, [-60.0, 0.0, -800.0])
    for xyz in ([0.0, 0.0, 0.0], [90.0, -70.0, 50.0], [-120.0, 80.0, -30.0]):
        assert np.allclose(cam.project(np.array([xyz])), _metashape_pixel(xyz, cam.centre), atol=1e-9)


def test_a_metashape_camera_without_a_transform_is_named(tmp_path):
    (tmp_path / "cameras.xml").write_text(METASHAPE)
    with pytest.raises(CalibrationError, match="'pod0.right' has no transform"):
        calibfiles.read_calibration(tmp_path / "cameras.xml")


FACE_TAKE = """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 2}}
  - {id: rig, type: synthetic.rig, params: {pods: 2},
     inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - {id: face, type: export.take, inputs: {mono: rig.mono, colour: rig.colour}}
"""


@pytest.mark.slow
def test_a_face_take_runs_through_capture_yaml_with_the_calibration_found(board_take, calibrated, tmp_path):
    from conftest import ROOT
    g = write_graph(tmp_path, FACE_TAKE, "face.yaml")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "f.dcs"), "--out", str(tmp_path / "out")]) == 0
    take = tmp_path / "out" / "face"
    shutil.copy(calibrated[0], take / "calibration.json")
    overlay = write_graph(tmp_path, f"""\
dcsflow: 1
extends: {ROOT / 'graphs' / 'capture.yaml'}
override:
  rig: {{params: {{folder: {take}}}}}
""", "take.yaml")
    assert cli.main(["run", str(overlay), "--store", str(tmp_path / "t.dcs"), "--out", str(tmp_path / "t"),
                     "--until", "scan"]) == 0
    # the scans, in the calibration's rig frame, laid on the true face by the cameras' alignment
    found = cameras_of(calibfiles.read_calibration(take / "calibration.json"))
    truth = _truth(board_take)
    u, _, vt = np.linalg.svd(sum(truth[c.name].R.T @ c.R for c in found))
    A = u @ vt
    b = np.mean([truth[c.name].centre - A @ c.centre for c in found], axis=0)
    from dcsflow.face.porttypes import named
    from dcsflow.face.surface import Surface
    face = Store.open(str(tmp_path / "f.dcs"), "r")
    faces = face.read_static("performance", "topology")["faces"]
    scans = Store.open(str(tmp_path / "t.dcs"), "r").read_ragged("scan", "overlap", range(0, 2), named("scan").fields)
    for f, scan in enumerate(scans):
        true = Surface(face.read_frames("performance", "mesh", range(f, f + 1))[0], faces)
        moved = scan["vertices"].astype(np.float64) @ A.T + b
        d = np.linalg.norm(true.closest(moved)[0] - moved, axis=1)
        assert len(d) > 5_000 and np.median(d) < 0.6, (f, len(d), np.median(d))


def test_the_board_prints_at_its_size_and_reads_back(tmp_path, capsys):
    (tmp_path / "b.json").write_text(json.dumps({"kind": "charuco", "squares": [8, 6], "square_mm": 25.0,
                                                "marker_mm": 18.0, "dictionary": "DICT_5X5_100"}))
    assert cli.main(["calibration", "board", str(tmp_path / "b.json"), str(tmp_path / "b.png"),
                     "--px-per-mm", "8"]) == 0
    img = cv2.imread(str(tmp_path / "b.png"), 0)
    assert img.shape == (8 * (150 + 25), 8 * (200 + 25))
    ids, _ = Board.read(tmp_path / "b.json").detect(cv2.resize(img, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))
    assert len(ids) == 35


@pytest.mark.slow
def test_a_checkerboard_take_calibrates_too(tmp_path):
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - {id: board, type: synthetic.board, params: {frames: 12, kind: checkerboard, columns: 9, rows: 6, square_mm: 20, travel_mm: 80}}
  - {id: rig, type: synthetic.rig, params: {pods: 2}, inputs: {board: board.board, board_pose: board.pose}}
  - {id: calibrate, type: calibrate.board, inputs: {mono: rig.mono, board: board.board}}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "c.dcs"), "--out", str(tmp_path / "out")]) == 0
    store = Store.open(str(tmp_path / "c.dcs"), "r")
    truth = {c.name: c for c in cameras_of(store.read_static("rig", "calibration")) if c.role != "colour"}
    found = cameras_of(store.read_static("calibrate", "calibration"))
    assert sorted(c.name for c in found) == sorted(truth)
    for name, (focal, pp, pos, rot) in _aligned_errors(found, truth).items():
        assert focal < 0.003 and pp < 3.0 and pos < 1.5 and rot < 0.15, (name, focal, pp, pos, rot)


@pytest.mark.slow
def test_a_take_of_videos_calibrates_as_its_images_do(board_take, calibrated, tmp_path):
    take = tmp_path / "videos"
    take.mkdir()
    shutil.copy(board_take["folder"] / "board.json", take)
    for folder in sorted(p for p in board_take["folder"].iterdir() if p.is_dir()):
        frames = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in sorted(folder.iterdir())]
        video = cv2.VideoWriter(str(take / f"{folder.name}.avi"), cv2.VideoWriter_fourcc(*"FFV1"), 25,
                                (frames[0].shape[1], frames[0].shape[0]))
        for frame in frames:
            video.write(frame)
        video.release()
    assert cli.main(["calibrate", str(take), "-o", str(tmp_path / "v.json")]) == 0
    assert _pixel_projection_error(calibfiles.read_calibration(calibrated[0]),
                                   calibfiles.read_calibration(tmp_path / "v.json")) < 1e-6


def test_a_take_folder_with_a_bad_image_names_it(tmp_path, capsys):
    take = tmp_path / "take"
    for name in ("pod0.left", "pod0.right"):
        (take / name).mkdir(parents=True)
        cv2.imwrite(str(take / name / "000000.png"), np.zeros((48, 64), np.uint8))
    (take / "board.json").write_text(json.dumps({"squares": [8, 6]}))
    cv2.imwrite(str(take / "pod0.right" / "000001.png"), np.zeros((40, 64), np.uint8))
    assert cli.main(["calibrate", str(take), "-o", str(tmp_path / "c.json")]) == 2
    assert "pod0.right/000001.png" in capsys.readouterr().err
    (take / "pod0.right" / "000001.png").write_bytes(b"not a png")
    assert cli.main(["calibrate", str(take), "-o", str(tmp_path / "c.json")]) == 2
    assert "000001.png: cannot read this image" in capsys.readouterr().err


def test_a_camera_sharing_no_frame_with_the_others_is_named():
    from dcs_calibrate.inputs import CameraInfo, Views
    from dcs_calibrate.solve import CalibrationFailed, place_cameras
    views = Views([CameraInfo(n, 640, 480, 0, r) for n, r in (("pod0.left", "left"), ("pod0.right", "right"),
                                                               ("pod1.left", "left"))])
    seen = [{f: np.eye(4) for f in range(0, 6)}, {f: np.eye(4) for f in range(3, 9)},
            {f: np.eye(4) for f in range(20, 26)}]
    with pytest.raises(CalibrationFailed, match=r"\['pod1.left'\] never saw the board in a frame"):
        place_cameras(views, seen)
