"""Small numeric nodes with every temporal footprint.

They exist to exercise the engine (tests, benchmarks, a farm's smoke test) and to show plugin
authors each footprint at work on data simple enough to check by hand. Values are float64
vectors per frame (port type ``series``).
"""

from __future__ import annotations

import os
import time

import numpy as np

from dcsflow import (FrameSpec, Node, Param, Port, Reference, Segmented, SpecError, StaticSpec, Whole, Window,
                     common_frame_count, hookimpl)

_COST = Param("cost_ms", "float", 0.0, "simulated work per item (sleep), for tests and benchmarks",
              min=0, max=60000, units="ms", affects_output=False)


def _spend(ctx) -> None:
    if ctx.params["cost_ms"]:
        time.sleep(ctx.params["cost_ms"] / 1000)


def _same_as(inputs, port):
    spec = inputs[port]
    return FrameSpec(spec.n_frames, spec.frame_shape, spec.dtype)


class Ramp(Node):
    type = "debug.ramp"
    version = 1
    doc = "A source: y[f, k] = sin(0.1 f + seed + k) + f / 100. Journal edits of target 'debug' (key 'y') replace frames."
    outputs = (Port("y", "series"),)
    params = (Param("frames", "int", 100, "frames in the take", min=1, max=10_000_000),
              Param("width", "int", 4, "values per frame", min=1, max=1_000_000),
              Param("seed", "int", 0, "shifts the sine", min=0, max=2**31), _COST)
    journal = "debug"

    def specs(self, params, inputs, types):
        return {"y": FrameSpec(params["frames"], (params["width"],), "float64")}

    def compute(self, ctx):
        _spend(ctx)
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
    params = (Param("file", "path", None, "the .npy file"), _COST)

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
        _spend(ctx)
        return {"y": np.asarray(self._array(ctx.params)[ctx.frames.start:ctx.frames.stop], dtype=np.float64)}


class Fail(Node):
    type = "debug.fail"
    version = 1
    doc = ("Local: y = x, but the items holding any of the frames 'fail_at' raise an error (for testing failure "
           "paths); with 'flaky', only their first attempt fails.")
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("fail_at", "list", [], "frames whose item fails", item_kind="int", min=0, max=10_000_000), _COST,
              Param("flaky", "path", None, "a file each failing attempt marks: an item already marked there succeeds",
                    must_exist=False))

    def specs(self, params, inputs, types):
        return {"y": _same_as(inputs, "x")}

    def compute(self, ctx):
        _spend(ctx)
        bad = sorted(set(ctx.params["fail_at"]) & set(ctx.frames))
        flaky = ctx.params["flaky"]
        mark = f"{ctx.task.node} {ctx.frames.start}\n"
        if bad and flaky and os.path.exists(flaky) and mark in open(flaky).read():
            bad = []
        if bad:
            if flaky:
                with open(flaky, "a") as f:
                    f.write(mark)
            raise ValueError(f"asked to fail at frames {bad}")
        return {"y": ctx.read("x")}


class Scale(Node):
    type = "debug.scale"
    version = 1
    doc = "Local: y = factor * x + offset."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("factor", "float", 2.0, min=-1e9, max=1e9), Param("offset", "float", 0.0, min=-1e9, max=1e9), _COST)

    def specs(self, params, inputs, types):
        return {"y": _same_as(inputs, "x")}

    def compute(self, ctx):
        _spend(ctx)
        return {"y": ctx.read("x") * ctx.params["factor"] + ctx.params["offset"]}


class Square(Node):
    type = "debug.square"
    version = 1
    doc = "Local: y = x * x (a drop-in swap for debug.scale in overlays)."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (_COST,)

    def specs(self, params, inputs, types):
        return {"y": _same_as(inputs, "x")}

    def compute(self, ctx):
        _spend(ctx)
        x = ctx.read("x")
        return {"y": x * x}


class Add(Node):
    type = "debug.add"
    version = 1
    doc = "Local: y = a + b (two inputs of the same shape)."
    inputs = (Port("a", "series"), Port("b", "series"))
    outputs = (Port("y", "series"),)
    params = (_COST,)

    def specs(self, params, inputs, types):
        common_frame_count(inputs)
        if inputs["a"].frame_shape != inputs["b"].frame_shape:
            raise SpecError(f"inputs a {inputs['a'].frame_shape} and b {inputs['b'].frame_shape} differ in shape")
        return {"y": _same_as(inputs, "a")}

    def compute(self, ctx):
        _spend(ctx)
        return {"y": ctx.read("a") + ctx.read("b")}


class MovingAverage(Node):
    type = "debug.moving_average"
    version = 1
    doc = "Window(radius): y[f] = mean of x over [f - radius, f + radius] clipped to the take."
    inputs = (Port("x", "series"),)
    outputs = (Port("y", "series"),)
    params = (Param("radius", "int", 2, "half width of the window", min=0, max=10_000, units="frames"), _COST)

    def footprint(self, params):
        return Window(params["radius"])

    def specs(self, params, inputs, types):
        return {"y": _same_as(inputs, "x")}

    def compute(self, ctx):
        _spend(ctx)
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
    params = (Param("reference", "int", 0, "the reference frame", min=0, max=10_000_000), _COST)

    def footprint(self, params):
        return Reference((params["reference"],))

    def specs(self, params, inputs, types):
        return {"y": _same_as(inputs, "x")}

    def compute(self, ctx):
        _spend(ctx)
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
                    max=10_000_000), _COST)
    journal = "debug"

    def footprint(self, params):
        return Segmented()

    def keyframes(self, params):
        return sorted(set(params["keyframes"]) | {0})

    def specs(self, params, inputs, types):
        return {"y": _same_as(inputs, "x")}

    def compute(self, ctx):
        _spend(ctx)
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


class Mean(Node):
    type = "debug.mean"
    version = 1
    doc = "Static: the mean of x over the 'frames' listed (read once per take), and x minus it per frame."
    inputs = (Port("x", "series"),)
    outputs = (Port("mean", "table"), Port("y", "series"))
    params = (Param("frames", "list", [0], "frames averaged", item_kind="int", min=0, max=10_000_000), _COST)

    def static_frames(self, params):
        return sorted(set(params["frames"]))

    def specs(self, params, inputs, types):
        return {"mean": StaticSpec(inputs["x"].n_frames), "y": _same_as(inputs, "x")}

    def compute_static(self, ctx):
        rows = [ctx.read("x", range(f, f + 1))[0] for f in sorted(set(ctx.params["frames"])) if f < ctx.n_frames]
        if not rows:
            raise ValueError(f"none of the frames {ctx.params['frames']} is inside the take ({ctx.n_frames} frames)")
        return {"mean": np.mean(rows, axis=0).tolist()}

    def compute(self, ctx):
        _spend(ctx)
        return {"y": ctx.read("x") - np.asarray(ctx.static("mean"))}


class Points(Node):
    type = "debug.points"
    version = 1
    doc = "Local, ragged output: frame f holds (f mod 7) points (none on every 7th frame) derived from x."
    inputs = (Port("x", "series"),)
    outputs = (Port("points", "pointcloud"),)
    params = (_COST,)

    def compute(self, ctx):
        _spend(ctx)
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
    params = (_COST,)

    def compute(self, ctx):
        _spend(ctx)
        return {"y": np.array([[len(p["xyz"]), float(p["xyz"].sum())] for p in ctx.read("points")])}

    def specs(self, params, inputs, types):
        return {"y": FrameSpec(inputs["points"].n_frames, (2,), "float64")}


class Summary(Node):
    type = "debug.summary"
    version = 1
    doc = "Whole: writes <node id>.csv with the sum of x per frame, streaming chunk by chunk."
    inputs = (Port("x", "series"),)
    outputs = (Port("csv", "files"),)
    params = (Param("filename", "str", "", "output file name (default: <node id>.csv)"),
              Param("separator", "str", ",", "column separator", choices=(",", ";", "\t")), _COST)

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        _spend(ctx)
        name = ctx.params["filename"] or f"{ctx.task.node}.csv"
        step = ctx.task.frame_chunk
        with open(ctx.output_file(name), "w") as f:
            sep = ctx.params["separator"]
            f.write(f"frame{sep}sum\n")
            for a in range(0, ctx.n_frames, step):
                x = ctx.read("x", range(a, min(ctx.n_frames, a + step)))
                for i, s in enumerate(x.sum(axis=1)):
                    f.write(f"{a + i}{sep}{float(s)!r}\n")
        return {}


NODES = [Ramp, Load, Fail, Scale, Square, Add, MovingAverage, Relative, Cumulative, Mean, Points, Count, Summary]


@hookimpl
def dcsflow_node_types():
    return NODES


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
