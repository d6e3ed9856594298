"""Landmark accuracy against a known truth (for benchmarks and tests): errors, drift, and how well
the confidence tells the landmarks a person would fix from the others."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow import Figure
from dcsflow.face import fap, landmarks, mpeg4

FLAG = landmarks.LOW_CONFIDENCE
OFF_MM = 2.0  # off by more than this: one a person would fix
#: the confidence's two gates, held together (flagging everything meets the first, nothing the second):
#: of the landmark-frames off by more than OFF_MM at least this share flagged, of the others at most this
FLAG_RECALL = 0.8
FALSE_FLAG_RATE = 0.1


@dataclass(frozen=True)
class Accuracy:
    rmse: float            # mm, every landmark of every frame
    p95: float             # mm
    rigid_rmse: float      # mm, eye corners and ear top joins
    drift: float           # RMSE of the last 50 frames / of the first 50
    rigid_drift: float     # the same of the rigid set (eye corners, ear top joins), which no expression moves
    off: float             # fraction of landmark-frames off by more than 2 mm
    flagged: float | None  # fraction of those the confidence flags (None when there are none)
    false_flags: float | None  # fraction of the good landmark-frames flagged (None when there are none)

    def figures(self) -> dict:
        return {k: None if v is None else round(float(v), 4) for k, v in self.__dict__.items()}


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

    def drift(e: np.ndarray) -> float:
        return float(np.sqrt((e[-n:] ** 2).mean()) / max(np.sqrt((e[:n] ** 2).mean()), 1e-9)) if n else 1.0
    off = err > OFF_MM
    flagged = conf < FLAG
    return Accuracy(float(np.sqrt((err ** 2).mean())), float(np.percentile(err, 95)),
                    float(np.sqrt((err[:, rigid] ** 2).mean())), drift(err), drift(err[:, rigid]), float(off.mean()),
                    float(flagged[off].mean()) if off.any() else None,
                    float(flagged[~off].mean()) if (~off).any() else None)


def flag_figures(label: str, acc: Accuracy, gated: bool = True) -> list[Figure]:
    """The confidence's flags as figures: the share of the bad landmark-frames flagged and the
    share of the good ones flagged too, each against its gate (``gated``; else for information).
    A share of no landmark-frames at all says so and meets its gate: it has nothing to flag, or
    nothing to flag wrongly."""
    return [_share(f"{label}: of those, flagged by the confidence", acc.flagged, ">=", FLAG_RECALL, gated,
                   "no landmark-frame is off"),
            _share(f"{label}: good landmark-frames flagged too", acc.false_flags, "<=", FALSE_FLAG_RATE, gated,
                   "no landmark-frame is good")]


def _share(name: str, share: float | None, sense: str, limit: float, gated: bool, none: str) -> Figure:
    target = f"{sense} {100 * limit:g}" if gated else "(for information)"
    if share is None:
        return Figure(name, none, "", target, True)
    ok = not gated or (share >= limit if sense == ">=" else share <= limit)
    return Figure(name, round(100 * share, 1), "%", target, ok)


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
