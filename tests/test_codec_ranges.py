"""The value range of every fixed-point port type: each one registered declares bounds, and a node
that writes values outside them (the largest floats, infinities, NaN, values just past a bound)
gets what its type says, through a real run into a store: clamped with a warning, made holes with
a warning, or the item refused with an error naming the output, the frame, the value and the
bounds; a NaN is a hole where the type has holes; what is stored is never wrapped round 32 bits.
A type that gives a step without bounds (or bounds the store cannot keep) is refused when it is
registered."""

import json
import shutil

import numpy as np
import pytest

from dcsflow import Bounds, Field, PortType
from dcsflow.engine import driver, graph, registry
from dcsflow.engine.bounds import OutOfBounds
from dcsflow.engine.codecs import kept, kept_within
from dcsflow.engine.store import Store
from dcsflow.engine.types import TypeTable
from conftest import DATA, write_graph

#: the plugin that writes one value a frame into an output of a port type
PLUGIN = DATA / "plugins" / "extreme_values.py"
#: a dense type's symbolic dimensions (cameras, height, width...) in the test: small
SIDE = 2


def fixed_point_ports() -> list[dict]:
    """Every fixed-point output the registered port types have: each frames type with a step and
    each field with a step of a ragged type."""
    out = []
    for t in registry.load().types:
        if t.kind == "frames" and t.step is not None:
            shape = [d if isinstance(d, int) else SIDE for d in t.frame_shape]
            out.append({"port_type": t.name, "kind": "frames", "dtype": t.dtype, "frame_shape": shape,
                        "step": t.step, "bounds": t.bounds})
        for f in t.fields if t.kind == "ragged" else ():
            if f.step is not None:
                out.append({"port_type": t.name, "kind": "ragged", "dtype": f.dtype, "field": f.name,
                            "fields": [[g.name, g.dtype, list(g.shape)] for g in t.fields],
                            "step": f.step, "bounds": f.bounds})
    return out


def just_past(bound: float, step: float, direction: float, dtype) -> float:
    """The value of ``dtype`` nearest ``bound`` beyond it by more than half a step (the half step
    rounding puts at the bound anyway), as the store compares them: in ``dtype``."""
    kind = np.dtype(dtype).type
    return float(np.nextafter(kind(bound + direction * step / 2), kind(direction * np.inf)))


def outside(value: float, port: dict) -> bool:
    """``value`` is outside the port's bounds by more than half a step, compared in its dtype."""
    b, s, kind = port["bounds"], port["step"], np.dtype(port["dtype"]).type
    v = as_written(value, port)
    return bool(v < kind(b.low - s / 2) or v > kind(b.high + s / 2))


def values_written(port: dict) -> list[float]:
    """The values the node writes, one a frame: the extremes, just past each bound, just inside."""
    b, s, dt = port["bounds"], port["step"], port["dtype"]
    extremes = [1e308, -1e308, np.inf, -np.inf, np.nan]
    past = [just_past(b.high, s, 1, dt), just_past(b.low, s, -1, dt)]
    inside = [b.high, b.low, b.high - s, b.low + s, b.high + 0.4 * s, b.low - 0.4 * s, (b.low + b.high) / 2]
    return extremes + past + inside


def as_written(value: float, port: dict) -> np.floating:
    """``value`` as the node's array of the port's dtype holds it: 1e308 in float32 is inf."""
    with np.errstate(over="ignore"):
        return np.dtype(port["dtype"]).type(value)


def expected(value: float, port: dict) -> float | str:
    """What the store gives back of ``value`` written into ``port``, or "refused"."""
    b, s, dt = port["bounds"], port["step"], port["dtype"]
    v = float(as_written(value, port))
    if np.isnan(v):
        return "refused" if b.hole is None else b.hole
    if not outside(v, port):
        return float(kept(np.array([min(max(v, b.low), b.high)], dt), s)[0])
    return {"clamp": b.high if v > b.high else b.low, "hole": b.hole, "refuse": "refused"}[b.outside]


def node_type(port: dict) -> str:
    return f"test.extremes.{port['port_type']}.{port.get('field', 'values')}"


@pytest.fixture(scope="module")
def ports():
    found = fixed_point_ports()
    assert {p["port_type"] for p in found} >= {"depth", "pointcloud", "scan"}, found  # the registry was read
    return found


@pytest.fixture(scope="module")
def ran(ports, tmp_path_factory):
    """One run of a node per fixed-point output, one item a frame, each frame one value."""
    tmp = tmp_path_factory.mktemp("ranges")
    shutil.copy(PLUGIN, tmp / PLUGIN.name)
    cases = [{k: v for k, v in p.items() if k not in ("step", "bounds")}
             | {"node_type": node_type(p), "values": values_written(p)} for p in ports]
    (tmp / "cases.json").write_text(json.dumps(cases))  # json writes NaN and Infinity, and reads them back
    nodes = "".join(f"  - {{id: n{i}, type: {node_type(p)}}}\n" for i, p in enumerate(ports))
    g = write_graph(tmp, f"dcsflow: 1\nframe_chunk: 1\nretries: 0\nplugins: [{PLUGIN.name}]\nnodes:\n{nodes}")
    store = tmp / "take.dcs"
    summary = driver.run(graph.load(g), str(store), str(tmp / "out"), keep_going=True, progress=False,
                         warn=lambda _: None)
    return summary, Store.open(str(store), mode="r")


def stored(store: Store, node: str, port: dict, frame: int) -> np.ndarray:
    """Every value the store holds of ``port``'s frame (the one written is the first)."""
    if port["kind"] == "frames":
        return store.read_frames(node, "values", range(frame, frame + 1)).ravel()
    fields = registry.load().types.get(port["port_type"]).fields
    return store.read_ragged(node, "values", range(frame, frame + 1), fields)[0][port["field"]].ravel()


def test_every_fixed_point_port_type_declares_bounds_its_step_keeps(ports):
    for p in ports:
        b = p["bounds"]
        assert b is not None and b.low < b.high and b.outside in ("clamp", "hole", "refuse"), p
        assert max(abs(b.low), abs(b.high)) / p["step"] < np.iinfo(np.int32).max, p


def test_each_value_comes_back_as_its_type_says_and_nothing_wraps(ports, ran):
    summary, store = ran
    failures = "\n".join(summary.failures)
    for i, p in enumerate(ports):
        node, b = f"n{i}", p["bounds"]
        for frame, value in enumerate(values_written(p)):
            want = expected(value, p)
            label = f"{node} frames {frame}-{frame}: "
            if want == "refused":
                assert label in failures, (p, value, failures)
                continue
            assert label not in failures, (p, value, failures)
            back = stored(store, node, p, frame)
            assert np.all((b.low <= back) & (back <= b.high)), (p, value, back)  # nothing wrapped
            assert back[0] == pytest.approx(want, abs=1e-9), (p, value, back[0])


def test_a_refused_value_names_the_output_the_frame_the_value_and_the_bounds(ports, ran):
    summary, _ = ran
    refusing = [(i, p) for i, p in enumerate(ports) if p["bounds"].outside == "refuse"]
    assert refusing, "no type refuses: the positions and normals should"
    for i, p in refusing:
        b = p["bounds"]
        for frame, value in enumerate(values_written(p)):
            if expected(value, p) != "refused" or np.isnan(value):
                continue
            line = next(f for f in summary.failures if f.startswith(f"n{i} frames {frame}-{frame}: "))
            where = f"output 'values' field '{p['field']}', frame {frame}" if p["kind"] == "ragged" \
                else f"output 'values', frames {frame}-{frame}: frame {frame}"
            said = f"{as_written(value, p)}"  # the double it is, all its digits: not the bound it is next to
            assert where in line and f"holds {said}," in line and b.span() in line, line
            assert "32 bits" not in line, line


def test_a_nan_where_a_type_has_no_holes_is_refused_by_name(ports, ran):
    summary, _ = ran
    nan_frame = values_written(ports[0]).index(next(v for v in values_written(ports[0]) if np.isnan(v)))
    for i, p in enumerate(ports):
        if p["bounds"].hole is None:
            line = next(f for f in summary.failures if f.startswith(f"n{i} frames {nan_frame}-{nan_frame}: "))
            assert "holds NaN" in line and "no holes" in line and f"'{p.get('field', 'values')}'" in line, line


def test_each_value_clamped_or_made_a_hole_is_warned_about_in_its_frame(ports, ran):
    summary, _ = ran
    by_item = {(w.node, w.frames[0]): w.warning.text for w in summary.warnings}
    for i, p in enumerate(ports):
        b = p["bounds"]
        for frame, value in enumerate(values_written(p)):
            text = by_item.get((f"n{i}", frame))
            if b.outside in ("clamp", "hole") and outside(value, p):
                done = "clamped to them" if b.outside == "clamp" else f"stored as holes ({b.hole:g})"
                assert text and "1 value was outside the bounds" in text and b.span() in text and done in text, \
                    (p, value, text)
            else:
                assert text is None, (p, value, text)


def test_the_largest_doubles_get_what_each_type_says_too(ports):
    """In float32 the node's 1e308 is already inf; in float64 it is a number far past 32 bits."""
    for p in ports:
        b = p["bounds"]
        values = np.array([1e308, -1e308, b.high, b.low])
        if b.outside == "refuse":
            with pytest.raises(OutOfBounds, match=r"holds 1e\+308, outside the bounds") as e:
                kept_within(values, p["step"], b)
            assert e.value.at == (0,)
            continue
        back, n = kept_within(values, p["step"], b)
        far = [b.high, b.low] if b.outside == "clamp" else [b.hole, b.hole]
        assert n == 2 and back.tolist() == pytest.approx(far + [b.high, b.low]), (p, back)


def test_depth_beyond_reach_or_behind_the_camera_is_a_hole():
    depth = registry.load().types.get("depth")
    assert depth.bounds.outside == "hole" and depth.bounds.hole == 0.0 and depth.bounds.low == 0.0
    # the far point of a real scene's background (a disparity of almost nothing) is no depth, not an overflow
    back, outside = kept_within(np.array([9.65005e7, 850.0, -3.0, np.nan], np.float32), depth.step, depth.bounds)
    assert back.tolist() == [0.0, 850.0, 0.0, 0.0] and outside == 2


@pytest.mark.parametrize("ptype, said", [
    (PortType("t.nobounds", "frames", "", "float32", ("N",), step=0.01), "declares no bounds"),
    (PortType("t.fieldnobounds", "ragged", "", fields=(Field("xyz", "float32", (3,), 0.01),)),
     "field 'xyz' keeps its values to a step of 0.01 (fixed point) but declares no bounds"),
    (PortType("t.wide", "frames", "", "float32", ("N",), step=0.01, bounds=Bounds(0, 1e8, "refuse")), "32 bits"),
    (PortType("t.noholes", "frames", "", "float32", ("N",), step=0.01, bounds=Bounds(0, 1, "hole")), "marks no hole"),
    (PortType("t.policy", "frames", "", "float32", ("N",), step=0.01, bounds=Bounds(0, 1, "wrap")), "'wrap'"),
    (PortType("t.stepless", "frames", "", "float32", ("N",), bounds=Bounds(0, 1, "clamp")), "no step"),
    (PortType("t.offstep", "frames", "", "float32", ("N",), step=0.01, bounds=Bounds(0, 1.005, "clamp")),
     "not whole multiples"),
])
def test_a_type_the_store_cannot_keep_in_bounds_is_refused_when_registered(ptype, said):
    with pytest.raises(ValueError) as e:
        TypeTable().add(ptype, "studio_types")
    assert f"port type '{ptype.name}' from studio_types" in str(e.value) and said in str(e.value), str(e.value)


def test_a_plugin_registering_a_step_without_bounds_fails_to_load_naming_the_type(tmp_path):
    plugin = tmp_path / "unbounded_types.py"
    plugin.write_text("from dcsflow import PortType, hookimpl\n\n@hookimpl\ndef dcsflow_port_types():\n"
                      "    return [PortType('studio.heat', 'frames', 'heat', 'float32', ('N',), step=0.1)]\n")
    reg = registry.Registry()
    failure = reg.load_spec(str(plugin), None)
    assert failure is not None and "port type 'studio.heat'" in failure.reason and "no bounds" in failure.reason
    assert reg.types.get("studio.heat") is None
