"""A run after a journal edit starts the items nearest the edited frames first (then in plan
order, whole-take items last) and says when the edited frames' outputs are complete; an edit made
while a run goes on takes over the work still pending, and nothing is computed twice for the same
inputs."""

import json
import time
from types import SimpleNamespace

import numpy as np

import dcsflow
from dcsflow import Journal, Store
from dcsflow.engine import cli, driver, plan as plan_mod
from dcsflow.engine.journal import Journal as EngineJournal
from dcsflow.engine.manifest import Manifest

from conftest import store_arrays, write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 10
nodes:
  - {{id: src, type: debug.ramp, params: {{frames: {frames}, width: 3, cost_ms: {cost}}}}}
  - {{id: scaled, type: debug.scale, inputs: {{x: src.y}}, params: {{cost_ms: {cost}}}}}
  - {{id: smooth, type: debug.moving_average, params: {{radius: 2, cost_ms: {cost}}}, inputs: {{x: scaled.y}}}}
  - {{id: acc, type: debug.cumulative, params: {{keyframes: [0, 50], cost_ms: {cost}}}, inputs: {{x: smooth.y}}}}
  - {{id: both, type: debug.add, inputs: {{a: acc.y, b: scaled.y}}, params: {{cost_ms: {cost}}}}}
  - {{id: total, type: debug.summary, inputs: {{x: both.y}}}}
"""


def _graph(tmp, cost=0, frames=100, name="g.yaml"):
    return dcsflow.load_graph(write_graph(tmp, GRAPH.format(cost=cost, frames=frames), name))


def _run(g, store, **options) -> tuple[driver.RunSummary, list[driver.RunEvent]]:
    events = []
    summary = dcsflow.run(g, str(store), str(store) + "-out", progress=False,
                          on_event=options.pop("on_event", events.append), **options)
    return summary, events


def _edit(store, frame, value=(9.0, 9.0, 9.0)):
    """A landmark-style edit through the Journal API, as `dcsflow landmarks edit` makes one."""
    Journal(Store.open(str(store)).engine_dir).set("debug", frame, "y", list(value))


def _started(events) -> list[tuple[str, int]]:
    return [e.item for e in events if e.kind == "started"]


def test_the_edited_frames_chain_starts_first_and_is_done_before_the_run(tmp_path):
    store = tmp_path / "s.dcs"
    _run(_graph(tmp_path), store)
    _edit(store, 75)
    # every item of `both` is stale too (forced): in plan order they would start before both 7
    summary, events = _run(_graph(tmp_path, cost=25), store, force=("both",))
    started = _started(events)
    # frame 75 first, alone, down the chain but for the forced node; then what is left of its items:
    # src 7 and scaled 7 none (only frame 75 changed), smooth 7 its neighbours, acc 7 (sequential) whole
    firsts = [e for e in events if e.kind == "edited frames first"]
    assert events[:len(firsts)] == firsts and [e.item for e in firsts] == [("src", 7), ("scaled", 7), ("smooth", 7),
                                                                            ("acc", 7)]
    assert all(e.frames == (75,) for e in firsts) and summary.edited_frames_first_seconds == firsts[-1].seconds
    assert {n: s.first for n, s in summary.nodes.items() if s.first} == {"src": 1, "scaled": 1, "smooth": 1, "acc": 1}
    assert started[:3] == [("smooth", 7), ("acc", 7), ("both", 7)], started
    assert started[-1] == ("total", 0)  # the whole-take item last
    # then nearest first: both 6 and 8 (one frame away) before both 5 and 9, both 0 last of them
    both = [c for n, c in started if n == "both"]
    assert both[0] == 7 and set(both[1:3]) == {6, 8} and both.index(0) == len(both) - 1, both
    assert summary.edited_frames == [75]
    done = next(n for n, e in enumerate(events) if e.kind == "edited frames done")
    assert events[done].frames == (75,) and events[done].seconds == summary.edited_frames_done_seconds
    assert 0 < summary.edited_frames_done_seconds < summary.seconds
    # done once both 7 (the last node holding frame 75) finished: acc 8 and 9 (to the end of the
    # segment), the other 9 of `both` and the whole-take item had yet to start
    assert _started(events[:done]) == started[:3] and len(_started(events[done:])) == 12
    assert summary.to_json()["edited_frames_done_seconds"] == round(summary.edited_frames_done_seconds, 3)


def test_a_run_without_edits_keeps_the_plan_order(tmp_path):
    store = tmp_path / "s.dcs"
    summary, events = _run(_graph(tmp_path), store)
    plan_order = list(plan_mod.build(_graph(tmp_path)).items)
    assert _started(events) == plan_order
    assert summary.edited_frames == [] and summary.edited_frames_done_seconds is None
    assert "edited_frames_done_seconds" not in summary.to_json()


def test_ranks_follow_the_chain_an_edited_frame_needs(tmp_path):
    store = tmp_path / "s.dcs"
    _run(_graph(tmp_path), store)
    _edit(store, 31)
    _edit(store, 88)
    st = Store.open(str(store))
    plan = plan_mod.build(_graph(tmp_path), EngineJournal(st.engine_dir))
    edited = plan_mod.edited_frames(plan, Manifest(st.engine_dir))
    assert edited == [31, 88]
    rank, holding = driver.ranks(plan, edited)
    assert holding == {(n, c) for n in ("src", "scaled", "smooth", "acc", "both") for c in (3, 8)}
    # what no other item needs ranks by its frames' distance to the nearest edited frame
    assert [rank[("both", c)] for c in range(10)] == [31 - 9, 31 - 19, 31 - 29, 0, 40 - 31, 50 - 31, 88 - 69,
                                                      88 - 79, 0, 90 - 88]
    # acc 4 (frames 40-49) is needed by both 4 only (keyframe 50 starts acc 5's segment)
    assert rank[("acc", 4)] == rank[("smooth", 4)] == 40 - 31
    # the rest ranks with the chains of acc 3 (its segment from keyframe 0: frame 31 is a keyframe,
    # 30 is not) and acc 8 (from keyframe 50), and the halos of smooth 3 and 8 (radius 2)
    assert all(rank[(n, c)] == 0 for n in ("src", "scaled") for c in range(10))
    assert [rank[("acc", c)] for c in (0, 1, 2, 3, 5, 6, 7, 8)] == [0] * 8
    assert rank[("total", 0)] == driver._LAST  # the whole-take item
    # a pool of 4 workers holds 5 items at once while the edited frames' items are pending, then 8
    loop = driver.Loop(plan, st, Manifest(st.engine_dir), SimpleNamespace(workers=4), str(store) + "-out", set(),
                       False, None, driver.Progress(plan, False), None, 0)
    assert loop.holding == holding and loop.window() == 5
    loop.holding.clear()
    assert loop.window() == 8


def test_an_edit_while_a_run_goes_on_takes_over_the_work_pending(tmp_path):
    # which items an edit at frame 25 reaches, from a quick store of the same graph (cost_ms does
    # not enter the keys)
    ref = tmp_path / "ref.dcs"
    _run(_graph(tmp_path, name="quick.yaml"), ref)
    _edit(ref, 25)
    reached = set(_run(_graph(tmp_path, name="quick.yaml"), ref)[0].ran_items)
    assert {("src", 2), ("scaled", 2), ("smooth", 2), ("acc", 4), ("both", 4), ("total", 0)} <= reached
    assert ("src", 3) not in reached

    store = tmp_path / "s.dcs"

    def edit_early(event):
        events.append(event)
        if event.kind == "started" and event.item == ("scaled", 5) and len(_started(events)) == 16:
            _edit(store, 25)  # the sources and scaled 2 already ran without it
            time.sleep(driver._JOURNAL_SECONDS)  # the item takes that long: the run reads the journal after it

    events = []
    summary, _ = _run(_graph(tmp_path), store, on_event=edit_early)
    started = _started(events)
    assert summary.replanned == 1 and summary.failed == 0
    took_over = next(n for n, e in enumerate(events) if e.kind == "replanned")
    on_the_old_plan = set(_started(events[:took_over]))
    assert on_the_old_plan == set(started[:16])  # taken over once the item in hand was recorded
    # the items that ran on the old plan and that the edit reaches, src 2 and scaled 2, computed
    # only the edited frame again (alone, first: ``front``), and none started twice
    assert reached & on_the_old_plan == {("src", 2), ("scaled", 2)}
    assert all(started.count(i) == 1 for i in set(started))
    assert summary.nodes["src"].first == summary.nodes["scaled"].first == 1
    # the items it reaches that were still pending ran once, with the edit: the work it took over
    assert {("acc", 2), ("both", 2), ("total", 0)} <= reached - on_the_old_plan
    assert all(started.count(i) == 1 for i in reached - on_the_old_plan)
    assert summary.ran == len(plan_mod.build(_graph(tmp_path)).items) and summary.not_run == 0

    # the edit is in force at the end: a following run computes nothing, and the store is the
    # reference's, which ran with the edit
    again, _ = _run(_graph(tmp_path), store)
    assert again.ran == 0
    mine, theirs = store_arrays(store), store_arrays(ref)
    assert mine.keys() == theirs.keys() and all(np.array_equal(mine[k], theirs[k]) for k in mine)


def test_an_edit_at_the_runs_last_item_is_taken_over_before_it_ends(tmp_path):
    store = tmp_path / "s.dcs"
    _run(_graph(tmp_path), store)
    _edit(store, 45)

    def edit_at_the_end(event):
        events.append(event)
        if event.kind == "started" and event.item == ("total", 0) and _started(events).count(("total", 0)) == 1:
            _edit(store, 5)

    events = []
    summary, _ = _run(_graph(tmp_path), store, on_event=edit_at_the_end)
    assert summary.replanned == 1 and summary.edited_frames == [5, 45]
    # src 0's frame 5 computed alone first (``front``), nothing else of it; total run again
    assert _started(events).count(("src", 0)) == 0 and summary.nodes["src"].first == 2
    assert _started(events).count(("total", 0)) == 2
    assert _run(_graph(tmp_path), store)[0].ran == 0


def test_run_json_and_the_markup_rerun_report_the_edited_frames_done(tmp_path, capsys):
    from dcs_markup.rerun import Rerun
    g = write_graph(tmp_path, GRAPH.format(cost=0, frames=40))
    store = tmp_path / "s.dcs"
    _run(dcsflow.load_graph(g), store)
    _edit(store, 12)
    rerun = Rerun(str(store), Store.open(str(store)).engine_dir)
    rerun.start()
    rerun._proc.wait(timeout=60)
    state = rerun.state()
    assert state["returncode"] == 0, state["log"]
    assert state["edited_first"].startswith("edited frames first: frames 12 of node 'both', in "), state["log"]
    assert state["edited_done"].startswith("edited frames done: frames 12, in "), state["log"]
    _edit(store, 33)
    assert cli.main(["run", str(g), "--store", str(store), "--json"]) == 0
    captured = capsys.readouterr()
    got = json.loads(captured.out)
    assert "edited frames done: frames 33, in " in captured.err and "edited frames first: frames 33 of node 'src', in " in captured.err
    assert got["edited_frames"] == [33] and 0 < got["edited_frames_done_seconds"] <= got["seconds"]
    assert 0 < got["edited_frames_first_seconds"] <= got["edited_frames_done_seconds"]


def test_ranking_a_ten_thousand_item_plan_puts_the_edited_chains_first():
    # a chain of 5 nodes over 2,000 chunks, each item reading its chunk and the next one upstream
    # (a window's halo), and a whole-take item reading them all: 10,001 items
    nodes = ("a", "b", "c", "d", "e")
    items = {}
    for k, n in enumerate(nodes):
        for c in range(2000):
            deps = [(nodes[k - 1], d) for d in (c, c + 1) if d < 2000] if k else []
            items[(n, c)] = plan_mod.PlannedItem(n, c, (10 * c, 10 * c + 10), deps=deps)
    items[("all", 0)] = plan_mod.PlannedItem("all", 0, (0, 20_000), deps=[("e", c) for c in range(2000)])
    plan = SimpleNamespace(items=items, nodes={n: SimpleNamespace(node=SimpleNamespace(
        footprint=SimpleNamespace(whole=n == "all"))) for n in nodes + ("all",)})
    rank, holding = driver.ranks(plan, [3_005, 17_000])
    q = driver.Queue.of(plan.items, rank)
    order = []
    while q.ready:
        order.append(q.pop())
        q.finished(order[-1])
    assert holding == {(n, c) for n in nodes for c in (300, 1700)}
    assert order[:2] == [("a", 300), ("a", 301)] and order[-1] == ("all", 0)
    # the items the edited chunk e 300 needs rank with it (a 300-304 through the halos), a 305 with
    # e 301 (5 frames away), the nearest item needing it; the others by their own frames' distance
    assert [rank[("a", c)] for c in range(300, 306)] == [0, 0, 0, 0, 0, 3_010 - 3_005]
    assert rank[("e", 299)] == 3_005 - 2_999 and rank[("e", 302)] == 3_020 - 3_005
