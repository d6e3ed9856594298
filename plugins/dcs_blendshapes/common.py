"""What the blend-shape nodes share: the shape-set params, read once per worker while the files
stay the same."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from dcsflow import Param, SpecError
from dcsflow.face import ict, shapeset

SHAPE_PARAMS = (
    Param("shapes", "str", "ict", "the blend-shape set: 'ict' (the ICT head's 57 expressions), a folder of OBJ "
          "targets (neutral.obj and one <shape name>.obj each) or an .fbx file with blend shapes"),
    Param("shape_units", "str", "mm", "the length unit of OBJ targets (an FBX says its own)",
          choices=tuple(shapeset.UNITS_MM)),
)


def _stamp(spec: str) -> tuple:
    """What says a shape set's files are unchanged: the sizes and times of the path and its OBJs."""
    path = Path(spec)
    if spec == "ict" or not path.exists():
        return ()
    files = sorted(path.glob("*.obj")) if path.is_dir() else [path]
    return tuple((str(p), os.stat(p).st_size, os.stat(p).st_mtime_ns) for p in files)


@functools.lru_cache(maxsize=4)
def _cached(spec: str, units: str, identity: tuple[float, ...], stamp: tuple) -> shapeset.ShapeSet:
    return shapeset.load(spec, units, np.array(identity, np.float32) if identity else None)


def outline(params) -> tuple[tuple[str, ...], int]:
    """(shape names, vertex count) of the set, for specs: the ICT set's without loading its shapes."""
    if params["shapes"] == "ict":
        n, names = ict.outline()
        return names, n
    s = shape_set(params)
    return s.names, len(s.neutral)


def shape_set(params, identity: tuple[float, ...] = ()) -> shapeset.ShapeSet:
    """The set the node's params name; SpecError naming the param and the file."""
    try:
        return _cached(params["shapes"], params["shape_units"], identity, _stamp(params["shapes"]))
    except shapeset.ShapeSetError as e:
        raise SpecError(f"param 'shapes': {e}") from None
