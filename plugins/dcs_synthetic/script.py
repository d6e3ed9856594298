"""A seeded facial performance: expression weights and rigid head motion as functions of time.

Everything is a sum of compactly supported bumps (raised cosines) or of sinusoids under an onset
envelope, so any frame is computed alone (the node has a local footprint), frame 0 is exactly
neutral and facing forward, and the same seed gives the same performance on any machine.

What it performs, at 25 fps:
- speech: phrases of 1.5 to 3.5 s separated by 0.4 to 1.2 s pauses, syllables at 3 to 5 Hz; each
  opens the jaw (jawOpen 0.15 to 0.55) with the lower lip following, and some round the lips
  (mouthFunnel, mouthPucker) or close them (mouthClose, mouthPress);
- blinks every 2 to 6 s, 0.15 to 0.25 s long, both eyes;
- brow raises (inner and outer) every 3 to 7 s, 0.6 to 1.5 s long;
- smiles every 4 to 9 s, 1.5 to 3 s long, with cheek squint;
- head motion: rotation within +-max_rotation_deg about each axis, translation within
  +-max_translation_mm, a few slow sinusoids (0.05 to 0.4 Hz) per axis.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

ONSET_S = 0.5  # nothing moves before this: frame 0 is neutral and the FAP units are measured there


@dataclass(frozen=True)
class Bump:
    start: float   # seconds
    length: float  # seconds
    amplitude: float

    def at(self, t: np.ndarray) -> np.ndarray:
        u = (t - self.start) / self.length
        inside = (u > 0) & (u < 1)
        return np.where(inside, self.amplitude * 0.5 * (1 - np.cos(2 * np.pi * np.clip(u, 0, 1))), 0.0)


def _events(rng: np.random.Generator, duration: float, gap: tuple[float, float], length: tuple[float, float],
            amplitude: tuple[float, float]) -> list[Bump]:
    out, t = [], ONSET_S + rng.uniform(*gap) * 0.5
    while t < duration:
        ln = rng.uniform(*length)
        out.append(Bump(t, ln, rng.uniform(*amplitude)))
        t += ln + rng.uniform(*gap)
    return out


@dataclass(frozen=True)
class Performance:
    """Channels as lists of bumps, keyed by blendshape name; head motion as sinusoids."""

    channels: dict[str, tuple[Bump, ...]]
    rotation: np.ndarray     # [3 axes, K, 3] (amplitude rad, frequency Hz, phase)
    translation: np.ndarray  # [3 axes, K, 3] (amplitude mm, frequency Hz, phase)

    def weights(self, names: tuple[str, ...], t: np.ndarray) -> np.ndarray:
        """[len(t), len(names)] expression weights in [0, 1]."""
        w = np.zeros((len(t), len(names)))
        for j, name in enumerate(names):
            for b in self.channels.get(name, ()):
                w[:, j] += b.at(t)
        return np.clip(w, 0.0, 1.0)

    def motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotation angles [n, 3] (rad, about x, y, z) and translation [n, 3] (mm)."""
        env = _onset(t)
        def series(table):
            a, f, p = table[..., 0], table[..., 1], table[..., 2]
            s = (a[None] * (np.sin(2 * np.pi * f[None] * t[:, None, None] + p[None]) - np.sin(p[None]))).sum(-1)
            return s * env[:, None]
        return series(self.rotation), series(self.translation)


def _onset(t: np.ndarray) -> np.ndarray:
    """0 before ONSET_S, rising smoothly to 1 over the next second."""
    u = np.clip((t - ONSET_S) / 1.0, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _sinusoids(rng, amplitude: float, k: int = 3) -> np.ndarray:
    table = np.zeros((3, k, 3))
    for axis in range(3):
        amps = rng.uniform(0.3, 1.0, k)
        # the sum of k terms of sin(.) - sin(p) stays within 2 * sum(a): scale so it meets the bound
        table[axis, :, 0] = amps / (2 * amps.sum()) * amplitude
        table[axis, :, 1] = rng.uniform(0.05, 0.4, k)
        table[axis, :, 2] = rng.uniform(0, 2 * np.pi, k)
    return table


@functools.lru_cache(maxsize=8)
def perform(seed: int, duration: float, max_rotation_deg: float, max_translation_mm: float,
            speech: bool = True) -> Performance:
    rng = np.random.default_rng(seed)
    ch: dict[str, list[Bump]] = {}

    def add(names, bumps):
        for n in names:
            ch.setdefault(n, []).extend(bumps)

    if speech:
        t = ONSET_S + rng.uniform(0.2, 0.8)
        while t < duration:
            phrase_end = t + rng.uniform(1.5, 3.5)
            while t < min(phrase_end, duration):
                syll = 1.0 / rng.uniform(3.0, 5.0)
                open_ = rng.uniform(0.15, 0.55)
                add(["jawOpen"], [Bump(t, syll * 1.3, open_)])
                add(["mouthLowerDown_L", "mouthLowerDown_R"], [Bump(t, syll * 1.3, open_ * 0.6)])
                shape = rng.uniform()
                if shape < 0.2:
                    add(["mouthFunnel"], [Bump(t, syll * 1.5, rng.uniform(0.3, 0.7))])
                elif shape < 0.35:
                    add(["mouthPucker"], [Bump(t, syll * 1.5, rng.uniform(0.3, 0.7))])
                elif shape < 0.5:
                    add(["mouthClose"], [Bump(t + syll * 0.6, syll * 0.9, open_ * 0.8)])
                    add(["mouthPress_L", "mouthPress_R"], [Bump(t + syll * 0.6, syll * 0.9, 0.3)])
                elif shape < 0.6:
                    add(["mouthUpperUp_L", "mouthUpperUp_R"], [Bump(t, syll * 1.2, rng.uniform(0.2, 0.5))])
                t += syll
            t += rng.uniform(0.4, 1.2)
    add(["eyeBlink_L", "eyeBlink_R"], _events(rng, duration, (2.0, 6.0), (0.15, 0.25), (0.9, 1.0)))
    brows = _events(rng, duration, (3.0, 7.0), (0.6, 1.5), (0.3, 0.8))
    add(["browInnerUp_L", "browInnerUp_R"], brows)
    add(["browOuterUp_L", "browOuterUp_R"], [Bump(b.start, b.length, b.amplitude * 0.8) for b in brows])
    smiles = _events(rng, duration, (4.0, 9.0), (1.5, 3.0), (0.3, 0.7))
    add(["mouthSmile_L", "mouthSmile_R"], smiles)
    add(["cheekSquint_L", "cheekSquint_R"], [Bump(b.start, b.length, b.amplitude * 0.5) for b in smiles])
    return Performance({k: tuple(v) for k, v in ch.items()},
                       _sinusoids(rng, np.deg2rad(max_rotation_deg)), _sinusoids(rng, max_translation_mm))
