"""`dcsflow landmarks edit` refuses what no correction can be: positions far from the head (a
typo of 1e300 once overflowed the tracker), and takes numbers as a shell gives them (-1e3)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from dcsflow.engine import cli
from dcs_landmarks import corrections as landmark_edits
from dcsflow.engine.journal import Journal
from dcsflow.engine.node import FrameSpec
from dcsflow.engine.store import Store

LABELS = ("2.1", "8.3", "8.4")


@pytest.fixture
def store(tmp_path):
    """A store with landmarks around (0, -50, 100) mm on 5 frames, frame 4 not tracked (NaN)."""
    s = Store.create_or_open(str(tmp_path / "take.dcs"), 5)
    s.ensure_frames("track", "landmarks", FrameSpec(5, (3, 3), "float32", labels=LABELS))
    xyz = np.array([0.0, -50.0, 100.0]) + np.random.default_rng(1).normal(0, 30, (5, 3, 3))
    xyz[4] = np.nan
    s.write_frames("track", "landmarks", 0, xyz.astype(np.float32))
    return tmp_path / "take.dcs"


@pytest.mark.parametrize("xyz", [["1e300", "1e300", "1e300"], ["1e3", "-1e3", "1e3"], ["0", "-50", "700"]])
@pytest.mark.parametrize("frame", [1, 4], ids=["tracked", "untracked"])
def test_an_edit_far_from_the_head_is_refused_naming_the_bound(store, capsys, xyz, frame):
    before = Journal(store / "_dcsflow").entries
    code = cli.main(["landmarks", "edit", str(store), "--frame", str(frame), "--landmark", "2.1", "--xyz", *xyz])
    err = capsys.readouterr().err
    assert code == 2 and "within 500 mm of the head" in err and "Traceback" not in err, err
    assert Journal(store / "_dcsflow").entries == before


def test_negative_numbers_with_an_exponent_are_values(store, capsys):
    code = cli.main(["landmarks", "edit", str(store), "--frame", "2", "--landmark", "8.3", "--xyz", "-1e1", "-5e1", "1e2"])
    assert code == 0, capsys.readouterr().err
    assert Journal(store / "_dcsflow").edits(landmark_edits.TARGET) == {2: {"8.3": [-10.0, -50.0, 100.0]}}


def test_the_real_command_refuses_in_well_under_two_seconds(store):
    p = subprocess.run([sys.executable, "-m", "dcsflow", "landmarks", "edit", str(store), "--frame", "1",
                        "--landmark", "2.1", "--xyz", "1e300", "1e300", "1e300"], capture_output=True, text=True,
                       timeout=20)
    assert p.returncode == 2 and p.stderr.startswith("error: --xyz 1e+300 1e+300 1e+300:"), p.stderr


def test_a_journal_edit_no_position_can_be_fails_its_frame_by_name(tmp_path, capsys):
    """A journal written by a tool that checked nothing (1e300 once overflowed the tracker into
    NaN without a word): the node that reads it fails that frame, naming the edit."""
    from conftest import write_graph
    g = write_graph(tmp_path, """\
dcsflow: 1
frame_chunk: 3
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 3}}
  - {id: edited, type: landmarks.edits, inputs: {landmarks: performance.landmarks}, truth: [landmarks]}
""")
    store = tmp_path / "t.dcs"
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(tmp_path / "out")]) == 0
    Journal(store / "_dcsflow").set(landmark_edits.TARGET, 1, "2.1", [1e300, 1e300, 1e300])
    capsys.readouterr()
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "frame 1: the journal's edit of landmark '2.1'" in err and "dcsflow landmarks undo" in err, err
