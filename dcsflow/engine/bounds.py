"""The values a fixed-point port type's data can take, and what the store does with the others.

A float output or field with a ``step`` is stored as 32-bit integer multiples of that step
(dcsflow.engine.codecs), which hold only so much. So its port type declares ``Bounds``: the least
and greatest value its data can take (whole multiples of the step, inside what 32 bits hold at it),
what the store does with a value outside them, and, where its data has holes, the value that marks
one:

- ``clamp``: the value is kept at the nearer bound, and the work item warns how many were (a
  score, where past an end means that end);
- ``hole``: the value is stored as the hole value, and the work item warns how many were (a
  measurement, where a value out of range is no measurement at all);
- ``refuse``: the work item fails with an error naming the output, the frame, the value and the
  bounds (a value out of range is the node's mistake, and neither a bound nor a hole stands for it).

A NaN is stored as the hole value, silently, where the type has one (it is how a node says "no
value here"), and refused under every policy where it has none. An infinity is a value outside the
bounds like any other. A value beyond a bound by at most half a step is kept at the bound under
every policy, silently: rounding to the step puts it there anyway (float arithmetic lands a value
computed to be exactly a bound just past it). The store keeps a hole as its value and gives that
value back: a reader tells holes by it, never by NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

#: the integers the store keeps fixed-point values as, and the largest magnitude they hold
STORED_DTYPE = np.dtype("<i4")
LIMIT = float(np.iinfo(STORED_DTYPE).max)

Outside = Literal["clamp", "hole", "refuse"]
POLICIES = ("clamp", "hole", "refuse")


@dataclass(frozen=True)
class Bounds:
    """The least and greatest value (in the port type's units) of a fixed-point port type's data,
    what the store does with a value outside them (``clamp``, ``hole`` or ``refuse``), and the
    value that marks a hole (no value here), or None where its data has none."""

    low: float
    high: float
    outside: Outside
    hole: float | None = None

    def span(self) -> str:
        return f"[{self.low:g}, {self.high:g}]"

    def describe(self) -> dict:
        out = {"low": self.low, "high": self.high, "outside": self.outside}
        return out | ({"hole": self.hole} if self.hole is not None else {})


def problem(step: float | None, bounds: Bounds | None) -> str | None:
    """Why values kept to ``step`` cannot be stored within ``bounds`` without a wrap, or None (a
    phrase that follows what has them: "field 'xyz' ...")."""
    if step is None:
        return None if bounds is None else f"declares bounds {bounds.span()} but no step: bounds are for fixed point"
    if bounds is None:
        return (f"keeps its values to a step of {step:g} (fixed point) but declares no bounds: it must say the "
                "least and greatest value its data can take and what the store does outside them "
                "(Bounds(low, high, 'clamp', 'hole' or 'refuse'))")
    if not step > 0:
        return f"keeps its values to a step of {step:g}, which is not positive"
    if bounds.outside not in POLICIES:
        return f"says {bounds.outside!r} outside its bounds: the store can 'clamp', 'hole' or 'refuse'"
    if bounds.outside == "hole" and bounds.hole is None:
        return f"makes values outside its bounds {bounds.span()} holes but marks no hole (Bounds(..., hole=value))"
    if not bounds.low < bounds.high:
        return f"declares bounds {bounds.span()}, which hold no values"
    if max(abs(bounds.low), abs(bounds.high)) / step + 0.5 > LIMIT:
        return (f"declares bounds {bounds.span()} beyond what 32 bits hold at its step of {step:g} "
                f"(+-{LIMIT * step:g})")
    if any(abs(v / step - round(v / step)) > 1e-6 for v in (bounds.low, bounds.high)):
        return f"declares bounds {bounds.span()} that are not whole multiples of its step {step:g}"
    if bounds.hole is not None and not bounds.low <= bounds.hole <= bounds.high:
        return f"marks a hole with {bounds.hole:g}, outside its bounds {bounds.span()}"
    return None


class OutOfBounds(ValueError):
    """A value the store refuses: ``at`` is its index in the array written."""

    def __init__(self, message: str, at: tuple[int, ...]):
        super().__init__(message)
        self.at = at


def bounded(values: np.ndarray, bounds: Bounds, step: float) -> tuple[np.ndarray, int]:
    """``values`` (floats) as the store takes them within ``bounds``: NaN made the hole value, values
    outside clamped to the bounds or made holes, as the bounds say; and how many were outside.
    OutOfBounds for the first value the bounds refuse (any NaN where there are no holes)."""
    kind = values.dtype.type
    low, high = kind(bounds.low), kind(bounds.high)
    if values.size == 0 or (low <= values.min() and values.max() <= high):  # a NaN fails both
        return values, 0
    if bounds.hole is not None:
        values = np.where(np.isnan(values), kind(bounds.hole), values)
    nan = np.isnan(values)
    far = nan | (values < kind(bounds.low - step / 2)) | (values > kind(bounds.high + step / 2))
    refused = far if bounds.outside == "refuse" else nan
    if refused.any():
        at = tuple(int(i) for i in np.unravel_index(int(np.argmax(refused)), values.shape))
        raise OutOfBounds(_refusal(values[at], bounds), at)
    if bounds.outside == "hole":
        values = np.where(far, kind(bounds.hole), values)
    return np.clip(values, low, high), int(far.sum())


def _refusal(value: np.floating, bounds: Bounds) -> str:
    """Why ``value`` (as the node wrote it, in its dtype) is refused: printed with every digit it
    has, so that one just past a bound does not read as the bound."""
    if np.isnan(value):
        return (f"holds NaN, and its port type has no holes: every value must be a number within its bounds "
                f"{bounds.span()}")
    hole = f", or write {bounds.hole:g} (a hole) where it has no value" if bounds.hole is not None else ""
    return (f"holds {value}, outside the bounds {bounds.span()} its port type declares, which refuses values "
            f"outside them: the node must keep its values inside{hole}")


def outside_warning(count: int, bounds: Bounds) -> str:
    """The warning for ``count`` values outside ``bounds`` that were clamped or made holes."""
    were = "value was" if count == 1 else "values were"
    done = (f"stored as holes ({bounds.hole:g})" if bounds.outside == "hole" else "clamped to them")
    return f"{count} {were} outside the bounds {bounds.span()} its port type declares: {done}"
