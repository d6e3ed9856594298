"""How near a scan is to the synthetic rig's true surface, both ways: for benchmarks and tests (no
node reads the truth)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import ict, seen
from .surface import Surface

NEAR_MM = 2.0   # a true vertex within this of the scan is covered


@dataclass(frozen=True)
class ScanFigures:
    median_mm: float     # of the scan's vertices' distances to the true surface
    p95_mm: float
    coverage: float      # the share of the face's vertices some pod sees that lie within NEAR_MM of the scan


def scan_figures(scan: dict, true_vertices: np.ndarray, faces: np.ndarray, calibration: dict,
                 true_depth: np.ndarray) -> ScanFigures:
    """One frame's scan (its ``vertices`` and ``faces``) against the true mesh of that frame and
    the rig's true depth maps [cameras, H, W]: the scan's distance to the truth over all of it,
    and how much of ICT's face region (the face with the ears) that some pod sees with both its
    cameras it covers."""
    to_truth = Surface(true_vertices, faces).distance(scan["vertices"])
    face = true_vertices[:ict.FACE_VERTICES]
    visible = seen.seen_vertices(face, calibration, true_depth)
    back = Surface(scan["vertices"], scan["faces"]).distance(face[visible])
    return ScanFigures(float(np.median(to_truth)), float(np.percentile(to_truth, 95)), float(np.mean(back < NEAR_MM)))
