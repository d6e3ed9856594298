"""landmarks.read: landmarks given in other tools' files, into a take."""

import json

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import landmarks, ljson, meshio
from conftest import REPO_DATA, run, write_graph

IBUG_SET = landmarks.DATA / "ibug68_landmarks.yaml"


def _root(store):
    return zarr.open_group(str(store), mode="r")


def test_what_export_landmarks_writes_reads_back(tmp_path):
    """The CSV and the JSON of export.landmarks, read by landmarks.read: the same landmarks."""
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 4}
  - id: table
    type: export.landmarks
    inputs: {landmarks: performance.landmarks}
    truth: [landmarks]
""")
    assert run(g, tmp_path / "a.dcs", tmp_path / "out") == 0
    truth = _root(tmp_path / "a.dcs")["nodes/performance/landmarks"][...]
    g2 = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: from_csv
    type: landmarks.read
    params: {{path: {tmp_path / 'out' / 'table.csv'}}}
  - id: from_json
    type: landmarks.read
    params: {{path: {tmp_path / 'out' / 'table.json'}, frame: 2, frames: 8}}
""", "read.yaml")
    assert run(g2, tmp_path / "b.dcs", tmp_path / "out2") == 0
    root = _root(tmp_path / "b.dcs")
    assert np.abs(root["nodes/from_csv/landmarks"][...] - truth).max() <= 1e-4
    assert tuple(root["nodes/from_csv/landmarks"].attrs["labels"]) == tuple(landmarks.load_set().ids)
    shifted = root["nodes/from_json/landmarks"][...]
    assert np.isnan(shifted[:2]).all() and np.isnan(shifted[6:]).all()
    assert np.abs(shifted[2:6] - truth).max() <= 1e-4
    conf = root["nodes/from_json/confidence"][...]
    assert (conf[2:6] == 1).all() and (conf[:2] == 0).all()
    assert root["nodes/from_json/keyframe"].attrs["value"]["frame"] == 2


@pytest.fixture
def james_take(tmp_path):
    """james.obj as a one-frame take (capture.models)."""
    folder = REPO_DATA / "menpo3d-james"
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "000000.obj").write_bytes((folder / "james.obj").read_bytes())
    return tmp_path, ljson.read_ibug68(folder / "james.ljson")


def _james_graph(tmp, read_params: str, conform: bool = False) -> str:
    text = f"""\
dcsflow: 1
nodes:
  - id: source
    type: capture.models
    params: {{folder: {tmp / 'models'}}}
  - id: given
    type: landmarks.read
    params: {read_params}
    inputs: {{scan: source.scan}}
"""
    if conform:
        text += f"""\
  - id: conform
    type: conform.nicp
    params: {{generic_landmarks: {landmarks.DATA / 'ict_ibug68.yaml'}}}
    inputs: {{scan: source.scan, landmarks: given.landmarks}}
"""
    return text


def test_an_ibug_array_of_points_17_to_67_conforms_the_head_to_james(james_take):
    tmp, points = james_take
    np.save(tmp / "inner.npy", points[17:] / 10.0)  # in cm
    g = write_graph(tmp, _james_graph(tmp, f"{{path: {tmp / 'inner.npy'}, landmark_set: {IBUG_SET}, first_point: 17, "
                                           "units: cm}", conform=True))
    assert run(g, tmp / "j.dcs", tmp / "out") == 0
    root = _root(tmp / "j.dcs")
    got = root["nodes/given/landmarks"][0]
    assert np.isnan(got[:17]).all() and np.allclose(got[17:], points[17:], atol=1e-3)
    assert root["nodes/conform/mesh"].shape == (1, 11248, 3)


@pytest.mark.parametrize("kind", ["ljson", "pp"])
def test_menpo_ljson_and_meshlab_picked_points(james_take, kind):
    tmp, points = james_take
    if kind == "ljson":
        path = REPO_DATA / "menpo3d-james" / "james.ljson"
        params = f"{{path: {path}}}"
    else:
        path = tmp / "picked.pp"
        rows = [f'<point x="{x / 1000}" y="{y / 1000}" z="{z / 1000}" active="1" name="ibug_{i:02d}"/>'
                for i, (x, y, z) in enumerate(points) if i >= 17]
        rows.append('<point x="0" y="0" z="0" active="0" name="ibug_00"/>')  # unticked in MeshLab: skipped
        path.write_text("<!DOCTYPE PickedPoints>\n<PickedPoints>\n <DocumentData/>\n " + "\n ".join(rows) +
                        "\n</PickedPoints>\n")
        params = f"{{path: {path}, landmark_set: {IBUG_SET}, units: m}}"
    g = write_graph(tmp, _james_graph(tmp, params))
    assert run(g, tmp / "j.dcs", tmp / "out") == 0
    got = _root(tmp / "j.dcs")["nodes/given/landmarks"][0]
    first = 0 if kind == "ljson" else 17
    assert np.allclose(got[first:], points[first:], atol=1e-3) and np.isnan(got[:first]).all()


def test_given_points_off_the_scan_are_warned_about_by_frame_and_point(james_take, capsys):
    tmp, points = james_take
    moved = points.copy()
    moved[30] += [0.0, 0.0, 60.0]  # the nose tip, 6 cm in front of the face
    np.save(tmp / "all.npy", moved)
    g = write_graph(tmp, _james_graph(tmp, f"{{path: {tmp / 'all.npy'}, landmark_set: {IBUG_SET}}}"))
    assert run(g, tmp / "j.dcs", tmp / "out") == 0
    err = capsys.readouterr().err
    assert "frame 0" in err and "'ibug_30'" in err, err
    conf = _root(tmp / "j.dcs")["nodes/given/confidence"][0]
    assert conf[30] == 0 and conf.sum() == 67


BAD = [
    ("bad.csv", "frame,landmark,x_mm,y_mm,z_mm\n0,2.1,1,2,3\n0,2.2,1,two,3\n", ["line 3", "'2.2'", "two"]),
    ("bad.csv", "f,id,x,y,z\n0,2.1,1,2,3\n", ["line 1", "header"]),
    ("twice.csv", "frame,landmark,x_mm,y_mm,z_mm\n0,2.1,1,2,3\n0,2.1,1,2,3\n", ["line 3", "twice"]),
    ("bad.json", '{"labels": ["2.1"], "frames": [[[1, 2]]]}', ["frame 0", "'2.1'"]),
    ("broken.json", '{"labels": ["2.1"],\n "frames": [[[1, 2, 3]]', ["line 2"]),
    ("bad.pp", '<PickedPoints><point x="1" y="2" z="3" name="nose"/></PickedPoints>', ["point 1", "'nose'"]),
    ("far.npy", None, ["frame 0", "ibug_20", "units"]),
    ("shape.npy", None, ["shape (4, 2)"]),
    ("missing.csv", None, ["not found"]),
    ("points.txt", "1 2 3\n", ["unknown landmark file type"]),
]


@pytest.mark.parametrize("name, text, words", BAD)
def test_bad_landmark_files_exit_2_naming_file_line_and_point(tmp_path, capsys, name, text, words):
    path = tmp_path / name
    if name == "far.npy":
        a = np.zeros((68, 3))
        a[20] = [1e6, 0, 0]
        np.save(path, a)
    elif name == "shape.npy":
        np.save(path, np.zeros((4, 2)))
    elif text is not None:
        path.write_text(text)
    set_param = f", landmark_set: {IBUG_SET}" if name.endswith((".npy", ".pp")) else ""
    g = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: given
    type: landmarks.read
    params: {{path: {path}{set_param}, frames: 1}}
""")
    capsys.readouterr()
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert name in err and all(w in err for w in words), err
