"""A store at a URL (s3://, through fsspec and Zarr's fsspec store), against moto's S3 server on
127.0.0.1: a run there writes the local run's bytes, serially and on Dask, keeps its edits
journal and its lease, and survives the lease lost and the server restarted."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.engine.folder import folder_at
from dcsflow.engine.journal import Journal
from dcsflow.engine.lock import Lease
from dcsflow.engine.store import Store
from conftest import store_arrays, write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 3, cost_ms: {cost}}}}}
  - {{id: scaled, type: debug.scale, params: {{cost_ms: {cost}}}, inputs: {{x: src.y}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 4, cost_ms: {cost}}}, inputs: {{x: scaled.y}}}}
  - {{id: csv, type: debug.summary, inputs: {{x: smooth.y}}}}
"""


def _graph(tmp_path, frames=40, cost=0):
    return write_graph(tmp_path, GRAPH.format(frames=frames, cost=cost))


def _run(graph, store, out, *extra) -> int:
    return cli.main(["run", str(graph), "--store", str(store), "--out", str(out), *extra])


def _same_store(a, b) -> None:
    x, y = store_arrays(a), store_arrays(b)
    assert x.keys() == y.keys() and x
    for k in x:
        assert x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k]), k


def _edit(location: str, frame: int) -> None:
    Journal(Store.open(location).engine_dir).set("debug", frame, "y", [9.0, 9.0, 9.0])


def test_a_run_at_a_url_writes_the_local_runs_bytes_serially_and_on_dask(s3, tmp_path, capsys):
    g = _graph(tmp_path)
    local, url = tmp_path / "local.dcs", s3.url("take.dcs")
    assert _run(g, local, tmp_path / "lo") == 0
    assert _run(g, url, tmp_path / "so") == 0
    assert f"store: {url}" in capsys.readouterr().err
    _same_store(local, url)
    assert (tmp_path / "lo" / "csv.csv").read_bytes() == (tmp_path / "so" / "csv.csv").read_bytes()
    for node in ("src", "scaled", "smooth"):  # the same chunk and metadata files, so the same size
        assert Store.open(url).stored_bytes(node) == Store.open(str(local)).stored_bytes(node) > 0, node
    assert _run(g, url, tmp_path / "so", "--json") == 0  # all cached: the manifest reads back
    assert json.loads(capsys.readouterr().out)["ran"] == 0
    for where in (local, url):  # the same edit reruns the same work on both
        _edit(str(where), 12)
    assert _run(g, local, tmp_path / "lo") == 0
    assert _run(g, url, tmp_path / "so", "--executor", "dask", "--workers", "2") == 0
    _same_store(local, url)
    assert (tmp_path / "lo" / "csv.csv").read_bytes() == (tmp_path / "so" / "csv.csv").read_bytes()
    assert cli.main(["status", str(g), "--store", url, "--out", str(tmp_path / "so")]) == 0
    assert "fresh" in capsys.readouterr().out


def test_a_second_run_is_refused_while_a_lease_is_held(s3, tmp_path, capsys):
    g = _graph(tmp_path)
    url = s3.url("take.dcs")
    assert _run(g, url, tmp_path / "o") == 0
    capsys.readouterr()
    with Lease(Store.open(url).engine_dir, seconds=30):
        assert _run(g, url, tmp_path / "o") == 2
        assert f"store {url} is in use by pid" in capsys.readouterr().err
    assert _run(g, url, tmp_path / "o") == 0  # released: the next run takes it


def test_the_lease_lost_stops_the_run_and_a_run_again_finishes_it(s3, tmp_path, capsys):
    g = _graph(tmp_path, frames=40, cost=400)
    url = s3.url("take.dcs")
    assert _run(g, tmp_path / "ref.dcs", tmp_path / "ref") == 0
    env = {**__import__("os").environ, "DCSFLOW_LEASE_SECONDS": "3"}
    p = subprocess.Popen([sys.executable, "-m", "dcsflow", "run", str(g), "--store", url, "--out", str(tmp_path / "o")],
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lease = folder_at(url).child("_dcsflow").child("lease")
    deadline = time.time() + 60
    while time.time() < deadline and not lease.names():
        time.sleep(0.1)
    time.sleep(1.0)
    ours = lease.names()[-1]
    thief = f"{int(ours[:-5]) + 1:012d}.json"  # another driver, as if this one's lease had run out
    assert lease.create(thief, json.dumps({"pid": 1, "host": "elsewhere", "since": "now",
                                           "expires": time.time() + 600}).encode())
    out, err = p.communicate(timeout=120)
    assert p.returncode != 0, out
    assert "lost its lease (another run took it by pid 1 on elsewhere" in out + err
    lease.remove(thief)  # that other run finished
    capsys.readouterr()
    assert _run(g, url, tmp_path / "o", "--json") == 0
    assert json.loads(capsys.readouterr().out)["ran"] > 0  # it stopped with work left, which this run did
    _same_store(tmp_path / "ref.dcs", url)


def test_the_server_restarted_mid_run_loses_nothing(s3, tmp_path):
    g = _graph(tmp_path, frames=40, cost=150)
    url = s3.url("take.dcs")
    assert _run(g, tmp_path / "ref.dcs", tmp_path / "ref") == 0
    p = subprocess.Popen([sys.executable, "-m", "dcsflow", "run", str(g), "--store", url, "--out", str(tmp_path / "o")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    manifest = folder_at(url).child("_dcsflow").child("manifest")
    deadline = time.time() + 60
    while time.time() < deadline and not manifest.names():
        time.sleep(0.1)
    s3.stop()
    time.sleep(3.0)
    s3.start()
    out, err = p.communicate(timeout=120)
    if p.returncode != 0:  # it gave up while the server was away: a clear error, then a run again resumes
        assert "cannot" in out + err, out + err
        assert _run(g, url, tmp_path / "o") == 0
    _same_store(tmp_path / "ref.dcs", url)
    assert (tmp_path / "ref" / "csv.csv").read_bytes() == (tmp_path / "o" / "csv.csv").read_bytes()


def test_journal_writers_at_a_url_never_share_a_number(s3):
    url = s3.url("take.dcs")
    Store.create_or_open(url, 10)
    saved: list[int] = []

    def write(worker: int) -> None:
        journal = Journal(Store.open(url).engine_dir)
        for i in range(15):
            saved.append(journal.set("landmarks", i, "2.1", [float(worker), float(i), 0.0]).seq)
            if i % 5 == 4:
                saved.append(journal.undo().seq)

    threads = [threading.Thread(target=write, args=(w,)) for w in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    entries = Journal(Store.open(url).engine_dir).entries
    assert sorted(saved) == [e.seq for e in entries] == list(range(1, 55))
    undone = [e.of for e in entries if e.op == "undo"]
    assert len(undone) == len(set(undone))


@pytest.mark.parametrize("where", ["local", "s3"])
def test_a_folder_behaves_the_same_on_disk_and_at_a_url(where, tmp_path, request):
    folder = folder_at(str(tmp_path / "f") if where == "local" else request.getfixturevalue("s3").url("f"))
    assert not folder.exists() and folder.empty() and folder.names() == [] and folder.sizes() == {}
    assert folder.create("a/1.json", b"one") and not folder.create("a/1.json", b"other")
    assert folder.read("a/1.json") == b"one"
    before = folder.stamp("a/1.json")
    folder.write("a/1.json", b"three")
    assert folder.read("a/1.json") == b"three" and folder.stamp("a/1.json") != before
    folder.write("a/2.json", b"22")
    folder.write("b/c/3", b"")
    assert folder.names("a") == ["1.json", "2.json"] and folder.child("a").names() == ["1.json", "2.json"]
    assert folder.sizes() == {"a/1.json": 5, "a/2.json": 2, "b/c/3": 0}
    folder.remove("a/1.json")
    folder.remove("b")
    folder.remove("nothing/there")
    assert folder.sizes() == {"a/2.json": 2} and folder.stamp("a/1.json") is None and not folder.empty()
    with pytest.raises(FileNotFoundError):
        folder.read("a/1.json")


def test_a_url_store_that_cannot_be_reached_is_named_at_once(s3, tmp_path):
    g = _graph(tmp_path)
    nowhere = str(tmp_path / "none")
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith("AWS_")} | {
        "AWS_ENDPOINT_URL": s3.env["AWS_ENDPOINT_URL"], "AWS_SHARED_CREDENTIALS_FILE": nowhere,
        "AWS_CONFIG_FILE": nowhere, "AWS_EC2_METADATA_DISABLED": "true"}  # no credentials anywhere
    url = s3.url("take.dcs")
    for command, expected in ((["run", str(g), "--store", url, "--out", str(tmp_path / "o")],
                               f"store {url}: cannot reach it (NoCredentialsError"),
                              (["status", str(g), "--store", url], f"store {url}: cannot reach it (NoCredentialsError"),
                              (["run", str(g), "--store", "s3://", "--out", str(tmp_path / "o")],
                               "store location 's3://' names no bucket or folder")):
        started = time.time()
        done = subprocess.run([sys.executable, "-m", "dcsflow", *command], env=env, capture_output=True, text=True)
        assert done.returncode == 2 and expected in done.stderr and "Traceback" not in done.stderr, done.stderr
        assert time.time() - started < 10
    assert not folder_at(url).sizes()  # nothing written


@pytest.mark.parametrize("where", ["local", "s3"])
def test_a_folder_that_is_not_a_store_is_never_written_into(where, tmp_path, request, capsys):
    location = str(tmp_path / "f") if where == "local" else request.getfixturevalue("s3").url("f")
    folder = folder_at(location)
    folder.write("deep/inside/notes.txt", b"a production's file")
    assert _run(_graph(tmp_path), location, tmp_path / "o") == 2
    assert f"{location} exists and is not a dcsflow store: refusing to write into it" in capsys.readouterr().err
    assert folder.sizes() == {"deep/inside/notes.txt": 19}
