"""The ICT head's expressions with the skin held to the skull where anatomy holds it."""

from __future__ import annotations

import functools

import numpy as np

from . import fap, ict, landmarks


def _ramp(d: np.ndarray, inner: float, outer: float) -> np.ndarray:
    u = np.clip((d - inner) / (outer - inner), 0.0, 1.0)
    return u * u * (3 - 2 * u)


@functools.lru_cache(maxsize=2)
def expressions(set_path: str = str(landmarks.DEFAULT_SET), placement_path: str = str(landmarks.ICT_PLACEMENT)) -> np.ndarray:
    """The head model's expression deltas with the skin anchored to the skull at the ears and the
    eye corners, [E, V, 3].

    The ICT blendshapes move the ears by up to 1.5 mm in a smile and the ear lobes by 2 mm when
    the jaw opens, and the eye corners by 0.6 mm in a blink; on a real head the auricle and the
    canthal tendons hold these to the skull, and the paper's head pose (section 5.3) rests on it.
    The deltas fade out within 30-42 mm of each ear's centre and 2-7 mm of each eye corner.
    """
    model = ict.load()
    lmset = landmarks.load_set(set_path)
    ids = landmarks.load_placement(placement_path, len(model.neutral)).vertex_ids(lmset)
    n = model.neutral
    keep = np.ones(len(n))
    for ears in (fap.EARS_LEFT, fap.EARS_RIGHT):
        centre = n[ids[lmset.indices(ears)]].mean(0)
        keep = np.minimum(keep, _ramp(np.linalg.norm(n - centre, axis=1), 30.0, 42.0))
    for corner in ("3.7", "3.8", "3.11", "3.12"):
        keep = np.minimum(keep, _ramp(np.linalg.norm(n - n[ids[lmset.index(corner)]], axis=1), 2.0, 7.0))
    return (model.expressions * keep[None, :, None]).astype(np.float32)
