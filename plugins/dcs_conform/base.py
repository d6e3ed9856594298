"""What the conformer nodes share: the generic mesh's params, the ports, the checks of the
landmark ids, and the loop over a work item's frames. Each node says only how it conforms."""

from __future__ import annotations

import functools

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face import topologyspec, units
from dcsflow.face.conform import MIN_LANDMARKS, ConformError
from dcsflow.face.surface import Surface

from . import generic

GENERIC_PARAMS = (
    Param("generic", "path", None, "the generic mesh (OBJ, PLY, VRML); default: the ICT head"),
    Param("generic_scale", "float", 1.0, "millimetres per unit of the generic mesh file", min=1e-6, max=1e6),
    Param("generic_landmarks", "path", None, "the generic mesh's landmark file (ids: vertex index or "
          "[x, y, z]); default: the ICT head's"),
    Param("spline", "str", "surface", "the global map's spline: bending measured over the generic's "
          "'surface' (lips and eyelids part), or through 'space' (the paper's radial basis function)",
          choices=("surface", "space")),
    Param("max_normal_angle_deg", "float", 60.0, "reject matches whose normals differ more", min=1.0,
          max=180.0, units="deg"),
    Param("landmark_weight", "float", 10.0, "pull of the landmarks on their vertices in the local stage, "
          "against 1 for a scan match", min=0.0, max=1e6),
)


class Conform(Node):
    """A generic mesh conformed to each frame's scan through the frame's landmarks. Subclasses
    give ``whole_head`` (the ICT head's default snap mask) and ``make(params, generic, ids)``, an
    object with the generic's ``vertices`` whose ``conform(landmarks [L, 3], Surface)`` returns a
    ``conform.Result``."""

    whole_head = False
    takes_start = False  # True: optional input 'start', a first guess per frame given to conform()
    inputs = (Port("scan", "scan", "the scan mesh of each frame"),
              Port("landmarks", "landmarks", "the frame's landmarks (ids as in the generic's landmark file)"))
    outputs = (Port("mesh", "mesh.sequence", "conformed vertex positions, mm"),
               Port("topology", "mesh.topology", "faces and UVs of the generic mesh"),
               Port("fit", "series", "per frame: fraction of snappable vertices matched, RMS match distance (mm)"))

    @classmethod
    def generic_of(cls, p) -> generic.Generic:
        return generic.load(p["generic"], p["generic_scale"], p["generic_landmarks"], p["snap_mask"], cls.whole_head)

    @classmethod
    @functools.lru_cache(maxsize=4)
    def _cached(cls, key: tuple, ids: tuple[str, ...]):
        """One conformer per node type, params and landmark ids, kept between the items of a worker
        (it holds the generic mesh's factorised spline)."""
        p = dict(key)
        return cls.make(p, cls.generic_of(p), ids)

    def conformer(self, params: dict, ids: tuple[str, ...]):
        return self._cached(tuple(sorted(params.items())), ids)

    def specs(self, params, inputs, types):
        g = self.generic_of(params)
        ids = inputs["landmarks"].labels
        if not ids:
            raise SpecError("input 'landmarks' has no landmark ids: the conformer matches them to the generic "
                            "mesh's landmark file by id")
        known = [i for i in ids if i in g.placement.points]
        if len(known) < MIN_LANDMARKS:
            raise SpecError(f"only {len(known)} of the input's {len(ids)} landmarks are in the generic mesh's "
                            f"landmark file {g.placement.source}: the spline needs at least {MIN_LANDMARKS}")
        n = inputs["scan"].n_frames
        start = inputs.get("start")
        if start is not None and tuple(start.frame_shape) != (len(g.vertices), 3):
            raise SpecError(f"input 'start' holds meshes of shape {start.frame_shape}: the generic mesh has "
                            f"{len(g.vertices)} vertices")
        return {"mesh": FrameSpec(n, (len(g.vertices), 3), "float32"),
                "topology": StaticSpec(n, labels=topologyspec.labels(g.topology())),
                "fit": FrameSpec(n, (2,), "float64")}

    def compute_static(self, ctx):
        return {"topology": self.generic_of(ctx.params).topology()}

    def compute(self, ctx):
        conformer = self.conformer(ctx.params, ctx.labels("landmarks"))
        marks = ctx.read("landmarks")
        starts = ctx.read("start") if self.takes_start and ctx.connected("start") else None
        out = np.zeros((len(ctx.frames), len(conformer.vertices), 3), np.float32)
        fit = np.zeros((len(ctx.frames), 2))
        for i, (f, scan) in enumerate(zip(ctx.frames, ctx.read("scan"))):
            problem = units.frame_problem(marks[i], scan["vertices"])
            if problem is not None:
                raise ValueError(f"frame {f}: {problem}")
            surface = Surface(scan["vertices"], scan["faces"])
            if surface.empty:
                ctx.warn("the scan is empty: the mesh follows the landmarks only", f)
            try:
                result = (conformer.conform(marks[i], surface) if starts is None
                          else conformer.conform(marks[i], surface, starts[i].astype(np.float64)))
            except ConformError as e:
                raise ValueError(f"frame {f}: {e}") from None
            out[i], fit[i] = result.vertices, (result.matched, result.rms)
        return {"mesh": out, "fit": fit}
