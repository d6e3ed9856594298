"""Temporal footprints: which input frames a work item over output frames [a, b) reads.

docs/design.md, Footprints. Every footprint answers one question for the planner, ``reads(a, b, n,
keyframes)``, a list of frame ranges of each per-frame input; the segmented footprint also says
whether an item carries state from the frame before it. A node's context refuses reads outside
its footprint, so a cache key built from the footprint covers everything the node looked at.

A footprint is ``separable`` when each output frame is a function of what that frame alone reads
(``reads(f, f + 1, ...)``), whatever other frames the item covers: local, window and reference
are, by their definition (docs/design.md, Footprints). The engine then recomputes only the output frames
whose reads changed and keeps the rest of the item (``affected``). A node that couples the frames
of an item (a solve over its whole window) says so with ``Window(h, coupled=True)``.
"""

from __future__ import annotations

import abc
import bisect
from dataclasses import dataclass


def _merge(ranges: list[range]) -> list[range]:
    out: list[range] = []
    for r in sorted((r for r in ranges if len(r)), key=lambda r: r.start):
        if out and r.start <= out[-1].stop:
            out[-1] = range(out[-1].start, max(out[-1].stop, r.stop))
        else:
            out.append(r)
    return out


class Footprint(abc.ABC):
    name = "footprint"
    whole = False
    separable = False

    @abc.abstractmethod
    def reads(self, a: int, b: int, n: int, keyframes: list[int]) -> list[range]:
        """The frame ranges of each per-frame input that the item over [a, b) reads."""

    def affected(self, frames: range, changed: set[int], n: int, keyframes: list[int]) -> list[int]:
        """The output frames among ``frames`` whose reads (of an input of ``n`` frames) include a
        frame of ``changed`` (separable footprints only)."""
        if not self.separable:
            raise TypeError(f"a {self.name} footprint's frames are not computed one by one")
        return [f for f in frames if any(g in changed for r in self.reads(f, f + 1, n, keyframes) for g in r)]

    def carries_state(self, a: int, keyframes: list[int]) -> bool:
        """True when the item at [a, b) continues from its own output at frame a - 1."""
        return False

    def describe(self) -> str:
        return self.name


@dataclass(frozen=True)
class Local(Footprint):
    """The same frames of each input."""

    name = "local"
    separable = True

    def reads(self, a, b, n, keyframes):
        return [range(a, b)]


@dataclass(frozen=True)
class Window(Footprint):
    """Frames [a - h, b + h) of each input, clipped to the take; ``coupled`` when the item's frames
    are solved together (then not separable)."""

    halo: int = 0
    coupled: bool = False
    name = "window"

    def __post_init__(self):
        if self.halo < 0:
            raise ValueError("window halo must be >= 0")

    @property
    def separable(self) -> bool:
        return not self.coupled

    def reads(self, a, b, n, keyframes):
        return [range(max(0, a - self.halo), min(n, b + self.halo))]

    def describe(self):
        return f"window({self.halo}{', coupled' if self.coupled else ''})"


@dataclass(frozen=True)
class Reference(Footprint):
    """Its own frames plus fixed reference frames (e.g. the neutral frame 0)."""

    frames: tuple[int, ...] = (0,)
    name = "reference"
    separable = True

    def reads(self, a, b, n, keyframes):
        return _merge([range(a, b)] + [range(f, f + 1) for f in self.frames if 0 <= f < n])

    def describe(self):
        return f"reference({', '.join(map(str, self.frames))})"


@dataclass(frozen=True)
class Segmented(Footprint):
    """State carried from the previous frame, restarting at keyframes.

    The item over [a, b) reads its own frames, the keyframe that starts the segment holding a, and
    (unless a is itself a keyframe) its own output at a - 1.
    """

    name = "segmented"

    @staticmethod
    def segment_start(a: int, keyframes: list[int]) -> int:
        i = bisect.bisect_right(keyframes, a) - 1
        return keyframes[i] if i >= 0 else 0

    def reads(self, a, b, n, keyframes):
        k = self.segment_start(a, keyframes)
        return _merge([range(a, b), range(k, k + 1)])

    def carries_state(self, a, keyframes):
        return a > 0 and self.segment_start(a, keyframes) < a


@dataclass(frozen=True)
class Whole(Footprint):
    """Every frame: one work item for the whole take (exporters writing one file)."""

    name = "whole"
    whole = True

    def reads(self, a, b, n, keyframes):
        return [range(0, n)]
