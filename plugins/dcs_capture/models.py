"""``capture.models``: per-frame 3D models as the 3D-DCS produced them (VRML 2.0, OBJ, PLY), their
size checked against a head's (dcsflow.face.units)."""

from __future__ import annotations

import functools
from pathlib import Path

from dcsflow import Node, Param, Port, RaggedSpec, RefusedPath, SpecError, check_folder, regular_files
from dcsflow.face import units
from dcsflow.face.meshio import SUFFIXES, MeshReadError, read


def model_files(folder: Path) -> list[Path]:
    """The model files of a folder, in name order; SpecError where the folder is not one, or one
    of its model files is not a regular file (a FIFO, a device)."""
    try:
        check_folder(folder)
        return regular_files(folder, SUFFIXES)
    except RefusedPath as e:
        raise SpecError(str(e)) from None


@functools.lru_cache(maxsize=8)
def _first_model_units(path: str, unit: str, stamp: tuple[int, int]) -> units.Finding | None:
    """What the size of a model file read in ``unit`` says of its units (``stamp``: the file's
    size and time, so that a changed file is read again); None where it cannot be read (its
    frame's item says why)."""
    try:
        return units.scan_units(read(Path(path), units.MM_PER_UNIT[unit]).vertices, unit)
    except MeshReadError:
        return None


def _said(path: Path, finding: units.Finding) -> str:
    return f"{path}: {finding.text} (param 'head': false for models of anything else)"


class Models(Node):
    type = "capture.models"
    version = 1
    doc = ("A folder of per-frame models (.wrl VRML 2.0, .obj, .ply), one file a frame in name order. The models "
           "are taken to be of a head or face: a first model whose size says param 'units' is off by a power of "
           "ten is refused before anything runs, naming the file and the units that fit; any frame's model far "
           "from a head's size is refused or warned about, naming the frame (dcsflow.face.units).")
    outputs = (Port("scan", "scan", "the model of each frame, mm"),)
    params = (Param("folder", "path", None, "folder of per-frame model files"),
              Param("units", "str", "mm", "units of the files", choices=tuple(units.MM_PER_UNIT)),
              Param("head", "bool", True, "the models are of a head or face, and their size is checked against "
                    "one's (false: models of anything else)", affects_output=False),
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
        files = self._files(params)
        if params["head"]:
            stat = files[0].stat()
            finding = _first_model_units(str(files[0]), params["units"], (stat.st_size, stat.st_mtime_ns))
            if finding is not None and finding.error:
                raise SpecError(_said(files[0], finding))
        return {"scan": RaggedSpec(len(files))}

    def compute(self, ctx):
        files = self._files(ctx.params)
        unit = ctx.params["units"]
        out = []
        for f in ctx.frames:
            try:
                mesh = read(files[f], units.MM_PER_UNIT[unit])
            except MeshReadError as e:
                raise ValueError(f"frame {f}: {e}")
            finding = units.scan_units(mesh.vertices, unit) if ctx.params["head"] else None
            if finding is not None and finding.error:
                raise ValueError(f"frame {f}: {_said(files[f], finding)}")
            if finding is not None:
                ctx.warn(_said(files[f], finding), f, finding.values)
            out.append(mesh.record())
        return {"scan": out}
