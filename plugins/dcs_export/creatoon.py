"""``export.creatoon``: FAP channels and the head pose as a self-describing channel table.

CreaToon's own file formats are not published, so this follows no CreaToon specification: it is
a plain table an importer script for CreaToon (or any package) can read. Layout (UTF-8 text):

    # dcsflow channel table 1
    # {"fps": 25.0, "frames": F, "fapu_mm": {...}, "channels": [{"name", "fap", "unit", "min", "max"}, ...]}
    frame,time_s,<channel>,...
    0,0.0,...

one row a frame. FAP channels are in FAP units (column "unit" names the FAPU, whose size in mm
the header gives: a value times its FAPU's mm is a displacement); head_pitch/yaw/roll are also
given in degrees, from FAPs 48-50.
"""

from __future__ import annotations

import json

import numpy as np

from dcsflow import Node, Param, Port, Whole
from dcsflow.face import mpeg4

from .rate import FPS_PARAM, MASK_INPUT, fap_mask, fps

BLOCK = 1000


class CreaToon(Node):
    type = "export.creatoon"
    version = 2
    doc = ("Writes the FAPs of the mask and the head rotation as a channel table (<name>.channels.csv): a JSON "
           "header line with the frame rate, the FAP units in mm and each channel's unit and range, then one "
           "row a frame. For an importer into CreaToon, whose own formats are unpublished (docs/exports.md).")
    inputs = (Port("faps", "faps"), Port("fapu", "fapu", "the encoder's neutral face: its mask and FAP units"),
              MASK_INPUT)
    outputs = (Port("files", "files", "the channel table"),)
    params = (Param("name", "str", "", "file name without suffix (default: the node id)"),
              FPS_PARAM)

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        fapu = ctx.static("fapu")
        if not isinstance(fapu, dict) or "fapu" not in fapu:
            raise ValueError("input 'fapu' has no FAP units: connect the FAP encoder's fapu output")
        mask = fap_mask(ctx)
        rate = fps(ctx, "faps")
        numbers = [int(k) + 1 for k in np.flatnonzero(mask)]
        table = {f.number: f for f in mpeg4.faps()}
        (frames,) = ctx.allowed("faps")
        lo, hi = np.full(68, np.inf), np.full(68, -np.inf)
        for a in range(frames.start, frames.stop, BLOCK):  # ranges first, for the header
            block = ctx.read("faps", range(a, min(frames.stop, a + BLOCK)))
            lo, hi = np.minimum(lo, block.min(0)), np.maximum(hi, block.max(0))
        rotation = [n for n in mpeg4.HEAD_ROTATION if mask[n - 1]]
        channels = [{"name": table[n].name, "fap": n, "unit": table[n].fapu, "min": int(lo[n - 1]),
                     "max": int(hi[n - 1])} for n in numbers]
        channels += [{"name": f"{table[n].name}_deg", "fap": n, "unit": "deg",
                      "min": float(np.rad2deg(lo[n - 1] * mpeg4.ANGLE_UNIT)),
                      "max": float(np.rad2deg(hi[n - 1] * mpeg4.ANGLE_UNIT))} for n in rotation]
        header = {"fps": rate, "frames": len(frames), "first_frame": frames.start,
                  "fapu_mm": fapu["fapu"], "channels": channels}
        name = ctx.params["name"] or ctx.node
        with open(ctx.output_file(f"{name}.channels.csv"), "w", encoding="utf-8") as f:
            f.write("# dcsflow channel table 1\n# " + json.dumps(header) + "\n")
            f.write(",".join(["frame", "time_s"] + [c["name"] for c in channels]) + "\n")
            cols = [n - 1 for n in numbers]
            for a in range(frames.start, frames.stop, BLOCK):
                block = ctx.read("faps", range(a, min(frames.stop, a + BLOCK)))
                deg = np.rad2deg(block[:, [n - 1 for n in rotation]] * mpeg4.ANGLE_UNIT)
                for i, row in enumerate(block):
                    f.write(f"{a + i},{(a + i) / rate:.6f},"
                            + ",".join(str(int(v)) for v in row[cols])
                            + "".join(f",{d:.5f}" for d in deg[i]) + "\n")
        return {}
