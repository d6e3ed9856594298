"""Whether a scan or a landmark file is in the units it is read in: a check by size.

A mesh or a landmark file holds numbers, not units: a head in metres read as millimetres comes
out 1000 times too small, and every later step still runs on it (the conformer draws the generic
head onto a speck). Only the size can tell, against what a human face measures (``Norm``):

- a scan: its bounding box's diagonal, 120 to 900 mm. A face alone spans about 130-140 mm between
  the cheekbones (bizygomatic breadth) and 110-120 mm from the chin to the root of the nose
  (menton-sellion length), a whole head about 150 mm across, 190-200 mm front to back and some
  230 mm from chin to crown, the shoulders 360-400 mm (biacromial breadth): the means of women
  and men in C. C. Gordon et al., *1988 Anthropometric Survey of U.S. Army Personnel* (ANSUR,
  1989). So a scan of part of a face has a diagonal from about 120 mm, one of a head with neck and
  shoulders up to about 900 mm.
- landmarks: the eye separation (``norms.eye_separation``), 40 to 80 mm: 45 to 80 mm takes in
  (almost) all adults, about 40 mm the smallest of five-year-olds (N. A. Dodgson, "Variation and
  extrema of human interpupillary distance", Proc. SPIE 5291, 2004).

A size within its norm passes. One beyond it by more than ``MARGIN`` is a file read in the wrong
units, an error: no subject is half or twice the norm's ends, while a wrong unit makes a face 10,
100 or 1000 times too small or large. The error says which power of ten brings the size nearest
the middle of the norm (on a log scale) and which choice of a ``units`` param that is. A size
between is warned about: an unusual subject, a scan of more than the head, or a scale off by less
than a power of ten (a calibration's: ``dcsflow.face.norms``).

A scan and landmarks each in plausible units may still disagree (``disagreement``): the
landmarks of a face lie on its scan, so where most of them lie further outside the scan's
bounding box than the box's diagonal, or they span less than ``SPAN_RATIO[0]`` or more than
``SPAN_RATIO[1]`` times that diagonal, the two are not of one face in one unit. A face's
landmarks span about 0.2 to 1 times its scan's diagonal (james, data/menpo3d-james: iBUG 68 over
a head and neck, 0.58; a few landmarks of one feature, less): the bounds leave room for small
subsets, so a span alone finds units off by 100 or 1000, and one off by 10 is found by the
landmarks' or the scan's own norm.

A scan of fewer than ``MIN_VERTICES`` vertices is not measured: it is a fragment (a frame the
stereo mostly lost), whose size says nothing of units; a face read in other units keeps every
vertex of its file, thousands (james: 6393).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import norms
from .landmarks import LandmarkSet

#: millimetres per unit of the choices of a ``units`` param
MM_PER_UNIT = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
#: how far beyond a norm's ends a size is read as a file in the wrong units
MARGIN = 2.0
#: the least and most a face's landmarks span against its scan's diagonal, with room either side,
#: and the typical span between
SPAN_RATIO = (0.01, 3.0)
TYPICAL_SPAN_RATIO = 0.45
MIN_VERTICES = 1000


@dataclass(frozen=True)
class Norm:
    what: str
    low_mm: float
    high_mm: float

    @property
    def middle_mm(self) -> float:
        return math.sqrt(self.low_mm * self.high_mm)


SCAN = Norm("the bounding box's diagonal", 120.0, 900.0)
EYES = Norm("the eye separation", 40.0, 80.0)


@dataclass(frozen=True)
class Finding:
    """What a size says of the units: ``error`` where they are wrong, else a warning; ``text``
    says what was measured against what, and the units that would fit."""

    error: bool
    text: str
    values: dict


def diagonal(points: np.ndarray) -> float:
    """The diagonal of the bounding box of the finite points (0 where there are none)."""
    x = np.asarray(points, np.float64).reshape(-1, 3)
    x = x[np.isfinite(x).all(1)]
    return float(np.linalg.norm(np.ptp(x, axis=0))) if len(x) else 0.0


def power_of_ten(size: float, typical: float) -> float:
    """The power of ten that takes a size nearest a typical one, on a log scale."""
    return 10.0 ** round(math.log10(typical / size))


def _times(factor: float) -> str:
    return f"{factor:g} times larger" if factor > 1 else f"{1 / factor:g} times smaller"


def _advice(factor: float, unit: str | None) -> str:
    if unit is None:
        return "check the units its source reads it in (capture.models' param 'units')"
    fitting = MM_PER_UNIT[unit] * factor
    name = next((n for n, mm in MM_PER_UNIT.items() if math.isclose(mm, fitting)), None)
    if name is None:
        return (f"no choice of param 'units' ({', '.join(MM_PER_UNIT)}) reads it so: the file is in units of "
                f"{fitting:g} mm")
    return f"set param 'units' to '{name}' (it is '{unit}')"


def judged(size_mm: float, norm: Norm, unit: str | None = None) -> Finding | None:
    """None where the size lies within the norm (or is 0: nothing to measure); an error where it
    lies beyond it by more than MARGIN, saying the power of ten that fits and, for a file read in
    ``unit`` (a choice of MM_PER_UNIT), the unit that would; else a warning."""
    if not size_mm > 0 or norm.low_mm <= size_mm <= norm.high_mm:
        return None
    read = f" read in {unit}" if unit else ""
    said = f"{norm.what} is {size_mm:.4g} mm{read}, a human face's {norm.low_mm:g} to {norm.high_mm:g} mm"
    values = {"size_mm": round(size_mm, 6), "low_mm": norm.low_mm, "high_mm": norm.high_mm}
    if norm.low_mm / MARGIN <= size_mm <= norm.high_mm * MARGIN:
        return Finding(False, f"{said}: check param 'units'" if unit else said, values)
    factor = power_of_ten(size_mm, norm.middle_mm)
    return Finding(True, f"{said}: read {_times(factor)} it is one: {_advice(factor, unit)}",
                   values | {"factor": factor})


def scan_units(vertices_mm: np.ndarray, unit: str | None = None) -> Finding | None:
    """A scan's size (mm) against SCAN; ``unit``: what its file was read in. None for a fragment
    (fewer than MIN_VERTICES vertices)."""
    return judged(diagonal(vertices_mm), SCAN, unit) if len(vertices_mm) >= MIN_VERTICES else None


def landmark_units(points_mm: np.ndarray, labels, unit: str | None = None) -> Finding | None:
    """One frame's landmarks (mm, ids ``labels``) against EYES; None where the set has no eyes."""
    es = norms.eye_separation(points_mm, LandmarkSet.from_ids(list(labels)))
    return None if es is None else judged(es, EYES, unit)


def disagreement(landmarks_mm: np.ndarray, vertices_mm: np.ndarray) -> str | None:
    """Why a frame's landmarks and its scan are not of one face in one unit, or None (also where
    either is empty, or the scan a fragment of fewer than MIN_VERTICES vertices): most landmarks
    far outside the scan's bounding box, or a span out of SPAN_RATIO of the scan's diagonal."""
    marks = np.asarray(landmarks_mm, np.float64).reshape(-1, 3)
    marks = marks[np.isfinite(marks).all(1)]
    v = np.asarray(vertices_mm, np.float64).reshape(-1, 3)
    scan = diagonal(v)
    if not len(marks) or len(v) < MIN_VERTICES or not scan > 0:
        return None
    outside = np.linalg.norm(marks - np.clip(marks, v.min(0), v.max(0)), axis=1)
    if np.median(outside) > scan:
        return (f"the landmarks lie {np.median(outside):.3g} mm (median) outside the scan's bounding box, whose "
                f"diagonal is {scan:.3g} mm")
    span = diagonal(marks)
    if len(marks) >= 3 and span > 0 and not SPAN_RATIO[0] <= span / scan <= SPAN_RATIO[1]:
        return (f"the landmarks span {span:.3g} mm and the scan {scan:.3g} mm (a face's landmarks span "
                f"{SPAN_RATIO[0]:g} to {SPAN_RATIO[1]:g} times its scan's diagonal): read "
                f"{_times(power_of_ten(span, TYPICAL_SPAN_RATIO * scan))} they would fit it")
    return None


def frame_problem(landmarks_mm: np.ndarray, vertices_mm: np.ndarray) -> str | None:
    """Why a frame's scan and landmarks (both as mm) are not of a face in one unit: the scan's size
    off by a power of ten, or the two disagreeing; None where neither is."""
    finding = scan_units(vertices_mm)
    if finding is not None and finding.error:
        return f"the scan: {finding.text}"
    why = disagreement(landmarks_mm, vertices_mm)
    return None if why is None else f"the landmarks and the scan are not in one unit: {why}"
