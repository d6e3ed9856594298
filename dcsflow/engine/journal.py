"""The edits journal: manual corrections as source data, append-only, replayable, with undo.

In a local store it lives in ``_dcsflow/journal.jsonl``: every entry is one JSON line, written
with fsync before the command that made it returns (``FileLog``). In a store at a URL each entry
is an object of its own (``ObjectLog``). Nothing in dcsflow ever rewrites a complete entry, so no
rerun, upstream change or crash drops an edit.

Writers in several processes at once (the mark-up page, ``dcsflow landmarks edit``, a script)
read what the others appended and number their entry after it: locally under an exclusive
``flock`` on ``_dcsflow/journal.lock``, at a URL by creating the entry's object only if nobody
made that number first. Sequence numbers are unique and every entry a writer reports as saved is
in the journal. Readers take no lock.

Entries::

    {"seq": 7, "time": "...", "user": "ana", "op": "set", "target": "landmarks",
     "frame": 41, "key": "2.1", "old": [x, y, z] | null, "new": [x, y, z]}
    {"seq": 8, ..., "op": "undo", "of": 7}
    {"seq": 9, ..., "op": "redo", "of": 7}

The effective edits are the ``set`` entries not undone (a redo re-applies one). Nodes that read
a journal target see, per frame, a mapping key -> value; its digest per frame goes into their
cache keys, so an edit reruns exactly the work that reads that frame.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import functools
import getpass
import json
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import digest
from .folder import as_folder


@dataclass(frozen=True)
class Entry:
    seq: int
    time: str
    user: str
    op: str
    target: str = ""
    frame: int = -1
    key: str = ""
    old: Any = None
    new: Any = None
    of: int = -1

    def to_json(self) -> dict:
        d = {"seq": self.seq, "time": self.time, "user": self.user, "op": self.op}
        if self.op == "set":
            d.update(target=self.target, frame=self.frame, key=self.key, old=self.old, new=self.new)
        else:
            d["of"] = self.of
        return d


class JournalError(ValueError):
    pass


class Journal:
    """The journal of a store's engine folder (a Path or a dcsflow.engine.folder folder).
    ``wait``: at most how many seconds an append waits for another writer's lock (then
    TimeoutError, nothing written); None: as long as it takes."""

    def __init__(self, engine_dir, wait: float | None = None):
        folder = as_folder(engine_dir)
        self._log = FileLog(folder.local / "journal.jsonl", wait) if folder.local is not None else \
            ObjectLog(folder.child("journal"))
        self.path = self._log.where
        self.entries: list[Entry] = []
        self._read()

    def _read(self) -> None:
        """Read the entries appended since the last read."""
        self.entries.extend(Entry(**r) for r in self._log.new_records())

    def read_new(self) -> int:
        """Read the entries other writers appended since this journal was last read (a running
        driver watching for edits): how many there were."""
        before = len(self.entries)
        self._read()
        return len(self.entries) - before

    # -------------------------------------------------------------- state

    def active(self) -> list[Entry]:
        """The set entries in force, in the order they were made."""
        on: dict[int, Entry] = {}
        sets = {e.seq: e for e in self.entries if e.op == "set"}
        for e in self.entries:
            if e.op == "set":
                on[e.seq] = e
            elif e.op == "undo":
                on.pop(e.of, None)
            elif e.op == "redo" and e.of in sets:
                on[e.of] = sets[e.of]
        return sorted(on.values(), key=lambda e: e.seq)

    def edits(self, target: str) -> dict[int, dict[str, Any]]:
        """frame -> {key: value} of the effective edits of a target (later edits win)."""
        out: dict[int, dict[str, Any]] = {}
        for e in self.active():
            if e.target == target:
                out.setdefault(e.frame, {})[e.key] = e.new
        return out

    def frame_digests(self, target: str) -> dict[int, bytes]:
        return {f: digest.of_json(kv) for f, kv in self.edits(target).items()}

    def _undo_candidates(self) -> tuple[list[int], list[int]]:
        """(undoable set seqs, redoable set seqs), most recent last."""
        undone: list[int] = []
        active = {e.seq for e in self.active()}
        for e in self.entries:
            if e.op == "undo":
                undone.append(e.of)
            elif e.op == "redo" and e.of in undone:
                undone.remove(e.of)
            elif e.op == "set":
                undone.clear()  # a new edit ends the redo chain
        return sorted(active), undone

    # -------------------------------------------------------------- appending

    def _commit(self, fields) -> Entry:
        with self._log.writing():
            return self._append(fields)

    def _append(self, fields) -> Entry:
        """Append the entry ``fields()`` makes from the journal as it stands, every entry other
        writers appended read in first; where another writer took the same number first (a URL
        store, which has no lock), read it in and make the entry again. The caller holds the
        log's lock."""
        while True:
            self._read()
            seq = (self.entries[-1].seq + 1) if self.entries else 1
            now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")
            entry = Entry(seq=seq, time=now, user=_user(), **fields())
            line = json.dumps(entry.to_json(), separators=(",", ":"), allow_nan=False) + "\n"
            if self._log.append(seq, line.encode()):
                self.entries.append(entry)
                return entry

    def set(self, target: str, frame: int, key: str, new: Any, old: Any = None) -> Entry:
        return self._commit(functools.partial(_set_fields, target, frame, key, new, old))

    def set_many(self, target: str, frame: int, changes: list[tuple[str, Any, Any]]) -> list[Entry]:
        """Set entries of one frame, ``changes`` [(key, new, old)], appended under one hold of the
        lock: a writer that cannot get the lock in time writes none of them."""
        done: list[Entry] = []
        with self._log.writing():
            for key, new, old in changes:
                try:
                    done.append(self._append(functools.partial(_set_fields, target, frame, key, new, old)))
                except JournalError as e:
                    raise JournalError(f"{e} ({len(done)} of these {len(changes)} edits written)") from None
        return done

    def undo(self) -> Entry:
        return self._commit(lambda: self._latest("undo"))

    def redo(self) -> Entry:
        return self._commit(lambda: self._latest("redo"))

    def _latest(self, op: str) -> dict:
        """The fields of an undo of the latest edit in force, or a redo of the latest undone."""
        active, undone = self._undo_candidates()
        candidates = active if op == "undo" else undone
        if not candidates:
            raise JournalError(f"nothing to {op}")
        return dict(op=op, of=candidates[-1])

    def entry(self, seq: int) -> Entry:
        return next(e for e in self.entries if e.seq == seq)


class FileLog:
    """A local journal: one file, appended under an exclusive ``flock`` with fsync. An
    unterminated last line (a crash while appending it) was never an entry: reading ignores it and
    the next append cuts it off."""

    def __init__(self, path: Path, wait: float | None = None):
        self.where = path
        self.wait = wait
        self._read_bytes = 0  # the whole lines read so far
        self._read_lines = 0

    def new_records(self) -> list[dict]:
        try:
            with open(self.where, "rb") as f:
                f.seek(self._read_bytes)
                data = f.read()
        except FileNotFoundError:
            return []
        whole = data[:data.rfind(b"\n") + 1]
        lines = whole.split(b"\n")[:-1]
        records = _parsed(lines, lambda i: f"{self.where}:{self._read_lines + 1 + i}")
        self._read_lines += len(lines)
        self._read_bytes += len(whole)
        return records

    @contextmanager
    def writing(self):
        try:
            self.where.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.where.with_suffix(".lock"), os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise JournalError(f"{self.where}: cannot lock the journal for writing ({e.strerror or e})") from e
        try:
            self._lock(fd)
            yield
        finally:
            os.close(fd)  # closing releases the lock

    def _lock(self, fd: int) -> None:
        if self.wait is None:
            fcntl.flock(fd, fcntl.LOCK_EX)
            return
        deadline = time.monotonic() + self.wait
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise TimeoutError(f"{self.where}: another writer held the journal's lock for {self.wait:g} s; "
                                       "nothing was written") from None
                time.sleep(0.01)

    def append(self, seq: int, line: bytes) -> bool:
        """Append one line; the caller holds the lock, so its number is free."""
        try:
            _drop_torn_tail(self.where)
            fd = os.open(self.where, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            try:
                data = memoryview(line)
                while data:  # a nearly full disk takes part of a write and refuses the rest
                    data = data[os.write(fd, data):]
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as e:  # a full disk: at worst a torn last line, which was never an entry
            raise JournalError(f"{self.where}: cannot write the edit ({e.strerror or e}); the journal holds "
                               "every edit made before it") from e
        self._read_bytes += len(line)
        self._read_lines += 1
        return True


class ObjectLog:
    """A journal at a URL: one object per entry, ``journal/<seq>.json``, each created only if no
    writer made that number first (the object store's conditional put). Objects are never
    rewritten, and whole or absent, so there is no torn entry and no lock."""

    def __init__(self, folder):
        self.folder = folder
        self.where = folder.where()
        self._seen = 0

    def new_records(self) -> list[dict]:
        names = [n for n in self.folder.names() if n.endswith(".json") and int(n[:-len(".json")]) > self._seen]
        lines = [self.folder.read(n).rstrip(b"\n") for n in names]
        records = _parsed(lines, lambda i: self.folder.where(names[i]))
        if names:
            self._seen = int(names[-1][:-len(".json")])
        return records

    @contextmanager
    def writing(self):
        yield

    def append(self, seq: int, line: bytes) -> bool:
        try:
            made = self.folder.create(f"{seq:012d}.json", line)
        except OSError as e:
            raise JournalError(f"{self.where}: cannot write the edit ({e}); the journal holds every edit made "
                               "before it") from e
        if made:
            self._seen = seq
        return made


def _parsed(lines: list[bytes], where) -> list[dict]:
    """The records of journal lines, in one parse; line by line only to name a damaged one
    (``where(i)`` names line i)."""
    try:
        records = json.loads(b"[" + b",".join(line for line in lines if line.strip()) + b"]")
        for r in records:
            Entry(**r)
        return records
    except (ValueError, TypeError):
        for i, line in enumerate(lines):
            try:
                if line.strip():
                    Entry(**json.loads(line))
            except (ValueError, TypeError):
                raise JournalError(f"{where(i)}: damaged journal entry") from None
        raise JournalError("damaged journal") from None


def _drop_torn_tail(path: Path) -> None:
    """Cut an unterminated last line (a crash while appending it): it never was an entry."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return
    if not size:
        return
    with open(path, "rb+") as f:
        f.seek(-1, os.SEEK_END)
        if f.read(1) == b"\n":
            return
        f.seek(0)
        data = f.read()
        f.truncate(data.rfind(b"\n") + 1)
        f.flush()
        os.fsync(f.fileno())


def _set_fields(target: str, frame: int, key: str, new: Any, old: Any) -> dict:
    return dict(op="set", target=target, frame=int(frame), key=str(key), old=old, new=new)


def _user() -> str:
    try:
        return os.environ.get("DCSFLOW_USER") or getpass.getuser()
    except (KeyError, OSError):
        return "unknown"
