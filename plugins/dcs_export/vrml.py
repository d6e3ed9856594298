"""``export.vrml``: per-frame models as VRML 2.0 files, the 3D-DCS's own output format; with
param ``gzip``, gzip-compressed as ``.wrz`` (ISO/IEC 14772-1, VRML 97, allows a gzip-compressed
file, and VRML browsers read one as they read a plain one)."""

from __future__ import annotations

import gzip
from pathlib import Path, PurePosixPath

from dcsflow import FileSpec, Node, Param, Port, SpecError
from dcsflow.face.meshio import write_vrml, write_vrml_textured

from .meshseq import MeshSequenceExporter
from .naming import DIGITS, FOLDER
from .textures import TEXTURE_INPUTS, check_texture_inputs, faces_per_tile, write_into


class VRML(Node):
    type = "export.vrml"
    version = 1
    doc = ("Writes each frame's mesh as <folder>/<frame>.wrl (VRML 2.0), as the 3D-DCS did: the scans (input "
           "scan, with their vertex colours, or those of input colours: texture.scan's) or a fixed-topology sequence "
           "such as the conformed mesh (inputs mesh and topology, in mm; with inputs texture and texture_info, a "
           "Shape per UDIM tile with its frame's ImageTexture, the PNGs in <folder>/textures/); capture.models reads "
           "the .wrl files back. Param gzip: each file gzip-compressed, <folder>/<frame>.wrz.")
    inputs = (Port("scan", "scan", "a mesh per frame", optional=True),
              Port("colours", "scan.colours", "the scans' vertex colours, in place of their own (texture.scan)",
                   optional=True),
              Port("mesh", "mesh.sequence", "vertex positions per frame (with topology), mm", optional=True),
              Port("topology", "mesh.topology", "the faces of the mesh sequence", optional=True)) + TEXTURE_INPUTS
    outputs = (Port("files", "files", "one .wrl a frame"),)
    params = (FOLDER, DIGITS, Param("gzip", "bool", False, "write each file gzip-compressed, as <frame>.wrz"))

    def specs(self, params, inputs, types):
        scans, seq = inputs.get("scan") is not None, inputs.get("mesh") is not None
        if scans == seq or seq != (inputs.get("topology") is not None):
            raise SpecError("connect either input 'scan', or inputs 'mesh' and 'topology'")
        check_texture_inputs(inputs)
        if inputs.get("colours") is not None and not scans:
            raise SpecError("input 'colours' colours the scans of input 'scan': connect that too")
        if scans and inputs.get("texture") is not None:
            raise SpecError("input 'texture' goes with inputs 'mesh' and 'topology' (a scan has no UVs: texture.scan "
                            "colours its vertices)")
        return {"files": FileSpec(inputs["scan" if scans else "mesh"].n_frames)}

    def compute(self, ctx):
        folder = ctx.params["folder"] or ctx.node
        if ctx.connected("mesh"):
            meshes = ctx.read("mesh")
            topology = MeshSequenceExporter.topology(ctx, meshes.shape[1])
            textured = ctx.connected("texture")
            images = write_into(ctx, PurePosixPath(folder) / "textures", ctx.frames) if textured else None
            for i, (f, verts) in enumerate(zip(ctx.frames, meshes)):
                path = _file(ctx, folder, f)
                if images is None:
                    write_vrml(path, verts, topology["faces"], None, comment=f"dcsflow frame {f}")
                else:
                    parts = [(topology["faces"][faces], topology["faces_uv"][faces], images[tile][i].removeprefix("./"))
                             for tile, faces in faces_per_tile(topology, ctx.static("texture_info")["tiles"]).items()]
                    write_vrml_textured(path, verts, parts, topology["uv"], comment=f"dcsflow frame {f}")
                _compress(ctx, path)
            return {}
        scans = ctx.read("scan")
        colours = ctx.read("colours") if ctx.connected("colours") else scans
        for f, scan, rgb in zip(ctx.frames, scans, colours):
            if not len(scan["faces"]):
                ctx.warn("empty mesh: no file written", f)
                continue
            if len(rgb["rgb"]) != len(scan["vertices"]):
                raise ValueError(f"frame {f}: input 'colours' has {len(rgb['rgb'])} colours for a scan of "
                                f"{len(scan['vertices'])} vertices: are they of another scan?")
            path = _file(ctx, folder, f)
            write_vrml(path, scan["vertices"], scan["faces"], rgb["rgb"], comment=f"dcsflow frame {f}")
            _compress(ctx, path)
        return {}


def _file(ctx, folder: str, frame: int) -> Path:
    return ctx.output_file(f"{folder}/{frame:0{ctx.params['digits']}d}.{'wrz' if ctx.params['gzip'] else 'wrl'}")


def _compress(ctx, path: Path) -> None:
    """With param gzip, the file written compressed in place (no time stamp: the same model gives
    the same bytes)."""
    if ctx.params["gzip"]:
        path.write_bytes(gzip.compress(path.read_bytes(), mtime=0))
