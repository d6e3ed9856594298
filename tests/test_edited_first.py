"""The edited frames first (dcsflow.engine.front): after an edit each node's output at the edited
frame is computed alone, ahead of the items holding it, as far down the graph as what it reads
is final; then the rest of the run. At that moment the frame already holds what the run ends
with; the store ends as a clean run's; a failure or an interruption in between loses nothing."""

import numpy as np
import pytest

import dcsflow
from dcsflow import Journal, Store
from dcsflow.engine import driver

from conftest import store_arrays, write_graph

#: src reads the edits; acc (sequential) restarts at an edited frame, so the frames after it change;
#: smooth reads acc's neighbours (window 2), so it waits for them; late reads acc at its own frame
GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: 40, width: 3}}}}
  - {{id: scaled, type: debug.scale, inputs: {{x: src.y}}}}
  - {{id: acc, type: debug.cumulative, params: {{keyframes: [0]}}, inputs: {{x: scaled.y}}}}
  - {{id: late, type: debug.fail, inputs: {{x: acc.y}}, params: {{fail_at: {fail_at}, flaky: {flaky}}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 2}}, inputs: {{x: late.y}}}}
  - {{id: total, type: debug.summary, inputs: {{x: smooth.y}}}}
"""


def _graph(tmp, fail_at=(), flaky=None):
    flaky = "null" if flaky is None else str(flaky)
    return dcsflow.load_graph(write_graph(tmp, GRAPH.format(fail_at=list(fail_at), flaky=flaky)))


def _edit(store, frame=24, value=(9.0, 8.0, 7.0)):
    Journal(Store.open(str(store)).engine_dir).set("debug", frame, "y", list(value))


def _frame(store, frame) -> dict[str, np.ndarray]:
    return {k: v[frame].copy() for k, v in store_arrays(store).items() if v.ndim == 2 and v.shape[0] == 40}


def _clean(tmp_path, frame=24):
    """A store run from scratch with the edit."""
    clean = tmp_path / "clean.dcs"
    dcsflow.run(_graph(tmp_path), str(clean), str(clean) + "-out", progress=False)
    _edit(clean, frame)
    dcsflow.run(_graph(tmp_path), str(clean), str(clean) + "-out", progress=False)
    return store_arrays(clean)


def test_the_edited_frame_is_final_before_any_item_starts(tmp_path):
    store = tmp_path / "s.dcs"
    dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False)
    _edit(store)
    seen, events = {}, []

    def on_event(event):
        events.append(event)
        if event.kind == driver.EDITED_FRAMES_FIRST:
            seen.update(_frame(store, 24))

    summary = dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False, on_event=on_event)
    assert events[0].kind == driver.EDITED_FRAMES_FIRST and events[0].frames == (24,)
    # down to late, whose frame reads acc's own; smooth reads late's neighbours, which change: it waits
    assert {n: s.first for n, s in summary.nodes.items() if s.first} == {"src": 1, "scaled": 1, "acc": 1, "late": 1}
    final, clean = store_arrays(store), _clean(tmp_path)
    for key in ("nodes/src/y", "nodes/scaled/y", "nodes/acc/y", "nodes/late/y"):
        assert np.array_equal(seen[key], final[key][24]) and np.array_equal(final[key], clean[key]), key
    assert not np.array_equal(seen["nodes/smooth/y"], final["nodes/smooth/y"][24])  # the run's, after
    assert final.keys() == clean.keys() and all(np.array_equal(final[k], clean[k]) for k in final)
    # of the items holding frame 24, those of a separable footprint computed nothing of it again
    assert summary.nodes["src"].partial == summary.nodes["scaled"].partial == 1
    again = dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False)
    assert again.ran == 0


def test_a_failure_computing_a_frame_alone_leaves_the_item_to_the_run(tmp_path):
    store, flaky = tmp_path / "s.dcs", tmp_path / "flaky.txt"
    dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False)
    _edit(store)
    said = []
    summary = dcsflow.run(_graph(tmp_path, fail_at=(24,), flaky=flaky), str(store), str(store) + "-out",
                          progress=False, warn=said.append)
    assert any("late frames 20-29: computing edited frames 24 alone failed (ValueError: asked to fail at "
               "frames [24])" in s for s in said), said
    assert summary.failed == 0 and summary.nodes["late"].first == 0 and summary.nodes["acc"].first == 1
    final, clean = store_arrays(store), _clean(tmp_path)
    assert all(np.array_equal(final[k], clean[k]) for k in clean)


def test_an_interruption_after_the_edited_frames_loses_nothing(tmp_path):
    store = tmp_path / "s.dcs"
    dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False)
    _edit(store)

    def interrupt(event):
        if event.kind == driver.EDITED_FRAMES_FIRST:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False, on_event=interrupt)
    status = dcsflow.status(_graph(tmp_path), str(store), str(store) + "-out")
    assert status["acc"].stale == 2 and status["src"].stale == 1  # acc 20-29 and 30-39; src 20-29 is a part
    summary = dcsflow.run(_graph(tmp_path), str(store), str(store) + "-out", progress=False)
    assert summary.nodes["src"].first == 0  # it stands: the frame is not computed again
    final, clean = store_arrays(store), _clean(tmp_path)
    assert all(np.array_equal(final[k], clean[k]) for k in clean)
