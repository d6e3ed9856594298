"""``filter.gaussian`` and ``filter.gaussian_landmarks``: each vertex (or landmark) trajectory
convolved with the symmetric Gaussian kernel of the paper (docs/design.md, References), section 4.

The kernel has sigma in frames and reaches ceil(4 sigma) frames each way; at the ends of the take
it is cut off and renormalised, so an item that reads its frames plus that halo computes exactly
what filtering the whole take at once does. The half-power cutoff of a Gaussian of sigma frames
at fps frames a second is sqrt(ln 2) / (2 pi sigma / fps) Hz: 3.3 Hz for sigma 1 at 25 fps.
"""

from __future__ import annotations

import functools
import math
import os

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, Window
from dcsflow.face import vertexmap
from dcsflow.face import headpose


def halo(sigma: float) -> int:
    return math.ceil(4 * sigma)


def kernel(sigma: float) -> np.ndarray:
    r = halo(sigma)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    return k / k.sum()


def _correlate(x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """sum_j k[j] x[t + j - r] along frames for a symmetric kernel k, with zeros beyond the ends:
    a multiply-add of contiguous shifted slices per pair of taps (several times faster than a
    strided convolution along axis 0), in x's own float type."""
    r = len(k) // 2
    n = len(x)
    padded = np.zeros((n + 2 * r, *x.shape[1:]), x.dtype)
    padded[r:r + n] = x
    out = padded[r:r + n] * x.dtype.type(k[r])
    pair = np.empty_like(out)
    for j in range(r):
        np.add(padded[j:j + n], padded[2 * r - j:2 * r - j + n], out=pair)
        pair *= x.dtype.type(k[j])
        out += pair
    return out


def smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """x [F, ...] filtered along frames, the kernel cut off and renormalised at the ends of the
    take and around unknown (NaN) values, which stay NaN; float32 stays float32."""
    x = x if x.dtype in (np.float32, np.float64) else x.astype(np.float64)
    if sigma <= 0:
        return x.copy()
    k = kernel(sigma)
    known = np.isfinite(x)
    if known.all():
        den = _correlate(np.ones(len(x), x.dtype), k)
        return _correlate(x, k) / den.reshape(-1, *([1] * (x.ndim - 1)))
    num = _correlate(np.where(known, x, 0), k)
    den = _correlate(known.astype(x.dtype), k)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(known, num / den, np.nan)


def _stamp(path: str | None) -> tuple:
    """What says a file is the same as before: its size and modification time."""
    if not path:
        return ()
    try:
        st = os.stat(path)
    except OSError:
        return ()
    return st.st_size, st.st_mtime_ns


@functools.lru_cache(maxsize=8)
def _sigma_per_point(sigma: float, sigma_map: str | None, map_stamp: tuple, mask: str | None, mask_stamp: tuple,
                     n_points: int) -> np.ndarray:
    """The files read once per worker while they stay the same, not once per item."""
    try:
        sig = (vertexmap.values(sigma_map, n_points, "sigma_map", 0.0, 100.0) if sigma_map
               else np.full(n_points, sigma))
        if mask:
            sig = np.where(vertexmap.flags(mask, n_points, "mask"), sig, 0.0)
    except vertexmap.VertexMapError as e:
        raise SpecError(str(e)) from None
    if len(np.unique(sig)) > 64:
        raise SpecError("param 'sigma_map' has more than 64 distinct sigmas: round them (each costs a pass)")
    sig.setflags(write=False)
    return sig


class _Gaussian(Node):
    """What both filters share; subclasses name the data's port type."""

    data_type = ""
    data_doc = ""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        cls.inputs = (Port("input", cls.data_type, cls.data_doc),
                      Port("pose", "pose", "the head pose per frame: filter in the head's frame (the rigid motion "
                           "taken out first and put back after)", optional=True))
        cls.outputs = (Port("output", cls.data_type, "the filtered " + cls.data_doc),)

    params = (
        Param("sigma", "float", 1.0, "the kernel's sigma in frames; its half-power cutoff is "
              "sqrt(ln 2) fps / (2 pi sigma) Hz: at 25 fps 6.6 Hz for 0.5, 3.3 Hz for 1, 1.7 Hz for 2, "
              "0.8 Hz for 4", min=0.05, max=100.0, units="frames"),
        Param("sigma_map", "path", None, "a sigma per point (.npy or text, one number each, 0 = unfiltered), "
              "instead of 'sigma'"),
        Param("mask", "path", None, "only these points are filtered (.npy flags or ids, or a text file of ids)"),
    )

    def footprint(self, params):
        return Window(halo(self._max_sigma(params)))

    @staticmethod
    def _max_sigma(params) -> float:
        if params.get("sigma_map"):
            try:
                return float(np.max(vertexmap.values(params["sigma_map"], None, "sigma_map", 0.0, 100.0)))
            except vertexmap.VertexMapError:
                return params["sigma"]  # specs() reports the file's problem
        return params["sigma"]

    @staticmethod
    def _sigmas(params, n_points: int) -> np.ndarray:
        """[N] sigma per point (0 = unfiltered); SpecError naming the param and file."""
        return _sigma_per_point(params["sigma"], params["sigma_map"], _stamp(params["sigma_map"]), params["mask"],
                                _stamp(params["mask"]), n_points)

    def specs(self, params, inputs, types):
        spec = inputs["input"]
        self._sigmas(params, spec.frame_shape[0])
        return {"output": FrameSpec(spec.n_frames, spec.frame_shape, spec.dtype, labels=spec.labels)}

    def compute(self, ctx):
        (window,) = ctx.allowed("input")
        x = ctx.read("input")
        pose = ctx.read("pose") if ctx.connected("pose") else None
        if pose is not None:
            x = headpose.to_head(x.astype(np.float64), pose)
        sig = self._sigmas(ctx.params, x.shape[1])
        levels = np.unique(sig[sig > 0])
        if len(levels) == 1 and (sig == levels[0]).all():
            y = smooth(x, float(levels[0]))
        else:
            y = x.copy()
            for s in levels:
                pick = sig == s
                y[:, pick] = smooth(x[:, pick], float(s))
        if pose is not None:
            y = headpose.from_head(y, pose)
        a = ctx.frames.start - window.start
        return {"output": y[a:a + len(ctx.frames)]}


class Gaussian(_Gaussian):
    type = "filter.gaussian"
    version = 1
    doc = ("Smooths each vertex trajectory of a mesh sequence through time with a symmetric Gaussian kernel "
           "(sigma in frames, window ceil(4 sigma) each way); optionally per-vertex sigmas or a mask, and in the "
           "head's frame when a pose is given.")
    data_type = "mesh.sequence"
    data_doc = "vertex positions per frame, mm"


class GaussianLandmarks(_Gaussian):
    type = "filter.gaussian_landmarks"
    version = 1
    doc = "As filter.gaussian, for landmark trajectories (NaN where a landmark is unknown stays NaN)."
    data_type = "landmarks"
    data_doc = "landmark positions per frame, mm"
