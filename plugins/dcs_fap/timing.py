"""``fap.exaggerate`` and ``fap.retime``: what the paper leaves to the animator, as nodes."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, Whole
from dcsflow.face import mpeg4


def gains(params) -> np.ndarray:
    """[68] gain per FAP: the overall gain, then group gains, then single-FAP gains (by number or name)."""
    g = np.full(mpeg4.N_FAPS, float(params["gain"]))
    table = mpeg4.faps()
    names = mpeg4.by_name()
    for key, value in (params["groups"] or {}).items():
        try:
            group = mpeg4.group_of(key)
        except KeyError as e:
            raise SpecError(f"param 'groups': {e.args[0]}") from None
        g[[f.number - 1 for f in table if f.group == group]] = float(value)
    for key, value in (params["faps"] or {}).items():
        number = int(key) if str(key).isascii() and str(key).isdigit() else getattr(names.get(str(key)), "number", None)
        if number is None or not 1 <= number <= mpeg4.N_FAPS:
            raise SpecError(f"param 'faps': there is no FAP '{key}' (give a number 1-68 or a name like open_jaw)")
        g[number - 1] = float(value)
    flipped = [f"{f.number} {f.name}" for f in table if not f.bidirectional and f.translational and g[f.number - 1] < 0]
    if flipped:
        raise SpecError(f"FAPs {', '.join(flipped)} are unidirectional: their gain must be >= 0")
    return g


class Exaggerate(Node):
    type = "fap.exaggerate"
    version = 1
    doc = ("Scales FAPs: an overall gain, per-group gains (by number or name: eyebrows, outer_lips, "
           "head_rotation, ...) and per-FAP gains (by number or name). A unidirectional FAP (open_jaw, ...) takes no "
           "negative gain.")
    inputs = (Port("faps", "faps"),)
    outputs = (Port("faps", "faps"),)
    params = (
        Param("gain", "float", 1.0, "gain of every FAP", min=-10.0, max=10.0),
        Param("groups", "dict", {}, "gain per FAP group, e.g. {eyebrows: 1.5, head_rotation: 1.0}"),
        Param("faps", "dict", {}, "gain per FAP, e.g. {open_jaw: 1.3, 31: 2.0}"),
    )

    def specs(self, params, inputs, types):
        gains(params)
        return {"faps": inputs["faps"]}

    def compute(self, ctx):
        return {"faps": np.rint(ctx.read("faps") * gains(ctx.params)).astype(np.int32)}


def time_map(params, n_in: int) -> np.ndarray:
    """For every output frame, the (fractional) source frame it shows."""
    keys = params["keys"]
    if keys:
        try:
            pairs = np.array(keys, float).reshape(-1, 2)
        except ValueError:
            raise SpecError("param 'keys' must be a list of [output_frame, source_frame] pairs") from None
        out_f, src_f = pairs[:, 0], pairs[:, 1]
        if len(pairs) < 2 or np.any(np.diff(out_f) <= 0) or np.any(np.diff(src_f) < 0):
            raise SpecError("param 'keys': at least two [output_frame, source_frame] pairs, output frames "
                            "increasing and source frames never going back")
        if src_f.min() < 0 or src_f.max() > n_in - 1:
            raise SpecError(f"param 'keys': source frames must lie in 0..{n_in - 1}")
        return np.interp(np.arange(int(out_f[-1]) + 1), out_f, src_f)
    n_out = max(1, int(np.floor((n_in - 1) / params["speed"])) + 1)
    return np.minimum(np.arange(n_out) * params["speed"], n_in - 1)


class Retime(Node):
    type = "fap.retime"
    version = 1
    doc = ("Re-times a FAP stream: a constant speed (2 = twice as fast, 0.5 = half speed), or a piecewise-linear "
           "time warp through [output_frame, source_frame] keys. Values between source frames are interpolated "
           "linearly and rounded.")
    inputs = (Port("faps", "faps"),)
    outputs = (Port("faps", "faps"),)
    params = (
        Param("speed", "float", 1.0, "playback speed", min=0.01, max=100.0),
        Param("keys", "list", [], "time warp: [output_frame, source_frame] pairs (overrides speed)"),
    )

    def footprint(self, params):
        return Whole()

    def specs(self, params, inputs, types):
        return {"faps": FrameSpec(len(time_map(params, inputs["faps"].n_frames)), (68,), "int32")}

    def compute(self, ctx):
        src = ctx.read("faps").astype(np.float64)
        t = time_map(ctx.params, len(src))
        lo = np.floor(t).astype(int)
        hi = np.minimum(lo + 1, len(src) - 1)
        w = (t - lo)[:, None]
        return {"faps": np.rint(src[lo] * (1 - w) + src[hi] * w).astype(np.int32)}
