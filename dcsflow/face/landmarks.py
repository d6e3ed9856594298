"""Landmark sets and their placements on models, both read from data files.

A landmark set (``data/mpeg4_landmarks.yaml`` is the default) names the points: an id per point
(the MPEG-4 feature-point number where one exists), a descriptive name, a region, and outlines
(polylines through the points for drawing). A placement (``data/ict_landmarks.yaml``) puts a set
on one model: for each id a vertex index, or a position in mm. See the files' headers.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

DATA = Path(__file__).parent / "data"
#: a landmark-frame whose confidence is below this is one for a person to check (the mark-up
#: page lists them, the landmark benchmark counts how many of the wrong ones it catches)
LOW_CONFIDENCE = 0.5
DEFAULT_SET = DATA / "mpeg4_landmarks.yaml"
ICT_PLACEMENT = DATA / "ict_landmarks.yaml"


class LandmarkFileError(ValueError):
    """A landmark set or placement file that cannot be used; the message names the file and entry."""


@dataclass(frozen=True)
class LandmarkSet:
    name: str
    ids: tuple[str, ...]
    names: tuple[str, ...]
    regions: tuple[str, ...]
    outlines: dict[str, tuple[str, ...]]
    source: str = ""

    @classmethod
    def from_ids(cls, ids, name: str = "labels") -> "LandmarkSet":
        """A set known only by its ids (the labels of a landmarks array)."""
        ids = tuple(str(i) for i in ids)
        return cls(name, ids, ids, ("",) * len(ids), {})

    def index(self, landmark_id: str) -> int:
        try:
            return self.ids.index(landmark_id)
        except ValueError:
            raise KeyError(f"landmark '{landmark_id}' is not in the set '{self.name}'") from None

    def indices(self, ids) -> np.ndarray:
        return np.array([self.index(i) for i in ids], dtype=np.int64)

    def region(self, region: str) -> np.ndarray:
        return np.array([i for i, r in enumerate(self.regions) if r == region], dtype=np.int64)

    def has(self, landmark_id: str) -> bool:
        return landmark_id in self.ids


_SAFE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml where PyYAML has it: ten times faster


def _read_yaml(path: Path) -> dict:
    try:
        doc = yaml.load(Path(path).read_text(), Loader=_SAFE)
    except FileNotFoundError:
        raise LandmarkFileError(f"{path}: no such landmark file") from None
    except yaml.YAMLError as e:
        raise LandmarkFileError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(doc, dict):
        raise LandmarkFileError(f"{path}: expected a mapping at the top")
    return doc


@functools.lru_cache(maxsize=16)
def load_set(path: str | Path = DEFAULT_SET) -> LandmarkSet:
    doc = _read_yaml(Path(path))
    points = doc.get("points")
    if not isinstance(points, list) or not points:
        raise LandmarkFileError(f"{path}: 'points' must be a non-empty list")
    ids, names, regions = [], [], []
    for k, p in enumerate(points):
        if not isinstance(p, dict) or "id" not in p:
            raise LandmarkFileError(f"{path}: point {k + 1} needs an 'id'")
        pid = str(p["id"])
        if pid in ids:
            raise LandmarkFileError(f"{path}: landmark '{pid}' is listed twice")
        ids.append(pid)
        names.append(str(p.get("name", pid)))
        regions.append(str(p.get("region", "")))
    outlines = {}
    for name, line in (doc.get("outlines") or {}).items():
        unknown = [str(i) for i in line if str(i) not in ids]
        if unknown:
            raise LandmarkFileError(f"{path}: outline '{name}' names unknown landmarks {unknown}")
        outlines[str(name)] = tuple(str(i) for i in line)
    return LandmarkSet(str(doc.get("name", Path(path).stem)), tuple(ids), tuple(names), tuple(regions),
                       outlines, str(path))


@dataclass(frozen=True)
class Placement:
    """A set on a model: per landmark id a vertex index (int) or a position (3 floats, mm)."""

    model: str
    set_name: str
    points: dict[str, int | tuple[float, float, float]]
    source: str = ""

    def positions(self, lmset: LandmarkSet, vertices: np.ndarray) -> np.ndarray:
        """[L, 3] positions of the set's landmarks on the model's vertices (NaN where the placement
        has none)."""
        out = np.full((len(lmset.ids), 3), np.nan, dtype=np.float64)
        for i, pid in enumerate(lmset.ids):
            p = self.points.get(pid)
            if p is None:
                continue
            out[i] = vertices[p] if isinstance(p, int) else p
        return out

    def vertex_ids(self, lmset: LandmarkSet) -> np.ndarray:
        """[L] vertex index per landmark of the set; every one must be placed on a vertex."""
        missing = [pid for pid in lmset.ids if not isinstance(self.points.get(pid), int)]
        if missing:
            raise LandmarkFileError(f"{self.source}: landmarks {missing} of set '{lmset.name}' are not placed "
                                    f"on vertices of '{self.model}'")
        return np.array([self.points[pid] for pid in lmset.ids], dtype=np.int64)


@functools.lru_cache(maxsize=16)
def load_placement(path: str | Path = ICT_PLACEMENT, n_vertices: int | None = None) -> Placement:
    doc = _read_yaml(Path(path))
    raw = doc.get("vertices") or doc.get("points")
    if not isinstance(raw, dict) or not raw:
        raise LandmarkFileError(f"{path}: expected 'vertices' (id: vertex index) or 'points' (id: [x, y, z])")
    points: dict[str, int | tuple[float, float, float]] = {}
    for pid, v in raw.items():
        if isinstance(v, bool):
            v = None
        if isinstance(v, int):
            if v < 0 or (n_vertices is not None and v >= n_vertices):
                raise LandmarkFileError(f"{path}: landmark '{pid}': vertex {v} is not a vertex of the model "
                                        f"({n_vertices} vertices)")
            points[str(pid)] = v
        elif isinstance(v, list) and len(v) == 3 and all(isinstance(c, (int, float)) for c in v):
            points[str(pid)] = tuple(float(c) for c in v)
        else:
            raise LandmarkFileError(f"{path}: landmark '{pid}': expected a vertex index or [x, y, z], got {v!r}")
    return Placement(str(doc.get("model", "")), str(doc.get("set", "")), points, str(path))


def check_placement(lmset: LandmarkSet, placement: Placement) -> list[str]:
    """Ids the placement names that the set does not have (an error), and the set's ids it lacks."""
    unknown = [pid for pid in placement.points if not lmset.has(pid)]
    if unknown:
        raise LandmarkFileError(f"{placement.source}: names landmarks {unknown} that the set '{lmset.name}' "
                                f"({lmset.source}) does not have")
    return [pid for pid in lmset.ids if pid not in placement.points]


def set_on_model(set_path: str | Path, placement_path: str | Path, n_vertices: int) -> tuple[LandmarkSet, np.ndarray]:
    """A landmark set and the vertex of a model (with n_vertices) that each of its landmarks is
    placed on; LandmarkFileError naming the file if the placement names unknown points or leaves
    some of the set off the model's vertices."""
    lmset = load_set(set_path)
    placement = load_placement(placement_path, n_vertices)
    check_placement(lmset, placement)
    return lmset, placement.vertex_ids(lmset)
