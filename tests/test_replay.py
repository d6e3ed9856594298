"""The farm replay's parts: a graph of stand-ins has the capture graph's shape, its critical path
is the engine's plan's, and its items sleep what they are given."""

from __future__ import annotations

import time

import dcsflow
import pytest
import yaml
from dcs_debug import bench_replay

from dcsflow.engine import plan as plan_mod
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store

#: the capture graph's nodes, as the demo (which extends it) has them
NODES = tuple(n for n in dcsflow.load_graph(bench_replay.DEMO).nodes if n != "performance")


@pytest.fixture(scope="module")
def costs():
    """Seconds a frame, distinct per node so that a wrong edge moves the critical path."""
    out = {n: 0.001 * (i + 1) for i, n in enumerate(NODES) if n != "place"}
    return out | {"place:static": 0.05}


def test_the_stand_ins_have_the_capture_graphs_nodes_edges_and_footprints(costs, tmp_path):
    doc = bench_replay.replay_graph(costs, 120, 1.0, 25)
    (tmp_path / "replay.yaml").write_text(yaml.safe_dump(doc))
    replay, demo = dcsflow.load_graph(tmp_path / "replay.yaml"), dcsflow.load_graph(bench_replay.DEMO)
    assert set(replay.nodes) == set(NODES) and {"rig", "track", "conform", "smooth", "fbx"} <= set(NODES)
    for node, bound in replay.nodes.items():
        assert replay.needs[node] == demo.needs[node] - {"performance"}, node
        real = demo.nodes[node].footprint.name
        assert bound.footprint.name == ("segmented" if real == "outward" else real), node
    assert replay.nodes["smooth"].footprint.halo == demo.nodes["smooth"].footprint.halo
    assert doc["nodes"][[n["id"] for n in doc["nodes"]].index("track")]["inputs"]["s1"] == "place.static"


def test_the_critical_path_is_the_engines_plans(costs, tmp_path):
    doc = bench_replay.replay_graph(costs, 130, 1.0, 25)
    path = tmp_path / "replay.yaml"
    path.write_text(yaml.safe_dump(doc))
    g = dcsflow.load_graph(path)
    plan = plan_mod.build(g, Journal(Store.create_or_open(str(tmp_path / "s.dcs"), 25).engine_dir))

    def sleep(item):
        p = g.nodes[item.node].params
        if item.chunk == -1:
            return p["static_ms"] / 1000
        frames = p["frames"] if p["footprint"] == "whole" else item.frames[1] - item.frames[0]
        return p["ms_per_frame"] * frames / 1000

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
    # the tracker's chain is the path: one item after another from its keyframe to the end
    assert longest > costs["track"] * 130


def test_a_stand_in_sleeps_its_frames_and_reads_what_it_stands_for(costs, tmp_path):
    doc = bench_replay.replay_graph({n: 0.002 for n in costs}, 50, 1.0, 25)
    path = tmp_path / "replay.yaml"
    path.write_text(yaml.safe_dump(doc))
    t0 = time.perf_counter()
    summary = dcsflow.run(dcsflow.load_graph(path), str(tmp_path / "r.dcs"), str(tmp_path / "out"), progress=False)
    wall = time.perf_counter() - t0
    _, slept = bench_replay.critical_path(doc)
    assert summary.failed == 0 and summary.ran > 2 * len(NODES)
    assert summary.compute_seconds >= slept and wall >= slept
