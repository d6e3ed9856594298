"""``landmarks.place``: the landmark set placed on one frame of a take from a base model (the paper, section 3)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dcsflow import Node, Param, Port, SpecError, StaticSpec
from dcsflow.face import meshio
from dcsflow.face.camera import cameras_of
from dcsflow.face import align, landmarks, norms, placement
from dcsflow.face.units import MM_PER_UNIT
from dcsflow.face.surface import Surface

from .common import NEUTRAL_FRAME, SET_PARAMS, check_neutral_frame, fitter, landmark_set


def _base(params, lmset: landmarks.LandmarkSet):
    """A base mesh given by params: its vertices and the set's landmarks on it [L, 3] (mm)."""
    try:
        mesh = meshio.read(params["base_model"], params["base_scale"])
    except meshio.MeshReadError as e:
        raise SpecError(str(e)) from None
    if params["base_landmarks"] is None:
        raise SpecError("param 'base_landmarks' is required with 'base_model': the model's landmark file")
    try:
        placement = landmarks.load_placement(params["base_landmarks"], len(mesh.vertices))
        missing = landmarks.check_placement(lmset, placement)
    except landmarks.LandmarkFileError as e:
        raise SpecError(str(e)) from None
    if missing:
        raise SpecError(f"the base model's landmark file {params['base_landmarks']} lacks {missing} of the set "
                        f"'{lmset.name}': every landmark needs a place on the base")
    return mesh.vertices.astype(np.float64), placement.positions(lmset, mesh.vertices.astype(np.float64))


def _scale(units: str, vertices: np.ndarray) -> tuple[float, str]:
    """(millimetres per scan unit, the unit's name) from param 'units'."""
    if units == "auto":
        return placement.units_of(vertices)
    return MM_PER_UNIT[units], units


def _warn_if_another_scale_fits(ctx, frame: int, surface: Surface, vertex_ids, cams) -> None:
    """Where the scan, scaled, would be a face: a warning that the capture's scale is suspect."""
    fits = norms.fitting_scale(surface, fitter(), vertex_ids, cams)
    if fits is not None:
        factor, checks = fits
        ctx.warn(f"scaled by {factor:g} the scan is placed with every check passing (the head bent to "
                 f"{checks.identity_rms:.1f} standard deviations): the capture's scale is suspect (check the "
                 "calibration board's square size)", frame, {"fitting_scale": factor,
                                                             "identity_rms": round(checks.identity_rms, 3)})


class Place(Node):
    type = "landmarks.place"
    version = 4
    doc = ("Places the landmark set on the neutral frame's scan (param 'neutral_frame', 0 by default) from a base model "
           "with landmarks: the ICT head by default, found in any pose from 72 starts and fitted in pose and "
           "identity; or any mesh with its landmark file, aligned rigidly then warped by radial basis functions. "
           "The placement checks itself (the face's front on the scan, the fit's residual, landmarks on the "
           "scan): one that fails is warned about, naming the frame and the check, with confidence 0.")
    inputs = (Port("scan", "scan", "the take's scan meshes"),
              Port("calibration", "calibration", "cameras: the face is taken to look at them", optional=True))
    outputs = (Port("keyframe", "landmarks.frame", "the landmarks of that frame"),)
    params = (
        NEUTRAL_FRAME,
        Param("base_model", "path", None, "a base mesh (OBJ, PLY, VRML) instead of the ICT head"),
        Param("base_scale", "float", 1.0, "millimetres per unit of the base mesh file", min=1e-6, max=1e6),
        Param("base_landmarks", "path", None, "the base mesh's landmark file (vertex ids or positions)"),
        Param("units", "str", "auto", "the scan's units: 'auto' reads them from its size (a head is 150 to 450 "
              "mm across)", choices=("auto", "mm", "cm", "m")),
    ) + SET_PARAMS

    def static_frames(self, params):
        return [params["neutral_frame"]]

    def specs(self, params, inputs, types):
        lmset, _ = landmark_set(params)
        if params["base_model"] is not None:
            _base(params, lmset)
        n = inputs["scan"].n_frames
        check_neutral_frame(params, n)
        return {"keyframe": StaticSpec(n, labels=lmset.ids)}

    def compute_static(self, ctx):
        f = ctx.params["neutral_frame"]
        lmset, vertex_ids = landmark_set(ctx.params)
        scan = ctx.read("scan", range(f, f + 1))[0]
        if not len(scan["faces"]):
            raise ValueError(f"frame {f}: the scan is empty: no surface to place the landmarks on "
                             f"(choose another frame with param 'neutral_frame')")
        scale, unit = _scale(ctx.params["units"], scan["vertices"])
        if ctx.params["units"] == "auto" and unit != "mm":
            across = float(np.ptp(scan["vertices"], axis=0).max())
            ctx.warn(f"the scan is {across:.3g} across: read as {unit} (param 'units' says otherwise); the "
                     "landmarks are given in the scan's units", f, {"across": across, "unit": unit})
        surface = Surface(scan["vertices"] * scale, scan["faces"])
        calib = ctx.static("calibration")
        cams = [replace(c, t=c.t * scale) for c in cameras_of(calib)] if calib is not None else []
        state = None
        if ctx.params["base_model"] is None:
            points, state, checks = placement.place(surface, fitter(), vertex_ids, cams)
        else:
            base, marks = _base(ctx.params, lmset)
            points, rms = align.place_mesh(surface, base, marks, cams)
            checks = placement.Checks(1.0, rms, float((placement.meet(surface, points) <= placement.ON_SCAN_MM).mean()))
        measured = {"face_on_scan": round(checks.coverage, 3), "landmarks_on_scan": round(checks.landmarks_on_scan, 3),
                    "identity_rms": round(checks.identity_rms, 3), "failed": checks.failed()}
        if measured["failed"]:
            ctx.warn("the placement cannot be trusted (confidence 0): " + "; ".join(measured["failed"]), f,
                     measured | {"fit_rms_mm": round(checks.rms_mm, 3)})
            if ctx.params["base_model"] is None:
                _warn_if_another_scale_fits(ctx, f, surface, vertex_ids, cams)
        scale_suspect = None if measured["failed"] else norms.scale_warning(points, lmset)
        if scale_suspect:
            text, values = scale_suspect
            ctx.warn(text, f, values)
        keyframe = {"frame": f, "labels": list(lmset.ids), "xyz": np.round(points / scale, 6).tolist(),
                    "fit_rms_mm": round(checks.rms_mm, 3), "confidence": round(checks.confidence, 3),
                    "checks": measured}
        if state is not None and scale == 1.0:
            keyframe["fit"] = state.vector().tolist()  # the head as fitted: a tracker's start (fit.FitState)
        return {"keyframe": keyframe}
