"""What the exporters of a fixed-topology mesh sequence share: units, streaming the frames in
blocks (memory stays flat however long the take), and the topology check."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Param, Port, SpecError, Whole

from .rate import FPS_PARAM, fps

#: scene units per millimetre
UNITS = {"mm": 1.0, "cm": 0.1, "m": 0.001, "in": 1 / 25.4}
BLOCK = 100  # frames read at a time


class MeshSequenceExporter(Node):
    """Base of exporters reading ``mesh`` (and ``topology``) whole, a block of frames at a time."""

    inputs = (Port("mesh", "mesh.sequence", "vertex positions per frame, mm (conform.rbf, filter.gaussian)"),
              Port("topology", "mesh.topology", "the mesh's faces (and UVs)"))
    outputs = (Port("files", "files", "the exported file"),)
    extension = ""
    common_params = (Param("file", "str", "", "file name in the output folder (default: <node id> and the "
                                                "format's extension)"),
                     FPS_PARAM,
                     Param("units", "str", "cm", "the file's length unit (the store is in mm)", choices=tuple(UNITS)))
    #: the same for formats that carry no unit of their own (point caches): mm, as the store
    unitless_params = common_params[:2] + (Param("units", "str", "mm", "the file's length unit (the format "
                                                  "records none; the store is in mm)", choices=tuple(UNITS)),)

    def footprint(self, params):
        return Whole()

    def specs(self, params, inputs, types):
        if inputs["mesh"].frame_shape[1:] != (3,):
            raise SpecError(f"input 'mesh' has frames of shape {inputs['mesh'].frame_shape}, expected [V, 3]")
        return super().specs(params, inputs, types)

    def path(self, ctx):
        return ctx.output_file(ctx.params["file"] or f"{ctx.node}{self.extension}")

    @staticmethod
    def fps(ctx) -> float:
        """The frame rate to write: the param, else the mesh's source's, else 25."""
        return fps(ctx, "mesh")

    @staticmethod
    def scale(ctx) -> float:
        return UNITS[ctx.params["units"]]

    @staticmethod
    def topology(ctx, n_vertices: int) -> dict:
        """The topology, checked against the sequence: ValueError if its faces name other vertices."""
        topo = ctx.static("topology")
        faces = np.asarray(topo["faces"])
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= n_vertices:
            raise ValueError(f"input 'topology' has faces naming vertices up to {int(faces.max())}, but the mesh "
                             f"sequence has {n_vertices} vertices a frame: the topology does not belong to it")
        return topo

    @staticmethod
    def blocks(ctx, scale: float = 1.0):
        """(first frame, positions [n, V, 3] float64 in file units) for every block of the take."""
        (frames,) = ctx.allowed("mesh")
        for a in range(frames.start, frames.stop, BLOCK):
            yield a, ctx.read("mesh", range(a, min(frames.stop, a + BLOCK))).astype(np.float64) * scale
