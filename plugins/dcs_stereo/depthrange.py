"""Each pod's depth range: given (params ``near_mm``, ``far_mm``) or found from the take's first
frame, whose corner features are matched across the pair along the rectified rows and
triangulated; the subject's depths are the nearest cluster of them that holds a fair share of the
matches (a wall or a room behind it is another cluster, left out: holes in the depth maps), and
its robust percentiles widened by a margin are the range; and how much of a pod's depths crowd a
limit of its range."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from dcsflow import Param

from .pair import PairError, Rotation, normalised, rotation

FEATURES = 4000          # ORB features looked for in each image
MAX_HAMMING = 64         # of ORB's 256 bits: a worse match is no match
RATIO = 0.8              # the best match must beat the second best on its row band by this
ROW_PX = 1.5             # how far off its row a match may lie (px)
MIN_MATCHES = 20         # fewer and the frame gives no range
PERCENTILES = (1.0, 99.0)
MARGIN = 0.15            # the range reaches this fraction of the percentiles' depths beyond them (the features
                         # miss the surfaces that turn away: on the synthetic rig the far ones lie 6-12 % beyond)
CLUSTER_GAP = 0.15       # sorted depths further apart than this fraction of their depth: another cluster (a face's
                         # own features lie up to 12 % apart, front to cheeks, seen by converging cameras at 500 mm;
                         # a wall a metre or more behind it, 100 % and more)
SUBJECT_SHARE = 0.05     # the nearest cluster with this share of the matches (and MIN_MATCHES) is the subject's:
                         # a textured wall behind a face can hold most of the features
SAMPLE_FRAME = 0         # the frame whose features find the ranges
EDGE = 0.02              # a depth this fraction of a limit from it, or beyond, is at the limit
CROWD_SHARE = 0.02       # more of a pod's depths than this at a limit: a warning


def scene_depths(rot: Rotation, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Depths (mm along the left camera's axis) of the features matched between a pair's native
    images: ORB features, each left one matched to the right one nearest in its descriptor among
    those on its rectified row (within ROW_PX) ahead of both cameras, kept if that match is
    mutual and clearly better than the second best."""
    orb = cv2.ORB_create(nfeatures=FEATURES)
    kl, dl = orb.detectAndCompute(left, None)
    kr, dr = orb.detectAndCompute(right, None)
    if dl is None or dr is None or len(kl) < 2 or len(kr) < 2:
        return np.zeros(0)
    ul = normalised(rot.left, rot.to_rect_left, np.array([k.pt for k in kl]))
    ur = normalised(rot.right, rot.to_rect_right, np.array([k.pt for k in kr]))
    with np.errstate(invalid="ignore"):
        row = np.abs(ul[:, None, 1] - ur[None, :, 1]) * rot.focal <= ROW_PX
        ahead = ul[:, None, 0] - ur[None, :, 0] > 0
    mask = (row & ahead).astype(np.uint8)
    forward = _best(dl, dr, mask)
    backward = _best(dr, dl, np.ascontiguousarray(mask.T))
    pairs = [(i, j) for i, j in forward.items() if backward.get(j) == i]
    if not pairs:
        return np.zeros(0)
    i, j = np.array(pairs).T
    z = rot.baseline / (ul[i, 0] - ur[j, 0])                       # rectified depth
    rect = np.stack([ul[i, 0] * z, ul[i, 1] * z, z], axis=1)
    return rect @ rot.to_rect_left[:, 2]                          # the left camera's z of each


def _best(query: np.ndarray, train: np.ndarray, mask: np.ndarray) -> dict[int, int]:
    """{query index: train index} of the matches allowed by ``mask`` that pass the ratio test."""
    found = {}
    for m in cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(query, train, k=2, mask=mask):
        if m and m[0].distance <= MAX_HAMMING and (len(m) == 1 or m[0].distance < RATIO * m[1].distance):
            found[m[0].queryIdx] = m[0].trainIdx
    return found


def known(depths: np.ndarray) -> np.ndarray:
    """The depths that are known (finite and ahead: 0 and NaN mean unknown)."""
    return depths[np.isfinite(depths) & (depths > 0)]


def found_range(depths: np.ndarray, where: str) -> tuple[float, float]:
    """(near, far) mm around the depths: their PERCENTILES widened by MARGIN, rounded outwards to
    two significant digits and a half (so that frames of one scene share one range); PairError
    naming ``where`` if there are too few."""
    depths = known(depths)
    if len(depths) < MIN_MATCHES:
        raise PairError(f"{where}: only {len(depths)} features matched across the pair ({MIN_MATCHES} needed) to "
                        "find its depth range: give near_mm and far_mm")
    lo, hi = np.percentile(subject_depths(depths), PERCENTILES)
    return _rounded(lo / (1 + MARGIN), np.floor), _rounded(hi * (1 + MARGIN), np.ceil)


def subject_depths(depths: np.ndarray) -> np.ndarray:
    """The depths of the nearest cluster holding SUBJECT_SHARE of them and MIN_MATCHES (the whole
    set where none does): clusters are the runs of the sorted depths whose neighbours lie within CLUSTER_GAP of
    each other, in proportion to their depth (single-linkage on log depth), so that a background a
    metre behind the face, and the odd mismatch between them, fall outside the face's."""
    d = np.sort(depths)
    breaks = np.flatnonzero(np.diff(np.log(d)) > np.log1p(CLUSTER_GAP)) + 1
    for run in np.split(d, breaks):
        if len(run) >= max(MIN_MATCHES, SUBJECT_SHARE * len(d)):
            return run
    return d


def _rounded(value: float, direction) -> float:
    step = 10.0 ** (np.floor(np.log10(value)) - 1) / 2
    return float(direction(value / step) * step)


@dataclass(frozen=True)
class DepthLimit(Param):
    """A float param that may also be absent or 'auto' (then None: found from the take)."""

    def check(self, value, base_dir):
        return None if value is None or value == "auto" else super().check(value, base_dir)

    def allowed(self) -> str:
        return super().allowed() + " or 'auto'"


def crowding(depths: np.ndarray, near: float, far: float) -> dict[str, float]:
    """{"near": share, "far": share} of the depths (mm, 0 or NaN unknown) that lie within EDGE of
    each limit or beyond it."""
    d = known(depths)
    if not len(d):
        return {"near": 0.0, "far": 0.0}
    return {"near": float(np.mean(d <= near * (1 + EDGE))), "far": float(np.mean(d >= far * (1 - EDGE)))}


def warn_if_crowded(warn: Callable, what: str, depths: np.ndarray, near: float, far: float, pod: int,
                    frame: int | None) -> None:
    """``warn(text, frame, values)`` for each limit that more than CROWD_SHARE of the depths crowd."""
    for limit, share in crowding(depths, near, far).items():
        if share > CROWD_SHARE:
            value = near if limit == "near" else far
            warn(f"pod {pod}: {100 * share:.1f} % of {what} lie at the {limit} limit of its depth range "
                 f"({near:g} to {far:g} mm) or beyond: the face may reach past it (widen {limit}_mm, or "
                 "leave it 'auto')", frame, {"pod": pod, "limit": limit, "limit_mm": value, "share": share,
                                             "near_mm": near, "far_mm": far})


def pod_range(pod: int, left, right, left_image: np.ndarray, right_image: np.ndarray,
              near: float | None, far: float | None, warn: Callable) -> dict:
    """A pod's depth range as the node records it: {"pod", "near_mm", "far_mm", "found" (the limits
    found from the images), "matches"}, near_mm and far_mm None when they were to be found and too
    few features matched (with a warning). The given limits stand; a warning when the features'
    depths crowd one. PairError naming the pod when its cameras cannot be rectified."""
    try:
        rot = rotation(left, right)
    except PairError as e:
        raise PairError(f"pod {pod} ({left.name}, {right.name}): {e}") from None
    depths = scene_depths(rot, left_image, right_image)
    out = {"pod": pod, "near_mm": near, "far_mm": far, "found": [], "matches": len(depths)}
    if near is None or far is None:
        try:
            found = found_range(depths, f"pod {pod}")
        except PairError as e:
            warn(f"{e}: no stereo from that pod", SAMPLE_FRAME, {"pod": pod, "matches": len(depths)})
            return {**out, "near_mm": None, "far_mm": None}
        out["found"] = [name for name, given in (("near_mm", near), ("far_mm", far)) if given is None]
        out["near_mm"], out["far_mm"] = (found[0] if near is None else near), (found[1] if far is None else far)
    if out["near_mm"] >= out["far_mm"]:
        raise PairError(f"pod {pod}: its depth range {out['near_mm']:g} to {out['far_mm']:g} mm is empty (the "
                        "given limit lies beyond the found one): give both near_mm and far_mm")
    if len(depths) >= MIN_MATCHES:
        subject = subject_depths(known(depths)) if out["found"] else depths
        warn_if_left_out(warn, depths, subject, pod)
        warn_if_crowded(warn, f"the features matched in frame {SAMPLE_FRAME}", subject, out["near_mm"],
                        out["far_mm"], pod, SAMPLE_FRAME)
    return out


def warn_if_left_out(warn: Callable, depths: np.ndarray, subject: np.ndarray, pod: int) -> None:
    """``warn(text, frame, values)`` when more than CROWD_SHARE of the matched depths lie outside
    the subject's cluster, which the found range leaves out: those beyond it (a background, another
    thing in view) and those nearer (mismatched features, or something in front), said apart."""
    d = known(depths)
    share = 1 - len(subject) / max(1, len(d))
    if share <= CROWD_SHARE:
        return
    left_out = np.setdiff1d(d, subject)
    lo, hi = np.percentile(left_out, [10, 90])
    nearer = left_out[left_out < subject.min()] if len(subject) else left_out[:0]
    beyond = left_out[left_out > subject.max()] if len(subject) else left_out
    where = "; ".join(f"{100 * len(part) / len(d):.0f} % {what} (most at {np.percentile(part, 10):.0f} to "
                      f"{np.percentile(part, 90):.0f} mm)"
                      for part, what in ((nearer, "nearer than it: mismatched features, or something in front of it"),
                                         (beyond, "beyond it: the background, or another thing in view"))
                      if len(part))
    warn(f"pod {pod}: {100 * share:.0f} % of the features matched in frame {SAMPLE_FRAME} lie outside the "
         f"subject's depths ({where}): left out of the depth range found, so they are holes in the depth maps "
         "(give near_mm and far_mm to include them)", SAMPLE_FRAME,
         {"pod": pod, "share": share, "left_out_mm": [float(lo), float(hi)],
          "nearer": len(nearer) / len(d), "beyond": len(beyond) / len(d)})
