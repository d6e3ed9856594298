"""``blendshapes.read``: blend-shape weights per frame from a file (dcsflow.face.weightsfile): what
export.weights and export.livelink write, or a Live Link Face take from the phone."""

from __future__ import annotations

import functools
import os

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError
from dcsflow.face import weightsfile


@functools.lru_cache(maxsize=4)
def _read(path: str, stamp: tuple) -> weightsfile.Weights:
    return weightsfile.read(path)


def read(path: str) -> weightsfile.Weights:
    """The file's weights, read once per worker while it stays the same; SpecError naming it."""
    try:
        st = os.stat(path)
        return _read(path, (st.st_size, st.st_mtime_ns))
    except OSError:
        raise SpecError(f"param 'file': {path}: no such file") from None
    except weightsfile.WeightsFileError as e:
        raise SpecError(f"param 'file': {e}") from None


class ReadWeights(Node):
    type = "blendshapes.read"
    version = 1
    doc = ("Reads blend-shape weights per frame from a dcsflow weights CSV or JSON or a Live Link Face CSV, "
           "for blendshapes.retarget and the exporters.")
    outputs = (Port("weights", "series", "each shape's weight per frame, named as in the file, at its frame rate "
                    "where it says one (the JSON)"),)
    params = (
        Param("file", "path", None, "the weights file (.csv or .json)"),
        Param("frames", "int", 0, "frames in the take (0: as many as the file has); a file with fewer is an error",
              min=0, max=10_000_000),
    )

    def specs(self, params, inputs, types):
        if not params["file"]:
            raise SpecError("param 'file' is required: the weights file to read")
        got = read(str(params["file"]))
        n = params["frames"] or len(got.values)
        if len(got.values) < n or n == 0:
            raise SpecError(f"param 'file': {params['file']} has {len(got.values)} frames of weights, the take "
                            f"{n} (param 'frames')")
        return {"weights": FrameSpec(n, (len(got.names),), "float32", labels=got.names, fps=got.fps)}

    def compute(self, ctx):
        got = read(str(ctx.params["file"]))
        return {"weights": got.values[ctx.frames.start:ctx.frames.stop].astype(np.float32)}
