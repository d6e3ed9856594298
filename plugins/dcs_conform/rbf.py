"""``conform.rbf``: the generic mesh conformed to every frame's scan (the paper, section 4; dcsflow.conform)."""

from __future__ import annotations

from dcsflow import Param
from dcsflow.face.conform import Conformer, schedule

from .base import GENERIC_PARAMS, Conform


class RBF(Conform):
    type = "conform.rbf"
    version = 1
    doc = ("Conforms a generic mesh (the ICT head by default, or any mesh with its landmark file) to each frame: "
           "a thin-plate spline with an affine part through the landmarks, then a local deformation onto the "
           "closest surfaces of the scan (distance and normal checks, a smooth displacement field, coarse to "
           "fine). Vertices off the snap mask (mouth and eye rims, the back of the head) and unseen ones follow "
           "smoothly. Output: the generic mesh's topology moving through the take.")
    params = GENERIC_PARAMS + (
        Param("snap_mask", "path", None, "vertices that may snap to the scan (.npy flags or ids, or a text file "
              "of ids); default: the ICT face less its mouth and eye rims, or every vertex"),
        Param("max_distance_mm", "float", 1.5, "farthest match accepted in the last round (earlier rounds "
              "accept 4 and 1.5 times this)", min=0.05, max=50.0, units="mm"),
        Param("stiffness", "float", 0.3, "membrane stiffness of the displacements in the last round (earlier "
              "rounds 3.3 and 10 times this)", min=1e-4, max=1e4),
    )

    @staticmethod
    def make(p, g, ids):
        xyz, vid = g.landmarks_for(ids)
        return Conformer(g.vertices, g.faces, xyz, vid, g.snap, schedule(p["stiffness"], p["max_distance_mm"]),
                         p["spline"], p["max_normal_angle_deg"], p["landmark_weight"])
