"""A test plugin: a running sum outward from an anchor frame (footprint Outward)."""

import numpy as np

from dcsflow import Node, Outward, Param, Port, hookimpl


class OutwardSum(Node):
    type = "test.outward_sum"
    doc = ("y[anchor] = x[anchor]; after it y[f] = y[f - 1] + x[f], before it y[f] = y[f + 1] + x[f]; "
           "y = x at param 'keyframes'.")
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("anchor", "int", 0, min=0, max=1000),
              Param("keyframes", "list", [], item_kind="int", min=0, max=1000))

    def footprint(self, params):
        return Outward(params["anchor"])

    def keyframes(self, params):
        return params["keyframes"]

    def specs(self, params, inputs, types):
        return {"y": inputs["x"]}

    def compute(self, ctx):
        fp, keyframes = self.footprint(ctx.params), ctx.params["keyframes"]
        keys = set(fp.keys(keyframes))
        out = np.zeros((len(ctx.frames),) + ctx.read("x", range(ctx.frames.start, ctx.frames.start + 1)).shape[1:])
        for walk in fp.walks(ctx.frames.start, ctx.frames.stop, keyframes):
            prev = ctx.state("y") if walk.start == ctx.frames.start and walk.step == 1 else None
            for f in walk:
                x = ctx.read("x", range(f, f + 1))[0]
                prev = x if (f in keys or prev is None) else prev + x
                if f in ctx.frames:
                    out[f - ctx.frames.start] = prev
        return {"y": out}


@hookimpl
def dcsflow_node_types():
    return [OutwardSum]
