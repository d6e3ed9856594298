"""What the debug nodes share: a param that simulates work, and an output spec like an input's."""

from __future__ import annotations

import time

from dcsflow import FrameSpec, Param

COST = Param("cost_ms", "float", 0.0, "simulated work per item (sleep), for tests and benchmarks",
              min=0, max=60000, units="ms", affects_output=False)


def spend(ctx) -> None:
    if ctx.params["cost_ms"]:
        time.sleep(ctx.params["cost_ms"] / 1000)


def same_as(inputs, port):
    spec = inputs[port]
    return FrameSpec(spec.n_frames, spec.frame_shape, spec.dtype)
