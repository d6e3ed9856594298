"""Nodes that read other frames: a window, a reference frame, segments with keyframes, the whole take."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Param, Port, Reference, Segmented, StaticSpec, Window

from .common import COST, same_as, spend


class MovingAverage(Node):
    type = "debug.moving_average"
    version = 1
    doc = "Window(radius): y[f] = mean of x over [f - radius, f + radius] clipped to the take."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("radius", "int", 2, "half width of the window", min=0, max=10_000, units="frames"), COST)

    def footprint(self, params):
        return Window(params["radius"])

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        (window,) = ctx.allowed("x")
        x = ctx.read("x")
        r = ctx.params["radius"]
        out = np.empty((len(ctx.frames), x.shape[1]))
        for i, f in enumerate(ctx.frames):
            # summed per frame (not by running sums) so a frame's value never depends on the chunk
            lo, hi = max(window.start, f - r) - window.start, min(window.stop, f + r + 1) - window.start
            out[i] = x[lo:hi].mean(axis=0)
        return {"y": out}


class Relative(Node):
    type = "debug.relative"
    version = 1
    doc = "Reference(frame): y[f] = x[f] - x[reference]."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("reference", "int", 0, "the reference frame", min=0, max=10_000_000), COST)

    def footprint(self, params):
        return Reference((params["reference"],))

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        ref = ctx.params["reference"]
        if ref >= ctx.n_frames:
            raise ValueError(f"reference frame {ref} is past the take's last frame {ctx.n_frames - 1}")
        return {"y": ctx.read("x", ctx.frames) - ctx.read("x", range(ref, ref + 1))}


class Cumulative(Node):
    type = "debug.cumulative"
    version = 1
    doc = ("Segmented: y[f] = y[f-1] + x[f], restarting at keyframes (param 'keyframes' and every frame with "
           "a journal edit of target 'debug', key 'y', whose value becomes y at that frame).")
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("keyframes", "list", [0], "frames where the sum restarts at x", item_kind="int", min=0,
                    max=10_000_000), COST)
    journal = "debug"

    def footprint(self, params):
        return Segmented()

    def keyframes(self, params):
        return sorted(set(params["keyframes"]) | {0})

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        x = ctx.read("x", ctx.frames)
        keys = set(ctx.keyframes)
        prev = ctx.state("y")
        out = np.empty_like(x)
        for i, f in enumerate(ctx.frames):
            edit = ctx.edits(f).get("y")
            if edit is not None:
                out[i] = edit
            elif f in keys or prev is None:
                out[i] = x[i]
            else:
                out[i] = prev + x[i]
            prev = out[i]
        return {"y": out}


class Decay(Node):
    type = "debug.decay"
    version = 1
    doc = ("Segmented, ending its segments: y = x, except that a journal edit of target 'debug', key 'y', at frame e "
           "sets y[e]; the offset y - x then halves each frame until it is under 'tolerance', when y is x again "
           "and the segment ends (a correction that rejoins the track it corrects).")
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"), Port("offset", "series", "y - x, 0 where y is x"))
    params = (Param("tolerance", "float", 0.01, "offset under which y rejoins x", min=1e-9, max=1e9), COST)
    journal = "debug"

    def footprint(self, params):
        return Segmented()

    def keyframes(self, params):
        return []

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x"), "offset": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        x = ctx.read("x", ctx.frames)
        offset = ctx.state("offset")
        offset = offset if offset is not None and offset.any() else None
        ended = ctx.frames.start if offset is None else None
        y, off = np.empty_like(x), np.zeros_like(x)
        for i, f in enumerate(ctx.frames):
            edit = ctx.edits(f).get("y")
            if edit is not None:
                offset, ended = np.broadcast_to(np.asarray(edit, float), x[i].shape) - x[i], None
            elif offset is not None:
                offset = offset / 2
                if np.abs(offset).max() < ctx.params["tolerance"]:
                    offset, ended = None, f
            y[i] = x[i] if offset is None else x[i] + offset
            off[i] = 0.0 if offset is None else offset
        if ended is not None:
            ctx.end_segment(ended)
        return {"y": y, "offset": off}


class Mean(Node):
    type = "debug.mean"
    version = 1
    doc = "Static: the mean of x over the 'frames' listed (read once per take), and x minus it per frame."
    inputs = (Port("x", "series"),)
    outputs = (Port("mean", "table"), Port("y", "series"))
    params = (Param("frames", "list", [0], "frames averaged", item_kind="int", min=0, max=10_000_000), COST)

    def static_frames(self, params):
        return sorted(set(params["frames"]))

    def specs(self, params, inputs, types):
        return {"mean": StaticSpec(inputs["x"].n_frames), "y": same_as(inputs, "x")}

    def compute_static(self, ctx):
        rows = [ctx.read("x", range(f, f + 1))[0] for f in sorted(set(ctx.params["frames"])) if f < ctx.n_frames]
        if not rows:
            raise ValueError(f"none of the frames {ctx.params['frames']} is inside the take ({ctx.n_frames} frames)")
        return {"mean": np.mean(rows, axis=0).tolist()}

    def compute(self, ctx):
        spend(ctx)
        return {"y": ctx.read("x") - np.asarray(ctx.static("mean"))}
