"""Benchmark of the FAP encoder: frames a second, through the node's own function."""

from __future__ import annotations

import time

import numpy as np

from dcsflow import Benchmark, Figure, at_least
from dcsflow.face import fap, headpose, ict, landmarks


def _take(frames: int) -> tuple[np.ndarray, landmarks.LandmarkSet]:
    """The ICT head's landmarks under seeded head motion and 0.2 mm jitter, [frames, L, 3]."""
    lmset = landmarks.load_set()
    neutral = landmarks.load_placement().positions(lmset, ict.load().neutral)
    rng = np.random.default_rng(0)
    rot = headpose.from_euler_xyz(rng.uniform(-0.25, 0.25, (frames, 3)))
    moved = np.einsum("fij,lj->fli", rot, neutral) + rng.uniform(-20, 20, (frames, 1, 3))
    return moved + rng.normal(0, 0.2, moved.shape), lmset


def encode(quick: bool):
    frames = 20_000 if quick else 100_000
    x, lmset = _take(frames)
    neutral = fap.neutral_face(x[0], lmset)
    fap.encode(x[:100], neutral, lmset)
    t0 = time.perf_counter()
    fap.encode(x, neutral, lmset)
    rate = frames / (time.perf_counter() - t0)
    # the baseline: the batched SVD of 3x3 matrices alone, the encoder's heaviest step
    c = np.einsum("ni,fnj->fij", neutral.key_rigid, x[:, lmset.indices(fap.RIGID)])
    t0 = time.perf_counter()
    np.linalg.svd(c)
    svd = frames / (time.perf_counter() - t0)
    return [at_least(f"fap.encode, frames a second ({frames} frames, {len(lmset.ids)} landmarks)", rate, 20_000,
                     "frames/s"),
            Figure("the same / the SVDs alone", round(rate / svd, 3), "ratio", "(for information)", True)]


BENCHMARKS = [Benchmark("fap.encode", "the FAP encoder's throughput", encode,
              covers=("dcsflow.face.fap", "dcsflow.face.mpeg4", "dcsflow.face.headpose"))]
