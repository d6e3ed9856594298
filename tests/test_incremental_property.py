"""Property: after any sequence of param changes, journal edits and overlays, an incremental run
gives the same store as a clean full run, and runs no item outside the minimal stale set.

The minimal stale set is computed here independently of the engine: from the graph model, a
re-statement of each debug node's footprint, and the values of the two clean runs (before and
after the change).
"""

from __future__ import annotations

import copy
import itertools
from pathlib import Path

import numpy as np
import yaml
import zarr
from hypothesis import HealthCheck, given, settings, strategies as st

from dcsflow.engine import driver
from dcsflow.engine import graph
from dcsflow.engine.journal import Journal
from dcsflow.engine.store import Store

ONE_INPUT = ("debug.scale", "debug.square", "debug.moving_average", "debug.relative", "debug.cumulative", "debug.mean")


@st.composite
def models(draw):
    frames = draw(st.integers(8, 30))
    chunk = draw(st.integers(3, 10))
    nodes = [{"id": "src", "type": "debug.ramp", "params": {"frames": frames, "width": 2, "seed": 0}, "inputs": {}}]
    for k in range(draw(st.integers(2, 5))):
        t = draw(st.sampled_from(ONE_INPUT + ("debug.add",)))
        ups = [n["id"] for n in nodes]
        params = {
            "debug.scale": lambda: {"factor": draw(st.sampled_from([0.5, 2.0, -1.0])), "offset": 0.0},
            "debug.square": dict,
            "debug.moving_average": lambda: {"radius": draw(st.integers(0, 4))},
            "debug.relative": lambda: {"reference": draw(st.integers(0, frames - 1))},
            "debug.cumulative": lambda: {"keyframes": sorted(set(draw(st.lists(st.integers(0, frames - 1), max_size=2)) + [0]))},
            "debug.mean": lambda: {"frames": sorted(set(draw(st.lists(st.integers(0, frames - 1), min_size=1, max_size=2))))},
            "debug.add": dict,
        }[t]()
        if t == "debug.add":
            inputs = {"a": f"{draw(st.sampled_from(ups))}.y", "b": f"{draw(st.sampled_from(ups))}.y"}
        else:
            inputs = {"x": f"{draw(st.sampled_from(ups))}.y"}
        nodes.append({"id": f"n{k}", "type": t, "params": params, "inputs": inputs})
    return {"chunk": chunk, "nodes": nodes}


OPS = st.lists(st.one_of(
    st.tuples(st.just("param"), st.integers(0, 99), st.integers(0, 99)),
    st.tuples(st.just("edit"), st.integers(0, 99), st.integers(-3, 3)),
    st.tuples(st.just("undo"), st.just(0), st.just(0)),
    st.tuples(st.just("swap"), st.integers(0, 99), st.just(0)),
), min_size=1, max_size=4)


def change_param(model, pick, value):
    node = model["nodes"][pick % len(model["nodes"])]
    p = node["params"]
    frames = model["nodes"][0]["params"]["frames"]
    t = node["type"]
    if t == "debug.ramp":
        if value % 2:
            p["seed"] = value % 3
        else:
            p["frames"] = max(8, frames + (value % 7) - 3)  # the take grows or shrinks
    elif t == "debug.scale":
        p["factor"] = [0.5, 2.0, -1.0, 3.0][value % 4]
    elif t == "debug.moving_average":
        p["radius"] = value % 5
    elif t == "debug.relative":
        p["reference"] = value % frames
    elif t == "debug.cumulative":
        p["keyframes"] = sorted({0, value % frames})
    elif t == "debug.mean":
        p["frames"] = sorted({value % frames, (value * 7) % frames})


def swap(model, pick):
    cands = [n for n in model["nodes"] if n["type"] in ("debug.scale", "debug.square")]
    if not cands:
        return
    node = cands[pick % len(cands)]
    if node["type"] == "debug.scale":
        node["type"], node["params"] = "debug.square", {}
    else:
        node["type"], node["params"] = "debug.scale", {"factor": 2.0, "offset": 0.0}


def clip(model):
    """Params that name frames stay inside a take that shrank."""
    frames = model["nodes"][0]["params"]["frames"]
    for n in model["nodes"]:
        p = n["params"]
        if n["type"] == "debug.relative":
            p["reference"] = min(p["reference"], frames - 1)
        elif n["type"] == "debug.mean":  # which refuses a list of frames none of which is in the take
            p["frames"] = sorted({min(f, frames - 1) for f in p["frames"]})


def write(model, base_model, folder: Path) -> Path:
    """The base graph, and the current model as an overlay of it (extends + override)."""
    def doc(m):
        return {"dcsflow": 1, "frame_chunk": m["chunk"],
                "nodes": [{k: v for k, v in n.items() if v or k in ("id", "type")} for n in m["nodes"]]}
    (folder / "base.yaml").write_text(yaml.safe_dump(doc(base_model)))
    override = {}
    for n, b in zip(model["nodes"], base_model["nodes"]):
        change = {}
        if n["type"] != b["type"]:
            change["type"] = n["type"]
        if n["params"] != b["params"] or "type" in change:
            change["params"] = n["params"]
        if change:
            override[n["id"]] = change
    over = {"dcsflow": 1, "extends": "base.yaml"}
    if override:
        over["override"] = override
    path = folder / "take.yaml"
    path.write_text(yaml.safe_dump(over))
    return path


def run(path: Path, store: Path) -> driver.RunSummary:
    s = driver.run(graph.load(path), str(store), str(store.parent / (store.stem + "-out")), progress=False)
    assert s.failed == 0, s.failures
    return s


def outputs(store: Path, model) -> dict:
    root = zarr.open_group(str(store), mode="r")
    out = {}
    for n in model["nodes"]:
        out[n["id"]] = root[f"nodes/{n['id']}/y"][...]
        if n["type"] == "debug.mean":
            out[n["id"] + ":mean"] = root[f"nodes/{n['id']}/mean"].attrs["value"]
    return out


# ---------------------------------------------------------------- the independent model of staleness

def keyframes(node, frames, edits):
    if node["type"] != "debug.cumulative":
        return []
    return sorted(({0} | set(node["params"]["keyframes"]) | set(edits)) & set(range(frames)))


def segment_start(a, keys):
    return max([k for k in keys if k <= a], default=0)


def reads(node, a, b, frames, keys):
    t, p = node["type"], node["params"]
    if t == "debug.moving_average":
        return set(range(max(0, a - p["radius"]), min(frames, b + p["radius"])))
    if t == "debug.relative":
        return set(range(a, b)) | ({p["reference"]} if p["reference"] < frames else set())
    if t == "debug.cumulative":
        return set(range(a, b)) | {segment_start(a, keys)}
    return set(range(a, b))


def items(model):
    frames, fc = model["nodes"][0]["params"]["frames"], model["chunk"]
    for n in model["nodes"]:
        if n["type"] == "debug.mean":
            yield n, -1, (0, frames)
        for c in range((frames + fc - 1) // fc):
            yield n, c, (c * fc, min(frames, (c + 1) * fc))


def same(old, new, frames):
    if old is None or new is None:
        return False
    return all(f < len(old) and f < len(new) and np.array_equal(old[f], new[f]) for f in frames)


def minimal_stale(old_model, new_model, old_out, new_out, old_edits, new_edits) -> set:
    old_nodes = {n["id"]: n for n in old_model["nodes"]}
    old_frames, frames = old_model["nodes"][0]["params"]["frames"], new_model["nodes"][0]["params"]["frames"]
    old_items = {(n["id"], c): fr for n, c, fr in items(old_model)}
    stale = set()
    for n, c, (a, b) in items(new_model):
        i = (n["id"], c)
        o = old_nodes.get(n["id"])
        if o is None or (o["type"], o["params"]) != (n["type"], n["params"]) or old_items.get(i) != (a, b) \
                or old_model["chunk"] != new_model["chunk"]:
            stale.add(i)
            continue
        keys_old = keyframes(n, old_frames, old_edits)
        keys_new = keyframes(n, frames, new_edits)
        if c == -1:
            read = {f for f in n["params"]["frames"] if f < frames}
        else:
            read = reads(n, a, b, frames, keys_new)
            if read != reads(n, a, b, old_frames, keys_old):
                stale.add(i)
                continue
        for ref in n["inputs"].values():
            up = ref.split(".")[0]
            if not same(old_out.get(up), new_out.get(up), read):
                stale.add(i)
        if n["type"] in ("debug.ramp", "debug.cumulative"):
            jframes = set(range(a, b)) if n["type"] == "debug.ramp" else read
            if any(old_edits.get(f) != new_edits.get(f) for f in jframes):
                stale.add(i)
        if n["type"] == "debug.mean" and c != -1 and old_out.get(n["id"] + ":mean") != new_out.get(n["id"] + ":mean"):
            stale.add(i)
        if n["type"] == "debug.cumulative" and c != -1:
            mine_old = {segment_start(a, keys_old)} | {k for k in keys_old if a <= k < b}
            mine_new = {segment_start(a, keys_new)} | {k for k in keys_new if a <= k < b}
            if mine_old != mine_new:
                stale.add(i)
            elif a > 0 and segment_start(a, keys_new) < a and not same(old_out[n["id"]], new_out[n["id"]], [a - 1]):
                stale.add(i)
    return stale


def edits_of(store: Path) -> dict:
    return {f: kv.get("y") for f, kv in Journal(Store.open(str(store)).engine_dir).edits("debug").items()}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(model=models(), ops=OPS)
def test_incremental_equals_clean(model, ops, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("prop")
    base = copy.deepcopy(model)
    inc = tmp / "inc.dcs"
    path = write(model, base, tmp)
    run(path, inc)
    counter = itertools.count()
    prev_clean = tmp / "clean0.dcs"
    run(path, prev_clean)
    prev_model = copy.deepcopy(model)
    for op, x, y in ops:
        if op == "param":
            change_param(model, x, y)
            clip(model)
        elif op == "swap":
            swap(model, x)
        journal = Journal(Store.open(str(inc)).engine_dir)
        if op == "edit":
            frames = model["nodes"][0]["params"]["frames"]
            journal.set("debug", x % frames, "y", [float(y), float(-y)])
        elif op == "undo" and journal.active():
            journal.undo()
        path = write(model, base, tmp)
        old_edits = edits_of(prev_clean)
        new_edits = edits_of(inc)
        summary = run(path, inc)
        clean = tmp / f"clean{next(counter) + 1}.dcs"
        Store.create_or_open(str(clean), model["chunk"])
        # the clean store gets the same journal: edits are source data
        if (inc / "_dcsflow" / "journal.jsonl").exists():
            (clean / "_dcsflow").mkdir()
            (clean / "_dcsflow" / "journal.jsonl").write_bytes((inc / "_dcsflow" / "journal.jsonl").read_bytes())
        run(path, clean)
        got, want = outputs(inc, model), outputs(clean, model)
        assert got.keys() == want.keys()
        for k in want:
            assert np.array_equal(np.asarray(got[k]), np.asarray(want[k])), (op, k)
        minimal = minimal_stale(prev_model, model, outputs(prev_clean, prev_model), want, old_edits, new_edits)
        ran = set(summary.ran_items)
        assert ran <= minimal, (op, sorted(ran - minimal))
        prev_clean, prev_model = clean, copy.deepcopy(model)
