"""Landmarks given in files from other tools, read into a landmark set's order.

Formats, by suffix:
- ``.csv``: what ``export.landmarks`` writes (header ``frame,landmark,x_mm,y_mm,z_mm[,confidence]``,
  one row a frame and landmark, empty cells where unknown); the ids are the file's own;
- ``.json``: what ``export.landmarks`` writes (``{labels, frames: [[[x, y, z] | null, ...], ...]}``);
- ``.npy``: an array [L, 3] (one frame) or [F, L, 3], rows in the set's order from ``first_point``
  (iBUG 17-67: 51 rows from point 17), NaN where unknown;
- ``.ljson``: menpo's LJSON (68-point faces, into iBUG order: ``ljson``);
- ``.pp``: MeshLab's picked points (XML ``<point x= y= z= name= active=>``); a name is a set id, or a
  0-based position in the set; inactive points are skipped.

Positions are scaled by ``mm_per_unit``. Every error is a LandmarkFileError naming the file, and the
line or frame and point where it can.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dcsflow import parse_float, parse_int, parsed

from .landmarks import LandmarkFileError, LandmarkSet
from .ljson import read_ibug68

SUFFIXES = (".csv", ".json", ".npy", ".ljson", ".pp")
#: no given landmark is further from the origin than this (a file in the wrong units, or garbage): 100 m
BOUND_MM = 1e5


@dataclass(frozen=True)
class Given:
    """Landmarks read from a file: ids [L], and the positions [L, 3] (mm, NaN where not given) of
    each frame the file gives, keyed by its frame number (0 for a one-frame file)."""

    labels: tuple[str, ...]
    frames: dict[int, np.ndarray]


def read(path: str | Path, lmset: LandmarkSet | None, mm_per_unit: float = 1.0, first_point: int = 0) -> Given:
    """The landmarks of a file; ``lmset`` names the points of the formats that do not (npy, pp;
    LJSON is iBUG-68's), and may be None for CSV and JSON, which carry their ids."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise LandmarkFileError(f"{path}: unknown landmark file type '{suffix}' (known: {', '.join(SUFFIXES)})")
    if not path.is_file():
        raise LandmarkFileError(f"{path}: no such landmark file")
    if suffix in (".npy", ".pp") and lmset is None:
        raise LandmarkFileError(f"{path}: a {suffix} file does not name its points: give the landmark set")
    reader = {".csv": _csv, ".json": _json, ".npy": _npy, ".ljson": _ljson, ".pp": _pp}[suffix]
    given = reader(path, lmset, first_point)
    frames = {f: xyz * mm_per_unit for f, xyz in given.frames.items()}
    for f, xyz in frames.items():
        far = np.flatnonzero(np.isfinite(xyz).all(1) & (np.abs(np.nan_to_num(xyz)).max(1) > BOUND_MM))
        if len(far):
            raise LandmarkFileError(f"{path}: frame {f}, point '{given.labels[far[0]]}' lies {np.abs(xyz[far[0]]).max():.3g} "
                                    f"mm from the origin: check the file's units")
    return Given(given.labels, frames)


def _number(text: str, path: Path, where: str) -> float:
    """A coordinate of the file (spaces around it are layout): a finite number in plain ASCII
    (``parse_float``); LandmarkFileError naming the file and ``where``."""
    return parsed(parse_float, text.strip(), LandmarkFileError, f"{path}: {where}")


def _csv(path: Path, lmset, first_point) -> Given:
    labels: list[str] = []
    rows: dict[int, dict[str, np.ndarray]] = {}
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if not header or [h.strip() for h in header[:5]] != ["frame", "landmark", "x_mm", "y_mm", "z_mm"]:
            raise LandmarkFileError(f"{path}: line 1: expected the header frame,landmark,x_mm,y_mm,z_mm[,confidence], "
                                    f"got {','.join(header or [])!r}")
        for row in reader:
            line = reader.line_num
            if not row:
                continue
            if len(row) < 5:
                raise LandmarkFileError(f"{path}: line {line}: {len(row)} cells, expected at least 5")
            frame = parsed(parse_int, row[0].strip(), LandmarkFileError, f"{path}: line {line}: frame")
            if frame < 0:
                raise LandmarkFileError(f"{path}: line {line}: frame {frame} is negative")
            pid = row[1].strip()
            if not pid:
                raise LandmarkFileError(f"{path}: line {line}: no landmark id")
            if pid not in labels:
                labels.append(pid)
            cells = [c.strip() for c in row[2:5]]
            if all(c == "" for c in cells):
                xyz = np.full(3, np.nan)
            else:
                xyz = np.array([_number(c, path, f"line {line}, point '{pid}'") for c in cells])
            if pid in rows.setdefault(frame, {}):
                raise LandmarkFileError(f"{path}: line {line}: point '{pid}' given twice for frame {frame}")
            rows[frame][pid] = xyz
    if not rows:
        raise LandmarkFileError(f"{path}: no landmark rows")
    return Given(tuple(labels), {f: np.array([pts.get(pid, np.full(3, np.nan)) for pid in labels])
                                 for f, pts in sorted(rows.items())})


def _json(path: Path, lmset, first_point) -> Given:
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise LandmarkFileError(f"{path}: line {e.lineno}: not JSON ({e.msg})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("labels"), list) or not isinstance(doc.get("frames"), list):
        raise LandmarkFileError(f"{path}: expected {{labels: [...], frames: [[[x, y, z] or null, ...], ...]}}")
    labels = tuple(str(x) for x in doc["labels"])
    frames = {}
    for f, frame in enumerate(doc["frames"]):
        if not isinstance(frame, list) or len(frame) != len(labels):
            raise LandmarkFileError(f"{path}: frame {f}: {len(frame) if isinstance(frame, list) else 'no'} points "
                                    f"for {len(labels)} labels")
        xyz = np.full((len(labels), 3), np.nan)
        for i, p in enumerate(frame):
            if p is None:
                continue
            if not isinstance(p, list) or len(p) != 3:
                raise LandmarkFileError(f"{path}: frame {f}, point '{labels[i]}': {p!r} is not [x, y, z]")
            xyz[i] = [_number(str(v), path, f"frame {f}, point '{labels[i]}'") for v in p]
        frames[f] = xyz
    return Given(labels, frames)


def _in_set(rows: np.ndarray, lmset: LandmarkSet, first_point: int, path: Path) -> np.ndarray:
    """Rows [k, 3] placed in the set's order from ``first_point`` [L, 3] (NaN elsewhere)."""
    if first_point < 0 or first_point + len(rows) > len(lmset.ids):
        raise LandmarkFileError(f"{path}: {len(rows)} points from point {first_point} do not fit the set "
                                f"'{lmset.name}' of {len(lmset.ids)}")
    out = np.full((len(lmset.ids), 3), np.nan)
    out[first_point:first_point + len(rows)] = rows
    return out


def _npy(path: Path, lmset, first_point) -> Given:
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as e:
        raise LandmarkFileError(f"{path}: not a NumPy array file ({e})") from None
    if a.ndim not in (2, 3) or a.shape[-1] != 3 or not np.issubdtype(a.dtype, np.number):
        raise LandmarkFileError(f"{path}: an array of shape {a.shape} ({a.dtype}), expected [L, 3] or [F, L, 3] numbers")
    if a.ndim == 2:
        a = a[None]
    bad = np.argwhere(np.isinf(a))
    if len(bad):
        f, i, _ = bad[0]
        raise LandmarkFileError(f"{path}: frame {f}, point {first_point + i}: not a finite number")
    return Given(lmset.ids, {f: _in_set(a[f].astype(np.float64), lmset, first_point, path) for f in range(len(a))})


def _ljson(path: Path, lmset, first_point) -> Given:
    points = read_ibug68(path)
    ids = tuple(f"ibug_{i:02d}" for i in range(68))
    if lmset is not None and lmset.ids != ids:
        raise LandmarkFileError(f"{path}: an LJSON face holds iBUG's 68 points, not the set '{lmset.name}'")
    return Given(ids, {0: points})


def _pp(path: Path, lmset, first_point) -> Given:
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise LandmarkFileError(f"{path}: line {e.position[0]}: not MeshLab picked points ({e})") from None
    if root.tag != "PickedPoints":
        raise LandmarkFileError(f"{path}: root element <{root.tag}>, expected <PickedPoints>")
    xyz = np.full((len(lmset.ids), 3), np.nan)
    for k, p in enumerate(root.iter("point")):
        name = p.get("name", "").strip()
        if p.get("active", "1").strip() == "0":
            continue
        if lmset.has(name):
            i = lmset.index(name)
        elif name.isascii() and name.isdigit() and first_point + int(name) < len(lmset.ids):
            i = first_point + int(name)
        else:
            raise LandmarkFileError(f"{path}: point {k + 1} '{name}' is neither an id of the set '{lmset.name}' "
                                    f"nor a position in it")
        xyz[i] = [_number(p.get(c, ""), path, f"point '{name}', {c}") for c in "xyz"]
    return Given(lmset.ids, {0: xyz})
