"""A stand-in for any node: its footprint, what it reads and how long it takes, and nothing else.

A graph of stand-ins has the shape of another graph (the same nodes, edges and temporal
footprints) and, item for item, the work the engine does for it: planning, cache checks, reads
and writes of the store, the manifest and the journal. Each item's own compute is a sleep of the
time the node it stands for measured a frame, so a farm of hundreds of workers can be replayed on
one machine (``dcs_debug.bench_replay``). Values are one float a frame (port type ``series``) and one
list for the take (``table``): the store's traffic is the engine's, not the data's.
"""

from __future__ import annotations

import time

import numpy as np

from dcsflow import FrameSpec, Local, Node, Param, Port, Reference, Segmented, StaticSpec, Whole, Window

#: per-frame and static inputs a stand-in can take (the capture graph's widest node reads 5 nodes)
FRAME_INPUTS = 8
STATIC_INPUTS = 4

FOOTPRINTS = ("local", "window", "reference", "segmented", "whole")


def _sleep(ms: float) -> None:
    if ms > 0:
        time.sleep(ms / 1000)


class StandIn(Node):
    type = "debug.stand_in"
    version = 1
    doc = ("Another node's place in a graph: its footprint, its inputs (x0..x7 per frame, s0..s3 static), a sleep "
           "of ms_per_frame for each frame an item computes (of the whole take for footprint 'whole') and of "
           "static_ms for its static item, and of ms_per_item for each other item; y is the sum of what it read.")
    inputs = (tuple(Port(f"x{i}", "series", optional=True) for i in range(FRAME_INPUTS))
              + tuple(Port(f"s{i}", "table", optional=True) for i in range(STATIC_INPUTS)))
    outputs = (Port("y", "series"), Port("static", "table"))
    params = (
        Param("frames", "int", 100, "frames in the take when no per-frame input is connected", min=1,
              max=10_000_000),
        Param("footprint", "str", "local", "the footprint of the node it stands for", choices=FOOTPRINTS),
        Param("halo", "int", 0, "window: frames read each side", min=0, max=10_000, units="frames"),
        Param("reference", "list", [0], "reference: the frames read besides its own", item_kind="int", min=0,
              max=10_000_000),
        Param("keyframes", "list", [0], "segmented: the frames where the state restarts", item_kind="int", min=0,
              max=10_000_000),
        Param("static_frame", "int", 0, "the frame its static item reads", min=0, max=10_000_000),
        Param("ms_per_frame", "float", 0.0, "the work an item does a frame it computes", min=0, max=600_000,
              units="ms", affects_output=False),
        Param("ms_per_item", "float", 0.0, "the fixed work of an item, whatever its frames", min=0, max=600_000,
              units="ms", affects_output=False),
        Param("static_ms", "float", 0.0, "the work of its static item", min=0, max=600_000, units="ms",
              affects_output=False),
    )

    def footprint(self, params):
        kind = params["footprint"]
        if kind == "window":
            return Window(params["halo"])
        if kind == "reference":
            return Reference(tuple(params["reference"]))
        if kind == "segmented":
            return Segmented()
        if kind == "whole":
            return Whole()
        return Local()

    def keyframes(self, params):
        return sorted(set(params["keyframes"]) | {0})

    def static_frames(self, params):
        return [params["static_frame"]]

    def specs(self, params, inputs, types):
        framed = [s for s in inputs.values() if isinstance(s, FrameSpec)]
        n = framed[0].n_frames if framed else params["frames"]
        return {"y": FrameSpec(n, (1,), "float64"), "static": StaticSpec(n)}

    def compute_static(self, ctx):
        _sleep(ctx.params["static_ms"])
        f = min(ctx.params["static_frame"], ctx.n_frames - 1)
        return {"static": [self._sum(ctx, range(f, f + 1))]}

    def compute(self, ctx):
        frames = ctx.n_frames if ctx.params["footprint"] == "whole" else len(ctx.frames)
        _sleep(ctx.params["ms_per_item"] + ctx.params["ms_per_frame"] * frames)
        return {"y": np.full((len(ctx.frames), 1), self._sum(ctx, None))}

    @staticmethod
    def _sum(ctx, frames: range | None) -> float:
        """What it read, summed: every connected input is read as the node it stands for reads it."""
        total = 0.0
        for i in range(FRAME_INPUTS):
            if ctx.connected(f"x{i}"):
                for part in ([frames] if frames is not None else ctx.allowed(f"x{i}")):
                    total += float(np.sum(ctx.read(f"x{i}", part)))
        for i in range(STATIC_INPUTS):
            if ctx.connected(f"s{i}"):
                total += float(np.sum(ctx.static(f"s{i}")))
        return total
