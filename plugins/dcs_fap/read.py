"""``fap.read``: an ASCII .fap file as a FAP stream in the store."""

from __future__ import annotations

from dcsflow import FrameSpec, Node, Param, Port, SpecError
from dcsflow.face import fapfile


def _stream(params) -> fapfile.FapStream:
    try:
        return fapfile.read(params["path"])
    except fapfile.FapFileError as e:
        raise SpecError(str(e)) from None


class Read(Node):
    type = "fap.read"
    version = 1
    doc = ("Reads an ASCII MPEG-4 .fap file (the Xface, Greta, VREng and visage dialects). FAPs a frame's mask "
           "leaves off are 0; FAPs 1 and 2 (visemes, expressions) are not kept.")
    outputs = (Port("faps", "faps", "FAP values per frame of the file"),)
    params = (Param("path", "path", None, "the .fap file"),)

    def specs(self, params, inputs, types):
        if params["path"] is None:
            raise SpecError("param 'path' is required: the .fap file to read")
        return {"faps": FrameSpec(len(_stream(params)), (68,), "int32")}

    def compute(self, ctx):
        stream = _stream(ctx.params)
        return {"faps": stream.faps[ctx.frames.start:ctx.frames.stop]}
