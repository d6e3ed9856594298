"""Several processes writing one store's edits journal at once (the CLI's edit and undo, the
mark-up page's append): every edit reported as saved is in force exactly once, sequence numbers
are unique, and a writer killed mid-append leaves a journal that reads."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from dcs_landmarks import corrections as landmark_edits
from dcsflow.engine.journal import Journal
from dcsflow.engine.node import FrameSpec
from dcsflow.engine.store import Store

EDITS_EACH = 250  # each append reads the journal back, so time grows with the square: 1,000 appends of four writers
LABELS = ("2.1", "8.3", "8.4")


def _make_store(path) -> str:
    store = Store.create_or_open(str(path), 10)
    spec = FrameSpec(20, (len(LABELS), 3), "float32", labels=LABELS)
    store.ensure_frames("track", "landmarks", spec)
    store.write_frames("track", "landmarks", 0, np.random.default_rng(0).normal(0, 50, (20, len(LABELS), 3)))
    return str(path)


def _writer(location: str, kind: str, worker: int, report: str) -> None:
    """Write EDITS_EACH entries the way one kind of client does; report each one saved."""
    store = Store.open(location)
    saved = []
    for i in range(EDITS_EACH):
        frame, label = (worker * 7 + i) % 20, LABELS[i % len(LABELS)]
        xyz = [float(worker), float(i % 100), 1.0]
        if kind == "cli":  # what `dcsflow landmarks edit` calls
            done = landmark_edits.edit(store, frame, label, xyz)
            saved.append({"op": "set", "seq": done["seq"]})
        elif kind == "page":  # what the mark-up page's POST /api/edit appends
            entry = Journal(store.engine_dir).set(landmark_edits.TARGET, frame, label, xyz, old=None)
            saved.append({"op": "set", "seq": entry.seq})
        elif i % 4 == 3:  # an undoer: mostly edits, every fourth an undo (`dcsflow landmarks undo`)
            done = landmark_edits.undo(store)
            saved.append({"op": "undo", "seq": done["seq"], "of": done["undid"]})
        else:
            done = landmark_edits.edit(store, frame, label, xyz)
            saved.append({"op": "set", "seq": done["seq"]})
    with open(report, "w") as f:
        json.dump(saved, f)


@pytest.mark.parametrize("kinds", [("cli", "page"),
                                   pytest.param(("cli", "page", "undo", "cli"), marks=pytest.mark.slow)],
                         ids=["two", "four"])
def test_concurrent_writers_lose_nothing(tmp_path, kinds):
    location = _make_store(tmp_path / "take.dcs")
    ctx = mp.get_context("spawn")
    reports = [str(tmp_path / f"report{i}.json") for i in range(len(kinds))]
    procs = [ctx.Process(target=_writer, args=(location, k, i, r)) for i, (k, r) in enumerate(zip(kinds, reports))]
    for p in procs:
        p.start()
    for p in procs:
        p.join(300)
        assert p.exitcode == 0
    saved = [e for r in reports for e in json.load(open(r))]
    journal = Journal(Store.open(location).engine_dir)
    seqs = [e.seq for e in journal.entries]
    assert len(seqs) == len(set(seqs)) == len(saved) == EDITS_EACH * len(kinds)
    assert sorted(seqs) == seqs  # numbered in the order they were written
    assert sorted(e["seq"] for e in saved) == seqs  # every reported entry is in the file, once
    sets = {e["seq"] for e in saved if e["op"] == "set"}
    undone = [e["of"] for e in saved if e["op"] == "undo"]
    assert len(undone) == len(set(undone))  # no edit was undone twice
    assert {e.seq for e in journal.active()} == sets - set(undone)  # and the rest are in force


_APPEND_FOREVER = """
import sys
from dcsflow.engine.journal import Journal
from pathlib import Path
j = Journal(Path(sys.argv[1]))
i = 0
while True:
    j.set("landmarks", i % 50, "2.1", [float(i), 2.0, 3.0])
    i += 1
    if i == 20:
        print("writing", flush=True)
"""


def test_a_writer_killed_mid_append_leaves_a_journal_that_reads(tmp_path):
    for trial in range(5):
        p = subprocess.Popen([sys.executable, "-c", _APPEND_FOREVER, str(tmp_path)], stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "writing"
        time.sleep(0.05 * trial)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        j = Journal(tmp_path)
        before = [e.seq for e in j.entries]
        entry = j.set("landmarks", 1, "8.3", [1.0, 1.0, 1.0])
        after = [e.seq for e in Journal(tmp_path).entries]
        assert after == before + [entry.seq] and len(set(after)) == len(after)
