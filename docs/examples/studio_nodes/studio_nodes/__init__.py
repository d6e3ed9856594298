"""studio_nodes: studio's own dcsflow node, shipped as its own package.

``studio.deadband`` is a noise gate for animation channels: values whose magnitude stays under a
threshold are set to zero, so a channel that should rest does rest. It works on any ``series``
and keeps its channels' names (blend-shape weights stay named for the exporters).
"""

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, hookimpl


class Deadband(Node):
    type = "studio.deadband"
    version = 1
    doc = "Zeroes channel values whose magnitude is below 'threshold' (a noise gate)."
    inputs = (Port("x", "series", "channels to gate"),)
    outputs = (Port("y", "series", "gated channels"),)
    params = (Param("threshold", "float", 0.05, "values with |x| below this become 0", min=0.0, max=1e9),)

    def specs(self, params, inputs, types):
        x = inputs["x"]
        return {"y": FrameSpec(x.n_frames, x.frame_shape, x.dtype, labels=x.labels)}

    def compute(self, ctx):
        x = ctx.read("x")
        return {"y": np.where(np.abs(x) < ctx.params["threshold"], 0.0, x)}


@hookimpl
def dcsflow_node_types():
    return [Deadband]
