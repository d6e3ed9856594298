"""The driver killed with SIGKILL at random points of a run: the rerun completes and its outputs
are identical to an uninterrupted run. Edits in the journal are never lost."""

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from dcsflow.journal import Journal
from conftest import store_arrays, write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 120, width: 3, cost_ms: 40}}
  - {id: scaled, type: debug.scale, params: {cost_ms: 40}, inputs: {x: src.y}}
  - {id: smooth, type: debug.moving_average, params: {radius: 4, cost_ms: 40}, inputs: {x: scaled.y}}
  - {id: acc, type: debug.cumulative, params: {keyframes: [50], cost_ms: 40}, inputs: {x: smooth.y}}
  - {id: mean, type: debug.mean, params: {frames: [0, 60], cost_ms: 40}, inputs: {x: acc.y}}
  - {id: csv, type: debug.summary, inputs: {x: mean.y}}
"""


def dcsflow(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "dcsflow.cli", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True, **kw)


def run_to_end(graph, store, out, *extra):
    p = dcsflow("run", str(graph), "--store", str(store), "--out", str(out), *extra)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()


def edit(store):
    """Two corrections; the one at frame 0 changes the mean's reference, so much reruns."""
    journal = Journal(store / "_dcsflow")
    journal.set("debug", 0, "y", [0.5, 0.5, 0.5])
    journal.set("debug", 5, "y", [1.0, 2.0, 3.0])


def outputs(store, out):
    arrays = store_arrays(store)
    arrays["csv"] = np.frombuffer((out / "csv.csv").read_bytes(), dtype=np.uint8)
    return arrays


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("reference")
    graph = write_graph(tmp, GRAPH)
    run_to_end(graph, tmp / "ref.dcs", tmp / "out")
    edit(tmp / "ref.dcs")
    run_to_end(graph, tmp / "ref.dcs", tmp / "out")
    return graph, outputs(tmp / "ref.dcs", tmp / "out")


@pytest.mark.parametrize("trial", range(10))
def test_sigkill_then_rerun(trial, reference, tmp_path):
    graph, want = reference
    rng = random.Random(trial)
    store, out = tmp_path / "take.dcs", tmp_path / "out"
    executor = ["--executor", "processes", "--workers", "2"] if trial % 4 == 3 else []
    incremental = trial % 3 == 2
    if incremental:  # killed while rerunning after an edit
        run_to_end(graph, store, out)
        edit(store)
    p = dcsflow("run", str(graph), "--store", str(store), "--out", str(out), *executor)
    time.sleep(rng.uniform(0.5, 3.0 if not incremental else 1.6))
    os.killpg(p.pid, signal.SIGKILL)
    assert p.wait() == -signal.SIGKILL, "the run ended before the kill: make the graph slower"
    if not incremental:
        if (store / "_dcsflow").exists():
            edit(store)
        else:
            run_to_end(graph, store, out, "--until", "src")
            edit(store)
    run_to_end(graph, store, out)
    got = outputs(store, out)
    assert got.keys() == want.keys()
    for k in want:
        assert np.array_equal(got[k], want[k]), k
    assert [e.frame for e in Journal(store / "_dcsflow").active()] == [0, 5]
