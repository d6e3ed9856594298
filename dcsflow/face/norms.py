"""How far a measured face lies from human norms: a check of the capture's scale.

Everything a rig measures is in the calibration's units, and those come from one number typed
by a person (the board's square size). A scale a few percent off gives a face a few percent too
large or small, and every fit still converges: only the face's size can tell. The size measured
is the eye separation, the MPEG-4 FAP unit ES (ISO/IEC 14496-2: the distance between the pupils,
here the middles of each eye's corners, MPEG-4's or iBUG 68's, where the set has no pupils),
against the adult interpupillary distance: mean 63.4 mm, standard deviation 3.8 mm (N. A.
Dodgson, "Variation and extrema of human interpupillary distance", Proc. SPIE 5291, 2004, from
the 1988 US Army anthropometric survey). A face beyond ``SPREAD`` standard deviations of it is
warned about: about one adult in twenty lies there, so the warning says that the scale is
suspect, not wrong. (A unit wrong by a power of ten, far beyond: ``dcsflow.face.units``.)

A scan too large for any face of the head model is not placed at all (the model cannot grow to
it, so its eye separation stays human while its checks fail): there ``fitting_scale`` places the
set again on the scan scaled by each of ``SCALES`` and gives the factor at which the placement's
checks pass with the head bent least, which says how far off the scale is.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import placement
from .camera import Camera
from .fit import HeadFitter
from .landmarks import LandmarkSet
from .surface import Surface

EYE_SEPARATION_MM = 63.4
EYE_SEPARATION_SD_MM = 3.8
SPREAD = 2.0

#: the factors ``fitting_scale`` tries on the scan: a scale 10 to 25 % off either way
SCALES = (0.8, 0.9, 1.1, 1.25)

_PUPILS = ("3.5", "3.6")
#: each eye's outer and inner corner, one eye then the other: MPEG-4's, then iBUG 68's
_CORNERS = ((("3.7", "3.11"), ("3.8", "3.12")), (("ibug_36", "ibug_39"), ("ibug_42", "ibug_45")))


def eye_separation(points: np.ndarray, lmset: LandmarkSet) -> float | None:
    """The distance (mm) between the pupils, or between the middles of each eye's corners (the
    MPEG-4 set's or iBUG 68's); None where the set has neither (or they are not finite)."""
    x = np.asarray(points, np.float64)
    corners = next((eyes for eyes in _CORNERS if all(lmset.has(i) for eye in eyes for i in eye)), None)
    if all(lmset.has(i) for i in _PUPILS):
        left, right = x[lmset.index(_PUPILS[0])], x[lmset.index(_PUPILS[1])]
    elif corners is not None:
        left, right = (x[lmset.indices(list(eye))].mean(0) for eye in corners)
    else:
        return None
    d = float(np.linalg.norm(left - right))
    return d if np.isfinite(d) else None


def scale_warning(points: np.ndarray, lmset: LandmarkSet) -> tuple[str, dict] | None:
    """A warning and its values where the face's eye separation lies beyond SPREAD standard
    deviations of the adult mean; None where it does not, or cannot be measured."""
    es = eye_separation(points, lmset)
    if es is None:
        return None
    z = (es - EYE_SEPARATION_MM) / EYE_SEPARATION_SD_MM
    if abs(z) <= SPREAD:
        return None
    ratio = es / EYE_SEPARATION_MM
    return (f"the face's eye separation is {es:.1f} mm, {abs(z):.1f} standard deviations from the adult mean "
            f"({EYE_SEPARATION_MM} mm): the capture's scale may be about {100 * abs(ratio - 1):.0f} % too "
            f"{'large' if ratio > 1 else 'small'} (check the calibration board's square size)",
            {"eye_separation_mm": round(es, 2), "standard_deviations": round(z, 2), "ratio_to_mean": round(ratio, 3)})


def fitting_scale(surface: Surface, fitter: HeadFitter, landmark_vertices: np.ndarray,
                  cameras: list[Camera]) -> tuple[float, placement.Checks] | None:
    """The factor of SCALES by which the scan (mm) must be scaled for the set's placement to pass
    its checks, with the head model bent least, and those checks; None where no factor makes it
    pass (the scan is not a face, or not one this far off)."""
    best = None
    for factor in SCALES:
        scaled = Surface(surface.vertices * factor, surface.faces)
        cams = [replace(c, t=c.t * factor) for c in cameras]
        _, _, checks = placement.place(scaled, fitter, landmark_vertices, cams)
        if not checks.failed() and (best is None or checks.identity_rms < best[1].identity_rms):
            best = factor, checks
    return best
