"""The tracker's confidence: the rise of the fitted head's local residual over the keyframe's.

(Its gates on a tracked take, FLAG_RECALL and FALSE_FLAG_RATE, are asserted in
test_landmarks.py's test_tracked_landmarks_meet_the_truth_and_beat_projection.)"""

import numpy as np

from dcs_landmarks.common import landmark_set
from dcs_landmarks.track import Keyframe, Track, Tracker
from dcsflow.face.fit import FitState

DEFAULTS = {p.name: p.default for p in Track.params}
STILL = FitState(np.eye(3), np.zeros(3), np.zeros(0), np.zeros(0))


def _confidence(residual, key_residual, rise_mm: float = 0.3) -> np.ndarray:
    _, vertex_ids = landmark_set(DEFAULTS)
    n = len(residual)
    tracker = Tracker({**DEFAULTS, "residual_rise_mm": rise_mm}, [], vertex_ids[:n])
    key = Keyframe(0, [], np.zeros((n, 3)), [], STILL, np.asarray(key_residual, float))
    return tracker.confidence(np.asarray(residual, float), key)


def test_the_keyframes_own_misfit_is_not_held_against_a_landmark():
    # a subject the head fits badly (or a noisy scan): 1.5 mm at the keyframe and after it
    conf = _confidence([1.5, 1.5 + 0.3, 1.5 + 0.6, 1.2], [1.5, 1.5, 1.5, 1.5])
    assert conf[0] == 1.0 and conf[3] == 1.0  # as well or better than at the keyframe
    assert abs(conf[1] - 0.5) < 1e-9  # a rise of residual_rise_mm: 0.5, the flag's edge
    assert abs(conf[2] - 0.5 ** 4) < 1e-9 and conf[2] < 0.5  # twice that: flagged
    assert np.all(np.diff(_confidence([0.1, 0.2, 0.4, 0.8], [0.1] * 4)) < 0)  # monotone in the rise


def test_no_scan_around_a_landmark_gives_confidence_0_and_no_keyframe_scan_measures_from_0():
    conf = _confidence([np.inf, 0.2, 0.4], [0.1, np.inf, np.inf])
    assert conf[0] == 0.0
    assert abs(conf[1] - 0.5 ** ((0.2 / 0.3) ** 2)) < 1e-9 and conf[2] < 0.5


def test_the_param_scales_the_flag():
    assert _confidence([0.5], [0.0], rise_mm=0.3)[0] < 0.5 < _confidence([0.5], [0.0], rise_mm=0.6)[0]
