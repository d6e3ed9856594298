"""``conform.rbf``: the generic mesh conformed to every frame's scan (seed section 4; dcsflow.conform)."""

from __future__ import annotations

import functools

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face.conform import MIN_LANDMARKS, ConformError, Conformer, schedule
from dcsflow.face.surface import Surface

from . import generic


def _generic(p) -> generic.Generic:
    return generic.load(p["generic"], p["generic_scale"], p["generic_landmarks"], p["snap_mask"])


@functools.lru_cache(maxsize=2)
def _conformer(key: tuple, ids: tuple[str, ...]) -> Conformer:
    """One conformer per generic mesh, landmark ids and params, kept between the items of a worker
    (it holds the generic mesh's factorised spline)."""
    p = dict(key)
    g = _generic(p)
    xyz, vid = g.landmarks_for(ids)
    return Conformer(g.vertices, g.faces, xyz, vid, g.snap, schedule(p["stiffness"], p["max_distance_mm"]),
                     p["spline"], p["max_normal_angle_deg"], p["landmark_weight"])


class RBF(Node):
    type = "conform.rbf"
    version = 1
    doc = ("Conforms a generic mesh (the ICT head by default, or any mesh with its landmark file) to each frame: "
           "a thin-plate spline with an affine part through the landmarks, then a local deformation onto the "
           "closest surfaces of the scan (distance and normal checks, a smooth displacement field, coarse to "
           "fine). Vertices off the snap mask (mouth and eye rims, the back of the head) and unseen ones follow "
           "smoothly. Output: the generic mesh's topology moving through the take.")
    inputs = (Port("scan", "scan", "the scan mesh of each frame"),
              Port("landmarks", "landmarks", "the frame's landmarks (ids as in the generic's landmark file)"))
    outputs = (Port("mesh", "mesh.sequence", "conformed vertex positions, mm"),
               Port("topology", "mesh.topology", "faces and UVs of the generic mesh"),
               Port("fit", "series", "per frame: fraction of snappable vertices matched, RMS match distance (mm)"))
    params = (
        Param("generic", "path", None, "the generic mesh (OBJ, PLY, VRML); default: the ICT head"),
        Param("generic_scale", "float", 1.0, "millimetres per unit of the generic mesh file", min=1e-6, max=1e6),
        Param("generic_landmarks", "path", None, "the generic mesh's landmark file (ids: vertex index or "
              "[x, y, z]); default: the ICT head's"),
        Param("snap_mask", "path", None, "vertices that may snap to the scan (.npy flags or ids, or a text file "
              "of ids); default: the ICT face less its mouth and eye rims, or every vertex"),
        Param("spline", "str", "surface", "the global map's spline: bending measured over the generic's "
              "'surface' (lips and eyelids part), or through 'space' (the paper's radial basis function)",
              choices=("surface", "space")),
        Param("max_distance_mm", "float", 1.5, "farthest match accepted in the last round (earlier rounds "
              "accept 4 and 1.5 times this)", min=0.05, max=50.0, units="mm"),
        Param("max_normal_angle_deg", "float", 60.0, "reject matches whose normals differ more", min=1.0,
              max=180.0, units="deg"),
        Param("stiffness", "float", 0.3, "membrane stiffness of the displacements in the last round (earlier "
              "rounds 3.3 and 10 times this)", min=1e-4, max=1e4),
        Param("landmark_weight", "float", 10.0, "pull of the landmarks on their vertices in the local stage, "
              "against 1 for a scan match", min=0.0, max=1e6),
    )

    def specs(self, params, inputs, types):
        g = _generic(params)
        ids = inputs["landmarks"].labels
        if not ids:
            raise SpecError("input 'landmarks' has no landmark ids: the conformer matches them to the generic "
                            "mesh's landmark file by id")
        known = [i for i in ids if i in g.placement.points]
        if len(known) < MIN_LANDMARKS:
            raise SpecError(f"only {len(known)} of the input's {len(ids)} landmarks are in the generic mesh's "
                            f"landmark file {g.placement.source}: the spline needs at least {MIN_LANDMARKS}")
        n = inputs["scan"].n_frames
        return {"mesh": FrameSpec(n, (len(g.vertices), 3), "float32"), "topology": StaticSpec(n),
                "fit": FrameSpec(n, (2,), "float64")}

    def compute_static(self, ctx):
        return {"topology": _generic(ctx.params).topology()}

    def compute(self, ctx):
        p = ctx.params
        conformer = _conformer(tuple(sorted(p.items())), ctx.labels("landmarks"))
        marks = ctx.read("landmarks")
        out = np.zeros((len(ctx.frames), len(conformer.vertices), 3), np.float32)
        fit = np.zeros((len(ctx.frames), 2))
        for i, (f, scan) in enumerate(zip(ctx.frames, ctx.read("scan"))):
            surface = Surface(scan["vertices"], scan["faces"])
            if surface.empty:
                ctx.warn("the scan is empty: the mesh follows the landmarks only", f)
            try:
                result = conformer.conform(marks[i], surface)
            except ConformError as e:
                raise ValueError(f"frame {f}: {e}") from None
            out[i], fit[i] = result.vertices, (result.matched, result.rms)
        return {"mesh": out, "fit": fit}
