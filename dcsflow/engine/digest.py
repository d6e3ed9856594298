"""Content digests: of frames, static values, files and cache-key ingredients.

Digests are 16-byte BLAKE2b. They depend only on content (bytes, dtype, shape, canonical JSON),
never on paths or the machine, so cache keys are portable between machines and store locations.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Iterable

import numpy as np

SIZE = 16


def _hasher() -> "hashlib._Hash":
    return hashlib.blake2b(digest_size=SIZE)


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: the same value always gives the same text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=_json_default)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot make {type(value).__name__} canonical JSON")


def of_json(value: Any) -> bytes:
    h = _hasher()
    h.update(b"json:")
    h.update(canonical_json(value).encode())
    return h.digest()


def of_array(array: np.ndarray) -> bytes:
    """Digest of one array: its dtype, shape and bytes."""
    a = np.ascontiguousarray(array)
    h = _hasher()
    h.update(f"nd:{a.dtype.str}:{a.shape}".encode())
    h.update(a.tobytes() if a.size == 0 else memoryview(a).cast("B"))
    return h.digest()


def of_record(record: dict[str, np.ndarray]) -> bytes:
    """Digest of a ragged frame: a few named arrays."""
    h = _hasher()
    for name in sorted(record):
        h.update(name.encode() + b"=")
        h.update(of_array(record[name]))
    return h.digest()


def of_file(path: Path) -> bytes:
    h = _hasher()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.digest()


def of_tree(path: Path) -> bytes:
    """Digest of a folder's listing: relative names, sizes and modification times.

    Reading every byte of a folder of images on each plan would cost more than it saves; a file
    that changes keeps its name only if it also keeps its size and time, which tools do not do.
    """
    h = _hasher()
    for p in sorted(path.rglob("*")):
        if p.is_file():
            st = p.stat()
            h.update(f"{p.relative_to(path).as_posix()}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.digest()


def combine(parts: Iterable[bytes]) -> bytes:
    h = _hasher()
    for p in parts:
        h.update(len(p).to_bytes(4, "little"))
        h.update(p)
    return h.digest()
