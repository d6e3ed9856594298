"""``export.weights`` and ``export.livelink``: blend-shape weights per frame as files
(dcsflow.face.weightsfile): dcsflow's CSV and JSON with the shapes' own names, and Epic's Live Link
Face CSV with ARKit's 52 (dcsflow.face.arkit matches the names)."""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Param, Port, SpecError, Whole
from dcsflow.face import arkit, headpose, weightsfile

from .rate import DEFAULT_FPS, FPS_PARAM, fps


class _WeightsExporter(Node):
    inputs = (Port("weights", "series", "each shape's weight per frame (blendshapes.solve, blendshapes.retarget)"),)
    outputs = (Port("files", "files", "the exported files"),)
    params = (Param("name", "str", "", "file name without suffix (default: the node id)"),
              FPS_PARAM)

    def footprint(self, params):
        return Whole()

    def specs(self, params, inputs, types):
        spec = inputs["weights"]
        if len(spec.frame_shape) != 1 or not spec.labels:
            raise SpecError("input 'weights' must be one value per shape a frame, named by the shapes "
                            "(blendshapes.solve's weights)")
        return super().specs(params, inputs, types)

    def _weights(self, ctx) -> tuple[tuple[str, ...], np.ndarray]:
        w = ctx.read("weights").astype(np.float64)
        bad = np.flatnonzero(~np.isfinite(w).all(1))
        if len(bad):
            ctx.warn(f"{len(bad)} frames have no weights (the solve could not fit them): written as 0", int(bad[0]))
        return ctx.labels("weights"), np.nan_to_num(w)


class WeightsFile(_WeightsExporter):
    type = "export.weights"
    version = 1
    doc = ("Writes blend-shape weights per frame as <name>.csv (frame, time_s, one column per shape) and "
           "<name>.json ({fps, first_frame, names, weights}).")

    def compute(self, ctx):
        names, w = self._weights(ctx)
        name, rate = ctx.params["name"] or ctx.node, fps(ctx, "weights")
        first = ctx.allowed("weights")[0].start
        weightsfile.write_csv(ctx.output_file(f"{name}.csv"), names, w, rate, first)
        weightsfile.write_json(ctx.output_file(f"{name}.json"), names, w, rate, first)
        return {}


class LiveLink(_WeightsExporter):
    type = "export.livelink"
    version = 1
    doc = ("Writes blend-shape weights as a Live Link Face CSV (Unreal's LiveLinkFaceImporter, MetaHuman): "
           "Timecode, BlendShapeCount, ARKit's 52 shapes (matched by name, split shapes combined), the head's "
           "yaw, pitch and roll from input pose (radians), eye angles 0.")
    inputs = _WeightsExporter.inputs + (
        Port("pose", "pose", "the head pose per frame (blendshapes.solve's), for HeadYaw, HeadPitch, HeadRoll",
             optional=True),)
    params = _WeightsExporter.params + (
        Param("timecode", "str", "00:00:00:00", "the timecode of the take's first frame, HH:MM:SS:FF"),)

    def specs(self, params, inputs, types):
        try:
            weightsfile.parse_timecode(params["timecode"], params["fps"] or DEFAULT_FPS)
        except ValueError:
            raise SpecError(f"param 'timecode' = {params['timecode']!r}: expected HH:MM:SS:FF") from None
        return super().specs(params, inputs, types)

    def compute(self, ctx):
        names, w = self._weights(ctx)
        mapping, unmatched = arkit.matrix(names, arkit.ARKIT_52)
        if unmatched:
            ctx.warn(f"no shape of {len(names)} drives ARKit's {unmatched}: written as 0")
        ypr = np.zeros((len(w), 3))
        if ctx.connected("pose"):
            pitch_yaw_roll = headpose.euler_xyz(ctx.read("pose")[:, :3, :3])
            ypr = np.nan_to_num(pitch_yaw_roll[:, [1, 0, 2]])  # a frame the solve could not fit: 0
        name = ctx.params["name"] or ctx.node
        weightsfile.write_live_link(ctx.output_file(f"{name}.csv"), np.clip(w @ mapping, 0.0, 1.0), ypr,
                                    fps(ctx, "weights"), ctx.params["timecode"])
        return {}
