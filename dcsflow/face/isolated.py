"""Running a call in a child process of its own, so that a library that can crash takes only the
child down: a crash there is a RuntimeError here, naming what was being read. The child is
spawned, not forked: a fork of a process with threads running (zarr's event loop, BLAS) can
inherit a lock another thread held.

ufbx 0.0.5's Python bindings crash when a wrapper outlives the one it came from, and when the
cyclic garbage collector visits their objects; the child runs with the collector off (it lives for
one call, so nothing accumulates)."""

from __future__ import annotations

import gc


def _without_collector(fn, path, args):
    gc.disable()
    return fn(path, *args)


def in_child(fn, path, *args):
    """``fn(path, *args)`` in a spawned child; a crash of the child is a RuntimeError naming path."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        try:
            return pool.submit(_without_collector, fn, path, args).result()
        except BrokenProcessPool:
            raise RuntimeError(f"reading {path} crashed its process") from None
