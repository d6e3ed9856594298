"""One driver per store.

A local store: an advisory ``flock`` on ``_dcsflow/lock``, which dies with its process.

A store at a URL has no locks, so a driver holds a lease: ``_dcsflow/lease/<generation>.json``
says who holds the store until when. Taking it creates the next generation's object only if no
other driver made it first (a conditional put), and only once the newest generation has expired;
a heartbeat thread renews it every third of its length. A driver that finds a newer generation
than its own, or cannot renew before its lease runs out, has lost it: its manifest writes nothing
more (``check``), so the run stops with what it recorded standing, and a run again resumes. The
lease lasts ``DCSFLOW_LEASE_SECONDS`` (60 by default); the machines' clocks must agree to well
within that (NTP).

Each driver that takes the store gets the next generation (``generation``, dcsflow.engine.fencing),
one more than the newest lease's and than any the manifest recorded, and names what it records
with it. Readers take only the newest generation's records, so what a driver that lost its lease
writes in the third of a lease before it notices counts for nothing.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import threading
import time

from . import fencing
from .errors import StoreError
from .folder import as_folder

LEASE_SECONDS = 60.0


def store_lock(engine_dir) -> "StoreLock | Lease":
    folder = as_folder(engine_dir)
    return StoreLock(folder) if folder.local is not None else Lease(folder)


def _holder() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%dT%H:%M:%S")}


def _who(holder: dict) -> str:
    return f" by pid {holder.get('pid')} on {holder.get('host')} since {holder.get('since')}" if holder else ""


class StoreLock:
    def __init__(self, engine_dir):
        self.folder = as_folder(engine_dir)
        self.path = self.folder.local / "lock"
        self._fd: int | None = None
        self.generation = 0

    def acquire(self) -> "StoreLock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = json.loads(os.pread(fd, 4096, 0) or b"{}")
            except (OSError, ValueError):
                holder = {}
            os.close(fd)
            raise StoreError(f"store {self.path.parent.parent} is in use{_who(holder)}: wait for that run to finish")
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(_holder()).encode(), 0)
        self._fd = fd
        self.generation = fencing.next_generation(self.folder)
        return self

    def check(self) -> None:
        """A flock is held until released."""

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


class Lease:
    def __init__(self, engine_dir, seconds: float | None = None):
        self.engine = as_folder(engine_dir)
        self.folder = self.engine.child("lease")
        self.seconds = seconds or float(os.environ.get("DCSFLOW_LEASE_SECONDS", LEASE_SECONDS))
        self.name: str | None = None
        self.generation = 0
        self._record: dict = {}
        self._lost: str | None = None
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None

    @property
    def _store(self) -> str:
        """The store's location, for messages (the lease is its _dcsflow/lease)."""
        return self.folder.where().rsplit("/", 2)[0]

    def _generations(self) -> list[str]:
        return [n for n in self.folder.names() if n.endswith(".json")]

    def _read(self, name: str) -> dict:
        try:
            return json.loads(self.folder.read(name))
        except (FileNotFoundError, ValueError):
            return {}

    def acquire(self) -> "Lease":
        gens = self._generations()
        newest = self._read(gens[-1]) if gens else {}
        if newest.get("expires", 0) > time.time():
            raise StoreError(f"store {self._store} is in use{_who(newest)} (its lease runs until "
                             f"{time.strftime('%H:%M:%S', time.localtime(newest['expires']))}): wait for that run to "
                             "finish")
        generation = fencing.next_generation(self.engine, int(gens[-1][:-len(".json")]) if gens else 0)
        name = f"{generation:012d}.json"
        self._record = _holder() | {"expires": time.time() + self.seconds}
        if not self.folder.create(name, json.dumps(self._record).encode()):
            raise StoreError(f"store {self._store} is in use{_who(self._read(name))}: wait for that run to finish")
        self.name, self.generation = name, generation
        for old in gens:
            self.folder.remove(old)
        self._beat = threading.Thread(target=self._heartbeat, name="dcsflow-lease", daemon=True)
        self._beat.start()
        return self

    def _heartbeat(self) -> None:
        while not self._stop.wait(self.seconds / 3):
            try:
                gens = self._generations()
                if gens[-1:] != [self.name]:  # another run's lease, or none: one that took it has removed ours
                    self._lost = (f"another run took it{_who(self._read(gens[-1]))}" if gens else
                                  "another run took it and has finished")
                    return
                renewed = self._record | {"expires": time.time() + self.seconds}
                self.folder.write(self.name, json.dumps(renewed).encode())
                self._record = renewed
            except Exception:  # noqa: BLE001 - the object store unreachable: try again until it expires
                if time.time() > self._record["expires"]:
                    self._lost = "it could not be renewed before it ran out"
                    return

    def check(self) -> None:
        """StoreError once the lease is lost (or ran out unrenewed)."""
        if self._lost is None and time.time() > self._record.get("expires", 0):
            self._lost = "it could not be renewed before it ran out"
        if self._lost is not None:
            raise StoreError(f"store {self._store}: this run lost its lease ({self._lost}), "
                             "so it stopped; what it recorded stands: run again to finish")

    def release(self) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
        if self.name is not None:  # this run writes nothing more, lease lost or not
            with contextlib.suppress(OSError):  # where it cannot be removed, it runs out by itself
                self.folder.remove(self.name)
        self.name = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
