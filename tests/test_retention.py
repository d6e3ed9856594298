"""Intermediates (keep: false): their per-frame outputs leave the store once what reads them is
done, reads of them are errors, and a rerun that needs them computes them again first, giving the
same bytes downstream as a store that kept everything."""

import json
import re

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.engine.errors import StoreError
from dcsflow.engine.store import Store

from conftest import write_graph
from test_engine import CHAIN

INTERMEDIATES = ("scaled", "acc", "pts")  # dense with a halo read, segmented, ragged


def _dropping(text: str) -> str:
    for node in INTERMEDIATES:
        text = text.replace(f"{{id: {node}, ", f"{{id: {node}, keep: false, ")
    return text


def _run(capsys, graph, store, out, *extra) -> dict:
    code = cli.main(["run", str(graph), "--store", str(store), "--out", str(out), "--json", *extra])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def _kept(store) -> dict:
    st = Store.open(str(store), "r")
    out = {f"{n}/y": st.read_frames(n, "y", range(0, 45)) for n in ("src", "smooth", "count")}
    return out | {"mean/mean": np.asarray(st.read_static("mean", "mean"))}


def _size(store) -> int:
    return sum(f.stat().st_size for f in store.rglob("*") if f.is_file())


@pytest.fixture
def both(tmp_path):
    """The engine's chain twice: as it is, and with three intermediates dropped."""
    (tmp_path / "all").mkdir()
    (tmp_path / "some").mkdir()
    return (write_graph(tmp_path / "all", CHAIN), write_graph(tmp_path / "some", _dropping(CHAIN)), tmp_path)


def test_intermediates_go_once_read_and_the_rest_is_the_same(both, capsys):
    full, some, tmp = both
    _run(capsys, full, tmp / "all.dcs", tmp / "all_out")
    first = _run(capsys, some, tmp / "some.dcs", tmp / "some_out")
    assert {n: first["nodes"][n].get("dropped") for n in INTERMEDIATES} == {"scaled": 5, "acc": 5, "pts": 5}
    assert all("dropped" not in first["nodes"][n] for n in ("src", "smooth", "count", "mean"))
    for k, v in _kept(tmp / "all.dcs").items():
        assert np.array_equal(_kept(tmp / "some.dcs")[k], v), k
    assert (tmp / "all_out" / "csv.csv").read_bytes() == (tmp / "some_out" / "csv.csv").read_bytes()
    assert _size(tmp / "some.dcs") < _size(tmp / "all.dcs")

    store = Store.open(str(tmp / "some.dcs"), "r")
    assert store.dropped("scaled", "y") == [(0, 45)] and store.dropped("pts", "points") == [(0, 45)]
    assert not list((tmp / "some.dcs" / "nodes" / "pts" / "points").glob("c0*"))
    with pytest.raises(StoreError, match=r"node 'scaled' output 'y', frames 10-19: dropped"):
        store.read_frames("scaled", "y", range(10, 20))
    assert zarr.open_group(str(tmp / "some.dcs"), mode="r")["nodes/acc/y"].attrs["dcsflow_dropped"] == [[0, 45]]

    again = _run(capsys, some, tmp / "some.dcs", tmp / "some_out")
    assert again["ran"] == 0 and all("recomputed" not in n for n in again["nodes"].values())


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_a_rerun_that_reads_dropped_frames_computes_them_again(both, capsys, executor):
    full, some, tmp = both
    _run(capsys, full, tmp / "all.dcs", tmp / "all_out")
    _run(capsys, some, tmp / "some.dcs", tmp / "some_out")
    for g in (full, some):  # the smoothing changes: it reads the dropped 'scaled' again
        g.write_text(g.read_text().replace("radius: 3", "radius: 2"))
    _run(capsys, full, tmp / "all.dcs", tmp / "all_out")
    code = cli.main(["run", str(some), "--store", str(tmp / "some.dcs"), "--out", str(tmp / "some_out"), "--json",
                     "--explain", "--executor", executor, "--workers", "2"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    rerun = json.loads(captured.out.strip().splitlines()[-1])
    assert rerun["nodes"]["scaled"]["recomputed"] == 5 and rerun["nodes"]["scaled"]["ran"] == 0
    assert "scaled frames 0-9: computed again for smooth frames 0-9 (its outputs were dropped" in captured.err
    assert rerun["nodes"]["scaled"]["dropped"] == 5  # and gone again once read
    for k, v in _kept(tmp / "all.dcs").items():
        assert np.array_equal(_kept(tmp / "some.dcs")[k], v), k
    assert (tmp / "all_out" / "csv.csv").read_bytes() == (tmp / "some_out" / "csv.csv").read_bytes()


def test_a_change_downstream_of_the_kept_outputs_recomputes_nothing_dropped(both, capsys):
    _, some, tmp = both
    _run(capsys, some, tmp / "some.dcs", tmp / "out")
    some.write_text(some.read_text().replace("frames: [0, 9]", "frames: [0, 19]"))
    rerun = _run(capsys, some, tmp / "some.dcs", tmp / "out")
    assert rerun["nodes"]["mean"]["ran"] >= 1
    assert all("recomputed" not in n for n in rerun["nodes"].values()), rerun["nodes"]


def test_repair_counts_dropped_frames_as_no_damage(both, capsys):
    _, some, tmp = both
    _run(capsys, some, tmp / "some.dcs", tmp / "out")
    repaired = _run(capsys, some, tmp / "some.dcs", tmp / "out", "--repair")
    assert repaired["repaired"] == [] and repaired["ran"] == 0


def test_keep_must_be_true_or_false(tmp_path, capsys):
    g = write_graph(tmp_path, CHAIN.replace("{id: acc, ", "{id: acc, keep: 3, "))
    assert cli.main(["validate", str(g)]) == 2
    err = capsys.readouterr().err
    assert "'keep' = 3 must be true or false" in err and f"{g.name}:7" in err, err


def test_gc_drops_what_a_graph_marks_after_the_run_and_status_says_so(both, capsys):
    full, some, tmp = both
    _run(capsys, full, tmp / "all.dcs", tmp / "out")  # run with everything kept
    before = _size(tmp / "all.dcs")
    assert cli.main(["gc", str(tmp / "all.dcs")]) == 0  # its own graph keeps everything
    assert "nothing to drop" in capsys.readouterr().out and _size(tmp / "all.dcs") == before
    assert cli.main(["gc", str(tmp / "all.dcs"), "--graph", str(some)]) == 0
    out = capsys.readouterr().out
    assert "gc: 15 items dropped" in out and "scaled: 5 items dropped" in out, out
    assert _size(tmp / "all.dcs") < before
    assert cli.main(["status", str(some), "--store", str(tmp / "all.dcs"), "--out", str(tmp / "out"), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["scaled"]["dropped"] == 5 and status["scaled"]["stale"] == 0 and status["smooth"]["dropped"] == 0
    again = _run(capsys, some, tmp / "all.dcs", tmp / "out")
    assert again["ran"] == 0
    assert cli.main(["gc", str(tmp / "nowhere.dcs")]) == 2
    assert "nowhere.dcs is not a dcsflow store" in capsys.readouterr().err


def test_an_overlay_may_say_keep(tmp_path):
    import dcsflow
    write_graph(tmp_path, _dropping(CHAIN), "base.yaml")
    overlay = write_graph(tmp_path, "dcsflow: 1\nextends: base.yaml\noverride:\n  acc: {keep: true}\n  smooth: {keep: false}\n",
                          "overlay.yaml")
    keep = {n: b.decl.keep for n, b in dcsflow.load_graph(overlay).nodes.items()}
    assert keep == {"src": True, "scaled": False, "smooth": False, "acc": True, "pts": False, "count": True,
                    "mean": True, "csv": True}


def test_a_dropped_item_that_fails_to_come_back_fails_what_reads_it_by_name(both, capsys, monkeypatch):
    from dcs_debug.local import Scale
    _, some, tmp = both
    _run(capsys, some, tmp / "some.dcs", tmp / "out")
    some.write_text(some.read_text().replace("radius: 3", "radius: 2"))

    def broken(self, ctx):  # the same node, version and params, failing this time (a lost mount, say)
        raise OSError("the take folder is gone")

    monkeypatch.setattr(Scale, "compute", broken)
    code = cli.main(["run", str(some), "--store", str(tmp / "some.dcs"), "--out", str(tmp / "out"), "--json",
                     "--keep-going"])
    captured = capsys.readouterr()
    assert code == 1
    summary = json.loads(captured.out)
    assert summary["nodes"]["scaled"]["failed"] == 0 and summary["nodes"]["smooth"]["failed"] == 5
    assert "failed: scaled frames 0-9: OSError: the take folder is gone" in captured.err, captured.err
    # smooth's first item reads scaled's first two (a halo): it names whichever failed first
    assert re.search(r"failed: smooth frames 0-9: reads scaled frames (0-9|10-19), whose dropped outputs could not be "
                     r"computed again", captured.err), captured.err
    assert Store.open(str(tmp / "some.dcs"), "r").dropped("scaled", "y") == [(0, 45)]  # still marked: not zeros
