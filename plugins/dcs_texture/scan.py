"""``texture.scan``: each scan's vertex colours from the colour cameras, as the 3D-DCS's VRML models
carried them: every vertex's colour blended from the cameras that see it (``blend``), in place of
the colour of its nearest stereo point (one pod's camera, shading and all)."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Port, RaggedSpec, lazy_import
from dcsflow.face.camera import cameras_of

from .blend import blend
from .colour import srgb_codes
from .node import BLEND_PARAMS, blend_params, check_cameras, live_cameras
from .points import surface_points

sparse = lazy_import("scipy.sparse")


class ScanColours(Node):
    type = "texture.scan"
    version = 3
    doc = ("Each scan's vertex colours from the colour cameras: blended from the views that see each vertex "
           "(depth-tested against the scan, weighted by angle and distance, feathered at depth edges), the strobe's "
           "shading and the cameras' colour balance evened out; a vertex no camera sees keeps its colour. Only "
           "the colours are stored: export.vrml and the mark-up page put them on the scans.")
    inputs = (Port("scan", "scan", "the scans, mm, in the calibration's frame"),
              Port("colour", "images.colour", "the colour cameras' images"),
              Port("calibration", "calibration", "the rig's cameras"))
    outputs = (Port("colours", "scan.colours", "each scan vertex's colour from the cameras (sRGB)"),)
    params = BLEND_PARAMS

    def specs(self, params, inputs, types):
        return {"colours": RaggedSpec(min(inputs["scan"].n_frames, inputs["colour"].n_frames))}

    def compute(self, ctx):
        cams = cameras_of(ctx.static("calibration"), "colour")
        scans, images = ctx.read("scan"), ctx.read("colour")
        check_cameras(cams, images)
        bp = blend_params(ctx.params)
        out = []
        for i, frame in enumerate(ctx.frames):
            scan = scans[i]
            rgb = np.array(scan["rgb"], np.uint8)
            live = live_cameras(ctx, frame, cams, images[i])
            if len(scan["faces"]) and live:
                n = len(scan["vertices"])
                b = blend(scan["vertices"], scan["faces"], surface_points(sparse.identity(n, np.float32, format="csr")),
                          [cams[k] for k in live], images[i, live], bp)
                seen = b.weight > 0
                rgb[seen] = srgb_codes(b.colour[:, seen].T)
            out.append({"rgb": rgb})
        return {"colours": out}
