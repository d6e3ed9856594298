"""Placing the landmark set on a head scan in any pose, position and unit, and saying when it cannot."""

import json

import numpy as np
import pytest
import zarr

from dcsflow.face import landmarks, ljson, meshio, placement
from dcsflow.face.surface import Surface
from dcs_landmarks.common import fitter, landmark_set
from conftest import REPO_DATA, run, write_graph

IBUG = {"landmark_set": str(landmarks.DATA / "ibug68_landmarks.yaml"),
        "ict_landmarks": str(landmarks.DATA / "ict_ibug68.yaml")}


def _turn(axis: int, degrees: float) -> np.ndarray:
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@pytest.fixture(scope="module")
def james():
    folder = REPO_DATA / "menpo3d-james"
    return meshio.read(folder / "james.obj"), ljson.read_ibug68(folder / "james.ljson")


@pytest.mark.parametrize("name, R, scale", [
    ("turned 90 degrees about the vertical", _turn(1, 90), 1.0),
    ("turned 180 degrees", _turn(1, 180), 1.0),
    ("upside down", _turn(2, 180), 1.0),
    ("lying on its side, in metres", _turn(0, 90), 0.001),
])
def test_placement_finds_the_face_in_any_pose_and_unit(james, name, R, scale):
    """james moved 300 mm off the origin and turned or scaled: the landmarks land where they land
    on james as given (turned and scaled with it), and every check passes."""
    scan, annotated = james
    _, vertex_ids = landmark_set(IBUG)
    here, _, checks = placement.place(Surface(scan.vertices, scan.faces), fitter(), vertex_ids, [])
    assert not checks.failed(), checks
    shift = np.array([300.0, -50.0, 20.0])
    moved = (scan.vertices @ R.T + shift) * scale
    mm_per_unit, unit = placement.units_of(moved)
    assert unit == ("m" if scale == 0.001 else "mm")
    got, _, checks = placement.place(Surface(moved * mm_per_unit, scan.faces), fitter(), vertex_ids, [])
    assert not checks.failed() and checks.confidence > 0.5, (name, checks)
    expected = (here @ R.T + shift) * scale * mm_per_unit
    assert np.sqrt(np.mean(np.sum((got - expected) ** 2, axis=1))) <= 0.5, name
    # and against the annotators' points (inner face: their jaw contour is traced elsewhere)
    err = np.linalg.norm(got - (annotated @ R.T + shift) * scale * mm_per_unit, axis=1)[17:]
    assert np.median(err) <= 4.0, (name, np.median(err))


def _scan_graph(tmp_path, vertices, faces, units="mm", head=True):
    (tmp_path / "models").mkdir()
    meshio.write_vrml(tmp_path / "models" / "000000.wrl", vertices, faces)
    return write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: source
    type: capture.models
    params: {{folder: models, head: {str(head).lower()}}}
  - id: place
    type: landmarks.place
    params: {{units: {units}}}
    inputs: {{scan: source.scan}}
""")


def _keyframe(tmp_path):
    return zarr.open_group(str(tmp_path / "p.dcs"), mode="r")["nodes/place/keyframe"].attrs["value"]


def _sphere(radius: float = 90.0):
    import open3d as o3d
    m = o3d.geometry.TriangleMesh.create_sphere(radius, 60)
    return np.asarray(m.vertices), np.asarray(m.triangles)


def _box():
    import open3d as o3d
    m = o3d.geometry.TriangleMesh.create_box(160.0, 220.0, 180.0).subdivide_midpoint(4)
    return np.asarray(m.vertices), np.asarray(m.triangles)


@pytest.mark.parametrize("shape", [_sphere, _box])
def test_a_scan_with_no_face_is_never_placed_silently(tmp_path, capsys, shape):
    vertices, faces = shape()
    g = _scan_graph(tmp_path, vertices, faces)
    assert run(g, tmp_path / "p.dcs", tmp_path / "out") == 0
    err = capsys.readouterr().err
    assert "frame 0" in err and "cannot be trusted" in err, err
    key = _keyframe(tmp_path)
    assert key["confidence"] == 0 and key["checks"]["failed"], key


def test_a_scan_in_metres_is_read_as_metres_and_its_landmarks_given_in_metres(tmp_path, capsys, james):
    scan, annotated = james
    g = _scan_graph(tmp_path, scan.vertices / 1000.0, scan.faces, units="auto", head=False)  # kept in metres
    assert run(g, tmp_path / "p.dcs", tmp_path / "out") == 0
    assert "read as m" in capsys.readouterr().err
    key = _keyframe(tmp_path)
    assert key["confidence"] > 0.5, key
    xyz = np.array(key["xyz"])
    assert np.abs(xyz).max() < 1.0  # metres, as the scan
    # the default set's nose tip (9.3) against the annotated nose tip (iBUG 30)
    nose = xyz[list(key["labels"]).index("9.3")]
    assert np.linalg.norm(nose * 1000.0 - annotated[30]) <= 4.0


def test_an_empty_scan_is_an_error_naming_the_frame(tmp_path, capsys):
    g = _scan_graph(tmp_path, np.zeros((0, 3)), np.zeros((0, 3), int))
    assert run(g, tmp_path / "p.dcs", tmp_path / "out") != 0
    assert "frame 0" in capsys.readouterr().err
