"""A segmented node may end its segment (ctx.end_segment): the items after it then read no
keyframe before them, so an edit's rerun stops where the node says its correction rejoined; the
store stays the same as a clean run's."""

import json

import numpy as np
import zarr

from dcsflow.engine import cli
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store

from conftest import write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 60, width: 3}}
  - {id: two, type: debug.scale, params: {factor: 2.0}, inputs: {x: src.y}}
  - {id: dec, type: debug.decay, inputs: {x: two.y}}
  - {id: sq, type: debug.square, inputs: {x: dec.y}}
"""


def _run(capsys, graph, store, *extra) -> tuple[dict, list[str]]:
    code = cli.main(["run", str(graph), "--store", str(store), "--out", str(store) + "-out", "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out), captured.err.splitlines()


def _y(store) -> dict:
    root = zarr.open_group(str(store), mode="r")
    return {n: np.asarray(root[f"nodes/{n}/y"]) for n in ("dec", "sq")}


def _journal(store) -> Journal:
    return Journal(Store.create_or_open(str(store), 10).engine_dir)


def test_the_rerun_stops_where_the_correction_rejoins(tmp_path, capsys):
    g = write_graph(tmp_path, GRAPH)
    _run(capsys, g, tmp_path / "inc.dcs")
    before = _y(tmp_path / "inc.dcs")
    _journal(tmp_path / "inc.dcs").set("debug", 14, "y", [9.0, 9.0, 9.0])
    summary, explained = _run(capsys, g, tmp_path / "inc.dcs", "--explain")
    after = _y(tmp_path / "inc.dcs")
    changed = np.flatnonzero((after["dec"] != before["dec"]).any(1))
    assert changed[0] == 14 and 20 <= changed[-1] < 30  # the offset of ~8 halves under 0.01 within 10 frames
    assert summary["nodes"]["dec"] == {"ran": 2, "cached": 4, "failed": 0, "first": 1,  # the edited frame alone first
                                       "seconds": summary["nodes"]["dec"]["seconds"]}
    assert any(f"dec frames 20-29: ended its segment at frame {changed[-1] + 1}" in line for line in explained)
    assert summary["nodes"]["sq"]["ran"] == 2 and summary["nodes"]["sq"]["partial"] == 2

    _journal(tmp_path / "clean.dcs").set("debug", 14, "y", [9.0, 9.0, 9.0])
    _run(capsys, g, tmp_path / "clean.dcs")
    clean = _y(tmp_path / "clean.dcs")
    for n in clean:
        assert np.array_equal(after[n], clean[n]), n

    _journal(tmp_path / "inc.dcs").undo()
    undone, _ = _run(capsys, g, tmp_path / "inc.dcs")
    assert undone["nodes"]["dec"]["cached"] == 4
    for n, v in _y(tmp_path / "inc.dcs").items():
        assert np.array_equal(v, before[n]), n


def test_a_correction_that_never_rejoins_runs_to_the_end(tmp_path, capsys):
    g = write_graph(tmp_path, GRAPH.replace("debug.decay,", "debug.decay, params: {tolerance: 1.0e-9},"))
    _run(capsys, g, tmp_path / "s.dcs")
    _journal(tmp_path / "s.dcs").set("debug", 14, "y", [1.0e6, 1.0e6, 1.0e6])
    summary, _ = _run(capsys, g, tmp_path / "s.dcs")
    assert summary["nodes"]["dec"]["ran"] == 5  # 10-19 to 50-59: 2^-45 * 1e6 is still over 1e-9
