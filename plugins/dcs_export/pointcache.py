"""``export.pc2`` and ``export.mdd``: the exact per-vertex motion as point caches."""

from __future__ import annotations

from dcsflow.face import pointcache

from .meshseq import MeshSequenceExporter


class PC2(MeshSequenceExporter):
    type = "export.pc2"
    version = 2
    doc = ("Writes the mesh sequence as a 3ds Max point cache 2 (.pc2: little-endian, one sample a frame), which "
           "Max's Point Cache modifier, Maya, Houdini and Blender's Mesh Cache modifier read.")
    extension = ".pc2"
    params = MeshSequenceExporter.unitless_params

    def compute(self, ctx):
        return _write(ctx, self, lambda path, v, f: pointcache.PC2Writer(path, v, f))


class MDD(MeshSequenceExporter):
    type = "export.mdd"
    version = 2
    doc = ("Writes the mesh sequence as an MDD point cache (big-endian, with each frame's time), which LightWave, "
           "Blender's Mesh Cache modifier, Max and Houdini read.")
    extension = ".mdd"
    params = MeshSequenceExporter.unitless_params

    def compute(self, ctx):
        return _write(ctx, self, lambda path, v, f: pointcache.MDDWriter(path, v, f, self.fps(ctx)))


def _write(ctx, node: MeshSequenceExporter, open_writer) -> dict:
    (frames,) = ctx.allowed("mesh")

    def start(points: int):
        node.topology(ctx, points)
        return open_writer(node.path(ctx), points, len(frames))
    # a failure leaves the part-written file under the engine's temporary name
    pointcache.write_blocks(start, (block for _, block in node.blocks(ctx, node.scale(ctx))))
    return {}
