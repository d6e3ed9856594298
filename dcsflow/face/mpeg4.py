"""The MPEG-4 FAP table (ISO/IEC 14496-2) as data: data/mpeg4_faps.csv, see data/MPEG4-SOURCE.txt.

The MPEG-4 neutral frame: +x the face's own left, +y up, +z forward (out of the face); FAP k is
column k - 1 of a ``[frames, 68]`` array.
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from pathlib import Path

N_FAPS = 68
ANGLE_UNIT = 1e-5  # rad: the AU of FAPs 23-26, 47-50
FAPU_NAMES = ("IRISD", "ES", "ENS", "MNS", "MW")
HEAD_ROTATION = (48, 49, 50)  # head_pitch, head_yaw, head_roll
GROUP_NAMES = {1: "visemes_expressions", 2: "jaw_chin_inner_lips", 3: "eyes", 4: "eyebrows", 5: "cheeks",
               6: "tongue", 7: "head_rotation", 8: "outer_lips", 9: "nose", 10: "ears"}

_TABLE = Path(__file__).parent / "data" / "mpeg4_faps.csv"


@dataclass(frozen=True)
class Fap:
    number: int             # 1..68
    name: str
    fapu: str               # IRISD, ES, ENS, MNS, MW, AU or na
    axis: str               # x, y, z (translation), rot_x, rot_y, rot_z, scale, or na
    sign: int               # FAP = sign * displacement / FAPU (0 where not a translation or rotation)
    bidirectional: bool
    feature_point: str      # the MPEG-4 feature point it moves ("" if none)
    group: int

    @property
    def translational(self) -> bool:
        return self.axis in ("x", "y", "z")

    @property
    def axis_index(self) -> int:
        return "xyz".index(self.axis[-1])


@functools.lru_cache(maxsize=1)
def faps() -> tuple[Fap, ...]:
    rows = []
    with open(_TABLE, newline="") as f:
        for r in csv.DictReader(f):
            sign = int(r["sign"]) if r["sign"] not in ("na", "") else 0
            rows.append(Fap(int(r["fap"]), r["name"], r["fapu"], r["axis"], sign, r["bidirectional"] == "1",
                            r["feature_point"] if r["feature_point"] != "na" else "", int(r["group"])))
    assert [r.number for r in rows] == list(range(1, N_FAPS + 1)), "mpeg4_faps.csv must list FAPs 1..68 in order"
    return tuple(rows)


def by_name() -> dict[str, Fap]:
    return {f.name: f for f in faps()}


def group_of(group: str | int) -> int:
    """A FAP group by number or by name (GROUP_NAMES)."""
    if isinstance(group, int) or (str(group).isascii() and str(group).isdigit()):
        g = int(group)
        if g not in GROUP_NAMES:
            raise KeyError(f"there is no FAP group {g} (groups are 1 to 10)")
        return g
    for g, name in GROUP_NAMES.items():
        if name == group:
            return g
    raise KeyError(f"there is no FAP group '{group}' (groups: {', '.join(GROUP_NAMES.values())})")
