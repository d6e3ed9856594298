"""The Outward footprint: sequential forwards after an anchor frame and backwards before it,
restarting at keyframes; what each item reads, and what an edit reruns."""

import json

import numpy as np
import pytest
import zarr

from dcsflow import Outward
from dcsflow.engine import cli
from dcsflow.engine.journal import Journal
from conftest import DATA, write_graph

N, CHUNK, ANCHOR = 40, 5, 22


def test_reads_after_before_and_across_the_anchor():
    fp = Outward(ANCHOR)
    assert fp.reads(25, 30, N, []) == [range(22, 23), range(25, 30)]  # after: as Segmented from the anchor
    assert fp.carries_state(25, []) and not fp.carries_state(22, []) and not fp.carries_state(15, [])
    assert fp.reads(20, 25, N, []) == [range(20, 25)]  # the anchor's item: its own frames, both ways
    assert fp.reads(10, 15, N, []) == [range(10, 23)]  # before: every frame up to the anchor
    assert fp.reads(0, 5, N, [8]) == [range(0, 9)]  # ... or up to the keyframe its last frame's segment starts at
    assert fp.reads(5, 10, N, [8]) == [range(5, 23)]  # frame 9 is the anchor's
    assert fp.reads(30, 35, N, [27]) == [range(27, 28), range(30, 35)] and fp.carries_state(30, [27])
    assert not fp.carries_state(27, [27])
    assert not fp.separable and fp.describe() == "outward(22)"
    with pytest.raises(ValueError):
        Outward(-1)


def test_walks_run_from_the_segment_starts():
    fp = Outward(ANCHOR)
    assert fp.walks(20, 25, []) == [range(22, 19, -1), range(22, 25)]
    assert fp.walks(0, 5, [8]) == [range(8, -1, -1)]
    assert fp.walks(25, 30, []) == [range(25, 30)]
    assert Outward(0).walks(0, 5, []) == [range(0, 5)]  # anchor 0: Segmented's order


def _expected(x: np.ndarray, anchor: int, keys: set) -> np.ndarray:
    y = np.zeros_like(x)
    for f in range(anchor, len(x)):
        y[f] = x[f] if f == anchor or f in keys else y[f - 1] + x[f]
    for f in range(anchor - 1, -1, -1):
        y[f] = x[f] if f in keys else y[f + 1] + x[f]
    return y


def _run(capsys, g, store) -> dict:
    assert cli.main(["run", str(g), "--store", str(store), "--out", str(store.parent / "out"), "--json"]) == 0
    return json.loads(capsys.readouterr().out)["nodes"]["sum"]


@pytest.mark.parametrize("keyframes", [[], [8, 31]])
def test_an_edit_reruns_only_the_items_on_its_far_side_from_the_anchor(tmp_path, capsys, keyframes):
    g = write_graph(tmp_path, f"""\
dcsflow: 1
frame_chunk: {CHUNK}
plugins: [{DATA / 'plugins' / 'outward_sum.py'}]
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {N}, width: 2}}}}
  - {{id: sum, type: test.outward_sum, params: {{anchor: {ANCHOR}, keyframes: {keyframes}}}, inputs: {{x: src.y}}}}
""")
    store = tmp_path / "t.dcs"
    assert _run(capsys, g, store)["ran"] == N // CHUNK

    def arrays():
        root = zarr.open_group(str(store), mode="r")
        return root["nodes/src/y"][...], root["nodes/sum/y"][...]

    x, y = arrays()
    assert np.allclose(y, _expected(x, ANCHOR, set(keyframes)))
    journal = Journal(store / "_dcsflow")
    journal.set("debug", 12, "y", [5.0, 5.0])  # before the anchor
    r = _run(capsys, g, store)
    x2, y2 = arrays()
    assert np.allclose(y2, _expected(x2, ANCHOR, set(keyframes)))
    changed = sorted(set(np.flatnonzero((y2 != y).any(1))))
    far = 9 if keyframes else 0  # down to the keyframe below the edit (8), or frame 0
    assert changed == list(range(far, 13))
    assert r["ran"] == (2 if keyframes else 3)  # chunks 2, 1 (and 0 without the keyframe at 8)
    journal.set("debug", 33, "y", [5.0, 5.0])  # after it: that chunk and the next, carrying its state
    r = _run(capsys, g, store)
    x3, y3 = arrays()
    assert np.allclose(y3, _expected(x3, ANCHOR, set(keyframes)))
    assert sorted(set(np.flatnonzero((y3 != y2).any(1)))) == list(range(33, N))
    assert r["ran"] == 2
