"""``conform.nicp``: the landmark spline, then a non-rigid ICP with annealed stiffness that draws
the generic onto the scan in both directions (dcsflow.face.nicp)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow import Param, Port
from dcsflow.face.conform import Conformer, Result
from dcsflow.face.nicp import NonRigidICP, anneal
from dcsflow.face.surface import Surface

from .base import GENERIC_PARAMS, Conform


@dataclass(frozen=True)
class SplineThenICP:
    """The spline's global map through the landmarks (or a given first guess, already in place),
    then the non-rigid ICP from there, landmarks held."""

    spline: Conformer
    from_spline: NonRigidICP
    from_start: NonRigidICP

    @property
    def vertices(self) -> np.ndarray:
        return self.spline.vertices

    def conform(self, frame_landmarks: np.ndarray, surface: Surface, start: np.ndarray | None = None) -> Result:
        if start is None:
            mapped, used = self.spline.global_map(frame_landmarks)
            return self.from_spline.fit(mapped, surface, self.spline.anchors(frame_landmarks, used))
        used = self.spline.used(np.asarray(frame_landmarks, np.float64))
        return self.from_start.fit(start, surface, self.spline.anchors(frame_landmarks, used))


#: the default schedules (first match distance mm, stages, final stiffness): the spline leaves parts of
#: the head tens of millimetres short of a real scan (james: cheeks, jaw and neck); a fitted head starts
#: within a few millimetres, where far matches would only be wrong ones (ears, neck), and it needs only
#: the shape its basis cannot make: stiffer, it takes less of the scan's noise (on the synthetic rig,
#: 20 frames: 95th percentile to the true surface 0.75 mm at 1.0, 0.89 at 0.1)
FROM_SPLINE = (40.0, 6, 0.1)
FROM_START = (4.0, 3, 1.0)  # 4 times max_distance_mm


class NICP(Conform):
    type = "conform.nicp"
    version = 2
    whole_head = True
    takes_start = True
    inputs = Conform.inputs + (Port("start", "mesh.sequence", "a first guess per frame in the generic's topology, "
                                    "already on the face (landmarks.track's fitted head); default: the spline",
                                    optional=True),)
    doc = ("Conforms a generic mesh (the ICT head by default, or any mesh with its landmark file) to each frame: "
           "the thin-plate spline through the landmarks, then a non-rigid ICP (after Amberg et al. 2007) from "
           "stiff to supple, matching each snappable vertex to its closest scan point and each scan point to its "
           "closest point on the mesh, landmarks held. Covers cheeks, jaw, neck and ears wherever the scan has "
           "surface; vertices with no scan near them follow smoothly.")
    params = GENERIC_PARAMS + (
        Param("snap_mask", "path", None, "vertices that may snap to the scan (.npy flags or ids, or a text file "
              "of ids); default: the ICT head less its mouth and eye rims, or every vertex"),
        Param("max_distance_mm", "float", 2.0, "farthest match accepted in the last stage", min=0.05, max=50.0,
              units="mm"),
        Param("first_distance_mm", "float", None, "farthest match accepted in the first, stiffest stage (the "
              "stages between fall geometrically); default: 40 mm from the spline, 4 times max_distance_mm from "
              "a given start", min=0.05, max=500.0, units="mm"),
        Param("stiffness", "float", None, "membrane stiffness of the displacements in the last stage (the first "
              "is 1000 times stiffer); default: 0.1 from the spline, 1.0 from a given start (a fitted head needs "
              "only the shape it cannot make, and takes less of the scan's noise)", min=1e-4, max=1e4),
        Param("stages", "int", None, "stages from stiff to supple, two pairings each; default: 6 from the "
              "spline, 3 from a given start", min=1, max=30),
        Param("polish_angle_deg", "float", 90.0, "a last stage at the final distance and stiffness accepts pairs "
              "whose normals differ up to this: the folds (nostrils, lip and ear creases) a stricter angle leaves "
              "off the scan", min=1.0, max=180.0, units="deg"),
        Param("scan_weight", "float", 1.0, "pull of each scan point on the mesh against 1 for a vertex's match "
              "(0: the mesh-to-scan direction only)", min=0.0, max=1e3),
    )

    @staticmethod
    def make(p, g, ids):
        xyz, vid = g.landmarks_for(ids)
        spline = Conformer(g.vertices, g.faces, xyz, vid, g.snap, (), p["spline"], p["max_normal_angle_deg"],
                           p["landmark_weight"])
        def icp(first_distance: float, stages: int, stiffness: float) -> NonRigidICP:
            schedule = anneal(p["stiffness"] or stiffness, p["max_distance_mm"], p["first_distance_mm"] or first_distance,
                              p["stages"] or stages, polish_angle=p["polish_angle_deg"])
            return NonRigidICP(g.faces, g.snap, g.vertices, schedule, p["max_normal_angle_deg"], p["landmark_weight"],
                               p["scan_weight"])
        distance, stages, stiffness = FROM_START
        return SplineThenICP(spline, icp(*FROM_SPLINE), icp(distance * p["max_distance_mm"], stages, stiffness))
