"""Sources: values from nothing (a ramp), from a file, and a node that fails on purpose."""

from __future__ import annotations

import os

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError

from .common import COST, same_as, spend


class Ramp(Node):
    type = "debug.ramp"
    version = 1
    doc = "A source: y[f, k] = sin(0.1 f + seed + k) + f / 100. Journal edits of target 'debug' (key 'y') replace frames."
    outputs = (Port("y", "series"),)
    params = (Param("frames", "int", 100, "frames in the take", min=1, max=10_000_000),
              Param("width", "int", 4, "values per frame", min=1, max=1_000_000),
              Param("seed", "int", 0, "shifts the sine", min=0, max=2**31), COST)
    journal = "debug"

    def specs(self, params, inputs, types):
        return {"y": FrameSpec(params["frames"], (params["width"],), "float64")}

    def compute(self, ctx):
        spend(ctx)
        f = np.arange(ctx.frames.start, ctx.frames.stop, dtype=np.float64)[:, None]
        k = np.arange(ctx.params["width"], dtype=np.float64)[None, :]
        y = np.sin(0.1 * f + ctx.params["seed"] + k) + f / 100.0
        for i, frame in enumerate(ctx.frames):
            if "y" in ctx.edits(frame):
                y[i] = np.broadcast_to(np.asarray(ctx.edits(frame)["y"], dtype=np.float64), y[i].shape)
        return {"y": y}


class Load(Node):
    type = "debug.load"
    version = 1
    doc = "A source: a series read from a .npy file of shape [frames, width]."
    outputs = (Port("y", "series"),)
    params = (Param("file", "path", None, "the .npy file"), COST)

    def _array(self, params):
        try:
            a = np.load(params["file"], mmap_mode="r")
        except (OSError, ValueError) as e:
            raise SpecError(f"param 'file': cannot read {params['file']}: {e}")
        if a.ndim != 2:
            raise SpecError(f"param 'file': {params['file']} holds shape {a.shape}, expected [frames, width]")
        return a

    def specs(self, params, inputs, types):
        if params["file"] is None:
            raise SpecError("param 'file' is required")
        a = self._array(params)
        return {"y": FrameSpec(a.shape[0], (a.shape[1],), "float64")}

    def compute(self, ctx):
        spend(ctx)
        return {"y": np.asarray(self._array(ctx.params)[ctx.frames.start:ctx.frames.stop], dtype=np.float64)}


class Fail(Node):
    type = "debug.fail"
    version = 1
    doc = ("Local: y = x, but the items holding any of the frames 'fail_at' raise an error (for testing failure "
           "paths); with 'flaky', only their first attempt fails.")
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("fail_at", "list", [], "frames whose item fails", item_kind="int", min=0, max=10_000_000), COST,
              Param("flaky", "path", None, "a file each failing attempt marks: an item already marked there succeeds",
                    must_exist=False))

    def specs(self, params, inputs, types):
        return {"y": same_as(inputs, "x")}

    def compute(self, ctx):
        spend(ctx)
        bad = sorted(set(ctx.params["fail_at"]) & set(ctx.frames))
        flaky = ctx.params["flaky"]
        mark = f"{ctx.node} {ctx.frames.start}\n"
        if bad and flaky and os.path.exists(flaky) and mark in open(flaky).read():
            bad = []
        if bad:
            if flaky:
                with open(flaky, "a") as f:
                    f.write(mark)
            raise ValueError(f"asked to fail at frames {bad}")
        return {"y": ctx.read("x")}
