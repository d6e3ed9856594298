"""``export.depth`` and ``export.ply``: what stereo measured, out of the store: depth maps as 16-bit
PNGs or OpenEXR images (float or half) with the cameras as JSON, and point clouds as binary PLY, one
file a frame."""

from __future__ import annotations

import json

import cv2
import numpy as np

from dcsflow import FileSpec, Node, Param, Port, SpecError

from .exr import EXR_PIXELS, write_exr
from .naming import DIGITS, FOLDER

MAX_DN = 65535


def _depth_cameras(calib: dict, n_maps: int) -> list[dict]:
    """The cameras whose pixels the depth maps are in: every pod's left camera (stereo's depth) or
    every mono camera (the rig's true depth), in calibration order."""
    left = [c for c in calib["cameras"] if c.get("role") == "left"]
    mono = [c for c in calib["cameras"] if c.get("role") in ("left", "right")]
    for cams in (left, mono):
        if len(cams) == n_maps:
            return cams
    raise SpecError(f"{n_maps} depth maps, but the calibration has {len(left)} left and {len(mono)} mono cameras")


def write_png_levels(path, image: np.ndarray, step: float) -> None:
    """A depth map (mm, 0 unknown) as a 16-bit PNG of levels of ``step`` mm; beyond the last level, 0."""
    levels = np.rint(image / step)
    levels[levels > MAX_DN] = 0
    path.write_bytes(cv2.imencode(".png", levels.astype(np.uint16))[1].tobytes())


class DepthFiles(Node):
    type = "export.depth"
    version = 2
    doc = ("Writes depth maps as 16-bit PNGs in steps of 'step_mm', or as OpenEXR images (format: exr) of the "
           "depth in mm in channel Z, float or half ('pixel_type'), <folder>/<camera>/<frame>.png|.exr (0 where "
           "unknown), with <folder>/depth.json: the format, the step, the units and every camera (calibration "
           "format, docs/sources.md), so that a pixel (u, v) of value d is at depth d * step mm (PNG) or d mm "
           "(EXR) along the camera's axis.")
    takes_truth = True  # its outputs are files: the rig's true depth may be written for other tools
    inputs = (Port("depth", "depth", "depth maps per frame, mm"),
              Port("calibration", "calibration", "the cameras the maps are in"))
    outputs = (Port("files", "files", "the images and depth.json"),)
    params = (FOLDER, DIGITS,
              Param("step_mm", "float", 0.05, "depth per PNG level: 0.05 mm reaches 3.28 m", min=1e-4, max=100.0,
                    units="mm"),
              Param("format", "str", "png", "png: 16-bit levels of step_mm; exr: OpenEXR, the depth in mm",
                    choices=("png", "exr")),
              Param("pixel_type", "str", "float", "the EXR's pixels: float (32-bit) or half (16-bit: 11 significant "
                    "bits, steps of 0.5 mm from 512 to 1024 mm)", choices=tuple(EXR_PIXELS)))

    def compute(self, ctx):
        depth = ctx.read("depth")
        cams = _depth_cameras(ctx.static("calibration"), depth.shape[1])
        folder, step, fmt = ctx.params["folder"] or ctx.node, ctx.params["step_mm"], ctx.params["format"]
        far = float(depth.max(initial=0.0))
        if fmt == "png" and far > MAX_DN * step:
            ctx.warn(f"depth up to {far:.1f} mm: beyond {MAX_DN * step:.1f} mm it is written as unknown (0); "
                     "raise step_mm")
        for i, f in enumerate(ctx.frames):
            maps = np.where(np.isfinite(depth[i]) & (depth[i] > 0), depth[i], 0.0)
            for cam, image in zip(cams, maps):
                path = ctx.output_file(f"{folder}/{cam['name']}/{f:0{ctx.params['digits']}d}.{fmt}")
                if fmt == "png":
                    write_png_levels(path, image, step)
                else:
                    write_exr(path, image, ctx.params["pixel_type"])
        if ctx.frames.start == 0:
            layout = {"step_mm": step} if fmt == "png" else {"channel": "Z", "pixel_type": ctx.params["pixel_type"]}
            with open(ctx.output_file(f"{folder}/depth.json"), "w") as fh:
                json.dump({"units": "mm", "format": fmt, **layout, "unknown": 0, "cameras": cams}, fh, indent=1)
        return {}


PLY_FIELDS = (("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
              ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("confidence", "<f4"), ("pod", "u1"))
_PLY_TYPES = {"<f4": "float", "u1": "uchar"}


def write_ply(path, points: dict) -> None:
    """A point cloud (the pointcloud port's fields) as binary little-endian PLY."""
    rows = np.zeros(len(points["xyz"]), dtype=list(PLY_FIELDS))
    for k, axis in enumerate("xyz"):
        rows[axis] = points["xyz"][:, k]
        rows["n" + axis] = points["normal"][:, k]
    for k, channel in enumerate(("red", "green", "blue")):
        rows[channel] = points["rgb"][:, k]
    rows["confidence"], rows["pod"] = points["confidence"], points["pod"]
    header = ["ply", "format binary_little_endian 1.0", "comment dcsflow stereo points, mm",
              f"element vertex {len(rows)}"] + [f"property {_PLY_TYPES[t]} {n}" for n, t in PLY_FIELDS] + ["end_header"]
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(rows.tobytes())


class PointFiles(Node):
    type = "export.ply"
    version = 1
    doc = ("Writes each frame's point cloud as binary PLY, <folder>/<frame>.ply: position (mm, rig frame), "
           "normal, colour, confidence and pod of every point, as MeshLab, CloudCompare and Open3D read it.")
    inputs = (Port("points", "pointcloud", "points per frame"),)
    outputs = (Port("files", "files", "one .ply a frame"),)
    params = (FOLDER, DIGITS)

    def specs(self, params, inputs, types):
        return {"files": FileSpec(inputs["points"].n_frames)}

    def compute(self, ctx):
        folder = ctx.params["folder"] or ctx.node
        for f, points in zip(ctx.frames, ctx.read("points")):
            write_ply(ctx.output_file(f"{folder}/{f:0{ctx.params['digits']}d}.ply"), points)
        return {}
