"""Benchmark of the synthetic rig: seconds per frame for 12 cameras at 640x480."""

from __future__ import annotations

import time

import numpy as np
import open3d as o3d

from dcsflow import Benchmark, Figure, at_most
from dcsflow.face.camera import calibration_json, pixel_rays
from dcsflow.face import ict

from . import rig
from .performance import albedo


class _Context:
    """What a work item's context gives the rig node, for calling compute directly."""

    def __init__(self, params, frames, statics, meshes):
        self.params, self.frames, self._statics, self._meshes = params, range(frames), statics, meshes

    def static(self, port):
        return self._statics.get(port)

    def read(self, port):
        return self._meshes

    def connected(self, port):
        return port == "mesh" or port in self._statics


def render(quick: bool):
    frames = 2 if quick else 8
    params = {p.name: p.default for p in rig.Rig.params}
    cams, projs = rig.build_rig(params)
    model = ict.load()
    statics = {"calibration": calibration_json(cams, projs), "topology": {"faces": model.faces},
               "albedo": albedo(model.neutral, model.faces, model.landmarks68)}
    meshes = np.repeat(model.neutral[None], frames, axis=0)
    node = rig.Rig()
    node.compute(_Context(params, 1, statics, meshes[:1]))  # rays of every pixel, once per process
    t0 = time.perf_counter()
    node.compute(_Context(params, frames, statics, meshes))
    per_frame = (time.perf_counter() - t0) / frames
    # the baseline: Open3D's ray casting alone, every pixel of the 12 cameras
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(model.neutral), o3d.core.Tensor(model.faces.astype(np.uint32)))
    tensors = [o3d.core.Tensor(pixel_rays(c)) for c in cams]
    t0 = time.perf_counter()
    for _ in range(frames):
        for rays in tensors:
            scene.cast_rays(rays)
    cast = (time.perf_counter() - t0) / frames
    return [at_most(f"synthetic rig, 12 cameras 640x480, per frame ({frames} frames)", per_frame, 0.5, "s"),
            Figure("the same / ray casting alone", round(per_frame / cast, 2), "ratio", "(for information)", True)]


BENCHMARKS = [Benchmark("synthetic.rig", "rendering the rig's 12 cameras for one frame", render)]
