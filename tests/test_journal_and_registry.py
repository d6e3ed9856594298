"""The edits journal (append-only, undo/redo, survives torn writes) and plugin loading failures."""

import json
import os
import subprocess
import sys

import pytest

from dcsflow.engine.journal import Journal, JournalError
from conftest import write_graph


def test_set_undo_redo(tmp_path):
    j = Journal(tmp_path)
    a = j.set("landmarks", 41, "2.1", [1.0, 2.0, 3.0], old=[1.0, 2.0, 2.5])
    j.set("landmarks", 41, "2.1", [1.0, 2.0, 4.0], old=[1.0, 2.0, 3.0])
    j.set("landmarks", 7, "8.4", [0.0, 0.0, 0.0])
    assert j.edits("landmarks") == {41: {"2.1": [1.0, 2.0, 4.0]}, 7: {"8.4": [0.0, 0.0, 0.0]}}
    j.undo()
    j.undo()
    assert j.edits("landmarks") == {41: {"2.1": [1.0, 2.0, 3.0]}}
    j.redo()
    assert j.edits("landmarks") == {41: {"2.1": [1.0, 2.0, 4.0]}}
    # a new edit ends the redo chain
    j.set("landmarks", 9, "3.5", [1.0, 1.0, 1.0])
    with pytest.raises(JournalError):
        j.redo()
    # every entry is still there, in order, with who and when
    again = Journal(tmp_path)
    assert [e.op for e in again.entries] == ["set", "set", "set", "undo", "undo", "redo", "set"]
    assert again.entry(a.seq).old == [1.0, 2.0, 2.5] and again.entries[0].user and again.entries[0].time
    assert again.edits("landmarks") == j.edits("landmarks")
    assert again.edits("other") == {}


def test_nothing_to_undo(tmp_path):
    with pytest.raises(JournalError, match="nothing to undo"):
        Journal(tmp_path).undo()


def test_torn_last_line_is_ignored_and_repaired(tmp_path):
    j = Journal(tmp_path)
    j.set("landmarks", 1, "2.1", [1.0, 1.0, 1.0])
    with open(j.path, "a") as f:
        f.write('{"seq": 2, "time": "2026-12-12T10:00:00", "us')  # a crash mid-write
    j2 = Journal(tmp_path)
    assert len(j2.entries) == 1
    j2.set("landmarks", 2, "2.1", [2.0, 2.0, 2.0])
    j3 = Journal(tmp_path)
    assert [e.frame for e in j3.active()] == [1, 2]


def test_damage_in_the_middle_is_an_error(tmp_path):
    j = Journal(tmp_path)
    j.set("landmarks", 1, "2.1", [1.0, 1.0, 1.0])
    j.set("landmarks", 2, "2.1", [1.0, 1.0, 1.0])
    lines = j.path.read_text().splitlines()
    j.path.write_text("garbage\n" + "\n".join(lines[1:]) + "\n")
    with pytest.raises(JournalError, match=r"journal.jsonl:1: damaged"):
        Journal(tmp_path)


def _broken_dist(tmp_path):
    """An installed package whose plugin module fails at import."""
    site = tmp_path / "site"
    dist = site / "broken_studio-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-studio\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[dcsflow]\nbroken = broken_studio\n")
    (site / "broken_studio.py").write_text("import libfx_that_is_not_installed\n")
    return dict(os.environ, PYTHONPATH=str(site))


def test_a_broken_entry_point_is_listed_with_its_reason(tmp_path):
    env = _broken_dist(tmp_path)
    p = subprocess.run([sys.executable, "-m", "dcsflow", "plugins", "--json"], env=env, capture_output=True,
                       text=True)
    assert p.returncode == 0
    failures = json.loads(p.stdout)["failures"]
    assert failures == [{"plugin": "broken = broken_studio", "reason": "cannot import broken_studio: "
                         "ModuleNotFoundError: No module named 'libfx_that_is_not_installed'"}]
    assert any(n["type"] == "debug.ramp" for n in json.loads(p.stdout)["nodes"])  # the others still load


def test_a_graph_using_a_type_from_a_broken_plugin_says_so(tmp_path):
    env = _broken_dist(tmp_path)
    g = write_graph(tmp_path, "dcsflow: 1\nnodes:\n  - {id: fx, type: broken.glow}\n")
    p = subprocess.run([sys.executable, "-m", "dcsflow", "validate", str(g)], env=env, capture_output=True,
                       text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "unknown node type 'broken.glow'" in p.stderr
    assert "plugin 'broken = broken_studio' failed to load: cannot import broken_studio" in p.stderr
