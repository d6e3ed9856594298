"""Local nodes: each output frame from the same input frames."""

from __future__ import annotations

from dcsflow import Node, Param, Port, SpecError, common_frame_count

from .common import COST, same_as, spend


class Scale(Node):
    type = "debug.scale"
    version = 1
    doc = "Local: y = factor * x + offset."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("factor", "float", 2.0, min=-1e9, max=1e9), Param("offset", "float", 0.0, min=-1e9, max=1e9), COST)

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        return {"y": ctx.read("x") * ctx.params["factor"] + ctx.params["offset"]}


class Square(Node):
    type = "debug.square"
    version = 1
    doc = "Local: y = x * x (a drop-in swap for debug.scale in overlays)."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (COST,)

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        x = ctx.read("x")
        return {"y": x * x}


class Add(Node):
    type = "debug.add"
    version = 1
    doc = "Local: y = a + b (two inputs of the same shape)."
    inputs = (Port("a", "series"), Port("b", "series"))
    outputs = (Port("y", "series"),)
    params = (COST,)

    def specs(self, params, inputs, types):
        common_frame_count(inputs)
        if inputs["a"].frame_shape != inputs["b"].frame_shape:
            raise SpecError(f"inputs a {inputs['a'].frame_shape} and b {inputs['b'].frame_shape} differ in shape")
        return {"y": same_as(inputs, "a")}

    def compute(self, ctx):
        spend(ctx)
        return {"y": ctx.read("a") + ctx.read("b")}


class Warn(Node):
    type = "debug.warn"
    version = 1
    doc = ("Local: y = x, and a warning for each of the frames 'warn_at' its item holds, naming the frame, with the "
           "frame's values (for testing the warnings kept with the take).")
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("warn_at", "list", [], "frames to warn about", item_kind="int", min=0, max=10_000_000),
              Param("item_warning", "bool", False, "also one warning for the item as a whole"), COST)

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        x = ctx.read("x")
        for f in sorted(set(ctx.params["warn_at"]) & set(ctx.frames)):
            row = x[f - ctx.frames.start]
            ctx.warn(f"asked to warn here: the first value is {row[0]:.3f}", f,
                     {"first": row[0], "values": row})
        if ctx.params["item_warning"]:
            ctx.warn(f"asked to warn about frames {ctx.frames.start}-{ctx.frames.stop - 1}")
        return {"y": x}
