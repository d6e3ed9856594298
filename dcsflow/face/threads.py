"""How many threads a node keeps busy: at most ``DCSFLOW_THREADS`` when it is set (a farm worker's
share of its machine; docs/farm.md), for the plugins' own pools and for OpenCV's; all it can use
when it is not. With a budget of one thread, a pool runs its work in the calling thread."""

from __future__ import annotations

import os
from concurrent.futures import Executor, Future, ThreadPoolExecutor

import cv2

ENV = "DCSFLOW_THREADS"


def budget() -> int | None:
    """The threads a node may keep busy (``DCSFLOW_THREADS``), or None for no limit."""
    value = os.environ.get(ENV)
    if not value:
        return None
    try:
        n = int(value)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{ENV}={value!r}: give a whole number of threads, at least 1")
    return n


class _InPlace(Executor):
    """An executor that runs each call at once, in the caller's thread."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        done: Future = Future()
        try:
            done.set_result(fn(*args, **kwargs))
        except BaseException as e:  # the caller gets it from the future, as from a pool
            done.set_exception(e)
        return done


def pool(at_most: int, name: str) -> Executor:
    """A pool of at most ``at_most`` threads, within the budget; OpenCV held to the budget too."""
    n = budget()
    if n is None:
        return ThreadPoolExecutor(at_most, thread_name_prefix=name)
    cv2.setNumThreads(n)
    return _InPlace() if n == 1 else ThreadPoolExecutor(min(at_most, n), thread_name_prefix=name)
