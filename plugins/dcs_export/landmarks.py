"""``export.landmarks``: landmarks per frame with their confidence, as CSV and JSON."""

from __future__ import annotations

import csv
import json

import numpy as np

from dcsflow import Node, Param, Port, SpecError, Whole

from .rate import FPS_PARAM, fps


class LandmarksFile(Node):
    type = "export.landmarks"
    version = 1
    doc = ("Writes landmarks per frame with confidence: <name>.csv (one row per frame and landmark: frame, id, "
           "x, y, z in mm, confidence; empty where unknown) and <name>.json ({labels, units, frames: [[x, y, z] "
           "per landmark] per frame, confidence}).")
    inputs = (Port("landmarks", "landmarks"), Port("confidence", "landmarks.confidence", optional=True))
    outputs = (Port("files", "files", "the CSV and JSON files"),)
    params = (Param("name", "str", "", "file name without suffix (default: the node id)"),
              FPS_PARAM)

    def footprint(self, params):
        return Whole()

    def specs(self, params, inputs, types):
        if not inputs["landmarks"].labels:
            raise SpecError("input 'landmarks' does not name its landmarks")
        return super().specs(params, inputs, types)

    def compute(self, ctx):
        labels = ctx.labels("landmarks")
        xyz = ctx.read("landmarks").astype(np.float64)
        conf = ctx.read("confidence") if ctx.connected("confidence") else np.where(np.isfinite(xyz).all(-1), 1.0, 0.0)
        name = ctx.params["name"] or ctx.node
        with open(ctx.output_file(f"{name}.csv"), "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["frame", "landmark", "x_mm", "y_mm", "z_mm", "confidence"])
            for frame in range(len(xyz)):
                for i, lid in enumerate(labels):
                    p = xyz[frame, i]
                    cells = [f"{v:.4f}" for v in p] if np.isfinite(p).all() else ["", "", ""]
                    w.writerow([frame, lid, *cells, f"{float(conf[frame, i]):.4f}"])
        doc = {"labels": list(labels), "units": "mm", "fps": fps(ctx, "landmarks"),
               "frames": [[[round(float(v), 4) for v in p] if np.isfinite(p).all() else None for p in fr] for fr in xyz],
               "confidence": np.round(np.asarray(conf, float), 4).tolist()}
        with open(ctx.output_file(f"{name}.json"), "w") as f:
            json.dump(doc, f)
        return {}
