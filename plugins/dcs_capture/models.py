"""``capture.models``: per-frame 3D models as the 3D-DCS produced them (VRML 2.0, OBJ, PLY)."""

from __future__ import annotations

from pathlib import Path

from dcsflow import Node, Param, Port, RaggedSpec, RefusedPath, SpecError, check_folder, regular_files
from dcsflow.face.meshio import SUFFIXES, MeshReadError, read

UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def model_files(folder: Path) -> list[Path]:
    """The model files of a folder, in name order; SpecError where the folder is not one, or one
    of its model files is not a regular file (a FIFO, a device)."""
    try:
        check_folder(folder)
        return regular_files(folder, SUFFIXES)
    except RefusedPath as e:
        raise SpecError(str(e)) from None


class Models(Node):
    type = "capture.models"
    version = 1
    doc = "A folder of per-frame models (.wrl VRML 2.0, .obj, .ply), one file a frame in name order."
    outputs = (Port("scan", "scan", "the model of each frame, mm"),)
    params = (Param("folder", "path", None, "folder of per-frame model files"),
              Param("units", "str", "mm", "units of the files", choices=tuple(UNITS)),
              Param("first", "int", 0, "first frame to take", min=0, max=10_000_000),
              Param("frames", "int", 0, "frames to take (0: all from 'first')", min=0, max=10_000_000))

    def _files(self, params) -> list[Path]:
        if params["folder"] is None:
            raise SpecError("param 'folder' is required")
        folder = Path(params["folder"])
        files = model_files(folder)
        if not files:
            raise SpecError(f"{folder}: no model files ({', '.join(SUFFIXES)})")
        first, n = params["first"], params["frames"] or len(files) - params["first"]
        if n <= 0 or first + n > len(files):
            raise SpecError(f"{folder}: frames {first}..{first + max(n, 1) - 1} asked, the folder has {len(files)}")
        return files[first:first + n]

    def specs(self, params, inputs, types):
        return {"scan": RaggedSpec(len(self._files(params)))}

    def compute(self, ctx):
        files = self._files(ctx.params)
        out = []
        for f in ctx.frames:
            try:
                out.append(read(files[f], UNITS[ctx.params["units"]]).record())
            except MeshReadError as e:
                raise ValueError(f"frame {f}: {e}")
        return {"scan": out}
