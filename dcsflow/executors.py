"""Executors: where work items run. All run the same function and give the same store.

- ``serial``: in the driver's process, one item at a time, in plan order (the default).
- ``processes``: a local pool of worker processes (``--workers N``).

Each executor offers ``submit(fn, *args) -> future`` and ``wait(futures) -> finished``; the
driver does the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os


class SerialExecutor:
    name = "serial"
    workers = 1

    def submit(self, fn, *args) -> cf.Future:
        f: cf.Future = cf.Future()
        f.set_result(fn(*args))
        return f

    def wait(self, futures) -> set:
        return set(futures)

    def close(self) -> None:
        pass


class ProcessExecutor:
    name = "processes"

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        # spawn: workers start clean (no inherited Zarr event loop or locks) and load plugins themselves
        self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))

    def submit(self, fn, *args) -> cf.Future:
        return self._pool.submit(fn, *args)

    def wait(self, futures) -> set:
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return done

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


EXECUTORS = ("serial", "processes")


def make(name: str, workers: int | None = None, scheduler: str | None = None):
    if name == "serial":
        return SerialExecutor()
    if name == "processes":
        return ProcessExecutor(workers)
    raise ValueError(f"unknown executor '{name}': choose one of {', '.join(EXECUTORS)}")
