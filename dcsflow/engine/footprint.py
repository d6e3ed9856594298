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

    def alone(self, f: int, keyframes: list[int]) -> bool:
        """True when output frame ``f`` follows from what ``reads(f, f + 1, ...)`` reads alone,
        whatever item holds it, so that it can be computed before the rest of its item: every
        frame of a separable footprint; a segment's first frame of a sequential one."""
        return self.separable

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

    def alone(self, f, keyframes):
        return self.segment_start(f, keyframes) == f


@dataclass(frozen=True)
class Whole(Footprint):
    """Every frame: one work item for the whole take (exporters writing one file)."""

    name = "whole"
    whole = True

    def reads(self, a, b, n, keyframes):
        return [range(0, n)]


@dataclass(frozen=True)
class Outward(Footprint):
    """Sequential outward from an anchor frame: forwards after it, backwards before it, each way
    restarting at keyframes.

    The anchor and the keyframes split the take into segments. After the anchor a segment runs
    forwards from its keyframe to the next, as ``Segmented``: the item over [a, b) with a after
    the anchor reads its own frames, the keyframe that starts the segment holding a (the anchor, or
    a keyframe after it) and, unless a is that keyframe, its own output at a - 1. Before the anchor
    a segment runs backwards from its keyframe (the next one at or above the frame, the anchor at
    most) down to the keyframe below it. The planner carries state forwards only, so an item
    wholly before the anchor carries none: it reads its own frames and every frame from them up to
    the keyframe its last frame's segment starts at, and recomputes that run. The item holding the
    anchor reads its own frames and runs both ways from it. Not separable: every output frame
    follows from the frames between it and its segment's keyframe.

    Its cost: an item before the anchor reads up to the anchor's distance in frames (an anchor a
    few chunks into the take costs those chunks again per item before it); its keys: exactly the
    frames and keyframes its outputs follow from, so an edit at a frame k before the anchor
    reruns the items from k down to the keyframe below it, and none between k and the anchor.
    """

    anchor: int = 0
    name = "outward"

    def __post_init__(self):
        if self.anchor < 0:
            raise ValueError("outward anchor must be >= 0")

    def keys(self, keyframes: list[int]) -> list[int]:
        """The keyframes with the anchor, sorted."""
        return sorted(set(keyframes) | {self.anchor})

    def segment_start(self, f: int, keyframes: list[int]) -> int:
        """The keyframe the segment holding frame ``f`` starts at: the last at or before it after
        the anchor, the first at or after it before the anchor."""
        keys = self.keys(keyframes)
        if f >= self.anchor:
            return keys[bisect.bisect_right(keys, f) - 1]
        return keys[bisect.bisect_left(keys, f)]

    def reads(self, a, b, n, keyframes):
        if a >= self.anchor:
            k = self.segment_start(a, keyframes)
            return _merge([range(a, b), range(k, k + 1)])
        if b > self.anchor:
            return [range(a, b)]
        return [range(a, min(n, self.segment_start(b - 1, keyframes) + 1))]

    def carries_state(self, a, keyframes):
        return a > self.anchor and self.segment_start(a, keyframes) < a

    def alone(self, f, keyframes):
        return self.segment_start(f, keyframes) == f

    def describe(self):
        return f"outward({self.anchor})"

    def walks(self, a: int, b: int, keyframes: list[int]) -> list[range]:
        """The runs in which the item over [a, b) computes its frames, each in the order it steps:
        backwards from the keyframe that starts its last frame's segment before the anchor down to
        a (the frames above b are read, not written), then forwards from the anchor or a to b. A run
        restarts at each keyframe it meets; the forward run starting at a continues from the item's
        state when ``carries_state``."""
        out = []
        if a < self.anchor:
            out.append(range(self.segment_start(min(b, self.anchor) - 1, keyframes), a - 1, -1))
        if b > self.anchor:
            out.append(range(max(a, self.anchor), b))
        return out
