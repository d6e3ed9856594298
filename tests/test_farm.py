"""The Dask executor: a worker killed in the middle of an item loses nothing (the demo graph on Dask
gives the serial run's bytes: tests/test_demo_exports.py)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.engine.folder import folder_at
from conftest import store_arrays, write_graph


KILL_GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 80, width: 3, cost_ms: 250}}
  - {id: scaled, type: debug.scale, params: {cost_ms: 250}, inputs: {x: src.y}}
  - {id: smooth, type: debug.moving_average, params: {radius: 4, cost_ms: 250}, inputs: {x: scaled.y}}
  - {id: csv, type: debug.summary, inputs: {x: smooth.y}}
"""


def _descendants(pid: int) -> list[int]:
    """Every process below pid, from /proc."""
    children: dict[int, list[int]] = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int(next(x for x in (p / "status").read_text().splitlines() if x.startswith("PPid:")).split()[1])
            except (OSError, StopIteration, ValueError):
                continue
            children.setdefault(ppid, []).append(int(p.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _dask_workers(pid: int) -> list[int]:
    found = []
    for c in _descendants(pid):
        try:
            cmd = Path(f"/proc/{c}/cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        if b"multiprocessing" in cmd and b"spawn" in cmd:
            found.append(c)
    return found


@pytest.mark.parametrize("where", ["local", "s3"])
def test_a_dask_worker_killed_mid_item_loses_nothing(tmp_path, where, request):
    g = write_graph(tmp_path, KILL_GRAPH)
    assert cli.main(["run", str(g), "--store", str(tmp_path / "ref.dcs"), "--out", str(tmp_path / "ref")]) == 0
    store = str(tmp_path / "farm.dcs") if where == "local" else request.getfixturevalue("s3").url("farm.dcs")
    p = subprocess.Popen([sys.executable, "-m", "dcsflow", "run", str(g), "--store", store,
                          "--out", str(tmp_path / "farm"), "--executor", "dask", "--workers", "2", "--json"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    manifest = folder_at(store).child("_dcsflow").child("manifest")
    deadline = time.time() + 120
    while time.time() < deadline and not manifest.names():
        time.sleep(0.2)  # the workers are up and items are running once the manifest has segments
    time.sleep(1.0)
    workers = _dask_workers(p.pid)
    assert workers, "no Dask worker process found"
    os.kill(workers[0], signal.SIGKILL)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()[-2000:]
    assert b"Restarting worker" in err  # Dask saw it die, and its item ran again elsewhere
    a, b = store_arrays(tmp_path / "ref.dcs"), store_arrays(store)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert (tmp_path / "ref" / "csv.csv").read_bytes() == (tmp_path / "farm" / "csv.csv").read_bytes()


def test_the_dask_benchmark_finds_one_element_changed(tmp_path):
    """The Dask benchmark's gate (every array of both stores equal) fails on one element of one array."""
    import zarr
    from dcs_debug.benchlib import same_arrays
    from conftest import DATA
    for name in ("a", "b"):
        assert cli.main(["run", str(DATA / "graphs" / "small.yaml"), "--store", str(tmp_path / f"{name}.dcs"),
                         "--out", str(tmp_path / f"out_{name}")]) == 0
    assert same_arrays(tmp_path / "a.dcs", tmp_path / "b.dcs")
    arrays = store_arrays(tmp_path / "b.dcs")
    path = next(k for k, v in arrays.items() if v.size and v.dtype.kind == "f")
    target = zarr.open_array(str(tmp_path / "b.dcs" / path), mode="r+")
    index = (0,) * target.ndim
    target[index] = target[index] + 1
    assert not same_arrays(tmp_path / "a.dcs", tmp_path / "b.dcs")
