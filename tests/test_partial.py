"""Items of separable footprints (local, window, reference) compute again only the frames whose
reads changed and keep the rest; the store is then the same as a clean run's, and a node whose
frames are coupled runs whole."""

import json

import numpy as np
import zarr

from dcsflow.engine import cli
from dcsflow.engine.footprint import Local, Reference, Segmented, Window, Whole
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store

from conftest import write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 30, width: 3}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}}
  - {id: smooth, type: debug.moving_average, params: {radius: 2}, inputs: {x: scaled.y}}
  - {id: rel, type: debug.relative, params: {reference: 3}, inputs: {x: smooth.y}}
  - {id: pts, type: debug.points, inputs: {x: smooth.y}}
  - {id: count, type: debug.count, inputs: {points: pts.points}}
"""
NODES = ("src", "scaled", "smooth", "rel", "count")


def _run(capsys, graph, store, *extra) -> tuple[dict, str]:
    code = cli.main(["run", str(graph), "--store", str(store), "--out", str(store) + "-out", "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out), captured.err


def _values(store) -> dict:
    root = zarr.open_group(str(store), mode="r")
    return {n: np.asarray(root[f"nodes/{n}/y"]) for n in NODES}


def _edit(store, frame: int, value) -> None:
    Journal(Store.create_or_open(str(store), 10).engine_dir).set("debug", frame, "y", value)


def test_an_edit_computes_only_the_frames_it_reaches(tmp_path, capsys):
    g = write_graph(tmp_path, GRAPH)
    _run(capsys, g, tmp_path / "inc.dcs")
    _edit(tmp_path / "inc.dcs", 14, [5.0, 6.0, 7.0])
    summary, explained = _run(capsys, g, tmp_path / "inc.dcs", "--explain")
    explain = [line for line in explained.splitlines() if line.startswith("explain: ")]
    # the edited frame first, alone, down the whole chain (``front``): what it reads is final
    first = {line.split(": ")[1] for line in explain if line.endswith("computing edited frames 14 alone first")}
    assert first == {f"{n} frames 10-19" for n in ("src", "scaled", "smooth", "rel", "pts")}  # count's frame 14 stands
    lines = {line.split(": ")[1]: line for line in explain if not line.endswith("alone first")}
    assert lines["src frames 10-19"].endswith("every frame whose reads changed was computed alone first: nothing left")
    assert lines["scaled frames 10-19"].endswith("computed alone first: nothing left")
    assert "computing frames 12-13, 15-16 again, keeping the other 6" in lines["smooth frames 10-19"]
    assert "computing frames 12-13, 15-16 again" in lines["pts frames 10-19"]  # a ragged output, merged
    assert "smooth frames 0-9" not in lines and "smooth frames 20-29" not in lines  # the halo of 2 stops short
    assert {n: summary["nodes"][n].get("partial", 0) for n in ("src", "scaled", "smooth", "pts", "count")} == \
        dict.fromkeys(("src", "scaled", "smooth", "pts", "count"), 1)
    # the reference frame is not among those changed: rel too runs only 12-16
    assert "computing frames 12-13, 15-16 again" in lines["rel frames 10-19"]

    _edit(tmp_path / "clean.dcs", 14, [5.0, 6.0, 7.0])
    _run(capsys, g, tmp_path / "clean.dcs")
    inc, clean = _values(tmp_path / "inc.dcs"), _values(tmp_path / "clean.dcs")
    for n in NODES:
        assert np.array_equal(inc[n], clean[n]), n
    again, _ = _run(capsys, g, tmp_path / "inc.dcs")
    assert again["ran"] == 0  # the merged items are recorded as whole items


def test_a_change_at_the_reference_frame_reruns_every_frame(tmp_path, capsys):
    g = write_graph(tmp_path, GRAPH)
    _run(capsys, g, tmp_path / "s.dcs")
    _edit(tmp_path / "s.dcs", 3, [1.0, 1.0, 1.0])
    _, explained = _run(capsys, g, tmp_path / "s.dcs", "--explain")
    rel = [line for line in explained.splitlines() if line.startswith("explain: rel frames")
           and not line.endswith("alone first")]
    # frame 3 is every frame's reference: each frame computed again, but frame 3 itself, computed first alone
    assert len(rel) == 3 and rel[0].endswith("computing frames 0-2, 4-9 again, keeping the other 1")
    assert not any("keeping" in line for line in rel[1:])


def test_coupled_and_stateful_footprints_are_not_separable():
    assert Local().separable and Window(3).separable and Reference((0,)).separable
    assert not Window(3, coupled=True).separable and not Segmented().separable and not Whole().separable
    assert Window(2).affected(range(10, 20), {14}, 30, []) == [12, 13, 14, 15, 16]
    assert Window(2).affected(range(10, 20), {29}, 30, []) == []
    assert Reference((3,)).affected(range(10, 20), {3}, 30, []) == list(range(10, 20))


FILES_GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {id: src, type: debug.ramp, params: {frames: 30, width: 3}}
  - {id: scaled, type: debug.scale, inputs: {x: src.y}}
  - {id: files, type: debug.frame_files, inputs: {x: scaled.y}}
"""


def _file_times(out) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (out / "files").iterdir()}


def test_a_whole_exporter_keeps_the_files_of_frames_that_did_not_change(tmp_path, capsys):
    """An edit of frame 12: the exporter runs (it is whole) and writes frame 12's file again, keeping
    the other 29 untouched; a kept file changed by hand is written again; a param change writes all."""
    g = write_graph(tmp_path, FILES_GRAPH)
    store, out = tmp_path / "t.dcs", tmp_path / "t.dcs-out"
    _run(capsys, g, store)
    first = _file_times(out)
    Journal(Store.open(str(store)).engine_dir).set("debug", 12, "y", [5.0, 5.0, 5.0])
    summary, _ = _run(capsys, g, store)
    assert summary["nodes"]["files"]["ran"] == 1
    after = _file_times(out)
    assert [n for n in first if after[n] != first[n]] == ["000012.txt"]
    assert (out / "files" / "000012.txt").read_text().split() == [repr(5.0 * 2.0)] * 3

    (out / "files" / "000003.txt").write_text("changed by hand\n")
    Journal(Store.open(str(store)).engine_dir).set("debug", 20, "y", [7.0, 7.0, 7.0])
    _run(capsys, g, store)
    assert (out / "files" / "000003.txt").read_text() != "changed by hand\n"
    again = _file_times(out)
    assert sorted(n for n in after if again[n] != after[n]) == ["000003.txt", "000020.txt"]

    g2 = write_graph(tmp_path, FILES_GRAPH.replace("{x: src.y}}", "{x: src.y}, params: {factor: 3.0}}"), "g2.yaml")
    _run(capsys, g2, store)
    assert all(t != again[n] for n, t in _file_times(out).items())
