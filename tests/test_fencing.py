"""Fencing: a driver that lost its lease records nothing that counts. Driver A takes the lease and
stalls; it runs out, driver B takes the store and runs; then A, not yet knowing, writes a manifest
segment (an invalidation of everything, an item of its own, a compaction) and a run record. The
readers take B's: the take, `dcsflow status` and the recorded output folder are B's."""

from __future__ import annotations

import json
import time

import pytest

from dcsflow.engine import cli, fencing, runrecord
from dcsflow.engine.errors import StoreError
from dcsflow.engine.lock import Lease
from dcsflow.engine.manifest import Manifest, segment_names
from dcsflow.engine.store import Store
from conftest import write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: 20, width: 3}}}}
  - {{id: scaled, type: debug.scale, params: {{factor: {factor}}}, inputs: {{x: src.y}}}}
"""


def _stalled_driver(engine_dir) -> tuple[Lease, Manifest]:
    """Driver A: it takes the lease and reads the manifest, then stalls (its heartbeat stops, as in
    a process paused) until its lease runs out; its guard does not notice, as in the third of a
    lease before the heartbeat would."""
    lease = Lease(engine_dir, seconds=0.3).acquire()
    manifest = Manifest(engine_dir, generation=lease.generation)
    lease._stop.set()  # the stall
    time.sleep(0.4)
    return lease, manifest


def test_a_stale_driver_s_late_writes_are_ignored_and_the_take_is_b_s(tmp_path, capsys):
    store, out_b = tmp_path / "t.dcs", tmp_path / "b-out"
    g1 = write_graph(tmp_path, GRAPH.format(factor=2.0), "one.yaml")
    g2 = write_graph(tmp_path, GRAPH.format(factor=3.0), "two.yaml")
    assert cli.main(["run", str(g1), "--store", str(store), "--out", str(tmp_path / "a-out")]) == 0
    engine_dir = Store.open(str(store)).engine_dir
    a_lease, a_manifest = _stalled_driver(engine_dir)

    with Lease(engine_dir, seconds=30) as b_lease:  # B takes the lease A let run out
        assert b_lease.generation == a_lease.generation + 1
    # B runs (a local store's lock is a flock; its generation follows the manifest's, one more)
    assert cli.main(["run", str(g2), "--store", str(store), "--out", str(out_b), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["nodes"]["scaled"]["ran"] == 2
    b_state = {n: dict(st.items) for n, st in Manifest(engine_dir, read_only=True).nodes.items()}

    # A's late writes: it forgets every item, records one of its own, compacts; and a run record
    a_manifest.invalidate([(n, c) for n, st in a_manifest.nodes.items() for c in st.items])
    a_manifest.done("scaled", 0, "a" * 64, (0, 10), {"y": bytes(16 * 10)}, {})
    a_manifest.compact()
    runrecord.write(engine_dir, g1, tmp_path / "a-out", a_lease.generation)
    late = [n for n in segment_names(engine_dir) if fencing.generation(n) == a_lease.generation]
    assert late  # A's segments are in the store, under names of its own generation

    now = Manifest(engine_dir, read_only=True)
    assert {n: dict(st.items) for n, st in now.nodes.items()} == b_state  # B's take, A's writes ignored
    assert now.nodes["scaled"].params["factor"] == 3.0
    assert runrecord.read(engine_dir).out == out_b.resolve()
    assert cli.main(["status", str(g2), "--store", str(store)]) == 0  # --out from the run record: B's
    status = capsys.readouterr().out
    assert "fresh" in status and "would run" not in status, status
    with pytest.raises(StoreError, match="a newer run"):  # A opening the manifest again is refused
        Manifest(engine_dir, generation=a_lease.generation)
    a_lease.release()

    assert cli.main(["run", str(g2), "--store", str(store), "--out", str(out_b), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 0  # nothing of A's made B's work stale
    assert not [n for n in segment_names(engine_dir) if fencing.generation(n) <= a_lease.generation]


def test_a_store_from_before_generations_opens_and_reads(tmp_path, capsys):
    store, out = tmp_path / "t.dcs", tmp_path / "out"
    g = write_graph(tmp_path, GRAPH.format(factor=2.0))
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(out)]) == 0
    engine = store / "_dcsflow"
    (seg,) = (engine / "manifest").iterdir()
    old = [line for line in seg.read_text().splitlines() if json.loads(line)["t"] != "snapshot"]
    seg.unlink()  # the layout before generations: seg-<seq>.jsonl, last_run.json, no snapshot record
    (engine / "manifest" / "seg-00000007.jsonl").write_text("\n".join(old) + "\n")
    for record in engine.glob("last_run-g*.json"):
        record.rename(engine / "last_run.json")
    assert cli.main(["status", str(g), "--store", str(store)]) == 0
    assert "would run" not in capsys.readouterr().out
    assert cli.main(["run", str(g), "--store", str(store), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ran"] == 0  # read whole, as generation 0
    assert runrecord.read(engine).out == out.resolve()  # the output folder it recorded, kept
    assert [fencing.generation(n) for n in segment_names(engine)] == [1]
