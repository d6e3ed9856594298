"""Faults: the driver killed with SIGKILL at random points of a run, and the disk filling up in the
middle of one. The rerun completes and its outputs are identical to an undisturbed run; edits in
the journal are never lost."""

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from dcsflow.engine.journal import Journal, JournalError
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
    return subprocess.Popen([sys.executable, "-m", "dcsflow", *args], stdout=subprocess.DEVNULL,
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


@pytest.mark.parametrize("trial", [*range(3), *(pytest.param(t, marks=pytest.mark.slow) for t in range(3, 10))])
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
    time.sleep(rng.uniform(0.5, 3.0) if not incremental else rng.uniform(0.3, 1.0))  # a rerun takes about 1.5 s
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


FULL_DISK_GRAPH = """\
dcsflow: 1
frame_chunk: 100
nodes:
  - {id: src, type: debug.ramp, params: {frames: 2000, width: 60}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}}
  - {id: smooth, type: debug.moving_average, params: {radius: 3}, inputs: {x: scaled.y}}
  - {id: csv, type: debug.summary, inputs: {x: smooth.y}}
"""


@pytest.fixture
def small_disk(tmp_path):
    """A 600 kB file system (tmpfs), grown to 64 MB by calling the returned function."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    yield mnt, lambda: subprocess.run(["mount", "-o", "remount,size=64m", str(mnt)], check=True)
    subprocess.run(["umount", str(mnt)])


def test_a_full_disk_mid_run_loses_nothing(small_disk, tmp_path):
    from dcsflow.engine.store import Store
    mnt, grow = small_disk
    graph = write_graph(tmp_path, FULL_DISK_GRAPH)
    store = mnt / "take.dcs"
    journal = Journal(Store.create_or_open(str(store), 100).engine_dir)
    journal.set("debug", 3, "y", [1.0] * 60)
    journal.set("debug", 1500, "y", [2.0] * 60)
    edits = journal.edits("debug")

    p = dcsflow("run", str(graph), "--store", str(store), "--out", str(mnt / "out"))
    _, err = p.communicate(timeout=300)
    err = err.decode()
    assert p.returncode == 1 and "Traceback" not in err, err
    assert "No space left on device" in err and "free space" in err
    assert Store.open(str(store), "r")  # still opens
    assert Journal(store / "_dcsflow").edits("debug") == edits  # every edit intact
    status = subprocess.run([sys.executable, "-m", "dcsflow", "status", str(graph), "--store", str(store),
                             "--out", str(mnt / "out")], capture_output=True, text=True)
    assert status.returncode == 0 and "stale" in status.stdout
    assert not list((store / "_dcsflow" / "manifest").glob("*.tmp"))

    fd = os.open(mnt / "filler", os.O_WRONLY | os.O_CREAT)  # whatever space is left, taken
    try:
        while os.write(fd, bytes(512)):
            pass
    except OSError:
        pass
    os.close(fd)
    with pytest.raises(JournalError, match="No space left"):  # edits fit in the file's last page, then not
        for frame in range(7, 60):
            Journal(store / "_dcsflow").set("debug", frame, "y", [3.0] * 60)
            edits.setdefault(frame, {})["y"] = [3.0] * 60
    assert Journal(store / "_dcsflow").edits("debug") == edits  # each written edit, none torn
    (mnt / "filler").unlink()

    grow()
    run_to_end(graph, store, mnt / "out")
    ref = tmp_path / "ref.dcs"  # an undisturbed run with the same edits
    Store.create_or_open(str(ref), 100)
    (ref / "_dcsflow").mkdir()
    (ref / "_dcsflow" / "journal.jsonl").write_bytes((store / "_dcsflow" / "journal.jsonl").read_bytes())
    run_to_end(graph, ref, tmp_path / "ref")
    a, b = store_arrays(ref), store_arrays(store)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert (mnt / "out" / "csv.csv").read_bytes() == (tmp_path / "ref" / "csv.csv").read_bytes()
