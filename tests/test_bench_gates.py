"""The benchmarks' gates fail for the right reason: a wrong result fails each, and doing nothing
useful (flagging every landmark, skipping every test) passes none."""

from __future__ import annotations

import numpy as np
import pytest

from dcsflow.face import landmarks
from dcs_conform import accuracy as conform_accuracy
from dcs_debug.bench_suite import tier_figures
from dcs_landmarks import accuracy as landmark_accuracy
from dcs_texture.bench import seam_added

LMSET = landmarks.load_set()


def _flags(confidence_of_bad: float, confidence_of_good: float, bad: int = 40):
    """Accuracy of a take of 20 frames whose first ``bad`` landmark-frames are 5 mm off (the rest
    exact), with the given confidences."""
    frames, n = 20, len(LMSET.ids)
    truth = np.zeros((frames, n, 3))
    estimate = truth.copy()
    confidence = np.full((frames, n), confidence_of_good)
    rows, cols = np.unravel_index(np.arange(n, n + bad), (frames, n))  # frame 0 is left out of the measure
    estimate[rows, cols, 0] = 5.0
    confidence[rows, cols] = confidence_of_bad
    return landmark_accuracy.flag_figures("track", landmark_accuracy.measure(truth, estimate, confidence, LMSET))


LOW, HIGH = landmark_accuracy.FLAG / 2, (1 + landmark_accuracy.FLAG) / 2


def test_the_flags_pass_when_the_bad_landmarks_are_flagged_and_the_good_not():
    assert all(f.ok for f in _flags(LOW, HIGH))


def test_flagging_everything_fails_the_false_flag_gate():
    recall, false_flags = _flags(LOW, LOW)
    assert recall.ok and not false_flags.ok and false_flags.value == 100.0


def test_flagging_nothing_fails_the_recall_gate():
    recall, false_flags = _flags(HIGH, HIGH)
    assert not recall.ok and recall.value == 0.0 and false_flags.ok


def test_a_take_with_no_bad_landmarks_says_so_instead_of_a_share():
    recall, false_flags = _flags(LOW, HIGH, bad=0)
    assert recall.value == "no landmark-frame is off" and recall.ok and false_flags.value == 0.0


def test_the_seam_gate_is_what_the_bake_adds_over_the_albedo():
    assert seam_added("view seams", 1.12, 1.10).ok  # the skin's own edges: the bake adds 2 %
    assert not seam_added("view seams", 1.30, 1.10).ok
    assert not seam_added("view seams", 0.98, 0.80).ok  # below 1 yet far over the albedo's own


@pytest.mark.parametrize("counts, ok", [({"passed": 10}, True), ({"passed": 9, "skipped": 1}, False),
                                        ({"passed": 9, "failed": 1}, False), ({"passed": 9, "error": 1}, False)])
def test_the_suite_bench_fails_a_tier_with_a_skip_or_a_failure(counts, ok):
    figures = tier_figures("the fast tier", 60.0, 3.0, counts, [])
    assert all(f.ok for f in figures) == ok and figures[0].name.endswith("10 tests")


def _grid(size_mm: float, step_mm: float = 1.0, z=lambda x, y: 0.0 * x):
    """A flat square mesh of ``size_mm`` centred on the origin, z = z(x, y)."""
    n = int(round(size_mm / step_mm)) + 1
    x, y = np.meshgrid(np.linspace(-size_mm / 2, size_mm / 2, n), np.linspace(-size_mm / 2, size_mm / 2, n))
    vertices = np.stack([x.ravel(), y.ravel(), z(x, y).ravel()], axis=1)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return vertices, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def test_both_ways_leaves_out_what_lies_past_the_scan_and_grades_the_rest():
    """A face region larger than the scan: its vertices past the scan's edge are not graded (their
    closest point is on the scan's border), those over the scan are, bump and all; and the scan is
    graded to the region the same way."""
    scan_vertices, scan_faces = _grid(40.0)
    bump = lambda x, y: 3.0 * np.exp(-(x ** 2 + y ** 2) / 20.0)  # noqa: E731
    vertices, faces = _grid(80.0, z=bump)
    region = np.ones(len(vertices), bool)
    to_scan, to_face = conform_accuracy.both_ways(vertices, faces, region, scan_vertices, scan_faces)
    over_scan = (np.abs(vertices[:, :2]) < 20.0 - conform_accuracy.BORDER_BAND_MM).all(1)
    assert len(to_scan) == pytest.approx(over_scan.sum(), rel=0.1)
    assert to_scan.max() == pytest.approx(3.0, abs=0.05)  # the bump is graded, not left out
    assert len(to_face) == len(scan_vertices)  # the region covers the whole scan
    flat = conform_accuracy.both_ways(_grid(80.0)[0], faces, region, scan_vertices, scan_faces)[0]
    assert flat.max() < 1e-6
