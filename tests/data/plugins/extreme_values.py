"""A test plugin: one source node per case of ``cases.json`` beside this file (the test copies the
plugin into a folder of its own and writes the cases there; JSON's NaN and Infinity included),
each writing one value a frame into one output of a port type, at one place of a frame: a dense
type's first entry, or a ragged field's first component of a frame's one element. Every other
entry is 0.

A case: {"node_type", "port_type", "kind": "frames" | "ragged", "dtype", "frame_shape" (frames),
"fields": [[name, dtype, shape], ...] (ragged), "field" (ragged: the one written), "values"}."""

import json
from pathlib import Path

import numpy as np

from dcsflow import FrameSpec, Node, Port, RaggedSpec, hookimpl

CASES = json.loads(Path(__file__).with_name("cases.json").read_text())


def _frames(case: dict, frames: range) -> np.ndarray:
    out = np.zeros((len(frames), *case["frame_shape"]), case["dtype"])
    out.reshape(len(frames), -1)[:, 0] = [case["values"][f] for f in frames]
    return out


def _ragged_frame(case: dict, value: float) -> dict:
    frame = {name: np.zeros((1, *shape), dtype) for name, dtype, shape in case["fields"]}
    frame[case["field"]].reshape(-1)[0] = value
    return frame


def _node_type(case: dict) -> type[Node]:
    class Extremes(Node):
        type = case["node_type"]
        doc = f"One extreme value a frame into a port of type {case['port_type']}."
        outputs = (Port("values", case["port_type"]),)

        def specs(self, params, inputs, types):
            n = len(case["values"])
            if case["kind"] == "frames":
                return {"values": FrameSpec(n, tuple(case["frame_shape"]), case["dtype"])}
            return {"values": RaggedSpec(n)}

        def compute(self, ctx):
            if case["kind"] == "frames":
                return {"values": _frames(case, ctx.frames)}
            return {"values": [_ragged_frame(case, case["values"][f]) for f in ctx.frames]}

    return Extremes


@hookimpl
def dcsflow_node_types():
    return [_node_type(case) for case in CASES]
