"""Ragged data: points per frame, and their count."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Port

from .common import COST, spend


class Points(Node):
    type = "debug.points"
    version = 1
    doc = "Local, ragged output: frame f holds (f mod 7) points (none on every 7th frame) derived from x."
    inputs = (Port("x", "series"),)
    outputs = (Port("points", "pointcloud"),)
    params = (COST,)

    def compute(self, ctx):
        spend(ctx)
        x = ctx.read("x")
        frames = []
        for i, f in enumerate(ctx.frames):
            n = f % 7
            xyz = (np.arange(n * 3, dtype=np.float32).reshape(n, 3) + np.float32(x[i, 0]))
            frames.append({"xyz": xyz, "rgb": np.full((n, 3), f % 256, np.uint8),
                           "normal": np.tile(np.float32([0, 0, 1]), (n, 1)),
                           "confidence": np.linspace(0, 1, n, dtype=np.float32), "pod": np.zeros(n, np.uint8)})
        return {"points": frames}


class Count(Node):
    type = "debug.count"
    version = 1
    doc = "Local, ragged input: per frame the number of points and the sum of their coordinates."
    inputs = (Port("points", "pointcloud"),)
    outputs = (Port("y", "series"),)
    params = (COST,)

    def compute(self, ctx):
        spend(ctx)
        return {"y": np.array([[len(p["xyz"]), float(p["xyz"].sum())] for p in ctx.read("points")])}

    def specs(self, params, inputs, types):
        return {"y": FrameSpec(inputs["points"].n_frames, (2,), "float64")}
