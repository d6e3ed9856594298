"""A placement's confidence travels: landmarks placed with confidence 0 give the frames tracked from
them, and the exported landmarks, confidence 0 with a warning naming the frames, or a failed item
(param 'untrusted_keyframe')."""

import csv

import numpy as np
import zarr

from dcsflow.engine import cli
from conftest import DATA, run, write_graph

FRAMES = 4


def _graph(tmp_path, mode: str = "zero", start_confidence: float = 0.0):
    return write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 2
retries: 0
plugins: [{DATA / 'plugins' / 'gappy_scans.py'}, {DATA / 'plugins' / 'ict_start.py'}]
nodes:
  - id: scans
    type: test.gappy_scans
    params: {{frames: {FRAMES}, gap: 99}}
  - id: start
    type: test.ict_start
    params: {{confidence: {start_confidence}}}
    inputs: {{scan: scans.scan}}
  - id: project
    type: landmarks.project
    params: {{untrusted_keyframe: {mode}}}
    inputs: {{scan: scans.scan, start: start.keyframe}}
  - id: table
    type: export.landmarks
    inputs: {{landmarks: project.landmarks, confidence: project.confidence}}
""")


def test_an_untrusted_start_gives_its_frames_and_the_export_confidence_0_and_says_which(tmp_path, capsys):
    g = _graph(tmp_path)
    assert run(g, tmp_path / "g.dcs", tmp_path / "out") == 0
    err = capsys.readouterr().err
    assert "frames 0-1 tracked from them get confidence 0" in err and "frames 2-3" in err, err
    root = zarr.open_group(str(tmp_path / "g.dcs"), mode="r")
    assert root["nodes/project/confidence"].shape[0] == FRAMES
    assert np.all(root["nodes/project/confidence"][...] == 0)
    assert np.isfinite(root["nodes/project/landmarks"][...]).all()  # tracked all the same
    rows = list(csv.DictReader(open(tmp_path / "out" / "table.csv")))
    assert len(rows) == FRAMES * 60 and {r["confidence"] for r in rows} == {"0.0000"}
    assert cli.main(["warnings", str(tmp_path / "g.dcs"), "--node", "project"]) == 0
    listed = capsys.readouterr().out
    assert "confidence 0: frames 0-1" in listed and "frames 2-3" in listed, listed


def test_with_fail_the_item_fails_naming_the_node_and_the_frame(tmp_path, capsys):
    g = _graph(tmp_path, "fail")
    assert run(g, tmp_path / "g.dcs", tmp_path / "out") == 1
    err = capsys.readouterr().err
    assert "project" in err and "frame 0: the landmarks placed there (input 'start') have confidence 0" in err, err
    assert "Traceback" not in err


def test_a_trusted_start_keeps_its_confidence(tmp_path, capsys):
    g = _graph(tmp_path, start_confidence=0.9)
    assert run(g, tmp_path / "g.dcs", tmp_path / "out") == 0
    assert "confidence 0" not in capsys.readouterr().err
    conf = zarr.open_group(str(tmp_path / "g.dcs"), mode="r")["nodes/project/confidence"][...]
    assert conf.mean() > 0.5
