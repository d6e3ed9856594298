"""Opening a path a user named: only a regular file (or a folder where one is meant), and read
within a byte limit whatever the file system says of its size.

What else a path can name costs the reader: a FIFO blocks whoever opens it until a writer comes, a
character device such as /dev/zero reads without end while os.stat says it holds 0 bytes, a
socket cannot be opened at all. They are refused by what os.stat says of the path (symlinks
followed, so a link to a FIFO is refused too) before anything opens it; the open is then
non-blocking and the descriptor checked again, so a path swapped for a FIFO in between is refused
too, never waited on. A read takes at most ``limit + 1`` bytes and refuses the file if that many
came, so a file that grows, or one whose size the file system does not know, costs no more.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

_BLOCK = 1 << 20

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"),
          (stat.S_ISREG, "a regular file"))


class RefusedPath(OSError):
    """A path that names the wrong kind of thing (a FIFO, a device, a socket; a folder where a file
    is meant, or the other way), or a file past its byte limit. The message names the path."""

    def __init__(self, path, why: str):
        super().__init__(f"{path}: {why}")
        self.path, self.why = str(path), why


def kind_of(mode: int) -> str:
    """What a file mode (os.stat's st_mode) says the path is, in words."""
    return next((name for test, name in _KINDS if test(mode)), "not a file")


def _refused(path, st: os.stat_result, meant: str) -> RefusedPath:
    linked = "links to" if _is_link(path) else "is"
    return RefusedPath(path, f"{linked} {kind_of(st.st_mode)}, not {meant}")


def _is_link(path) -> bool:
    try:
        return stat.S_ISLNK(os.lstat(path).st_mode)
    except OSError:
        return False


class FileTooLarge(RefusedPath):
    """A regular file past its byte limit."""


def _too_large(path, limit: int, what: str) -> FileTooLarge:
    return FileTooLarge(path, f"holds more than {limit:,} bytes; {what} is at most {limit:,} bytes")


def check_regular_file(path, limit: int | None = None, what: str = "this file") -> os.stat_result:
    """The os.stat of a regular file at ``path`` (at most ``limit`` bytes, as it says), for a reader
    that must be given the path itself; RefusedPath for anything else. FileNotFoundError and the
    other OSErrors of os.stat pass through."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise _refused(path, st, "a regular file")
    if limit is not None and st.st_size > limit:
        raise _too_large(path, limit, what)
    return st


def check_folder(path) -> None:
    """Nothing, where ``path`` is a folder; RefusedPath for anything else (FileNotFoundError where
    nothing is there)."""
    st = os.stat(path)
    if not stat.S_ISDIR(st.st_mode):
        raise _refused(path, st, "a folder")


def check_file_or_folder(path) -> None:
    """Nothing, where ``path`` is a regular file or a folder; RefusedPath for a FIFO, a device or
    a socket."""
    st = os.stat(path)
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        raise _refused(path, st, "a regular file or a folder")


def read_regular_file(path, limit: int, what: str = "this file") -> bytes:
    """The bytes of the regular file at ``path``: RefusedPath for anything else, or when it holds
    more than ``limit`` bytes (however large os.stat says it is)."""
    check_regular_file(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    with os.fdopen(fd, "rb", buffering=0) as f:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # swapped since the check
            raise _refused(path, st, "a regular file")
        blocks, n = [], 0
        while n <= limit:
            block = f.read(min(_BLOCK, limit + 1 - n))
            if not block:
                break
            blocks.append(block)
            n += len(block)
    if n > limit:
        raise _too_large(path, limit, what)
    return b"".join(blocks)


def regular_files(folder: Path, suffixes: tuple[str, ...]) -> list[Path]:
    """The files of ``folder`` whose suffix is one of ``suffixes`` (lower case), sorted by name;
    RefusedPath for such a name that is not a regular file (a FIFO named 000001.png is refused,
    not skipped, which would shift the frames after it)."""
    found = []
    with os.scandir(folder) as entries:
        for entry in entries:
            if Path(entry.name).suffix.lower() not in suffixes:
                continue
            if not entry.is_file():  # a directory entry's type, or a stat through a symlink
                try:
                    check_regular_file(entry.path)
                except FileNotFoundError:
                    raise RefusedPath(entry.path, "is a symlink to nothing (a broken link)") from None
            found.append(Path(entry.path))
    return sorted(found)
