"""Blend-shape weights per frame as files: dcsflow's CSV and JSON, and Epic's Live Link Face CSV.

- CSV: a header ``frame,time_s,<shape>...``, then one row per frame, weights in [0, 1].
- JSON: ``{"fps", "first_frame", "names", "weights": [[...] per frame]}``.
- Live Link Face CSV (as the iOS app exports a take): ``Timecode,BlendShapeCount``, ARKit's 52
  shapes in dcsflow.face.arkit.ARKIT_52's order, then ``HeadYaw,HeadPitch,HeadRoll`` and the
  left and right eye's yaw, pitch and roll (radians); ``BlendShapeCount`` is 61, the number of
  values after it. The timecode is ``HH:MM:SS:FF.mmm``: hours, minutes, seconds, the frame within
  the second at the take's rate, and the fraction of a frame.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dcsflow import parse_float, parse_int, parsed

from .arkit import ARKIT_52

HEAD_AND_EYES = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                 "RightEyeYaw", "RightEyePitch", "RightEyeRoll")
LIVE_LINK_HEADER = ("Timecode", "BlendShapeCount") + ARKIT_52 + HEAD_AND_EYES


class WeightsFileError(ValueError):
    pass


@dataclass(frozen=True)
class Weights:
    names: tuple[str, ...]
    values: np.ndarray     # [F, S]
    fps: float | None      # where the file says


def write_csv(path: Path, names, weights: np.ndarray, fps: float, first_frame: int = 0) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["frame", "time_s", *names])
        for k, row in enumerate(weights):
            frame = first_frame + k
            w.writerow([frame, f"{frame / fps:.6f}", *(f"{v:.6f}" for v in row)])


def write_json(path: Path, names, weights: np.ndarray, fps: float, first_frame: int = 0) -> None:
    doc = {"fps": fps, "first_frame": first_frame, "names": list(names),
           "weights": np.round(np.asarray(weights, np.float64), 6).tolist()}
    Path(path).write_text(json.dumps(doc))


def timecode(frame: int, fps: float, start_frames: int = 0) -> str:
    """``HH:MM:SS:FF.mmm`` of a frame at fps, counted from a start given in frames."""
    rate = max(1, round(fps))
    t = (start_frames + frame) * rate / fps          # in timecode frames
    whole = math.floor(t + 1e-9)
    ff, seconds = whole % rate, whole // rate
    return f"{seconds // 3600:02d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}:{ff:02d}.{round((t - whole) * 1000) % 1000:03d}"


def parse_timecode(text: str, fps: float) -> int:
    """The frames (at the timecode's rate, round(fps)) of ``HH:MM:SS:FF[.mmm]``; ValueError if it is none."""
    hms, _, _ = text.strip().partition(".")
    parts = [parse_int(p) for p in hms.split(":")]
    if len(parts) != 4 or min(parts) < 0:
        raise ValueError(text)
    h, m, s, ff = parts
    return ((h * 60 + m) * 60 + s) * max(1, round(fps)) + ff


def write_live_link(path: Path, arkit: np.ndarray, head_ypr: np.ndarray, fps: float, start: str = "00:00:00:00") -> None:
    """ARKit weights [F, 52] in ARKIT_52 order and head yaw, pitch, roll [F, 3] (radians); eyes 0."""
    try:
        start_frames = parse_timecode(start, fps)
    except ValueError:
        raise WeightsFileError(f"timecode {start!r} is not HH:MM:SS:FF") from None
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(LIVE_LINK_HEADER)
        for k in range(len(arkit)):
            values = [*arkit[k], *head_ypr[k], *([0.0] * 6)]
            w.writerow([timecode(k, fps, start_frames), len(values), *(f"{v:.6f}" for v in values)])


def _number(cell: str, where: str) -> float:
    """A cell's finite number in plain ASCII (spaces around it are layout); WeightsFileError naming ``where``."""
    return parsed(parse_float, cell.strip(), WeightsFileError, where)


def _check_count(cell: str, values: int, where: str) -> None:
    """WeightsFileError naming ``where`` unless a Live Link row's BlendShapeCount is its number of values."""
    count = parsed(parse_int, cell.strip(), WeightsFileError, f"{where}: BlendShapeCount")
    if count != values:
        raise WeightsFileError(f"{where}: BlendShapeCount says {count} values, the row holds {values}")


def _read_csv(path: Path) -> Weights:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise WeightsFileError(f"{path}: empty")
    header = [h.strip() for h in rows[0]]
    if header[:2] == ["frame", "time_s"]:
        names, skip, fps = tuple(header[2:]), 2, None
    elif header[:2] == ["Timecode", "BlendShapeCount"]:
        names = tuple(h for h in header[2:] if h not in HEAD_AND_EYES)
        skip, fps = 2, None
    else:
        raise WeightsFileError(f"{path}, line 1: the header starts {header[:2]}: expected 'frame,time_s' "
                               f"(dcsflow) or 'Timecode,BlendShapeCount' (Live Link Face)")
    values = []
    for number, row in enumerate(rows[1:], 2):
        if not row:
            continue
        if len(row) != len(header):
            raise WeightsFileError(f"{path}, line {number}: {len(row)} cells, the header has {len(header)}")
        if header[1] == "BlendShapeCount":
            _check_count(row[1], len(row) - 2, f"{path}, line {number}")
        values.append([_number(c, f"{path}, line {number}, column {header[skip + i]!r}")
                       for i, c in enumerate(row[skip:skip + len(names)])])
    return Weights(names, np.array(values, np.float64).reshape(-1, len(names)), fps)


def _read_json(path: Path) -> Weights:
    try:
        doc = json.loads(Path(path).read_text())
        names, values = tuple(str(n) for n in doc["names"]), np.array(doc["weights"], np.float64)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise WeightsFileError(f"{path}: not a dcsflow weights JSON ({e})") from None
    if values.ndim != 2 or values.shape[1] != len(names) or not np.isfinite(values).all():
        raise WeightsFileError(f"{path}: 'weights' must be a finite number per name ({len(names)}) per frame")
    return Weights(names, values, float(doc["fps"]) if "fps" in doc else None)


def read(path: Path) -> Weights:
    """Weights from a dcsflow CSV or JSON or a Live Link Face CSV; WeightsFileError names the file, line
    and column."""
    path = Path(path)
    if not path.is_file():
        raise WeightsFileError(f"{path}: no such file")
    return _read_json(path) if path.suffix.lower() == ".json" else _read_csv(path)
