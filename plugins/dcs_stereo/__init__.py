"""Stereo: depth from each calibrated pod's mono pair. ``stereo.sgbm`` and ``stereo.bm``."""

from __future__ import annotations

import abc
import dataclasses

import cv2
import numpy as np

from dcsflow.face import threads
from dcsflow import FrameSpec, Node, Param, Port, RaggedSpec, SpecError, StaticSpec, hookimpl

from .depthrange import SAMPLE_FRAME, DepthLimit, pod_range, warn_if_crowded
from .matching import Checks, empty_points, match_pod
from .pair import PairError, pair, pods, unpaired

_POOL = threads.pool(2, "stereo")

_COMMON = (
    DepthLimit("near_mm", "float", None, "nearest depth to look for, along each pod's left camera's axis; absent "
               "or 'auto': found per pod from the take's first frame (features matched across the pair)", min=10.0,
               max=100000.0, units="mm"),
    DepthLimit("far_mm", "float", None, "farthest depth to look for (as near_mm)", min=10.0, max=100000.0,
               units="mm"),
    Param("block_size", "int", 3, "matching window (odd)", min=1, max=51, units="px"),
    Param("uniqueness", "int", 0, "uniqueness ratio (%): a match must beat the second best by this much (0: off; "
          "the left-right check and the WLS confidence reject ambiguous matches)", min=0, max=100),
    Param("speckle_window", "int", 0, "largest speckle region removed (0: off)", min=0, max=10000, units="px"),
    Param("speckle_range", "int", 2, "disparity variation within a speckle", min=0, max=64, units="px"),
    Param("wls", "bool", True, "check the matches by the WLS filter's confidence (opencv-contrib ximgproc); with "
          "refine off, keep its filtered disparity"),
    Param("wls_lambda", "float", 8000.0, "WLS smoothness (of what is kept with refine off, and of what fill fills "
          "where no match was)", min=0.0, max=1e6),
    Param("wls_sigma", "float", 1.5, "WLS edge sensitivity (as wls_lambda)", min=0.01, max=100.0),
    Param("max_lr_px", "float", 1.0, "left-right check: largest disagreement of the two matches", min=0.0,
          max=64.0, units="px"),
    Param("min_confidence", "float", 0.5, "keep pixels whose WLS confidence is at least this", min=0.0, max=1.0),
    Param("edge_radius", "int", 1, "the WLS filter's confidence is 0 this close to a depth edge it finds", min=0,
          max=50, units="px"),
    Param("refine", "bool", True, "refine each kept match to sub-pixel precision against the images (a "
          "Lucas-Kanade fit along the rows, which the matcher's own parabola pulls towards whole pixels); off: the "
          "WLS filter's disparity where it is within a pixel of the match"),
    Param("refine_window", "int", 9, "the window each refined match is fitted over", min=3, max=51, units="px"),
    Param("refine_iterations", "int", 2, "refinement steps", min=1, max=20),
    Param("max_refine_px", "float", 0.5, "a refinement that moves a match further than this is not taken (a window "
          "across a depth edge)", min=0.0, max=16.0, units="px"),
    Param("smooth_px", "float", 1.0, "Gaussian smoothing (sigma) of the disparity over the pixels that have one (0: "
          "none)", min=0.0, max=20.0, units="px"),
    Param("backdrop_margin_px", "int", 3, "leave out the pixels this close to the unlit backdrop, where a window "
          "matches the head's outline rather than its surface", min=0, max=50, units="px"),
    Param("fill", "bool", False, "fill the holes a projector lights: from the matcher's own match, unchecked, else "
          "from the WLS filter's interpolation (confidence 0.001); off: holes stay holes"),
    Param("min_signal", "float", 12.0, "ignore pixels darker than this on average (unlit backdrop)", min=0.0,
          max=255.0, units="DN"),
    Param("min_texture", "float", 4.0, "a pod whose images vary less than this (grey-level std) is empty",
          min=0.0, max=255.0, units="DN"),
)


class _Stereo(Node, abc.ABC):
    inputs = (Port("mono", "images.mono", "mono cameras, pod-major"),
              Port("colour", "images.colour", "colour cameras", optional=True),
              Port("calibration", "calibration", "the rig's cameras"))
    outputs = (Port("points", "pointcloud", "all pods' points in the rig frame, mm"),
               Port("depth", "depth", "per pod, depth in its left camera's pixels (mm, 0 unknown)"),
               Port("depth_range", "table", "per pod, the depths searched: {pods: [{pod, near_mm, far_mm, found "
                    "(the limits found from the take), matches (features matched in its first frame)}]}"))

    def specs(self, params, inputs, types):
        near, far = params["near_mm"], params["far_mm"]
        if near is not None and far is not None and near >= far:
            raise SpecError(f"params near_mm {near:g} and far_mm {far:g}: the nearest depth must be nearer than the "
                            "farthest")
        mono = inputs["mono"]
        c, h, w = mono.frame_shape
        return {"points": RaggedSpec(mono.n_frames), "depth": FrameSpec(mono.n_frames, (c // 2, h, w), "float32"),
                "depth_range": StaticSpec(mono.n_frames)}

    def static_frames(self, params):
        return [SAMPLE_FRAME]

    def compute_static(self, ctx):
        """Each pod's depth range, from the params or found from the first frame (depthrange.py),
        checked by rectifying the pair for it: PairError naming the pod if it cannot be."""
        p, calib = ctx.params, ctx.static("calibration")
        mono = ctx.read("mono")[0]
        names = _mono_names(calib)
        ranges = []
        for pod, left, right, _ in pods(calib):
            r = pod_range(pod, left, right, mono[names.index(left.name)], mono[names.index(right.name)],
                          p["near_mm"], p["far_mm"], ctx.warn)
            if r["near_mm"] is not None:
                try:
                    pair(left, right, r["near_mm"], r["far_mm"])
                except PairError as e:
                    raise PairError(f"pod {pod} ({left.name}, {right.name}): {e}") from None
            ranges.append(r)
        return {"depth_range": {"pods": ranges}}

    @abc.abstractmethod
    def matchers(self, params, min_disp: int, num_disp: int):
        """(left matcher, right matcher or None, WLS filter or None) for this disparity range."""

    def compute(self, ctx):
        p = ctx.params
        calib = ctx.static("calibration")
        ranges = {r["pod"]: r for r in ctx.static("depth_range")["pods"]}
        mono = ctx.read("mono")
        colour = ctx.read("colour") if ctx.connected("colour") else None
        names = _mono_names(calib)
        colour_names = [c["name"] for c in calib["cameras"] if c["role"] == "colour"]
        pod_list = pods(calib)
        checks = Checks.from_params(p)
        for lone in unpaired(calib):
            ctx.warn(f"{lone} in the calibration: no stereo from that pod")
        depth = np.zeros((len(ctx.frames), len(pod_list), mono.shape[2], mono.shape[3]), np.float32)
        clouds = []

        def match(job):
            k, pod, left, right, li, ri, col, col_cam = job
            pr = pair(left, right, ranges[pod]["near_mm"], ranges[pod]["far_mm"])
            m, rm, wls = self.matchers(p, *pr.disparity_range())
            return k, pr, match_pod(pr, li, ri, col, col_cam, m, rm, wls, checks, pod)

        for i, f in enumerate(ctx.frames):
            jobs = []
            for k, (pod, left, right, col_cam) in enumerate(pod_list):
                li, ri = mono[i, names.index(left.name)], mono[i, names.index(right.name)]
                texture = min(cv2.meanStdDev(li)[1].item(), cv2.meanStdDev(ri)[1].item())
                if texture < p["min_texture"]:
                    ctx.warn(f"pod {pod}: images hold no texture (std {texture:.1f} DN): no points", f)
                    continue
                if ranges[pod]["near_mm"] is None:
                    continue  # no depth range found: warned once for the take
                col = colour[i, colour_names.index(col_cam.name)] if colour is not None and col_cam else None
                jobs.append((k, pod, left, right, li, ri, col, col_cam))

            # Two pods at a time: OpenCV's matchers leave some of the cores idle, which the other
            # pod's NumPy work (reprojection, normals, colour) takes up. Results stay in pod order.
            parts = []
            for k, pr, res in _POOL.map(match, jobs):
                depth[i, k] = res.depth
                parts.append(res.points)
                warn_if_crowded(ctx.warn, "its depths", res.depth, pr.near, pr.far, pod_list[k][0], f)
            clouds.append({k: np.concatenate([q[k] for q in parts]) for k in parts[0]} if parts else empty_points())
        return {"points": clouds, "depth": depth}


def _mono_names(calibration: dict) -> list[str]:
    """The mono cameras' names in the order of the mono images."""
    return [c["name"] for c in calibration["cameras"] if c["role"] in ("left", "right")]


def _with_wls(params, make):
    """(left matcher, right matcher, WLS filter or None) from ``make()``, which builds a left
    matcher. The WLS filter gets a matcher of its own: ximgproc's createDisparityWLSFilter sets the
    matcher it is given to its own liking (uniqueness, speckle window, left-right tolerance off)."""
    left = make()
    right = cv2.ximgproc.createRightMatcher(left)
    if not params["wls"]:
        return left, right, None
    wls = cv2.ximgproc.createDisparityWLSFilter(make())
    wls.setLambda(params["wls_lambda"])
    wls.setDepthDiscontinuityRadius(params["edge_radius"])
    wls.setSigmaColor(params["wls_sigma"])
    return left, right, wls


class SGBM(_Stereo):
    type = "stereo.sgbm"
    version = 7
    doc = ("Semi-global matching (OpenCV, 3-way) per pod, left-right checked, refined to sub-pixel against the images "
           "and smoothed, to rig-frame points.")
    params = _COMMON

    def matchers(self, params, min_disp, num_disp):
        b = params["block_size"] | 1
        return _with_wls(params, lambda: cv2.StereoSGBM.create(
            minDisparity=min_disp, numDisparities=num_disp, blockSize=b, P1=8 * b * b, P2=32 * b * b,
            disp12MaxDiff=-1, preFilterCap=63, uniquenessRatio=params["uniqueness"],
            speckleWindowSize=params["speckle_window"], speckleRange=params["speckle_range"],
            mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY))


# A block matcher's matches bleed further across depth edges than semi-global ones: a wider
# edge_radius drops them (on the synthetic face, RMSE 1.54 mm at 85.8 % valid with 1 px, 0.49 at
# 77.6 % with 3).
_BM_CHANGES = {"block_size": {"default": 11, "min": 5}, "edge_radius": {"default": 3}}


class BM(_Stereo):
    type = "stereo.bm"
    version = 7
    doc = "Block matching (OpenCV) per pod: faster and coarser than stereo.sgbm; the same outputs."
    params = tuple(dataclasses.replace(p, **_BM_CHANGES.get(p.name, {})) for p in _COMMON)

    def matchers(self, params, min_disp, num_disp):
        def make():
            m = cv2.StereoBM.create(numDisparities=num_disp, blockSize=params["block_size"] | 1)
            m.setMinDisparity(min_disp)
            m.setUniquenessRatio(params["uniqueness"])
            m.setSpeckleWindowSize(params["speckle_window"])
            m.setSpeckleRange(params["speckle_range"])
            m.setDisp12MaxDiff(-1)
            return m
        return _with_wls(params, make)


@hookimpl
def dcsflow_node_types():
    return [SGBM, BM]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
