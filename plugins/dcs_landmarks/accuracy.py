"""Landmark accuracy against a known truth, in the terms issue 5 sets (for benchmarks and tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow.face import fap, landmarks, mpeg4

FLAG = landmarks.LOW_CONFIDENCE
OFF_MM = 2.0  # off by more than this: one a person would fix


@dataclass(frozen=True)
class Accuracy:
    rmse: float            # mm, every landmark of every frame
    p95: float             # mm
    rigid_rmse: float      # mm, eye corners and ear top joins
    drift: float           # RMSE of the last 50 frames / of the first 50
    off: float             # fraction of landmark-frames off by more than 2 mm
    flagged: float         # fraction of those the confidence flags (1.0 when there are none)
    false_flags: float     # fraction of the good landmark-frames flagged

    def figures(self) -> dict:
        return {k: round(float(v), 4) for k, v in self.__dict__.items()}


def measure(truth: np.ndarray, estimate: np.ndarray, confidence: np.ndarray, lmset: landmarks.LandmarkSet,
            skip_first: bool = True) -> Accuracy:
    """Errors of estimated landmarks [F, L, 3] against the truth; frame 0 (where the landmarks were
    placed) is left out unless skip_first is False."""
    a = 1 if skip_first else 0
    err = np.linalg.norm(estimate[a:].astype(np.float64) - truth[a:], axis=-1)
    err = np.where(np.isfinite(err), err, 1e3)
    conf = confidence[a:]
    rigid = lmset.indices([i for i in fap.RIGID if lmset.has(i)])
    n = min(50, len(err) // 2)
    drift = float(np.sqrt((err[-n:] ** 2).mean()) / max(np.sqrt((err[:n] ** 2).mean()), 1e-9)) if n else 1.0
    off = err > OFF_MM
    flagged = conf < FLAG
    return Accuracy(float(np.sqrt((err ** 2).mean())), float(np.percentile(err, 95)),
                    float(np.sqrt((err[:, rigid] ** 2).mean())), drift, float(off.mean()),
                    float(flagged[off].mean()) if off.any() else 1.0,
                    float(flagged[~off].mean()) if (~off).any() else 0.0)


def lip_jaw_columns(mask: np.ndarray) -> list[int]:
    """The columns of the lip and jaw FAPs (groups 2 and 8) a mask gives."""
    return [f.number - 1 for f in mpeg4.faps() if f.group in (2, 8) and mask[f.number - 1]]


def fap_errors(got: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """FAPs [F, 68] against reference FAPs: the median absolute error of the lip and jaw FAPs
    (units), and the largest head rotation error (degrees)."""
    got, ref = got.astype(np.float64), ref.astype(np.float64)
    cols = lip_jaw_columns(mask)
    rot = np.rad2deg(np.abs(got[:, 47:50] - ref[:, 47:50]) * mpeg4.ANGLE_UNIT)
    return float(np.median(np.abs(got[:, cols] - ref[:, cols]))), float(rot.max())
