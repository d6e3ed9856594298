"""``fap.read``: an ASCII .fap file as a FAP stream in the store."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face import fapfile


def _stream(params) -> fapfile.FapStream:
    try:
        return fapfile.read(params["path"])
    except fapfile.FapFileError as e:
        raise SpecError(str(e)) from None


class Read(Node):
    type = "fap.read"
    version = 2
    doc = ("Reads an ASCII MPEG-4 .fap file (the Xface, Greta, VREng and visage dialects). FAPs a frame's mask "
           "leaves off are 0; FAPs 1 and 2 (visemes, expressions) are not kept.")
    outputs = (Port("faps", "faps", "FAP values per frame of the file, at its frame rate"),
               Port("mask", "fap.mask", "the FAPs the file gives (its frames' masks together)"))
    params = (Param("path", "path", None, "the .fap file"),)

    def specs(self, params, inputs, types):
        if params["path"] is None:
            raise SpecError("param 'path' is required: the .fap file to read")
        stream = _stream(params)
        return {"faps": FrameSpec(len(stream), (68,), "int32", fps=stream.fps or None),
                "mask": StaticSpec(len(stream))}

    def compute_static(self, ctx):
        return {"mask": [bool(m) for m in np.asarray(_stream(ctx.params).mask).reshape(-1, 68).any(axis=0)]}

    def compute(self, ctx):
        stream = _stream(ctx.params)
        return {"faps": stream.faps[ctx.frames.start:ctx.frames.stop]}
