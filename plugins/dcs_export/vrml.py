"""``export.vrml``: per-frame models as VRML 2.0 files, the 3D-DCS's own output format."""

from __future__ import annotations

from dcsflow import Node, Param, Port
from dcsflow.meshio import write_vrml


class VRML(Node):
    type = "export.vrml"
    version = 1
    doc = "Writes each frame's scan mesh as <folder>/<frame>.wrl (VRML 2.0 with vertex colours); capture.models reads them back."
    inputs = (Port("scan", "scan", "a mesh per frame"),)
    outputs = (Port("files", "files", "one .wrl a frame"),)
    params = (Param("folder", "str", "", "sub-folder of the output folder (default: the node id)"),
              Param("digits", "int", 6, "digits of the frame number in file names", min=1, max=12))

    def compute(self, ctx):
        folder = ctx.params["folder"] or ctx.task.node
        for f, scan in zip(ctx.frames, ctx.read("scan")):
            if not len(scan["faces"]):
                ctx.warn("empty mesh: no file written", f)
                continue
            path = ctx.output_file(f"{folder}/{f:0{ctx.params['digits']}d}.wrl")
            write_vrml(path, scan["vertices"], scan["faces"], scan["rgb"], comment=f"dcsflow frame {f}")
        return {}
