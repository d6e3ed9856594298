"""menpo's LJSON landmark files (version 3) of 68-point faces, read into the iBUG 68 order.

menpo writes a face's 68 points grouped by label (chin, leye, reye, leyebrow, nose, reyebrow,
mouth) in that order, not in iBUG's own order; each label's mask says which points it holds.
The iBUG ranges of the labels: chin 0-16, leyebrow 17-21, reyebrow 22-26, nose 27-35, leye 36-41,
reye 42-47, mouth 48-67.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .landmarks import LandmarkFileError

IBUG_RANGES = {"chin": range(0, 17), "leyebrow": range(17, 22), "reyebrow": range(22, 27), "nose": range(27, 36),
               "leye": range(36, 42), "reye": range(42, 48), "mouth": range(48, 68)}


def read_ibug68(path: str | Path) -> np.ndarray:
    """The 68 points [68, 3] of an LJSON file, in iBUG order; LandmarkFileError naming the file."""
    try:
        doc = json.loads(Path(path).read_text())
        group = next(iter(doc["groups"].values()))
        points = np.asarray(group["landmarks"]["points"], np.float64)
        labels = {lab["label"]: lab["mask"] for lab in group["labels"]}
    except FileNotFoundError:
        raise LandmarkFileError(f"{path}: no such landmark file") from None
    except (ValueError, KeyError, StopIteration, TypeError) as e:
        raise LandmarkFileError(f"{path}: not an LJSON landmark file ({e})") from None
    if set(labels) != set(IBUG_RANGES):
        raise LandmarkFileError(f"{path}: labels {sorted(labels)}, expected the 68-point face's {sorted(IBUG_RANGES)}")
    out = np.full((68, 3), np.nan)
    for name, ibug in IBUG_RANGES.items():
        mask = labels[name]
        if len(mask) != len(ibug):
            raise LandmarkFileError(f"{path}: label '{name}' has {len(mask)} points, expected {len(ibug)}")
        out[list(ibug)] = points[mask]
    return out
