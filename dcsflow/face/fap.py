"""MPEG-4 FAPs from landmarks and back (the paper, section 5; docs/design.md, References).

``neutral_face`` measures what every FAP is relative to, on the neutral frame: the pivot (mean of
the ten ear points), the head axes (section 5.2), the five FAPUs (section 5.1) and the neutral
landmarks in the head frame. ``encode`` turns landmark frames into FAPs (sections 5.3 and 5.4);
``decode`` applies FAPs to any face's neutral landmarks.

FAPU measurements (the repository's data/mpeg4/fapu.csv), in the head frame of the neutral face:
  IRISD0 = |3.1.y - 3.3.y| and |3.2.y - 3.4.y|, averaged over both eyes
  ES0    = |3.5.x - 3.6.x|, the pupils; where the set has none, the middle of each eye's corners
  ENS0   = |eye line.y - 9.15.y|, the eye line through the pupils (or the eye-corner middles)
  MNS0   = |9.15.y - 2.2.y|
  MW0    = |8.3.x - 8.4.x|
each divided by 1024; the angle unit is 1e-5 rad.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import headpose, mpeg4
from .landmarks import LandmarkSet

EARS_LEFT = ("10.1", "10.3", "10.5", "10.7", "10.9")
EARS_RIGHT = ("10.2", "10.4", "10.6", "10.8", "10.10")
RIGID = ("3.7", "3.11", "3.8", "3.12", "10.9", "10.10")  # eye corners and the ears' top joins (the paper, 5.3)
EXCLUDED_GROUPS = (1, 5, 6)  # visemes/expressions, cheeks and tongue: not measured (the paper, section 5)


class FapError(ValueError):
    """Landmarks the encoder cannot use; the message names the frame and the points."""


def _require(lmset: LandmarkSet, ids, what: str) -> np.ndarray:
    missing = [i for i in ids if not lmset.has(i)]
    if missing:
        raise FapError(f"the landmark set '{lmset.name}' has no {what} {missing}")
    return lmset.indices(ids)


@dataclass(frozen=True)
class NeutralFace:
    """What FAPs are measured against: all lengths in mm, axes as rows in rig coordinates."""

    frame: int
    pivot: np.ndarray          # [3]
    axes: np.ndarray           # [3, 3] rows: the head's x, y, z in rig coordinates
    fapu: dict[str, float]     # FAPU (X0 / 1024) per name, plus AU
    local: np.ndarray          # [L, 3] neutral landmarks in the head frame (origin at the pivot)
    key_rigid: np.ndarray      # [6, 3] the rigid landmarks minus the pivot, rig axes
    mask: np.ndarray           # [68] bool: the FAPs this set supports

    def to_json(self, lmset: LandmarkSet) -> dict:
        return {"frame": self.frame, "pivot": self.pivot.tolist(), "axes": self.axes.tolist(),
                "fapu": {k: float(v) for k, v in self.fapu.items()}, "mask": [int(m) for m in self.mask],
                "fap_numbers": [int(k + 1) for k in np.flatnonzero(self.mask)],
                "labels": list(lmset.ids), "local": self.local.tolist(), "key_rigid": self.key_rigid.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> tuple["NeutralFace", LandmarkSet]:
        """The neutral face and the landmark ids it was measured on."""
        try:
            face = cls(int(d["frame"]), np.array(d["pivot"], float), np.array(d["axes"], float),
                       {k: float(v) for k, v in d["fapu"].items()}, np.array(d["local"], float),
                       np.array(d["key_rigid"], float), np.array(d["mask"], bool))
        except (KeyError, TypeError) as e:
            raise FapError(f"not a neutral face measurement (missing {e})") from None
        return face, LandmarkSet.from_ids(d["labels"])


def supported_mask(lmset: LandmarkSet, encode_cheeks: bool = False) -> np.ndarray:
    """FAPs the set can give: translations of points it has, plus head rotation when it has the
    rigid points and the ears; never visemes, expressions, tongue, eyeballs or pupils, and cheeks
    only on request (the paper leaves them out)."""
    mask = np.zeros(mpeg4.N_FAPS, bool)
    excluded = set(EXCLUDED_GROUPS) - ({5} if encode_cheeks else set())
    for f in mpeg4.faps():
        if f.group in excluded:
            continue
        if f.translational:
            mask[f.number - 1] = lmset.has(f.feature_point)
        if f.number in mpeg4.HEAD_ROTATION:
            mask[f.number - 1] = all(lmset.has(i) for i in RIGID + EARS_LEFT + EARS_RIGHT)
    return mask


def _check_frame(points: np.ndarray, lmset: LandmarkSet, ids, frame: int) -> None:
    bad = [i for i, p in zip(ids, points) if not np.all(np.isfinite(p))]
    if bad:
        raise FapError(f"frame {frame}: landmarks {bad} are missing (NaN)")


def neutral_face(landmarks: np.ndarray, lmset: LandmarkSet, frame: int = 0,
                 encode_cheeks: bool = False) -> NeutralFace:
    """Measure the neutral face on one frame's landmarks [L, 3] (mm)."""
    x = np.asarray(landmarks, np.float64)
    ears_l = _require(lmset, EARS_LEFT, "ear points")
    ears_r = _require(lmset, EARS_RIGHT, "ear points")
    rigid = _require(lmset, RIGID, "rigid landmarks (eye corners, ear top joins)")
    needed = ["3.1", "3.2", "3.3", "3.4", "9.15", "2.2", "8.3", "8.4"]
    _require(lmset, needed, "points for the FAP units")
    for group in (EARS_LEFT + EARS_RIGHT, RIGID, needed):
        _check_frame(x[lmset.indices(group)], lmset, group, frame)

    ear_l, ear_r = x[ears_l].mean(0), x[ears_r].mean(0)
    pivot = 0.5 * (ear_l + ear_r)
    p = lambda i: x[lmset.index(i)]
    key_rigid = x[rigid] - pivot
    if np.linalg.matrix_rank(key_rigid - key_rigid.mean(0), tol=1.0) < 2:
        raise FapError(f"frame {frame}: the rigid landmarks {list(RIGID)} are collinear: no rotation can be found")
    x_vectors = np.stack([ear_l - ear_r, p("3.11") - p("3.8")])
    z_vectors = np.stack([p("3.7") - p("10.9"), p("3.12") - p("10.10")])
    try:
        axes = headpose.neutral_axes(x_vectors, z_vectors)
    except ValueError as e:
        raise FapError(f"frame {frame}: {e} (ears {EARS_LEFT + EARS_RIGHT}, eye corners 3.7, 3.8, 3.11, 3.12)")
    local = (x - pivot) @ axes.T
    q = lambda i: local[lmset.index(i)]

    if lmset.has("3.5") and lmset.has("3.6") and np.all(np.isfinite(q("3.5"))) and np.all(np.isfinite(q("3.6"))):
        pupil_l, pupil_r = q("3.5"), q("3.6")
    else:
        pupil_l, pupil_r = 0.5 * (q("3.7") + q("3.11")), 0.5 * (q("3.8") + q("3.12"))
    x0 = {
        "IRISD": 0.5 * (abs(q("3.1")[1] - q("3.3")[1]) + abs(q("3.2")[1] - q("3.4")[1])),
        "ES": abs(pupil_l[0] - pupil_r[0]),
        "ENS": abs(0.5 * (pupil_l[1] + pupil_r[1]) - q("9.15")[1]),
        "MNS": abs(q("9.15")[1] - q("2.2")[1]),
        "MW": abs(q("8.3")[0] - q("8.4")[0]),
    }
    small = {k: round(v, 3) for k, v in x0.items() if not v > 1e-3}
    if small:
        raise FapError(f"frame {frame}: FAP unit distances {small} mm are zero: is this frame a neutral face?")
    fapu = {k: v / 1024.0 for k, v in x0.items()}
    fapu["AU"] = mpeg4.ANGLE_UNIT
    return NeutralFace(frame, pivot, axes, fapu, local, key_rigid, supported_mask(lmset, encode_cheeks))


@dataclass(frozen=True)
class _Columns:
    """The translational FAPs of a mask as index arrays, for vectorised encoding and decoding."""

    numbers: np.ndarray   # [K] FAP numbers
    points: np.ndarray    # [K] landmark index
    axes: np.ndarray      # [K] 0, 1, 2
    scale: np.ndarray     # [K] sign / FAPU (FAP = displacement * scale)
    unidirectional: np.ndarray  # [K] bool


def _columns(neutral: NeutralFace, lmset: LandmarkSet) -> _Columns:
    rows = [f for f in mpeg4.faps() if neutral.mask[f.number - 1] and f.translational]
    return _Columns(np.array([f.number for f in rows]), lmset.indices([f.feature_point for f in rows]),
                    np.array([f.axis_index for f in rows]),
                    np.array([f.sign / neutral.fapu[f.fapu] for f in rows]),
                    np.array([not f.bidirectional for f in rows]))


def faps_from_local(local: np.ndarray, head_rotation: np.ndarray, neutral: NeutralFace,
                    lmset: LandmarkSet) -> np.ndarray:
    """FAPs [F, 68] int32 from landmarks in the head frame [F, L, 3] and head rotations [F, 3, 3]
    (neutral to current, head frame). Unsupported FAPs are 0 (the mask says which are)."""
    cols = _columns(neutral, lmset)
    out = np.zeros((len(local), mpeg4.N_FAPS), np.int64)
    disp = local[:, cols.points, cols.axes] - neutral.local[cols.points, cols.axes]
    values = np.rint(disp * cols.scale)
    values = np.where(cols.unidirectional & (values < 0), 0, values)
    out[:, cols.numbers - 1] = np.nan_to_num(values)
    if neutral.mask[47]:
        angles = headpose.euler_xyz(head_rotation)
        out[:, 47:50] = np.rint(np.nan_to_num(angles) / mpeg4.ANGLE_UNIT)
    return out.astype(np.int32)


@dataclass(frozen=True)
class Encoded:
    faps: np.ndarray      # [F, 68] int32
    pose: np.ndarray      # [F, 4, 4] neutral head to rig, as estimated
    residual: np.ndarray  # [F] RMS distance (mm) of the rigid points after the rotation


def encode(landmarks: np.ndarray, neutral: NeutralFace, lmset: LandmarkSet, first_frame: int = 0) -> Encoded:
    """FAPs of landmark frames [F, L, 3] (mm) against a neutral face (the paper, sections 5.3 and 5.4)."""
    x = np.asarray(landmarks, np.float64)
    ears = lmset.indices(EARS_LEFT + EARS_RIGHT)
    rigid = lmset.indices(RIGID)
    bad = ~np.isfinite(x[:, np.concatenate([ears, rigid])]).all(axis=(1, 2))
    if bad.any():
        f = int(np.flatnonzero(bad)[0])
        missing = [lmset.ids[i] for i in np.concatenate([ears, rigid]) if not np.isfinite(x[f, i]).all()]
        raise FapError(f"frame {first_frame + f}: landmarks {missing} are missing (NaN): the head pose needs "
                       f"the ear points and the rigid landmarks in every frame")
    pivot = x[:, ears].mean(1)                                         # [F, 3]
    rot = headpose.rotation_to_key(neutral.key_rigid, x[:, rigid] - pivot[:, None])  # current -> key, rig axes
    centred = x - pivot[:, None]
    back = np.einsum("fij,flj->fli", rot, centred)                     # rotated into the key orientation
    local = back @ neutral.axes.T
    head = np.swapaxes(rot, 1, 2)                                      # key -> current, rig axes
    head_local = neutral.axes @ head @ neutral.axes.T
    faps = faps_from_local(local, head_local, neutral, lmset)
    pose = np.tile(np.eye(4), (len(x), 1, 1))
    pose[:, :3, :3] = head
    pose[:, :3, 3] = pivot - np.einsum("fij,j->fi", head, neutral.pivot)
    residual = np.sqrt(((back[:, rigid] - neutral.key_rigid) ** 2).sum(-1).mean(-1))
    return Encoded(faps, pose, residual)


def decode(faps: np.ndarray, mask: np.ndarray, neutral: NeutralFace, lmset: LandmarkSet) -> tuple[np.ndarray, np.ndarray]:
    """Landmarks [F, L, 3] (rig coordinates of the neutral face) and head poses [F, 4, 4] from FAPs
    [F, 68] applied to a face measured by ``neutral``. Head rotation turns about the pivot; FAPs
    carry no head translation. Landmarks no FAP moves stay where the neutral face has them."""
    driven = replace(neutral, mask=np.asarray(mask, bool) & neutral.mask)
    cols = _columns(driven, lmset)
    f = np.asarray(faps, np.float64)
    local = np.repeat(neutral.local[None], len(f), axis=0)
    np.add.at(local, (slice(None), cols.points, cols.axes), f[:, cols.numbers - 1] / cols.scale)
    if driven.mask[47:50].all():
        head_local = headpose.from_euler_xyz(f[:, 47:50] * mpeg4.ANGLE_UNIT)
    else:
        head_local = np.tile(np.eye(3), (len(f), 1, 1))
    head = neutral.axes.T @ head_local @ neutral.axes                  # rig axes
    world = np.einsum("ij,flj->fli", neutral.axes.T, np.einsum("fij,flj->fli", head_local, local)) + neutral.pivot
    pose = np.tile(np.eye(4), (len(f), 1, 1))
    pose[:, :3, :3] = head
    pose[:, :3, 3] = neutral.pivot - np.einsum("fij,j->fi", head, neutral.pivot)
    return world, pose
