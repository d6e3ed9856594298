"""A store's folder, on a local disk or at a URL: the whole-file operations the engine needs.

A local folder is a directory (``/takes/a.dcs`` or ``file:///takes/a.dcs``): writes go to a
temporary file renamed into place. A URL (``s3://bucket/takes/a.dcs``, ``gs://...``) is an object
store reached through fsspec: every write puts a whole object, which readers see whole or not at
all, and ``create`` is the store's conditional put (``If-None-Match: *``). fsspec configures the
file system as it always does: credentials and endpoints from the environment (``AWS_*``,
``FSSPEC_S3_ENDPOINT_URL``) or fsspec's configuration files.

Names are ``/``-separated paths relative to the folder.
"""

from __future__ import annotations

import os
import shutil
import stat
import time
from pathlib import Path

from .errors import StoreError
from .regularfile import kind_of


def is_url(location: str) -> bool:
    return "://" in location and not location.startswith("file://")


def folder_at(location: str) -> "LocalFolder | RemoteFolder":
    if not is_url(location):
        return LocalFolder(Path(location.removeprefix("file://")))
    try:
        import fsspec
        fs, root = fsspec.url_to_fs(location, use_listings_cache=False)
    except (ImportError, ValueError) as e:
        scheme = location.split("://", 1)[0]
        raise StoreError(f"store location {location!r}: fsspec cannot open {scheme}:// ({e}); install its file "
                         "system (s3fs for s3://: pip install 'dcsflow[s3]')") from e
    if not root.strip("/"):
        raise StoreError(f"store location {location!r} names no bucket or folder: give one, as in "
                         f"{location.split('://', 1)[0]}://bucket/take.dcs")
    return RemoteFolder(fs, root.rstrip("/"), location.rstrip("/"))


def reached(location: str) -> "LocalFolder | RemoteFolder":
    """The folder of a location, with a URL's object store reached first: what stands in the way
    (credentials, the endpoint, a bucket that does not exist) is a StoreError naming the location,
    not a traceback later; so is a location that holds something other than a folder (a file)."""
    folder = folder_at(location)
    why = _local_problem(folder.local) if folder.local is not None else _remote_problem(folder)
    if why:
        raise StoreError(f"store {location}: {why}")
    return folder


def _local_problem(path: Path) -> str | None:
    """Why a local path cannot hold a store, or None (a folder, or nothing there yet)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as e:  # a file where a parent folder should be, no permission, a name too long
        return f"cannot use this path ({e.strerror or e})"
    return None if stat.S_ISDIR(st.st_mode) else f"is {kind_of(st.st_mode)}, not a store folder"


def _remote_problem(folder: "RemoteFolder") -> str | None:
    """Why a URL cannot hold a store, or None: its object store cannot be reached, its bucket does
    not exist, or an object sits at the location itself."""
    try:
        found = folder.fs.ls(folder.root, detail=True)
    except FileNotFoundError:  # nothing under the prefix yet, or no bucket
        found = []
    except Exception as e:  # noqa: BLE001 - whatever the object store's client raises
        return f"cannot reach it ({type(e).__name__}: {e})"
    if len(found) == 1 and found[0]["type"] == "file" and found[0]["name"].rstrip("/") == folder.root:
        return "is a file, not a store folder"
    if not found and not folder.fs.root_marker:  # an object store's paths start with the bucket
        bucket = folder.root.split("/", 1)[0]
        if not folder.fs.exists(bucket):
            return f"the bucket '{bucket}' does not exist (create it, or name one that does)"
    return None


def as_folder(where) -> "LocalFolder | RemoteFolder":
    """A folder from a local Path, or the folder itself."""
    return LocalFolder(where) if isinstance(where, Path) else where


class LocalFolder:
    """A directory; ``local`` is its path."""

    def __init__(self, path: Path):
        self.local = path

    def __str__(self) -> str:
        return str(self.local)

    def child(self, name: str) -> "LocalFolder":
        return LocalFolder(self.local / name)

    def where(self, name: str = "") -> str:
        return str(self.local / name) if name else str(self.local)

    def exists(self, name: str = "") -> bool:
        return (self.local / name).exists()

    def empty(self) -> bool:
        """Nothing is in it (or it is not there)."""
        return not self.local.exists() or not any(self.local.iterdir())

    def read(self, name: str) -> bytes:
        return (self.local / name).read_bytes()

    def write(self, name: str, data: bytes) -> None:
        """Replace a file whole: a reader sees the old one or the new one, and a failed write (a full
        disk) leaves no temporary file behind."""
        path = self.local / name
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self._temporary(path, data)
        try:
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)
            raise

    def create(self, name: str, data: bytes) -> bool:
        """Make a file that is not there yet, whole; False where it already is."""
        path = self.local / name
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self._temporary(path, data)
        try:
            os.link(tmp, path)
            return True
        except FileExistsError:
            return False
        finally:
            tmp.unlink(missing_ok=True)

    @staticmethod
    def _temporary(path: Path, data: bytes) -> Path:
        tmp = path.with_name(f"{path.name}.{os.getpid()}.{time.monotonic_ns()}.tmp")
        try:
            with open(tmp, "wb") as f:
                f.write(data)
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
        return tmp

    def names(self, sub: str = "") -> list[str]:
        """The files directly in a sub-folder, sorted by name (temporary files left out)."""
        try:
            return sorted(p.name for p in (self.local / sub).iterdir() if p.is_file() and p.suffix != ".tmp")
        except FileNotFoundError:
            return []

    def below(self, sub: str = "") -> list[str]:
        """Every file below a sub-folder, by its name relative to it."""
        top = self.local / sub
        return [os.path.relpath(os.path.join(folder, f), top).replace(os.sep, "/")
                for folder, _, files in os.walk(top) for f in files]

    def sizes(self, sub: str = "") -> dict[str, int]:
        """Every file below a sub-folder, by its name relative to it, with its size."""
        top = self.local / sub
        return {name: os.path.getsize(top / name) for name in self.below(sub)}

    def remove(self, name: str) -> None:
        path = self.local / name
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)

    def stamp(self, name: str) -> tuple | None:
        """What changes whenever the file is replaced; None where it is missing."""
        try:
            st = os.stat(self.local / name)
        except FileNotFoundError:
            return None
        return st.st_ino, st.st_mtime_ns, st.st_size

    def remove_temporaries(self) -> None:
        """Temporary files a killed writer left behind."""
        for tmp in self.local.glob("*.tmp"):
            tmp.unlink(missing_ok=True)


class RemoteFolder:
    """A prefix of an object store, through an fsspec file system; ``local`` is None."""

    local = None

    def __init__(self, fs, root: str, url: str):
        self.fs, self.root, self.url = fs, root, url

    def __str__(self) -> str:
        return self.url

    def _path(self, name: str) -> str:
        return f"{self.root}/{name}" if name else self.root

    def child(self, name: str) -> "RemoteFolder":
        return RemoteFolder(self.fs, self._path(name), f"{self.url}/{name}")

    def where(self, name: str = "") -> str:
        return f"{self.url}/{name}" if name else self.url

    def exists(self, name: str = "") -> bool:
        return self.fs.exists(self._path(name))

    def empty(self) -> bool:
        try:
            return not self.fs.ls(self.root)
        except FileNotFoundError:
            return True

    def read(self, name: str) -> bytes:
        return self.fs.cat_file(self._path(name))

    def write(self, name: str, data: bytes) -> None:
        self.fs.pipe_file(self._path(name), data)

    def create(self, name: str, data: bytes) -> bool:
        try:
            self.fs.pipe_file(self._path(name), data, mode="create")
            return True
        except FileExistsError:
            return False

    def names(self, sub: str = "") -> list[str]:
        try:
            found = self.fs.ls(self._path(sub), detail=True)
        except FileNotFoundError:
            return []
        return sorted(e["name"].rsplit("/", 1)[-1] for e in found if e["type"] == "file")

    def below(self, sub: str = "") -> list[str]:
        return list(self.sizes(sub))  # a listing gives the sizes anyway

    def sizes(self, sub: str = "") -> dict[str, int]:
        top = self._path(sub)
        found = self.fs.find(top, detail=True)
        return {name[len(top) + 1:]: e["size"] for name, e in found.items() if e["type"] == "file"}

    def remove(self, name: str) -> None:
        try:
            self.fs.rm(self._path(name), recursive=True)
        except FileNotFoundError:
            pass

    def stamp(self, name: str) -> tuple | None:
        try:
            info = self.fs.info(self._path(name))
        except FileNotFoundError:
            return None
        return info.get("ETag") or info.get("etag") or info.get("mtime") or info.get("LastModified"), info["size"]

    def remove_temporaries(self) -> None:
        """Whole-object writes leave none."""
