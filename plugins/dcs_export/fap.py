"""``export.fap``: a FAP stream as an ASCII MPEG-4 .fap file."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Param, Port, Whole
from dcsflow.face import fapfile

from .rate import FPS_PARAM, MASK_INPUT, fap_mask, fps


class FapFile(Node):
    type = "export.fap"
    version = 2
    doc = ("Writes FAPs as an ASCII .fap file (version 2.1, a 68-entry mask per frame, 0-based frame numbers), "
           "which Xface, Greta, VREng and visage play. The mask is the one given (input mask, fap.read's), else "
           "the encoder's (input fapu), else every FAP that is non-zero somewhere in the take; the frame rate the "
           "take's source gives, unless param fps says.")
    inputs = (Port("faps", "faps"), Port("fapu", "fapu", "the encoder's neutral face, for its mask", optional=True),
              MASK_INPUT)
    outputs = (Port("files", "files", "the .fap file"),)
    params = (Param("file", "str", "", "file name in the output folder (default: <node id>.fap)"),
              FPS_PARAM,
              Param("name", "str", "", "name written in the header (default: the node id)"))

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        faps = ctx.read("faps")
        mask = fap_mask(ctx, faps)
        name = ctx.params["name"] or ctx.node
        path = ctx.output_file(ctx.params["file"] or f"{ctx.node}.fap")
        fapfile.write(path, fapfile.FapStream(np.where(mask, faps, 0), mask, fps(ctx, "faps"), name))
        return {}
