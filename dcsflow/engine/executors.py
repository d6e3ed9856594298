"""Executors: where work items run. All run the same function and give the same store.

- ``serial``: in the driver's process, one item at a time, in plan order (the default).
- ``processes``: a local pool of worker processes (``--workers N``).
- ``dask``: dask.distributed, a LocalCluster of ``--workers N`` processes by default, or the
  scheduler at ``--scheduler tcp://host:port``. Workers get plain tasks and the store location,
  load the plugins themselves and write their chunks; the driver keeps the manifest.

Each executor offers ``submit(fn, *args) -> future`` and ``wait(futures) -> finished``; the
driver does the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os

from .errors import UserError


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


#: what Dask's nanny would set in a worker's environment, which dcsflow's workers do without
#: (None unsets a variable in Dask's config)
DASK_WORKER_ENVIRON = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _listening(address: str) -> None:
    """OSError at once where nothing listens at a tcp:// scheduler address (a refused connection),
    which Dask's client would retry for its whole timeout; other addresses are left to it."""
    import socket
    from distributed.comm.addressing import parse_address, parse_host_port
    scheme, location = parse_address(address)
    if scheme == "tcp" and location.rpartition(":")[2].isdigit():
        socket.create_connection(parse_host_port(location), timeout=10).close()


class DaskExecutor:
    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        import dask
        from dask import distributed
        self._distributed = distributed
        # Workers keep the driver's environment: Dask's nanny would start them with
        # OMP_NUM_THREADS=1 and friends, and some libraries' results then differ in the last bits
        # (Open3D's ray casting, at a few edge pixels), but stores must not depend on the executor.
        # And with its MALLOC_TRIM_THRESHOLD_, glibc maps every large array afresh and faults its
        # pages in again: a rig item took 1.6 times as long, with 30 times the page faults.
        dask.config.set({"distributed.nanny.pre-spawn-environ": dict.fromkeys(DASK_WORKER_ENVIRON)})
        self._cluster = None
        if scheduler:
            _listening(scheduler)
            self._client = distributed.Client(scheduler, timeout="10s")
        else:
            n = workers or os.cpu_count() or 1
            self._cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                     dashboard_address=None)
            self._client = distributed.Client(self._cluster)
        # what can run at once is the cluster's threads, not its worker processes: a farm's workers
        # often run several threads each (dask worker --nthreads)
        threads = sum(w.get("nthreads", 1) for w in self._client.scheduler_info().get("workers", {}).values())
        self.workers = max(1, threads or (workers or 1))

    def submit(self, fn, *args):
        # pure=False: an item must run each time it is submitted (a retry after a crash included)
        return self._client.submit(fn, *args, pure=False)

    def wait(self, futures) -> set:
        done, _ = self._distributed.wait(futures, return_when="FIRST_COMPLETED")
        return set(done)

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


EXECUTORS = ("serial", "processes", "dask")


def make(name: str, workers: int | None = None, scheduler: str | None = None):
    if name == "serial":
        return SerialExecutor()
    if name == "processes":
        return ProcessExecutor(workers)
    if name == "dask":
        try:
            return DaskExecutor(workers, scheduler)
        except (OSError, TimeoutError, ValueError) as e:
            where = f"the Dask scheduler at {scheduler}" if scheduler else "a local Dask cluster"
            raise UserError(f"--executor dask: cannot reach {where}: {type(e).__name__}: {e}") from None
    raise ValueError(f"unknown executor '{name}': choose one of {', '.join(EXECUTORS)}")
