"""Warnings stay with the work item that raised them: kept in the store beside its digests, shown
again by every run that reuses the item, by `status`, `dcsflow warnings` and the mark-up page,
until a run of the item no longer raises them."""

import json

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.engine.journal import Journal
from dcsflow.engine.manifest import Manifest, segment_names
from dcsflow.engine.store import Store
from dcsflow.engine.warnings_record import RecordedWarning, checked
from conftest import DATA, tree_state, write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: 25, width: 2}}}}
  - {{id: check, type: debug.warn, params: {{warn_at: {warn_at}, item_warning: {item}}}, inputs: {{x: src.y}}}}
"""


def _graph(tmp_path, warn_at=(3, 17), item=False):
    return write_graph(tmp_path, GRAPH.format(warn_at=list(warn_at), item=str(item).lower()))


def _cli(capsys, *args) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _run(capsys, graph, store, *extra) -> tuple[dict, str]:
    code, out, err = _cli(capsys, "run", graph, "--store", store, "--out", str(store) + "-out", "--json", *extra)
    assert code == 0, err
    return json.loads(out), err


def _recorded(capsys, store, *extra) -> list[dict]:
    code, out, err = _cli(capsys, "warnings", store, "--json", *extra)
    assert code == 0, err
    return json.loads(out)


@pytest.fixture
def warned(tmp_path, capsys):
    """A take whose 'check' node warned about frames 3 and 17, run once."""
    g, store = _graph(tmp_path), tmp_path / "w.dcs"
    first, err = _run(capsys, g, store)
    return g, store, first, err


def test_a_warning_is_printed_kept_and_shown_again_by_a_cached_rerun(warned, capsys):
    g, store, first, err = warned
    assert "warning: check frames 0-9: frame 3: asked to warn here" in err
    assert "warning: check frames 10-19: frame 17: asked to warn here" in err
    assert "recorded warnings" not in err  # nothing was reused
    assert all(w["new"] for w in first["warnings"]) and len(first["warnings"]) == 2

    again, err = _run(capsys, g, store)
    assert again["ran"] == 0 and again["cached"] == first["ran"]
    assert "recorded warnings (2, raised when the items this run reused last ran):" in err
    assert "  check frames 0-9: frame 3: asked to warn here: the first value is" in err
    assert "  check frames 10-19: frame 17: asked to warn here" in err
    src = Store.open(str(store), "r").read_frames("src", "y", range(25))
    by_frame = {w["frame"]: w for w in again["warnings"]}
    assert set(by_frame) == {3, 17} and not any(w["new"] for w in again["warnings"])
    w3 = by_frame[3]
    assert (w3["node"], w3["item"], w3["chunk"], w3["frames"]) == ("check", "check frames 0-9", 0, [0, 10])
    assert w3["text"] == f"asked to warn here: the first value is {src[3, 0]:.3f}"
    assert w3["values"]["first"] == pytest.approx(src[3, 0]) and w3["values"]["values"] == pytest.approx(src[3])
    assert by_frame[17]["frames"] == [10, 20]


def test_status_counts_them_per_node_and_its_json_lists_them(warned, capsys):
    g, store, _, _ = warned
    code, out, _ = _cli(capsys, "status", g, "--store", store)
    assert code == 0
    rows = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    assert "fresh, 2 warnings" in rows["check"] and "warning" not in rows["src"]
    assert f"dcsflow warnings {store}" in out
    code, out, _ = _cli(capsys, "status", g, "--store", store, "--json")
    nodes = json.loads(out)
    assert "warnings" not in nodes["src"]
    assert [(w["item"], w["frame"]) for w in nodes["check"]["warnings"]] == [("check frames 0-9", 3),
                                                                            ("check frames 10-19", 17)]
    assert all(set(w) == {"node", "item", "chunk", "frames", "frame", "text", "values"} for w in nodes["check"]["warnings"])


def test_the_warnings_command_lists_them_all_or_one_node_s(warned, capsys):
    _, store, _, _ = warned
    code, out, _ = _cli(capsys, "warnings", store)
    lines = out.splitlines()
    assert code == 0 and len(lines) == 3
    assert lines[0].startswith("check frames 0-9: frame 3: asked to warn here") and '"first":' in lines[0]
    assert lines[-1] == f"2 warnings recorded with its items in {store}"
    assert [w["frame"] for w in _recorded(capsys, store, "--node", "check")] == [3, 17]
    assert _recorded(capsys, store, "--node", "src") == []
    before = tree_state(store)
    code, out, err = _cli(capsys, "warnings", store, "--node", "chek")
    assert code == 2 and out == ""
    assert "--node chek" in err and "nodes: check, src" in err and "Traceback" not in err
    code, _, err = _cli(capsys, "warnings", store.parent / "nowhere.dcs")
    assert code == 2 and "nowhere.dcs" in err and "Traceback" not in err
    assert tree_state(store) == before  # only read


def test_they_are_in_the_manifest_s_compacted_log_and_reading_them_writes_nothing(warned, capsys):
    _, store, _, _ = warned
    engine_dir = Store.open(str(store)).engine_dir
    (segment,) = segment_names(engine_dir)  # the run compacted the log as it ended
    done = [json.loads(line) for line in (store / "_dcsflow" / "manifest" / segment).read_text().splitlines()]
    kept = {r["chunk"]: r["warnings"] for r in done if r["t"] == "done" and r["node"] == "check" and "warnings" in r}
    assert {c: [w["frame"] for w in ws] for c, ws in kept.items()} == {0: [3], 1: [17]}
    assert not any("warnings" in r for r in done if r.get("node") == "src")  # none: no field
    before = _recorded(capsys, store)
    with pytest.raises(RuntimeError, match="read_only"):  # what the readers of warnings open records nothing
        Manifest(engine_dir, read_only=True).invalidate([("check", 0)])
    assert _recorded(capsys, store) == before and segment_names(engine_dir) == (segment,)


def test_a_rerun_that_no_longer_warns_clears_them(warned, capsys, tmp_path):
    g, store, _, _ = warned
    g = _graph(tmp_path, warn_at=(17,))
    rerun, err = _run(capsys, g, store)
    assert rerun["nodes"]["check"]["ran"] == 3 and "recorded warnings" not in err
    assert [w["frame"] for w in rerun["warnings"]] == [17]
    assert [w["frame"] for w in _recorded(capsys, store)] == [17]
    g = _graph(tmp_path, warn_at=())
    rerun, err = _run(capsys, g, store)
    assert "warnings" not in rerun and "warning:" not in err
    assert _recorded(capsys, store) == []
    again, err = _run(capsys, g, store)
    assert again["ran"] == 0 and "warnings" not in again and "recorded warnings" not in err
    code, out, _ = _cli(capsys, "status", g, "--store", store)
    assert "warning" not in out


def test_a_partly_recomputed_item_keeps_the_warnings_of_the_frames_it_kept(tmp_path, capsys):
    g, store = _graph(tmp_path, warn_at=(13, 17), item=True), tmp_path / "p.dcs"
    _run(capsys, g, store)
    Journal(Store.open(str(store)).engine_dir).set("debug", 17, "y", [5.0, 6.0])  # only frame 17 changes
    rerun, err = _run(capsys, g, store)
    assert rerun["nodes"]["check"]["partial"] == 1
    new = {(w["frame"], w["text"]) for w in rerun["warnings"] if w["new"] and w["item"] == "check frames 10-19"}
    assert new == {(17, "asked to warn here: the first value is 5.000"), (None, "asked to warn about frames 17-17")}
    kept = [w for w in rerun["warnings"] if not w["new"] and w["item"] == "check frames 10-19"]
    assert [w["frame"] for w in kept] == [13]  # frame 13 was kept as stored, and its warning with it
    assert "  check frames 10-19: frame 13: asked to warn here" in err
    stored = [(w["frame"], w["text"]) for w in _recorded(capsys, store, "--node", "check") if w["chunk"] == 1]
    assert sorted(stored, key=str) == sorted([(13, kept[0]["text"]), *new], key=str)


def test_the_mark_up_take_gives_each_frame_its_warnings(tmp_path, capsys):
    """The page's landmarks of a frame carry the warnings about it (a frame without a scan)."""
    from dcs_markup.take import MarkupTake
    g = write_graph(tmp_path, f"""\
dcsflow: 1
plugins: [{DATA / 'plugins' / 'gappy_scans.py'}]
nodes:
  - {{id: scans, type: test.gappy_scans, params: {{frames: 4, gap: 2}}}}
  - {{id: place, type: landmarks.place, inputs: {{scan: scans.scan}}}}
  - {{id: project, type: landmarks.project, inputs: {{scan: scans.scan, start: place.keyframe}}}}
""")
    _run(capsys, g, tmp_path / "m.dcs")
    take = MarkupTake(str(tmp_path / "m.dcs"))
    got = take.landmarks(2)
    assert got["landmarks"] and [(w["node"], w["item"], w["frame"]) for w in got["warnings"]] == \
        [("project", "project frames 0-3", 2)]
    assert got["warnings"][0]["text"].startswith("the scan is empty")
    assert take.landmarks(1)["warnings"] == []
    _page_shows_the_warning_on_frame_2_only(take)


def _page_shows_the_warning_on_frame_2_only(take) -> None:
    """The page itself, in Chromium: the warnings strip lists frame 2's warning there and is hidden
    on frame 1."""
    import threading
    from dcs_markup import browser
    from dcs_markup.server import MarkupServer
    server = MarkupServer(take, port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with browser.page(server.url) as pg:
            for frame, shown in ((2, True), (1, False)):
                pg.evaluate(f"window.markup.goto({frame}, false)")
                browser.wait_loaded(pg, frame)
                strip = pg.evaluate("[document.getElementById('warnings').hidden, "
                                    "document.getElementById('warnings').textContent]")
                assert strip[0] == (not shown), (frame, strip)
                assert ("project frames 0-3: the scan is empty" in strip[1]) == shown, (frame, strip)
    finally:
        server.shutdown()
        server.server_close()


def test_a_warning_about_no_frame_concerns_each_frame_its_item_computed():
    of_item = RecordedWarning("check", 1, (10, 20), checked("drifts", None, {}, 25))
    assert [f for f in range(25) if of_item.concerns(f)] == list(range(10, 20))
    of_static = RecordedWarning("place", -1, (0, 25), checked("no face", None, {}, 25))
    assert of_static.item() == "place (static)" and not any(of_static.concerns(f) for f in range(25))
    named = RecordedWarning("place", -1, (0, 25), checked("no face", 4, {}, 25))
    assert [f for f in range(25) if named.concerns(f)] == [4]


def test_ctx_warn_checks_what_it_is_given():
    w = checked("far", np.int64(3), {"rms": np.float32(1.5), "xyz": np.zeros(2), "bad": float("nan")}, 10)
    assert (w.frame, w.values) == (3, {"rms": 1.5, "xyz": [0.0, 0.0], "bad": None})
    assert json.loads(json.dumps(w.to_json())) == {"text": "far", "frame": 3, "values": w.values}
    with pytest.raises(ValueError, match="frame 10 is not one of the take's"):
        checked("far", 10, None, 10)
    with pytest.raises(TypeError, match="must be a string"):
        checked(3, None, None, 10)
    with pytest.raises(TypeError, match="values must be a dict"):
        checked("far", None, [1], 10)
    with pytest.raises(TypeError, match="value 'when' is a"):
        checked("far", None, {"when": object()}, 10)


def test_placement_checks_that_fail_are_recorded_with_what_they_measured(tmp_path, capsys):
    """landmarks.place on a scan with no face: its failed checks are a warning of its static item,
    about the frame it placed on, with the checks' values."""
    from test_placement import _scan_graph, _sphere
    g, store = _scan_graph(tmp_path, *_sphere()), tmp_path / "p.dcs"
    _run(capsys, g, store)
    again, err = _run(capsys, g, store)
    assert "  place (static): frame 0: the placement cannot be trusted (confidence 0)" in err
    found = [w for w in again["warnings"] if w["node"] == "place" and "cannot be trusted" in w["text"]]
    assert len(found) == 1, again["warnings"]
    (w,) = found
    assert w["chunk"] == -1 and w["frame"] == 0 and w["values"]["failed"]
    assert {"face_on_scan", "landmarks_on_scan", "identity_rms", "fit_rms_mm"} <= set(w["values"])
    keyframe = Store.open(str(store), "r").root["nodes/place/keyframe"].attrs["value"]
    assert keyframe["checks"]["failed"] == w["values"]["failed"]


def test_a_dropped_item_computed_again_reports_its_warnings_as_new_once(tmp_path, capsys):
    """'check' keeps no outputs (keep: false); a downstream change makes it compute again: its
    warnings are this run's, listed once, not also as reused."""
    text = GRAPH.format(warn_at=[3], item="false").replace("inputs: {x: src.y}}", "inputs: {x: src.y}, keep: false}")
    after = "  - {id: after, type: debug.scale, params: {factor: FACTOR}, inputs: {x: check.y}}\n"
    store = tmp_path / "d.dcs"
    _run(capsys, write_graph(tmp_path, text + after.replace("FACTOR", "2.0")), store)
    again, _ = _run(capsys, write_graph(tmp_path, text + after.replace("FACTOR", "3.0")), store)
    frames = [(w["frame"], w["new"]) for w in again["warnings"] if w["node"] == "check"]
    assert frames == [(3, True)], again["warnings"]
