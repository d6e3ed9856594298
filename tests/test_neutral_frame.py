"""A neutral frame that is any frame: param 'neutral_frame' of the placement, the trackers (which run
outward from it, backwards to frame 0 and forwards to the end) and fap.encode (the FAP units), on a
synthetic take that starts mid-expression (synthetic.performance's 'neutral_frame': the frames
before it mirror those after it)."""

import numpy as np
import zarr

from dcsflow.engine import cli
from dcsflow.face import landmarks
from conftest import DATA, run, write_graph

FRAMES, NEUTRAL = 9, 4


def _take(tmp_path, tracker_neutral: int = NEUTRAL, frames: int = FRAMES):
    return write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 3
plugins: [{DATA / 'plugins' / 'ict_start.py'}]
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {frames}, fps: 2.0, neutral_frame: {NEUTRAL}, identity_sigma: 0.0, expression_seed: 2,
              max_rotation_deg: 8.0, max_translation_mm: 8.0}}
  - id: scan
    type: mesh.from_sequence
    inputs: {{mesh: performance.mesh, topology: performance.topology}}
    truth: [mesh]   # the true mesh as the scans: the tracker's order under test, not stereo
  - id: start
    type: test.ict_start
    params: {{frame: {NEUTRAL}, confidence: 1.0}}
    inputs: {{scan: scan.scan}}
  - id: project
    type: landmarks.project
    params: {{neutral_frame: {tracker_neutral}}}
    inputs: {{scan: scan.scan, start: start.keyframe}}
""")


def test_tracking_runs_backwards_from_the_neutral_frame_as_well_as_forwards(tmp_path, capsys):
    assert run(_take(tmp_path), tmp_path / "t.dcs", tmp_path / "out") == 0
    root = zarr.open_group(str(tmp_path / "t.dcs"), mode="r")
    truth, got = root["nodes/performance/landmarks"][...], root["nodes/project/landmarks"][...]
    weights = root["nodes/performance/weights"][...]
    assert weights[NEUTRAL].max() == 0 and weights[0].max() > 0.2  # the take starts mid-expression
    err = np.linalg.norm(got - truth, axis=2)
    assert err[NEUTRAL].max() < 1e-3  # the start itself
    before, after = np.sqrt((err[:NEUTRAL] ** 2).mean()), np.sqrt((err[NEUTRAL + 1:] ** 2).mean())
    # the frames before mirror those after: tracked backwards they come out as well
    assert before <= 1.25 * after + 0.1 and after <= 1.25 * before + 0.1, (before, after)
    # and it followed the head: the rigid landmarks (ears, forehead, nose bridge) off by under a fifth
    # of how far they moved from the neutral frame (this projection drifts with the expressions)
    rigid = landmarks.load_set().region("static")
    moved = np.linalg.norm(truth[:NEUTRAL] - truth[NEUTRAL], axis=2)[:, rigid].mean()
    assert err[:NEUTRAL, rigid].mean() < 0.2 * moved, (err[:NEUTRAL, rigid].mean(), moved)


def test_a_neutral_frame_outside_the_take_is_a_graph_error_naming_node_and_param(tmp_path, capsys):
    g = _take(tmp_path, tracker_neutral=FRAMES + 3)
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert "project" in err and "neutral_frame" in err and f"{FRAMES + 3}" in err and "Traceback" not in err, err


FAP_FRAMES, FAP_NEUTRAL, SMILE = 26, 2, 25


def _faps(tmp_path, encode_neutral: int):
    return write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: {FAP_FRAMES}, fps: 5.0, neutral_frame: {FAP_NEUTRAL}, expression_seed: 2}}
  - id: faps
    type: fap.encode
    params: {{neutral_frame: {encode_neutral}}}
    inputs: {{landmarks: performance.landmarks}}
    truth: [landmarks]
""")


def test_fap_units_are_measured_on_the_neutral_frame_and_a_smile_there_is_warned_about(tmp_path, capsys):
    assert run(_faps(tmp_path, FAP_NEUTRAL), tmp_path / "f.dcs", tmp_path / "out") == 0
    assert "not neutral" not in capsys.readouterr().err
    root = zarr.open_group(str(tmp_path / "f.dcs"), mode="r")
    got, truth = root["nodes/faps/fapu"].attrs["value"], root["nodes/performance/fapu"].attrs["value"]
    assert got["frame"] == FAP_NEUTRAL
    assert all(abs(got["fapu"][k] - v) <= 1e-4 * abs(v) for k, v in truth["fapu"].items()), (got["fapu"], truth["fapu"])
    weights = root["nodes/performance/weights"][...]
    smile = list(root["nodes/performance/weights"].attrs["labels"]).index("mouthSmile_L")
    assert weights[SMILE, smile] > 0.4
    assert run(_faps(tmp_path, SMILE), tmp_path / "f.dcs", tmp_path / "out") == 0
    err = capsys.readouterr().err
    assert f"frame {SMILE}" in err and "the neutral frame is not neutral: its inner lips are" in err, err
    assert cli.main(["warnings", str(tmp_path / "f.dcs"), "--node", "faps"]) == 0
    assert "not neutral" in capsys.readouterr().out
