"""Landmarks: the set, placing it, tracking it against the synthetic truth, and manual corrections."""

import csv
import json

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face import landmarks
from dcs_landmarks import accuracy
from conftest import REPO_DATA, TAKE_FRAMES as FRAMES, run, store_arrays, without_nicp, write_graph


def _root(tracked_take):
    return zarr.open_group(str(tracked_take[0] / "t.dcs"), mode="r")


def test_the_default_set_is_on_the_ict_head():
    lmset = landmarks.load_set()
    placement = landmarks.load_placement(n_vertices=11248)
    assert landmarks.check_placement(lmset, placement) == []
    assert len(lmset.ids) == 60 and len(lmset.region("ears")) == 10 and len(lmset.region("static")) == 6
    # MPEG-4 numbers from the compiled table wherever the point has one
    table = {row.split(",")[0] for row in (REPO_DATA / "mpeg4" / "fdp_points.csv").read_text().splitlines()[1:]}
    assert {i for i in lmset.ids if i[0].isdigit()} <= table


def test_placed_landmarks_are_close_to_the_truth(tracked_take):
    root = _root(tracked_take)
    placed = np.array(root["nodes/place/keyframe"].attrs["value"]["xyz"])
    truth = root["nodes/performance/landmarks"][0]
    err = np.linalg.norm(placed - truth, axis=1)
    # the subject is outside the fitters' basis: docs/performance.md, "Placing the landmarks on faces
    # outside the basis", gives place's RMSE on such identities as 1.50 mm median and 1.96 mm worst
    # (its targets, 1.0 and 1.5, missed: the basis's own best fit is 1.18 / 1.60 mm)
    assert np.sqrt((err ** 2).mean()) <= 2.0, err


def _tracked(tracked_take):
    root = _root(tracked_take)
    lmset = landmarks.load_set()
    truth = root["nodes/performance/landmarks"][...]
    got = {node: accuracy.measure(truth, root[f"nodes/{node}/landmarks"][...], root[f"nodes/{node}/confidence"][...],
                                  lmset) for node in ("track", "project")}
    return truth, got["track"], got["project"]


def test_tracked_landmarks_meet_the_truth_and_beat_projection(tracked_take):
    """The tracker on a subject outside its basis, held to what the conformers' benchmark publishes
    for such a subject (docs/performance.md, "Conformers and filter", the out-of-basis rows: tracked
    landmarks RMSE 2.05 mm, 95th percentile 3.42 mm, 33.5 % of landmark-frames off by more than
    2 mm, drift 1.10), which miss the tracker's targets (1.0 mm, 2.0 mm, 2 %): the basis holds the
    face only to about 1.2 mm at the landmarks (the table's floor row)."""
    truth, track, project = _tracked(tracked_take)
    assert track.rmse <= 2.1 and track.p95 <= 3.5, track
    assert track.off <= 0.34, track
    # drift on the rigid set: on a take this short the last half holds the expression's peak, where
    # every tracker errs more (the bench's takes gate the whole set's drift, 1.3)
    assert track.rigid_drift <= 1.3, track
    # of the good landmark-frames at most 10 % flagged (thousands of them: no allowance)
    assert track.false_flags <= accuracy.FALSE_FLAG_RATE, track
    assert track.rmse < project.rmse, (track, project)


@pytest.mark.xfail(strict=True, reason="out of the basis the rigid set is off by 2.3 mm on this take (the tracker's "
                   "target 0.8, no figure published for such a subject) and the confidence flags a fifth of the "
                   "landmark-frames off by 2 mm (the out-of-basis table: 71 %, target 80 %)")
def test_tracked_rigid_set_and_flags_meet_their_targets_out_of_the_basis(tracked_take):
    """The tracker's targets that no published figure for a subject outside its basis meets or
    bounds: the rigid set (eye corners, ear top joins) within 0.9 mm (0.8 on the 250-frame bench,
    docs/performance.md, "Landmarks"), and at least 80 % of the landmark-frames off by 2 mm flagged
    (allowed to miss by one landmark-frame beyond that)."""
    truth, track, _ = _tracked(tracked_take)
    n_off = round(track.off * truth.shape[0] * truth.shape[1])
    missed = 0 if track.flagged is None else (1 - track.flagged) * n_off
    assert track.rigid_rmse <= 0.9, track
    assert missed <= max(1.0, (1 - accuracy.FLAG_RECALL) * n_off) + 1 + 1e-9, (track, n_off)


def test_landmarks_move_with_the_face(tracked_take):
    """The truth moves by millimetres over the take: an estimate that stood still would fail above."""
    root = _root(tracked_take)
    truth = root["nodes/performance/landmarks"][...]
    assert np.linalg.norm(truth[-1] - truth[0], axis=1).mean() > 3.0


def test_export_landmarks_csv_and_json(tracked_take):
    tmp, _ = tracked_take
    root = _root(tracked_take)
    lm = root["nodes/edited/landmarks"][...]
    rows = list(csv.DictReader(open(tmp / "out" / "table.csv")))
    assert len(rows) == FRAMES * lm.shape[1]
    r = next(r for r in rows if r["frame"] == "7" and r["landmark"] == "8.3")
    i = list(root["nodes/edited/landmarks"].attrs["labels"]).index("8.3")
    assert np.allclose([float(r["x_mm"]), float(r["y_mm"]), float(r["z_mm"])], lm[7, i], atol=1e-3)
    doc = json.load(open(tmp / "out" / "table.json"))
    assert doc["labels"][i] == "8.3" and np.allclose(doc["frames"][7][i], lm[7, i], atol=1e-3)


def _edit_and_run(tracked_take, capsys, frame: int, move) -> tuple[dict, list, list, dict]:
    """Edit landmark 2.1 at ``frame`` by ``move`` (mm) and rerun the take without the slow
    conformer: (store arrays before, the edit, the run's summary, the arrays after)."""
    tmp, full = tracked_take
    store = tmp / "t.dcs"
    before = store_arrays(store)
    capsys.readouterr()
    assert cli.main(["landmarks", "show", str(store), "--frame", str(frame), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["node"] == "edited"
    old = next(r["xyz"] for r in shown["landmarks"] if r["id"] == "2.1")
    new = [a + b for a, b in zip(old, move)]
    assert cli.main(["landmarks", "edit", str(store), "--frame", str(frame), "--landmark", "2.1",
                     "--xyz", *map(str, new)]) == 0
    capsys.readouterr()
    assert run(without_nicp(full), store, tmp / "out", "--json") == 0
    return before, new, json.loads(capsys.readouterr().out)["nodes"], store_arrays(store)


def _undo_restores(tracked_take, capsys, before: dict) -> None:
    tmp, full = tracked_take
    assert cli.main(["landmarks", "undo", str(tmp / "t.dcs")]) == 0
    capsys.readouterr()
    assert run(without_nicp(full), tmp / "t.dcs", tmp / "out", "--json") == 0
    restored = store_arrays(tmp / "t.dcs")
    for key, value in before.items():
        assert np.array_equal(restored[key], value, equal_nan=True), key


def _label(store, name: str) -> int:
    return list(zarr.open_group(str(store), mode="r")["nodes/edited/landmarks"].attrs["labels"]).index(name)


#: the tracked take's chunks of 10 frames, and the frames the correction and the touch-up land on:
#: in the last chunk, with frames after them to follow the edit
CHUNKS = -(-FRAMES // 10)
CORRECTED, TOUCHED = FRAMES - 7, FRAMES - 8


def test_a_correction_is_tracked_anew_from_the_edit_and_undo_restores(tracked_take, capsys):
    before, new, nodes, after = _edit_and_run(tracked_take, capsys, CORRECTED, [1.5, -1.0, 0.0])
    i = _label(tracked_take[0] / "t.dcs", "2.1")
    assert nodes["track"]["ran"] == 0  # the automatic track reads no edit
    assert nodes["edited"] == nodes["edited"] | {"ran": 1, "cached": CHUNKS - 1}  # the last chunk only
    assert nodes["project"]["ran"] == 1  # the baseline restarts at the edit, to the end of the take
    for upstream in ("performance", "rig", "stereo", "scan", "place", "track"):
        assert nodes[upstream]["ran"] == 0, upstream
    assert np.allclose(after["nodes/edited/landmarks"][CORRECTED, i], new, atol=1e-4)
    assert np.array_equal(after["nodes/edited/landmarks"][:CORRECTED], before["nodes/edited/landmarks"][:CORRECTED])
    status = after["nodes/edited/status"]
    assert status[CORRECTED, 0] == 2 and (status[:CORRECTED, 0] == 0).all()  # 1.8 mm off the track: a correction
    moved = np.linalg.norm(after["nodes/edited/landmarks"][CORRECTED + 1] - before["nodes/edited/landmarks"][CORRECTED + 1],
                           axis=1)
    assert moved[i] > 0.1  # the frame after the edit follows it, not the old track
    # the conformer computes again only the frames of the last chunk whose landmarks changed: from the edit on
    assert nodes["conform"] == nodes["conform"] | {"ran": 1, "partial": 1}
    _undo_restores(tracked_take, capsys, before)


def test_a_touch_up_rejoins_the_track_within_a_few_frames(tracked_take, capsys):
    before, new, nodes, after = _edit_and_run(tracked_take, capsys, TOUCHED, [0.3, 0.0, 0.0])
    i = _label(tracked_take[0] / "t.dcs", "2.1")
    lm, track = after["nodes/edited/landmarks"], after["nodes/track/landmarks"]
    assert np.allclose(lm[TOUCHED, i], new, atol=1e-4)
    status = after["nodes/edited/status"]
    assert status[TOUCHED, 0] == 1  # within 1 mm: a touch-up
    retracked = np.flatnonzero(status[:, 0] != 0)
    # it rejoins the track: 7 frames re-tracked on this take of a subject outside the tracker's basis
    assert retracked[0] == TOUCHED and retracked[-1] <= TOUCHED + 8, retracked
    assert (status[retracked[-1] - 2:retracked[-1] + 1, 1] <= 0.05).all()  # 3 within 0.05 mm before handing back
    # what reads the landmarks sees a change only at the frames off the track by more than 0.05 mm
    differs = np.flatnonzero((lm != track).any(axis=(1, 2)))
    assert differs[0] == TOUCHED and (status[differs[1:], 1] > 0.05).all(), (differs, status[retracked])
    assert np.array_equal(np.delete(lm, differs, 0), np.delete(track, differs, 0))
    assert nodes["edited"] == nodes["edited"] | {"ran": 1, "cached": CHUNKS - 1}
    assert nodes["faps"]["ran"] == nodes["faps"]["partial"] == 1
    _undo_restores(tracked_take, capsys, before)


def test_cli_errors_name_what_is_wrong(tracked_take, capsys):
    tmp, _ = tracked_take
    store = str(tmp / "t.dcs")
    assert cli.main(["landmarks", "edit", store, "--frame", "3", "--landmark", "99.9", "--xyz", "0", "0", "0"]) == 2
    assert "99.9" in capsys.readouterr().err
    assert cli.main(["landmarks", "show", store, "--frame", str(FRAMES)]) == 2
    assert f"0 to {FRAMES - 1}" in capsys.readouterr().err
    assert cli.main(["landmarks", "show", store]) == 2
    assert "--frame" in capsys.readouterr().err
    assert cli.main(["landmarks", "show", str(tmp / "nowhere.dcs"), "--frame", "0"]) == 2


# ------------------------------------------------------------------------------ bad input

def test_a_landmark_file_naming_unknown_points_is_refused(tmp_path, capsys):
    (tmp_path / "ict.yaml").write_text(json.dumps({"vertices": {"2.1": 966, "77.7": 12}}))
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {frames: 2, landmark_placement: ict.yaml}
""")
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert "77.7" in err and "ict.yaml" in err


def test_a_base_model_without_some_landmarks_is_refused(tmp_path, capsys):
    from dcsflow.face import ict
    from dcsflow.face.meshio import write_vrml
    model = ict.load()
    write_vrml(tmp_path / "base.wrl", model.neutral, model.faces)
    placement = landmarks.load_placement()
    some = {k: v for k, v in list(placement.points.items())[:20]}
    (tmp_path / "base.yaml").write_text(json.dumps({"vertices": some}))
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - id: source
    type: capture.models
    params: {folder: models}
  - id: place
    type: landmarks.place
    params: {base_model: base.wrl, base_landmarks: base.yaml}
    inputs: {scan: source.scan}
""")
    (tmp_path / "models").mkdir()
    write_vrml(tmp_path / "models" / "000000.wrl", model.neutral, model.faces)
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert "base.yaml" in err and "lacks" in err and "4.1" in err


def test_a_frame_without_a_scan_gets_confidence_0_and_a_warning(tmp_path, capsys):
    from conftest import DATA
    g = write_graph(tmp_path, f"""\
dcsflow: 1
plugins: [{DATA / 'plugins' / 'gappy_scans.py'}]
nodes:
  - id: scans
    type: test.gappy_scans
  - id: place
    type: landmarks.place
    inputs: {{scan: scans.scan}}
  - id: project
    type: landmarks.project
    inputs: {{scan: scans.scan, start: place.keyframe}}
""")
    assert run(g, tmp_path / "g.dcs", tmp_path / "out") == 0
    assert "frame 2: the scan is empty" in capsys.readouterr().err
    root = zarr.open_group(str(tmp_path / "g.dcs"), mode="r")
    lm, conf = root["nodes/project/landmarks"][...], root["nodes/project/confidence"][...]
    assert np.all(conf[2] == 0) and np.array_equal(lm[2], lm[1])  # held, and flagged
    assert conf[3].mean() > 0.5 and not np.array_equal(lm[3], lm[2])  # and on again after the gap


def test_faps_of_tracked_landmarks_meet_the_reference(tracked_take):
    root = _root(tracked_take)
    got, ref = root["nodes/faps/faps"][...], root["nodes/performance/faps"][...]
    mask = np.array(root["nodes/faps/fapu"].attrs["value"]["mask"], bool)
    assert np.abs(ref[:, accuracy.lip_jaw_columns(mask)]).max() > 100  # the lips and jaw move in this take
    lip_jaw, rotation = accuracy.fap_errors(got, ref, mask)
    assert lip_jaw <= 20
    assert rotation <= 0.5
