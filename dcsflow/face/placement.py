"""Finding the face on a head scan in any pose, position and unit, and checking what was found.

The head model is tried from many starts: the 24 right-angle turns of its frame (about the
frame that faces the cameras when there are any), each at three heights along the head's up
axis. Each start is refined by rigid ICP of the model's front-facing samples, and scored by how
closely all of them meet the scan (each distance capped, so a start that fits the forehead onto
the chin pays for the face it leaves in the air). The best start is then fitted in identity.

What was found is checked (``Checks``): the share of the face's front that lies on the scan,
the fit's RMS distance, the share of the landmarks with scan surface under them, and how far the
model's identity shapes had to bend to fit (a sphere or a box can be met by a head bent out of
all likeness). A failed check is reported by name; ``confidence`` is 0 then.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, replace

import numpy as np

from .align import facing_cameras, rigid_icp
from .camera import Camera
from .fit import FitState, HeadFitter
from .surface import Surface, vertex_normals

CAP_MM = 6.0              # a front sample farther than this from the scan counts as this far
HEIGHTS_MM = (-30.0, 0.0, 30.0)
COARSE_STEPS = 5          # ICP steps from each start before they are ranked
REFINED = 4               # the best starts refined further
ON_SCAN_MM = 3.0
MIN_COVERAGE = 0.85       # share of the face's front on the scan (faces: 0.94; a sphere, box or cylinder: 0.7-0.8)
MAX_RMS_MM = 2.0
MIN_LANDMARKS_ON_SCAN = 0.8
#: the RMS of the fitted identity weights (the model's shapes are unit-variance: faces fit at 0.7-1.8,
#: a sphere, box or cylinder forced into a face at 5-6)
MAX_IDENTITY_RMS = 3.0
#: a head's bounding box is 150 to 450 mm across: smaller boxes are read as cm or m
UNIT_BOUNDS = ((2.0, 1000.0, "m"), (80.0, 10.0, "cm"))


def units_of(vertices: np.ndarray) -> tuple[float, str]:
    """(millimetres per unit, unit name) a head scan is in, from its bounding box's diagonal."""
    size = float(np.linalg.norm(np.ptp(vertices, axis=0))) if len(vertices) else 0.0
    for bound, scale, name in UNIT_BOUNDS:
        if size < bound:
            return scale, name
    return 1.0, "mm"


@functools.lru_cache(maxsize=1)
def quarter_turns() -> np.ndarray:
    """The 24 rotations [24, 3, 3] that take the axes onto the axes (the cube's turns)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return np.array(out)


def front_samples(fitter: HeadFitter, count: int = 400) -> np.ndarray:
    """Sample indices (into fitter.samples) of the neutral face's front: normals within 60 degrees
    of forward (+z), evenly thinned to ``count``."""
    m = fitter.model
    normals = vertex_normals(m.neutral.astype(np.float64), m.faces)[fitter.samples]
    front = np.flatnonzero(normals[:, 2] > 0.5)
    return front[np.linspace(0, len(front) - 1, min(count, len(front))).astype(np.int64)]


def meet(surface: Surface, points: np.ndarray) -> np.ndarray:
    """Each point's distance to the scan [n], capped at CAP_MM."""
    closest, _ = surface.closest(points)
    d = np.linalg.norm(closest - points, axis=1)
    return np.minimum(np.where(np.isfinite(d), d, CAP_MM), CAP_MM)


def best_start(surface: Surface, fitter: HeadFitter, cameras: list[Camera]) -> tuple[FitState, float]:
    """The rigid pose of the neutral model that best meets the scan over its front, from every
    start (a few ICP steps each, the best few then refined); and its score (mean capped distance, mm)."""
    state = fitter.neutral_state(np.eye(3), np.zeros(3))
    model_points = fitter.local(state, fitter.samples)[front_samples(fitter)]
    coarse = model_points[::4]
    centre = model_points.mean(0)
    facing = facing_cameras(surface.vertices, cameras)
    target = surface.vertices.astype(np.float64).mean(0)

    def scored(points, R, t, iterations):
        R, t, _ = rigid_icp(surface, points, R, t, iterations=iterations, max_distance=40.0)
        return float(meet(surface, model_points @ R.T + t).mean()), R, t

    starts = []
    for turn in quarter_turns():
        R0 = facing @ turn
        starts += [scored(coarse, R0, target - R0 @ (centre + np.array([0.0, h, 0.0])), COARSE_STEPS)
                   for h in HEIGHTS_MM]
    starts.sort(key=lambda s: s[0])
    score, R, t = min((scored(model_points, R, t, 15) for _, R, t in starts[:REFINED]), key=lambda s: s[0])
    return replace(state, rotation=R, translation=t), score


@dataclass(frozen=True)
class Checks:
    coverage: float          # share of the fitted face's front within ON_SCAN_MM of the scan
    rms_mm: float            # the fit's RMS point-to-plane distance
    landmarks_on_scan: float  # share of the landmarks within ON_SCAN_MM of the scan
    identity_rms: float = 0.0  # RMS of the fitted identity weights (0: not a fit of the head model)

    def failed(self) -> list[str]:
        out = []
        if not self.coverage >= MIN_COVERAGE:
            out.append(f"only {100 * self.coverage:.0f} % of the face's front lies on the scan "
                       f"(at least {100 * MIN_COVERAGE:.0f} % expected)")
        if not self.rms_mm <= MAX_RMS_MM:
            out.append(f"the fit's RMS distance is {self.rms_mm:.2f} mm (at most {MAX_RMS_MM} expected)")
        if not self.landmarks_on_scan >= MIN_LANDMARKS_ON_SCAN:
            out.append(f"only {100 * self.landmarks_on_scan:.0f} % of the landmarks have scan surface under "
                       f"them (at least {100 * MIN_LANDMARKS_ON_SCAN:.0f} % expected)")
        if not self.identity_rms <= MAX_IDENTITY_RMS:
            out.append(f"the head model had to be bent to {self.identity_rms:.1f} standard deviations (RMS) of "
                       f"its identity shapes to fit (at most {MAX_IDENTITY_RMS} expected of a face)")
        return out

    @property
    def confidence(self) -> float:
        """0 for a placement that fails a check; else from 0.5 (a check only just passed) to 1
        (every check passed with room): the least of the checks' margins."""
        if self.failed():
            return 0.0
        margins = ((self.coverage - MIN_COVERAGE) / (1 - MIN_COVERAGE), (MAX_RMS_MM - self.rms_mm) / MAX_RMS_MM,
                   (self.landmarks_on_scan - MIN_LANDMARKS_ON_SCAN) / (1 - MIN_LANDMARKS_ON_SCAN),
                   (MAX_IDENTITY_RMS - self.identity_rms) / MAX_IDENTITY_RMS)
        return float(min(1.0, 0.5 + min(margins)))


def check(surface: Surface, fitter: HeadFitter, state: FitState, rms: float, landmarks: np.ndarray) -> Checks:
    front = fitter.world(state, fitter.samples)[front_samples(fitter)]
    return Checks(float((meet(surface, front) <= ON_SCAN_MM).mean()), float(rms),
                  float((meet(surface, landmarks) <= ON_SCAN_MM).mean()),
                  float(np.sqrt(np.mean(state.identity ** 2))) if len(state.identity) else 0.0)


def place(surface: Surface, fitter: HeadFitter, landmark_vertices: np.ndarray,
          cameras: list[Camera]) -> tuple[np.ndarray, FitState, Checks]:
    """The head model placed on a neutral scan (mm): its landmarks [L, 3], the fit, and the checks.
    Expressions stay 0: freed, they slide the surface along itself."""
    state, _ = best_start(surface, fitter, cameras)
    state, _ = fitter.fit(surface, state, expression=False, iterations=6, max_distance=8.0)
    state, rms = fitter.fit(surface, state, identity=True, expression=False, iterations=15, max_distance=5.0)
    points = fitter.world(state, landmark_vertices)
    return points, state, check(surface, fitter, state, rms, points)
