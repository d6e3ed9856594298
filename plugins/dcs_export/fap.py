"""``export.fap``: a FAP stream as an ASCII MPEG-4 .fap file."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Param, Port, Whole
from dcsflow.face import fapfile


class FapFile(Node):
    type = "export.fap"
    version = 1
    doc = ("Writes FAPs as an ASCII .fap file (version 2.1, a 68-entry mask per frame, 0-based frame numbers), "
           "which Xface, Greta, VREng and visage play. The mask is the encoder's (input fapu) where connected, "
           "else every FAP that is non-zero somewhere in the take.")
    inputs = (Port("faps", "faps"), Port("fapu", "fapu", "the encoder's neutral face, for its mask", optional=True))
    outputs = (Port("files", "files", "the .fap file"),)
    params = (Param("file", "str", "", "file name in the output folder (default: <node id>.fap)"),
              Param("fps", "float", 25.0, "frame rate written in the header", min=0.1, max=1000.0, units="Hz"),
              Param("name", "str", "", "name written in the header (default: the node id)"))

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        faps = ctx.read("faps")
        fapu = ctx.static("fapu")
        mask = np.array(fapu["mask"], bool) if fapu is not None else (faps != 0).any(axis=0)
        name = ctx.params["name"] or ctx.task.node
        path = ctx.output_file(ctx.params["file"] or f"{ctx.task.node}.fap")
        fapfile.write(path, fapfile.FapStream(np.where(mask, faps, 0), mask, ctx.params["fps"], name))
        return {}
