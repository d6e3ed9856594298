"""PNG files that say what they hold, so that an export run again writes again only the images
that changed: each file carries a ``tEXt`` chunk (keyword ``dcsflow``) with a digest of the pixels
it was encoded from and one of its own image data. A file already in place is taken as it is when
it holds the same pixels and its image data is untouched (a file edited by another program, or
damaged, fails the second digest and is encoded anew)."""

from __future__ import annotations

import hashlib
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
KEYWORD = b"dcsflow"


def _digest(data: bytes | memoryview) -> str:
    return hashlib.blake2b(data, digest_size=16).hexdigest()


def _pixels(image: np.ndarray) -> str:
    return _digest(f"{image.shape}{image.dtype}{cv2.__version__}".encode() + np.ascontiguousarray(image).tobytes())


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _chunks(png: bytes):
    """(type, data) of each chunk of a PNG; stops at the first that does not fit."""
    at = len(SIGNATURE)
    while at + 8 <= len(png):
        size, kind = struct.unpack(">I4s", png[at:at + 8])
        if at + 12 + size > len(png):
            return
        yield kind, png[at + 8:at + 8 + size]
        at += 12 + size


def _image_data(png: bytes) -> str:
    return _digest(b"".join(data for kind, data in _chunks(png) if kind == b"IDAT"))


def _stamp(png: bytes) -> str | None:
    """What a PNG's dcsflow chunk says: "<pixels digest>:<image data digest>", or None."""
    for kind, data in _chunks(png):
        if kind == b"tEXt" and data.startswith(KEYWORD + b"\0"):
            return data[len(KEYWORD) + 1:].decode("latin-1")
        if kind == b"IDAT":
            return None
    return None


def encoded(image: np.ndarray, existing: Path | None = None) -> bytes:
    """The PNG of ``image`` (as cv2.imwrite writes it, BGR), with its dcsflow chunk after the
    header; the bytes of ``existing`` instead when that file holds these pixels untouched."""
    pixels = _pixels(image)
    if existing is not None and existing.is_file():
        old = existing.read_bytes()
        if old.startswith(SIGNATURE) and _stamp(old) == f"{pixels}:{_image_data(old)}":
            return old
    png = cv2.imencode(".png", image)[1].tobytes()
    header_end = len(SIGNATURE) + 8 + 13 + 4  # the IHDR chunk is first, 13 bytes of data
    text = _chunk(b"tEXt", KEYWORD + b"\0" + f"{pixels}:{_image_data(png)}".encode())
    return png[:header_end] + text + png[header_end:]
