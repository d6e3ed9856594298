"""Running a call in a child process of its own, so that a library that can crash takes only the
child down: a crash there is a RuntimeError here, naming what was being read. The child is
spawned, not forked: a fork of a process with threads running (zarr's event loop, BLAS) can
inherit a lock another thread held.

ufbx 0.0.5's Python bindings crash when a wrapper outlives the one it came from, when the cyclic
garbage collector visits their objects, and at times when a scene's objects are freed at all. So
the child runs with the collector off, the call hands what it must not free to ``keep``, and the
child ends without tearing anything down once its answer is sent (it lives for one call, so
nothing accumulates)."""

from __future__ import annotations

import gc
import os

#: what the call in this child keeps alive until the child ends (never freed: see the module)
_KEPT: list = []


def keep(*objects) -> None:
    """Keep a library's objects alive until this child ends, without freeing them then."""
    _KEPT.extend(objects)


def _child(conn, fn, path, args) -> None:
    gc.disable()
    try:
        answer = (True, fn(path, *args))
    except Exception as e:  # the library's own error: raised in the parent
        answer = (False, e)
    conn.send(answer)
    conn.close()
    os._exit(0)  # no teardown: what ``keep`` holds is never freed


def in_child(fn, path, *args):
    """``fn(path, *args)`` in a spawned child; a crash of the child is a RuntimeError naming path."""
    import multiprocessing as mp
    ctx = mp.get_context("spawn")
    receiver, sender = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(sender, fn, path, args), daemon=True)
    child.start()
    sender.close()
    try:
        ok, value = receiver.recv()
    except EOFError:  # it died before it answered
        raise RuntimeError(f"reading {path} crashed its process") from None
    finally:
        receiver.close()
        child.join()
    if not ok:
        raise value
    return value
