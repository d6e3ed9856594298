"""What every exporter of a take shares about time and FAP masks: the frame rate it writes (its
param, else the rate the take's source gave its input, else 25 fps) and the FAPs a stream gives."""

from __future__ import annotations

import numpy as np

from dcsflow import Param, Port

DEFAULT_FPS = 25.0

FPS_PARAM = Param("fps", "float", None, "frame rate written (default: the rate the take's source gives its input, "
                  "else 25)", min=0.1, max=1000.0, units="Hz")

MASK_INPUT = Port("mask", "fap.mask", "the FAPs the stream gives (fap.read's mask): written as the mask",
                  optional=True)


def fps(ctx, port: str) -> float:
    """The frame rate to write for a take read through input ``port``."""
    return ctx.params["fps"] or ctx.rate(port) or DEFAULT_FPS


def fap_mask(ctx, faps: np.ndarray | None = None) -> np.ndarray:
    """[68] the FAPs to write: input mask's where connected, else the encoder's (input fapu),
    else every FAP that is not 0 somewhere in ``faps``."""
    if ctx.connected("mask"):
        return np.array(ctx.static("mask"), bool)
    fapu = ctx.static("fapu") if ctx.connected("fapu") else None
    if isinstance(fapu, dict) and "mask" in fapu:
        return np.array(fapu["mask"], bool)
    if faps is None:
        raise ValueError("no FAP mask: connect input 'mask' (fap.read's) or 'fapu' (the encoder's)")
    return (faps != 0).any(axis=0)
