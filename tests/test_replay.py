"""The farm replay's parts: a graph of stand-ins has the capture graph's shape, its critical path
is the engine's plan's, and its items sleep what they are given."""

from __future__ import annotations

import time

import dcsflow
import pytest
import yaml
from dcs_debug import bench_replay
from dcs_landmarks.track import Track

from dcsflow.engine import plan as plan_mod
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store

#: the capture graph's nodes, as the demo (which extends it) has them
NODES = tuple(n for n in dcsflow.load_graph(bench_replay.DEMO).nodes if n != "performance")


@pytest.fixture(scope="module")
def demo():
    return dcsflow.load_graph(bench_replay.DEMO)


@pytest.fixture(scope="module")
def farm(tmp_path_factory):
    return dcsflow.load_graph(bench_replay.farm_demo(tmp_path_factory.mktemp("farm")))


@pytest.fixture(scope="module")
def costs():
    """Seconds a frame, distinct per node so that a wrong edge moves the critical path."""
    out = {n: 0.001 * (i + 1) for i, n in enumerate(NODES) if n != "place"}
    return out | {f"{n}:item": 0.0005 * (i + 1) for i, n in enumerate(NODES) if n != "place"} | {"place:static": 0.05}


def test_the_stand_ins_have_the_capture_graphs_nodes_edges_and_footprints(demo, costs, tmp_path):
    doc = bench_replay.replay_graph(demo, costs, 120, 1.0, 25)
    (tmp_path / "replay.yaml").write_text(yaml.safe_dump(doc))
    replay = dcsflow.load_graph(tmp_path / "replay.yaml")
    assert set(replay.nodes) == set(NODES) and {"rig", "track", "conform", "smooth", "fbx"} <= set(NODES)
    for node, bound in replay.nodes.items():
        assert replay.needs[node] == demo.needs[node] - {"performance"}, node
        real = demo.nodes[node].footprint.name
        assert bound.footprint.name == ("segmented" if real == "outward" else real), node
    assert replay.nodes["smooth"].footprint.halo == demo.nodes["smooth"].footprint.halo
    assert doc["nodes"][[n["id"] for n in doc["nodes"]].index("track")]["inputs"]["s1"] == "place.static"


@pytest.mark.parametrize("graph", ["demo", "farm"])
def test_the_critical_path_is_the_engines_plans(graph, costs, tmp_path, request):
    frames = 130 if graph == "demo" else 600  # the farm's: a restart every 250 frames
    doc = bench_replay.replay_graph(request.getfixturevalue(graph), costs, frames, 1.0, 25)
    path = tmp_path / "replay.yaml"
    path.write_text(yaml.safe_dump(doc))
    g = dcsflow.load_graph(path)
    plan = plan_mod.build(g, Journal(Store.create_or_open(str(tmp_path / "s.dcs"), 25).engine_dir))

    def sleep(item):
        p = g.nodes[item.node].params
        if item.chunk == -1:
            return p["static_ms"] / 1000
        frames = p["frames"] if p["footprint"] == "whole" else item.frames[1] - item.frames[0]
        return (p["ms_per_item"] + p["ms_per_frame"] * frames) / 1000

    finish = {}
    pending = dict(plan.items)
    while pending:  # the plan's own items and needs, longest path by repeated relaxation
        for key, item in list(pending.items()):
            deps = [d for d in item.deps if d in plan.items]
            if all(d in finish for d in deps):
                finish[key] = sleep(item) + max((finish[d] for d in deps), default=0.0)
                del pending[key]
    longest, total = bench_replay.critical_path(doc)
    assert longest == pytest.approx(max(finish.values()))
    assert total == pytest.approx(sum(sleep(i) for i in plan.items.values()))
    if graph == "demo":  # the tracker's chain is the path: one item after another from its keyframe to the end
        assert longest > costs["track"] * frames


def test_the_farm_restarts_the_track_and_the_retrack_at_the_same_frames(demo, farm, costs):
    trackers = {n: 1e-5 for n in costs} | {"track": 0.01, "landmarks": 0.01}  # the rest next to nothing
    doc = bench_replay.replay_graph(farm, trackers, 1100, 1.0, 25)
    keys = {n["id"]: n["params"].get("keyframes") for n in doc["nodes"]}
    assert keys["track"] == keys["landmarks"] == [0, 250, 500, 750, 1000]
    late = {"segment_frames": 250, "neutral_frame": 300, "keyframes": [7, 550]}  # both ways from the neutral frame
    assert [k for k in Track().keyframes(late) if k < 1100] == [7, 50, 300, 550, 800, 1050]
    # chains of 250 frames instead of 1100: the path is 850 frames of the track shorter (the re-track
    # follows it item by item, one item behind)
    saved = bench_replay.critical_path(bench_replay.replay_graph(demo, trackers, 1100, 1.0, 25))[0] - \
        bench_replay.critical_path(doc)[0]
    assert saved == pytest.approx(0.01 * 850, rel=0.02)


def test_the_replay_refuses_a_tracker_outward_from_another_frame_than_0(tmp_path, costs):
    path = tmp_path / "late.yaml"
    path.write_text(yaml.safe_dump({"dcsflow": 1, "extends": str(bench_replay.DEMO), "override": {
        n: {"params": {"neutral_frame": 5}} for n in ("place", "track", "landmarks", "faps", "solve")}}))
    with pytest.raises(ValueError, match="track: the replay stands in for an outward footprint from frame 0 only"):
        bench_replay.replay_graph(dcsflow.load_graph(path), costs, 100, 1.0, 25)


def test_an_items_cost_is_the_line_through_the_two_takes_seconds(monkeypatch, tmp_path):
    runs = {5: {"track": 3.0, "fbx": 2.5, "place": 9.0, "usd": 1.0},
            10: {"track": 5.0, "fbx": 2.6, "place": 9.5, "usd": 0.8}}
    monkeypatch.setattr(bench_replay, "_seconds", lambda frames, folder: runs[frames])
    got = bench_replay.measured_costs((5, 10), tmp_path)
    assert got["track"] == pytest.approx(0.4) and got["track:item"] == pytest.approx(1.0)
    assert got["fbx"] == pytest.approx(0.02) and got["fbx:item"] == pytest.approx(2.4)
    assert got["usd"] == 0.0 and got["usd:item"] == pytest.approx(0.8)  # noise below the line: no negative cost
    assert got["place:static"] == 9.5 and "place" not in got


def test_a_stand_in_sleeps_its_frames_and_reads_what_it_stands_for(demo, costs, tmp_path):
    doc = bench_replay.replay_graph(demo, {n: 0.002 for n in costs}, 50, 1.0, 25)
    path = tmp_path / "replay.yaml"
    path.write_text(yaml.safe_dump(doc))
    t0 = time.perf_counter()
    summary = dcsflow.run(dcsflow.load_graph(path), str(tmp_path / "r.dcs"), str(tmp_path / "out"), progress=False)
    wall = time.perf_counter() - t0
    _, slept = bench_replay.critical_path(doc)
    assert summary.failed == 0 and summary.ran > 2 * len(NODES)
    assert summary.compute_seconds >= slept and wall >= slept
