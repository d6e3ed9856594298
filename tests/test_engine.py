"""Engine behaviour through the CLI and the driver: caching, overlays, executors, failures,
ragged and static data, store integrity and locking."""

import json
from pathlib import Path

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.engine import graph
from dcsflow.engine.errors import StoreError
from dcsflow.engine.journal import Journal
from dcsflow.engine.lock import StoreLock
from dcsflow.engine.store import Store
from conftest import DATA, store_arrays, write_graph

CHAIN = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 45, width: 3}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}}
  - {id: smooth, type: debug.moving_average, params: {radius: 3}, inputs: {x: scaled.y}}
  - {id: acc, type: debug.cumulative, inputs: {x: smooth.y}}
  - {id: pts, type: debug.points, inputs: {x: acc.y}}
  - {id: count, type: debug.count, inputs: {points: pts.points}}
  - {id: mean, type: debug.mean, params: {frames: [0, 9]}, inputs: {x: count.y}}
  - {id: csv, type: debug.summary, inputs: {x: mean.y}}
"""


def run_json(capsys, *args) -> dict:
    code = cli.main(["run", *map(str, args), "--json"])
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    result["code"], result["stderr"] = code, captured.err
    return result


@pytest.fixture
def chain(tmp_path):
    g = write_graph(tmp_path, CHAIN)
    return g, tmp_path / "take.dcs", tmp_path / "out"


def test_json_summary_shape_and_noop_rerun(chain, capsys):
    g, store, out = chain
    first = run_json(capsys, g, "--store", store, "--out", out)
    assert set(first) == {"ran", "cached", "failed", "seconds", "nodes", "code", "stderr"}
    assert first["code"] == 0 and first["failed"] == 0 and first["cached"] == 0
    assert set(first["nodes"]) == {"src", "scaled", "smooth", "acc", "pts", "count", "mean", "csv"}
    assert first["nodes"]["src"] == {"ran": 5, "cached": 0, "failed": 0, "seconds": first["nodes"]["src"]["seconds"]}
    assert first["nodes"]["mean"]["ran"] == 6  # a static item and five chunks
    assert first["nodes"]["csv"]["ran"] == 1
    again = run_json(capsys, g, "--store", store, "--out", out)
    assert again["ran"] == 0 and again["cached"] == first["ran"]


def test_default_store_and_out_are_named_after_the_graph(tmp_path, capsys, monkeypatch):
    write_graph(tmp_path, CHAIN, "studio_take.yaml")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "studio_take.yaml"]) == 0
    assert (tmp_path / "studio_take.dcs" / "zarr.json").exists()
    assert (tmp_path / "studio_take-out" / "csv.csv").exists()
    err = capsys.readouterr().err
    assert f"store: {tmp_path / 'studio_take.dcs'}" in err and f"outputs: {tmp_path / 'studio_take-out'}" in err


def test_ragged_and_static_round_trip(chain, capsys):
    g, store, out = chain
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(out)]) == 0
    st = Store.open(str(store))
    from dcsflow.engine.registry import load
    fields = load().types.get("pointcloud").fields
    acc = st.read_frames("acc", "y", range(0, 45))
    pts = st.read_ragged("pts", "points", range(3, 24), fields)
    assert [len(p["xyz"]) for p in pts] == [f % 7 for f in range(3, 24)]
    # the store keeps point positions to their type's step (half a step at most from what was written)
    step = next(f.step for f in fields if f.name == "xyz")
    assert np.allclose(pts[5]["xyz"][:, 0], np.arange(0, 3 * (8 % 7), 3) + np.float32(acc[8, 0]), rtol=0,
                       atol=step / 2 + 1e-6)
    assert not np.allclose(pts[5]["xyz"][:, 0], np.arange(0, 3 * (8 % 7), 3) + np.float32(acc[8, 0]), rtol=0,
                           atol=1e-6)
    count = st.read_frames("count", "y", range(0, 45))
    assert count[:, 0].tolist() == [f % 7 for f in range(45)]
    mean = st.read_static("mean", "mean")
    assert np.allclose(mean, (count[0] + count[9]) / 2)
    # plain zarr reads the same ragged data (docs/store.md)
    root = zarr.open_group(str(store), mode="r")
    chunk = root["nodes/pts/points/c000001"]
    off = chunk["offsets"][chunk.attrs["fields"].index("xyz")]
    assert np.array_equal(chunk["xyz"][off[3]:off[4]], pts[13 - 3]["xyz"])


def test_a_frame_of_a_large_ragged_output_is_read_without_its_neighbours(tmp_path):
    """A frame chunk of large ragged frames (a scan's ~100,000 vertices) is kept in Zarr chunks of
    about a frame's rows inside one file, so one frame reads a chunk or two, not the whole chunk."""
    from dcsflow.engine.registry import load
    fields = load().types.get("pointcloud").fields
    st = Store.create_or_open(str(tmp_path / "t.dcs"), 10)
    rng = np.random.default_rng(0)
    frames = [{f.name: rng.normal(0, 100, (100_000 + 997 * i, *f.shape)).astype(f.dtype) for f in fields}
              for i in range(10)]
    st.ensure_ragged("n", "points")
    st.write_ragged("n", "points", 0, frames, fields)
    root = zarr.open_group(str(tmp_path / "t.dcs"), mode="r")
    xyz = root["nodes/n/points/c000000/xyz"]
    assert xyz.shape[0] == sum(len(fr["xyz"]) for fr in frames) and xyz.chunks[0] <= 2 * len(frames[-1]["xyz"])
    assert len([c for c in (tmp_path / "t.dcs/nodes/n/points/c000000/xyz").rglob("*") if c.is_file()]) == 2  # metadata, shard
    step = next(f.step for f in fields if f.name == "xyz")
    back = st.read_ragged("n", "points", range(6, 7), fields)[0]
    assert np.allclose(back["xyz"], frames[6]["xyz"], rtol=0, atol=step / 2 + 1e-4)
    assert all(len(back[f.name]) == len(frames[6][f.name]) for f in fields)


def test_param_change_reruns_that_node_and_downstream_only(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    g.write_text(CHAIN.replace("{radius: 3}", "{radius: 1}"))
    r = run_json(capsys, g, "--store", store, "--out", out)
    assert r["nodes"]["src"]["ran"] == 0 and r["nodes"]["scaled"]["ran"] == 0
    assert r["nodes"]["smooth"]["ran"] == 5 and r["nodes"]["acc"]["ran"] == 5


def test_early_cutoff_when_an_upstream_rerun_gives_the_same_output(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    # cost_ms does not affect output; --force reruns src, whose digests are unchanged
    r = run_json(capsys, g, "--store", store, "--out", out, "--force", "src")
    assert r["nodes"]["src"]["ran"] == 5
    assert all(r["nodes"][n]["ran"] == 0 for n in ("scaled", "smooth", "acc", "csv"))


def test_overlay_swapping_a_type_reruns_exactly_its_subgraph(chain, capsys):
    g, store, out = chain
    base = run_json(capsys, g, "--store", store, "--out", out)
    overlay = g.parent / "production.yaml"
    overlay.write_text(f"dcsflow: 1\nextends: {g.name}\noverride:\n  scaled: {{type: debug.square}}\n")
    r = run_json(capsys, overlay, "--store", store, "--out", out)
    down = {"scaled", "smooth", "acc", "pts", "count", "mean", "csv"}
    assert r["nodes"]["src"]["ran"] == 0
    for n in down:
        assert r["nodes"][n]["ran"] == base["nodes"][n]["ran"], n
    assert graph.load(overlay).nodes["scaled"].cls.type == "debug.square"


def test_frames_and_until(chain, capsys):
    g, store, out = chain
    r = run_json(capsys, g, "--store", store, "--out", out, "--frames", "12:18")
    # acc's chunk 10-19 carries state from its chunk 0-9 (one segment from keyframe 0), so both
    # run, and so smooth's chunks 0 and 1; smooth's halo of 3 reaches scaled's chunks 0, 1 and 2
    assert r["nodes"]["acc"]["ran"] == 2
    assert r["nodes"]["smooth"]["ran"] == 2 and r["nodes"]["scaled"]["ran"] == 3
    # mean's static item reads count at frames 0 and 9, so count runs chunks 0 and 1
    assert r["nodes"]["count"]["ran"] == 2 and r["nodes"]["mean"]["ran"] == 2
    assert "csv" not in r["nodes"] or r["nodes"]["csv"]["ran"] == 0  # a whole-take item needs every frame
    r = run_json(capsys, g, "--store", store, "--out", out, "--until", "smooth")
    assert set(k for k, v in r["nodes"].items() if v["ran"] or v["cached"]) == {"src", "scaled", "smooth"}


def test_failure_exit_1_and_keep_going(tmp_path, capsys):
    g = write_graph(tmp_path, """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 40}}
  - {id: bad, type: debug.fail, params: {fail_at: [15]}, inputs: {x: src.y}}
  - {id: after, type: debug.scale, inputs: {x: bad.y}}
  - {id: other, type: debug.scale, inputs: {x: src.y}}
""")
    store = tmp_path / "t.dcs"
    r = run_json(capsys, g, "--store", store, "--keep-going")
    assert r["code"] == 1 and r["failed"] == 1
    assert r["nodes"]["bad"] == {"ran": 3, "cached": 0, "failed": 1, "seconds": r["nodes"]["bad"]["seconds"]}
    assert r["nodes"]["after"]["ran"] == 3 and r["nodes"]["other"]["ran"] == 4
    err = r["stderr"]
    assert "failed: bad frames 10-19: ValueError: asked to fail at frames [15] (after 2 attempts)" in err
    assert "Traceback" not in err
    assert "Traceback" in (store / "_dcsflow" / "failures.log").read_text()
    # fixing the param reruns only the failed item and what waited on it
    g.write_text(g.read_text().replace("fail_at: [15]", "fail_at: []"))
    r = run_json(capsys, g, "--store", store)
    assert r["code"] == 0 and r["ran"] == 5  # bad: all 4 (param changed); after: the one that never ran


def test_a_failed_item_is_run_again_as_often_as_the_graph_says(tmp_path, capsys):
    def graph(retries):
        return write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 10
retries: {retries}
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: 30}}}}
  - {{id: flaky, type: debug.fail, params: {{fail_at: [15], flaky: {tmp_path / 'marks'}}}, inputs: {{x: src.y}}}}
""", f"r{retries}.yaml")
    r = run_json(capsys, graph(1), "--store", tmp_path / "a.dcs")
    assert r["code"] == 0 and r["nodes"]["flaky"]["ran"] == 3 and r["failed"] == 0
    assert "flaky frames 10-19: attempt 1 failed (ValueError: asked to fail at frames [15]): running it again" \
        in r["stderr"]
    (tmp_path / "marks").unlink()
    r = run_json(capsys, graph(0), "--store", tmp_path / "b.dcs")
    assert r["code"] == 1 and "flaky frames 10-19: ValueError: asked to fail at frames [15]\n" in r["stderr"] + "\n"
    assert "attempts" not in r["stderr"]
    code = cli.main(["validate", str(write_graph(tmp_path, "dcsflow: 1\nretries: -1\nnodes: []\n", "bad.yaml"))])
    assert code == 2 and "'retries' = -1 must be an int in [0, 10]" in capsys.readouterr().err


def test_without_keep_going_the_run_stops(tmp_path, capsys):
    g = write_graph(tmp_path, """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 100}}
  - {id: bad, type: debug.fail, params: {fail_at: [5]}, inputs: {x: src.y}}
""")
    r = run_json(capsys, g, "--store", tmp_path / "t.dcs")
    assert r["code"] == 1 and r["failed"] == 1
    assert r["ran"] + r["failed"] < 20
    assert "--keep-going runs the rest" in r["stderr"]


def test_processes_executor_gives_the_same_store(chain, tmp_path, capsys):
    g, store, out = chain
    assert run_json(capsys, g, "--store", store, "--out", out)["code"] == 0
    par = tmp_path / "par.dcs"
    r = run_json(capsys, g, "--store", par, "--out", tmp_path / "par-out", "--executor", "processes", "--workers", "2")
    assert r["code"] == 0
    a, b = store_arrays(store), store_arrays(par)
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert (out / "csv.csv").read_bytes() == (tmp_path / "par-out" / "csv.csv").read_bytes()


def test_dask_executor_gives_the_same_store(chain, tmp_path, capsys):
    g, store, out = chain
    assert run_json(capsys, g, "--store", store, "--out", out)["code"] == 0
    farm = tmp_path / "farm.dcs"
    r = run_json(capsys, g, "--store", farm, "--out", tmp_path / "farm-out", "--executor", "dask", "--workers", "2")
    assert r["code"] == 0 and r["failed"] == 0
    a, b = store_arrays(store), store_arrays(farm)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert (out / "csv.csv").read_bytes() == (tmp_path / "farm-out" / "csv.csv").read_bytes()


def test_a_running_scheduler_is_used_by_its_address(chain, tmp_path, capsys):
    """--scheduler: the run goes to a scheduler already running (its one worker a thread of this
    process, for speed), and gives the serial run's store."""
    from dask import distributed
    g, store, out = chain
    assert run_json(capsys, g, "--store", store, "--out", out)["code"] == 0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        r = run_json(capsys, g, "--store", tmp_path / "farm.dcs", "--out", tmp_path / "farm-out", "--executor", "dask",
                     "--scheduler", c.scheduler_address)
        assert c.scheduler.transition_counter > 0  # the items went through this scheduler
    assert r["code"] == 0 and r["failed"] == 0 and r["ran"] > 0, r
    a, b = store_arrays(store), store_arrays(tmp_path / "farm.dcs")
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_an_unreachable_scheduler_is_bad_input(chain, capsys):
    g, store, out = chain
    code = cli.main(["run", str(g), "--store", str(store), "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err and "Traceback" not in err
    assert not store.exists()


def test_status_reports_reasons(chain, capsys):
    g, store, out = chain
    assert cli.main(["status", str(g), "--store", str(store), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["src"]["stale"] == 5 and "never run" in s["src"]["reasons"][0] and s["src"]["stored_bytes"] == 0
    run_json(capsys, g, "--store", store, "--out", out)
    Journal(store / "_dcsflow").set("debug", 23, "y", [9.0, 9.0, 9.0])
    assert cli.main(["status", str(g), "--store", str(store), "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    on_disk = sum(f.stat().st_size for f in (store / "nodes" / "src").rglob("*") if f.is_file())
    assert s["src"] == {"fresh": 4, "stale": 1, "reasons": ["src frames 20-29: journal edits changed on frames 23"],
                        "frames": 45, "stored_bytes": on_disk, "dropped": 0} and on_disk > 0
    assert s["scaled"]["stale"] == 1 and "after upstream src" in s["scaled"]["reasons"][0]
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(out), "--explain"]) == 0
    err = capsys.readouterr().err
    assert "explain: scaled frames 20-29: computing edited frames 23 alone first" in err
    assert "explain: scaled frames 20-29: every frame whose reads changed was computed alone first: nothing left" in err
    assert "explain: smooth frames 20-29: input 'x' (scaled.y) changed on frames 23; computing frames 20-22, 24-26" in err
    (out / "csv.csv").unlink()
    assert cli.main(["status", str(g), "--store", str(store), "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["csv"]["reasons"] == ["csv frames 0-44: an output file is missing or was changed"]
    assert cli.main(["status", str(g), "--store", str(store), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    total = sum(n["stored_bytes"] for n in s.values())
    assert f"{total / 1e6:9.1f} MB  ({total / 1e6 / 45:.2f} MB a frame)" in text.splitlines()[-1]
    assert text.splitlines()[-1].startswith("(total)")


def test_explain_names_changed_params(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    g.write_text(CHAIN.replace("{radius: 3}", "{radius: 2}"))
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(out), "--explain"]) == 0
    assert "explain: smooth frames 0-9: params changed: radius 3 -> 2" in capsys.readouterr().err


def test_undo_restores_outputs_byte_for_byte(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    before = store_arrays(store)
    journal = Journal(store / "_dcsflow")
    journal.set("debug", 17, "y", [1.0, 1.0, 1.0])
    r = run_json(capsys, g, "--store", store, "--out", out)
    assert 0 < r["ran"] < 40
    changed = store_arrays(store)
    assert not np.array_equal(changed["nodes/acc/y"], before["nodes/acc/y"])
    journal.undo()
    run_json(capsys, g, "--store", store, "--out", out)
    after = store_arrays(store)
    assert all(np.array_equal(after[k], before[k]) for k in before)
    journal.redo()
    run_json(capsys, g, "--store", store, "--out", out)
    assert all(np.array_equal(store_arrays(store)[k], changed[k]) for k in changed)


def test_damaged_chunk_is_detected_on_read(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    chunk = next((store / "nodes" / "acc" / "y" / "c").rglob("*"))
    while chunk.is_dir():
        chunk = next(chunk.iterdir())
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2] ^= 0xFF
    chunk.write_bytes(bytes(data))
    with pytest.raises(Exception) as e:
        Store.open(str(store)).read_frames("acc", "y", range(0, 45))
    assert "checksum" in str(e.value).lower() or "crc" in str(e.value).lower()


def _flip_a_byte(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def test_repair_recomputes_damaged_chunks_and_files(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    before = store_arrays(store)
    csv_before = (out / "csv.csv").read_bytes()
    acc_chunk = sorted(p for p in (store / "nodes" / "acc" / "y" / "c").rglob("*") if p.is_file())[2]
    _flip_a_byte(acc_chunk)  # fails its checksum on read

    # a run that must read the damaged chunk names the node, output and frames, and the remedy
    r = run_json(capsys, g, "--store", store, "--out", out, "--force", "pts", "--keep-going")
    assert r["code"] == 1
    assert "node 'acc' output 'y', frames" in r["stderr"] and "--repair" in r["stderr"]

    ragged = sorted(p for p in (store / "nodes" / "pts" / "points").rglob("*") if p.is_file() and "/c/" in str(p))
    _flip_a_byte(ragged[0])
    (out / "csv.csv").write_text("edited by hand\n")

    r = run_json(capsys, g, "--store", store, "--out", out, "--repair")
    assert r["code"] == 0, r["stderr"]
    damaged = " | ".join(r["repaired"])
    assert "acc frames" in damaged and "pts frames" in damaged and "csv" in damaged
    assert "checksum" in damaged.lower()
    assert r["nodes"]["acc"]["ran"] == 1 and r["nodes"]["src"]["ran"] == 0
    after = store_arrays(store)
    assert after.keys() == before.keys() and all(np.array_equal(after[k], before[k]) for k in before)
    assert (out / "csv.csv").read_bytes() == csv_before
    r = run_json(capsys, g, "--store", store, "--out", out, "--repair")
    assert r["repaired"] == [] and r["ran"] == 0


def test_a_second_driver_is_refused(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    with StoreLock(store / "_dcsflow"):
        assert cli.main(["run", str(g), "--store", str(store)]) == 2
        assert "is in use by pid" in capsys.readouterr().err
        with pytest.raises(StoreError):
            StoreLock(store / "_dcsflow").acquire()
    assert cli.main(["run", str(g), "--store", str(store)]) == 0


def test_refuses_to_write_into_a_folder_that_is_not_a_store(chain, capsys):
    g, store, out = chain
    store.mkdir()
    (store / "precious.txt").write_text("keep me")
    assert cli.main(["run", str(g), "--store", str(store)]) == 2
    assert "is not a dcsflow store" in capsys.readouterr().err
    assert (store / "precious.txt").read_text() == "keep me"


def test_take_that_grows_and_shrinks(chain, capsys):
    g, store, out = chain
    run_json(capsys, g, "--store", store, "--out", out)
    for frames in (52, 31):
        g.write_text(CHAIN.replace("frames: 45", f"frames: {frames}"))
        run_json(capsys, g, "--store", store, "--out", out)
        clean = g.parent / f"clean{frames}.dcs"
        run_json(capsys, g, "--store", clean, "--out", g.parent / "clean-out")
        a, b = store_arrays(store), store_arrays(clean)
        for k in b:
            assert np.array_equal(a[k], b[k]), k


def test_plugins_listing_and_schema(capsys):
    assert cli.main(["plugins", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    by_type = {n["type"]: n for n in listing["nodes"]}
    smooth = by_type["debug.moving_average"]
    assert smooth["plugin"] == "debug = dcs_debug" and smooth["footprint"] == "window(2)"
    assert smooth["params"][0]["name"] == "radius" and smooth["params"][0]["allowed"] == "int in [0, 10000]"
    assert {t["name"] for t in listing["types"]} >= {"series", "landmarks", "pointcloud"}
    assert cli.main(["plugins", "--schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    variants = schema["properties"]["nodes"]["items"]["oneOf"]
    ma = next(v for v in variants if v["properties"]["type"]["const"] == "debug.moving_average")
    assert ma["properties"]["params"]["properties"]["radius"] == {
        "type": "integer", "description": "half width of the window", "default": 2, "minimum": 0, "maximum": 10000}
    assert cli.main(["plugins"]) == 0
    assert "debug.cumulative  v1  [segmented]" in capsys.readouterr().out


def test_schema_accepts_the_shipped_graphs():
    jsonschema = pytest.importorskip("jsonschema")
    import yaml
    from dcsflow.engine import registry
    from dcsflow.engine import schema
    from conftest import ROOT
    s = schema.graph_schema(registry.load())
    shipped = sorted((ROOT / "graphs").glob("*.yaml")) + sorted((ROOT / "docs" / "examples").glob("*.yaml"))
    assert len(shipped) >= 3, shipped
    for path in shipped + sorted((DATA / "graphs").glob("*.yaml")):
        jsonschema.validate(yaml.safe_load(path.read_text()), s)


def test_the_graph_and_the_plan_print_as_data(chain):
    from dcsflow.engine import plan
    g, _, _ = chain
    graph_ = graph.load(g)
    as_json = json.loads(json.dumps(graph_.to_json()))
    assert list(as_json["nodes"]) == list(graph_.nodes) and as_json["nodes"]["smooth"]["params"]["radius"] == 3
    assert as_json["nodes"]["smooth"]["inputs"] == {"x": "scaled.y"}
    p = json.loads(json.dumps(plan.build(graph_).to_json()))
    smooth = p["nodes"]["smooth"]["items"]
    assert [it["frames"] for it in smooth] == [[0, 10], [10, 20], [20, 30], [30, 40], [40, 45]]
    # a window of radius 3: frames 10-19 read 7-22 of 'scaled', so they wait for its chunks 0, 1 and 2
    assert smooth[1]["reads"] == [{"port": "x", "from": "scaled.y", "frames": [[7, 23]]}]
    assert smooth[1]["needs"] == ["scaled:0", "scaled:1", "scaled:2"]


def test_bench_command_prints_its_figures_as_json(capsys):
    """`dcsflow bench --quick --only NAME --json`: one benchmark, its figures and the machine."""
    assert cli.main(["bench", "--quick", "--only", "engine.noop_rerun", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (bench,) = out["benchmarks"]
    assert bench["name"] == "engine.noop_rerun" and out["machine"]["cores"] >= 1 and out["quick"] is True
    assert bench["figures"] and all(f["ok"] is True and f["target"] for f in bench["figures"])


def test_bench_figures_of_numpy_values_are_plain_json():
    """A benchmark that computes with NumPy gives a NumPy bool to compare with its target."""
    import numpy as np
    from dcsflow import at_least, at_most
    for f in (at_most("x", np.float64(0.5), 1.0, "s"), at_least("y", np.float32(2.0), 3.0, "ratio")):
        assert json.loads(json.dumps(f.to_json()))["ok"] in (True, False)
    count = at_most("frames", np.int64(3), 5, "frames").to_json()["value"]
    assert count == 3 and type(count) is int  # a count is written as 3, not 3.0


def test_the_suite_bench_reads_every_count_of_pytests_summary():
    """engine.test_suite's reading of pytest's last line: a failure or an error is counted, never
    lost among the passes, and a line without counts (pytest crashed) gives none."""
    from dcs_debug.bench_suite import pytest_counts
    assert pytest_counts("3 failed, 590 passed, 2 skipped, 1 error in 231.05s (0:03:51)") == {
        "failed": 3, "passed": 590, "skipped": 2, "error": 1}
    assert pytest_counts("595 passed, 4 errors in 230.00s") == {"passed": 595, "error": 4}
    assert pytest_counts("INTERNALERROR> Traceback (most recent call last):") == {}


def test_a_benchmark_runs_a_graph_through_the_driver_and_gets_its_summary(chain, capsys):
    """run_graph: the driver's RunSummary, outputs beside the store, the driver's options passed on
    (nothing printed on stdout); run_measured: the same in a fresh process, with its peak memory."""
    from dcsflow import MeasuredRun, RunSummary, run_graph, run_measured
    g, store, out = chain
    first = run_graph(g, store, until="mean")
    assert isinstance(first, RunSummary) and first.failed == 0
    assert first.nodes["mean"].ran == 6 and "csv" not in first.nodes  # --until mean: the csv not planned
    again = run_graph(g, store, force=("src",))
    assert again.nodes["src"].ran == 5 and again.nodes["scaled"].cached == 5 and again.nodes["csv"].ran == 1
    assert (store.parent / "out" / "csv.csv").exists() and capsys.readouterr().out == ""
    measured = run_measured(g, store.parent / "fresh.dcs", out)
    assert isinstance(measured, MeasuredRun) and measured.peak_mb > 10
    assert measured.summary.ran == first.ran + again.nodes["csv"].ran and (out / "csv.csv").exists()


def test_a_benchmark_graph_that_fails_is_an_error_naming_the_item(tmp_path):
    from dcsflow import run_graph
    g = write_graph(tmp_path, """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 20}}
  - {id: bad, type: debug.fail, params: {fail_at: [15]}, inputs: {x: src.y}}
""")
    with pytest.raises(RuntimeError, match=r"g\.yaml failed: bad frames 10-19: ValueError: asked to fail"):
        run_graph(g, tmp_path / "t.dcs")


def test_bench_without_json_reports_on_stdout(capsys):
    assert cli.main(["bench", "--quick", "--only", "engine.noop_rerun"]) == 0
    out = capsys.readouterr().out
    assert "bench engine.noop_rerun" in out and "ok  no-op rerun" in out



def test_status_remembers_the_output_folder_of_the_last_run(chain, capsys, monkeypatch, tmp_path):
    g, store, out = chain
    monkeypatch.chdir(tmp_path)  # where <graph stem>-out would be
    run_json(capsys, g, "--store", store, "--out", out)
    assert cli.main(["status", str(g), "--store", str(store), "--json"]) == 0
    assert all(s["stale"] == 0 for s in json.loads(capsys.readouterr().out).values())
    assert cli.main(["status", str(g), "--store", str(store), "--out", str(tmp_path / "elsewhere"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["csv"]["stale"] == 1  # told otherwise: its file is not there


def test_a_run_and_its_explain_remember_the_output_folder(chain, capsys, monkeypatch, tmp_path):
    g, store, out = chain
    monkeypatch.chdir(tmp_path)
    run_json(capsys, g, "--store", store, "--out", out)
    again = run_json(capsys, g, "--store", store, "--explain")  # no --out: the last run's folder
    assert again["ran"] == 0 and str(out.resolve()) in again["stderr"]
    assert not (tmp_path / f"{Path(g).stem}-out").exists()


def test_frames_says_which_whole_take_nodes_it_skips(chain, capsys):
    g, store, out = chain
    r = run_json(capsys, g, "--store", store, "--out", out, "--frames", "10:20")
    assert r["skipped"] == ["csv"] and "skipped: csv: they write files of the whole take" in r["stderr"]
    assert not (out / "csv.csv").exists()
    assert cli.main(["status", str(g), "--store", str(store), "--out", str(out), "--json"]) == 0
    csv_status = json.loads(capsys.readouterr().out)["csv"]
    assert csv_status["stale"] == 1 and "a run with --frames leaves out" in csv_status["reasons"][0]
    r = run_json(capsys, g, "--store", store, "--out", out)
    # the summary of docs/design.md, The command line, as it is without --frames
    assert "skipped" not in r and r["nodes"]["csv"]["ran"] == 1


def test_a_take_that_shrinks_and_grows_back_computes_the_frames_it_lost(tmp_path, capsys):
    """The frames past a shorter take go with the resize: when it grows back to its old length,
    the items holding them run again, not cached under their old keys (found by
    test_incremental_property: 11 frames, then 8, then 11)."""
    def graph(frames):
        return write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: 3
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 2}}}}
""")
    store = tmp_path / "s.dcs"
    first = run_json(capsys, graph(11), "--store", store, "--out", tmp_path / "out")
    want = np.asarray(zarr.open_group(str(store), mode="r")["nodes/src/y"])
    run_json(capsys, graph(8), "--store", store, "--out", tmp_path / "out")
    again = run_json(capsys, graph(11), "--store", store, "--out", tmp_path / "out")
    got = np.asarray(zarr.open_group(str(store), mode="r")["nodes/src/y"])
    assert first["ran"] == 4 and again["nodes"]["src"]["ran"] >= 2  # the item of frames 6-8 and that of 9-10
    assert np.array_equal(got, want) and np.abs(got[9:]).sum() > 0
