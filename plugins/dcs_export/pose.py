"""``export.pose``: the head pose per frame as CSV and JSON, for tools that take a rigid track."""

from __future__ import annotations

import csv
import json

import numpy as np

from dcsflow import Node, Param, Port, Whole
from dcsflow.face import headpose

from .rate import FPS_PARAM, fps

EULER_ORDER = "R = Rz(roll) Ry(yaw) Rx(pitch): pitch about x, then yaw about y, then roll about z, fixed axes"
COLUMNS = ("frame", "time_s", "tx_mm", "ty_mm", "tz_mm", "qx", "qy", "qz", "qw", "pitch_x_deg", "yaw_y_deg",
           "roll_z_deg")


def pose_table(poses: np.ndarray) -> np.ndarray:
    """[F, 10]: translation (mm), the rotation as a unit quaternion (x, y, z, w; w >= 0) and as
    Euler angles (degrees, EULER_ORDER)."""
    from scipy.spatial.transform import Rotation  # a quarter of a second to import: only when writing
    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    quat *= np.where(quat[:, 3:] < 0, -1.0, 1.0)
    return np.c_[poses[:, :3, 3], quat, np.rad2deg(headpose.euler_xyz(poses[:, :3, :3]))]


class PoseFile(Node):
    type = "export.pose"
    version = 1
    doc = ("Writes the head pose per frame (head to rig) as <name>.csv (frame, time, translation mm, quaternion "
           "x y z w, Euler degrees pitch yaw roll) and <name>.json (the same with the Euler order named).")
    inputs = (Port("pose", "pose", "the head pose per frame (fap.encode's, blendshapes.solve's)"),)
    outputs = (Port("files", "files", "the CSV and JSON files"),)
    params = (Param("name", "str", "", "file name without suffix (default: the node id)"),
              FPS_PARAM)

    def footprint(self, params):
        return Whole()

    def compute(self, ctx):
        (frames,) = ctx.allowed("pose")
        table = pose_table(ctx.read("pose").astype(np.float64))
        name, rate = ctx.params["name"] or ctx.node, fps(ctx, "pose")
        with open(ctx.output_file(f"{name}.csv"), "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(COLUMNS)
            for frame, row in zip(frames, table):
                w.writerow([frame, f"{frame / rate:.6f}", *(f"{v:.6f}" for v in row)])
        doc = {"fps": rate, "first_frame": frames.start, "units": "mm", "pose": "head to rig",
               "euler_order": EULER_ORDER, "columns": list(COLUMNS[2:]), "frames": np.round(table, 6).tolist()}
        with open(ctx.output_file(f"{name}.json"), "w") as f:
            json.dump(doc, f)
        return {}
