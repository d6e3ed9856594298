"""A test plugin: the ICT head turning slowly as a scan sequence, with no scan at all on frame 2."""

import numpy as np

from dcsflow import Node, Param, Port, RaggedSpec, hookimpl
from dcsflow.face import headpose, ict


class GappyScans(Node):
    type = "test.gappy_scans"
    doc = "The ICT head's neutral mesh, turning 1 degree a frame about y; frame 'gap' is empty."
    outputs = (Port("scan", "scan"),)
    params = (Param("frames", "int", 5, min=1, max=100), Param("gap", "int", 2, min=0, max=100))

    def specs(self, params, inputs, types):
        return {"scan": RaggedSpec(params["frames"])}

    def compute(self, ctx):
        model = ict.load()
        out = []
        for f in ctx.frames:
            if f == ctx.params["gap"]:
                out.append({"vertices": np.zeros((0, 3), np.float32), "faces": np.zeros((0, 3), np.int32),
                            "rgb": np.zeros((0, 3), np.uint8)})
                continue
            rot = headpose.from_euler_xyz(np.array([[0.0, np.deg2rad(f), 0.0]]))[0]
            v = (model.neutral @ rot.T).astype(np.float32)
            out.append({"vertices": v, "faces": model.faces, "rgb": np.full((len(v), 3), 200, np.uint8)})
        return {"scan": out}


@hookimpl
def dcsflow_node_types():
    return [GappyScans]
