"""Exporters: the take's values as a CSV file, and as a text file a frame."""

from __future__ import annotations

from dcsflow import Node, Param, Port, Whole

from .common import COST, spend


class Summary(Node):
    type = "debug.summary"
    version = 1
    doc = "Whole: writes <node id>.csv with the sum of x per frame, streaming chunk by chunk."
    inputs = (Port("x", "series"),)
    outputs = (Port("csv", "files"),)
    params = (Param("filename", "str", "", "output file name (default: <node id>.csv)"),
              Param("separator", "str", ",", "column separator", choices=(",", ";", "\t")), COST)

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        spend(ctx)
        name = ctx.params["filename"] or f"{ctx.node}.csv"
        step = ctx.frame_chunk
        with open(ctx.output_file(name), "w") as f:
            sep = ctx.params["separator"]
            f.write(f"frame{sep}sum\n")
            for a in range(0, ctx.n_frames, step):
                x = ctx.read("x", range(a, min(ctx.n_frames, a + step)))
                for i, s in enumerate(x.sum(axis=1)):
                    f.write(f"{a + i}{sep}{float(s)!r}\n")
        return {}


class FrameFiles(Node):
    type = "debug.frame_files"
    version = 1
    doc = ("Whole: writes <node id>/<frame>.txt with each frame's values, keeping untouched the files its last run "
           "wrote from frames that have not changed (ctx.unchanged_frames, ctx.keep_file).")
    inputs = (Port("x", "series"),)
    outputs = (Port("files", "files"),)
    params = (COST,)

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        spend(ctx)
        unchanged = ctx.unchanged_frames("x")
        for frame in range(ctx.n_frames):
            name = f"{ctx.node}/{frame:06d}.txt"
            if frame in unchanged and ctx.keep_file(name):
                continue
            values = ctx.read("x", range(frame, frame + 1))[0]
            ctx.output_file(name).write_text(" ".join(repr(float(v)) for v in values) + "\n")
        return {}
