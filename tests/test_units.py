"""A scan or a landmark file read in the wrong units is refused, naming the file and the param
(dcsflow.face.units): menpo3d's james (data/menpo3d-james) scaled into tmp_path and read by
capture.models, landmarks.read and conform.nicp."""

from __future__ import annotations

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.face import landmarks, ljson, meshio, units
from conftest import REPO_DATA, run, write_graph

JAMES = REPO_DATA / "menpo3d-james"
IBUG_SET = landmarks.DATA / "ibug68_landmarks.yaml"
ICT_IBUG = landmarks.DATA / "ict_ibug68.yaml"


@pytest.fixture(scope="module")
def james():
    return meshio.read(JAMES / "james.obj"), ljson.read_ibug68(JAMES / "james.ljson")


def _graph(tmp, scan, scale: float, model_params: str = "", marks: np.ndarray | None = None,
           mark_params: str = "", scan_to_landmarks: bool = True):
    """james's scan times ``scale`` as models/000000.wrl, his landmarks as james.ljson or the .npy
    of ``marks``, and capture.models, landmarks.read and conform.nicp over them."""
    (tmp / "models").mkdir(exist_ok=True)
    meshio.write_vrml(tmp / "models" / "000000.wrl", scan.vertices * scale, scan.faces)
    if marks is None:
        given = f"path: {JAMES / 'james.ljson'}"
    else:
        np.save(tmp / "marks.npy", marks)
        given = f"path: {tmp / 'marks.npy'}, landmark_set: {IBUG_SET}"
    scan_input = "inputs: {scan: scan.scan}" if scan_to_landmarks else ""
    mark_params += "" if scan_to_landmarks else ", frames: 1"
    return write_graph(tmp, f"""\
dcsflow: 1
nodes:
  - {{id: scan, type: capture.models, params: {{folder: models{model_params}}}}}
  - id: landmarks
    type: landmarks.read
    params: {{{given}{mark_params}}}
    {scan_input}
  - id: conform
    type: conform.nicp
    params: {{generic_landmarks: {ICT_IBUG}}}
    inputs: {{scan: scan.scan, landmarks: landmarks.landmarks}}
""")


def _refused(tmp, graph, capsys) -> str:
    code = run(graph, tmp / "t.dcs", tmp / "out")
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("scale, units_param, fits", [(0.1, "", "cm"), (0.001, "", "m"), (1.0, ", units: m", "mm"),
                                                      (0.1, ", units: m", "cm")])
def test_a_scan_in_other_units_is_refused_naming_the_file_param_and_fitting_unit(tmp_path, capsys, james, scale,
                                                                                 units_param, fits):
    err = _refused(tmp_path, _graph(tmp_path, james[0], scale, units_param), capsys)
    assert "000000.wrl" in err and "node 'scan'" in err and f"set param 'units' to '{fits}'" in err, err


def test_landmarks_in_metres_read_as_mm_are_refused_naming_the_file_and_param(tmp_path, capsys, james):
    scan, points = james
    err = _refused(tmp_path, _graph(tmp_path, scan, 1.0, marks=points / 1000.0), capsys)
    assert "marks.npy" in err and "node 'landmarks'" in err and "set param 'units' to 'm'" in err, err
    assert "eye separation is 0.066" in err, err


@pytest.mark.parametrize("what, marks", [
    ("two metres away", lambda p: p + [0.0, 0.0, 2000.0]),
    ("in metres, no eyes in them", lambda p: np.where(np.arange(68)[:, None] < 36, p / 1000.0, np.nan)),
])
def test_landmarks_not_on_their_scan_fail_the_frame_naming_the_file(tmp_path, capsys, james, what, marks):
    """Landmarks whose own units cannot be told wrong (the eyes at a human distance, or no eyes)
    but which do not fit their frame's scan: the item fails naming the file, frame and param (the
    scan is known only once its source ran: exit 1, not 2)."""
    scan, points = james
    code = run(_graph(tmp_path, scan, 1.0, marks=marks(points)), tmp_path / "t.dcs", tmp_path / "out")
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err, err
    assert "marks.npy" in err and "frame 0" in err and "not in one unit" in err and "param 'units'" in err, err


def test_the_conformer_refuses_landmarks_not_of_its_scan(tmp_path, capsys, james):
    """landmarks.read not told the scan: conform.nicp finds the frame's landmarks 2 m from it."""
    scan, points = james
    g = _graph(tmp_path, scan, 1.0, marks=points + [0.0, 0.0, 2000.0], scan_to_landmarks=False)
    code = run(g, tmp_path / "t.dcs", tmp_path / "out")
    err = capsys.readouterr().err
    assert code == 1 and "conform" in err and "frame 0: the landmarks and the scan are not in one unit" in err, err


def test_files_in_the_units_they_are_read_in_run(tmp_path, capsys, james):
    """james in cm read as cm, his landmarks in metres read as metres: no error, no warning of
    units, and the store holds him in mm."""
    scan, points = james
    g = _graph(tmp_path, scan, 0.1, ", units: cm", marks=points / 1000.0, mark_params=", units: m")
    assert cli.main(["validate", str(g)]) == 0
    assert run(g, tmp_path / "t.dcs", tmp_path / "out", "--until", "landmarks") == 0
    err = capsys.readouterr().err
    assert "a human face's" not in err and "not in one unit" not in err, err
    import zarr
    got = zarr.open_group(str(tmp_path / "t.dcs"), mode="r")["nodes/landmarks/landmarks"][0]
    assert np.allclose(got, points, atol=1e-3)


def test_a_scan_near_a_head_size_is_warned_about_and_one_of_anything_else_passes(tmp_path, capsys, james):
    """james at a quarter of his size (106 mm across) is not a power of ten off: a warning naming
    the file and frame; at a thousandth, with param 'head' false, nothing is checked."""
    scan = james[0]
    g = _graph(tmp_path, scan, 0.25)
    assert run(g, tmp_path / "t.dcs", tmp_path / "out", "--until", "scan") == 0
    err = capsys.readouterr().err
    assert "warning: scan" in err and "000000.wrl" in err and "check param 'units'" in err, err
    g = _graph(tmp_path, scan, 0.001, ", head: false")
    assert run(g, tmp_path / "t2.dcs", tmp_path / "out", "--until", "scan") == 0
    assert "a human face's" not in capsys.readouterr().err


@pytest.mark.parametrize("size, error, factor", [(400.0, None, None), (100.0, False, None), (1000.0, False, None),
                                                 (42.0, True, 10.0), (0.42, True, 1000.0), (4200.0, True, 0.1),
                                                 (0.0, None, None)])
def test_a_size_beyond_twice_the_norm_is_a_power_of_ten_off(size, error, factor):
    got = units.judged(size, units.SCAN, "mm")
    assert (got is None) == (error is None)
    if got is not None:
        assert got.error == error and got.values.get("factor") == factor, got
