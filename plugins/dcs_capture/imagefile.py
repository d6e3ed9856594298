"""One image file of a take, read only once its header says a size worth decoding.

An image's header says its width and height in a few bytes, and decoding it costs what they say
whatever the file holds: a 1 MB PNG can claim 30000 x 30000 pixels and take gigabytes to decode.
``read_checked`` reads the file's bytes (a regular file only, at most MAX_IMAGE_BYTES, as
dcsflow.read_regular_file reads them) and the size its header says, refusing one past
MAX_IMAGE_PIXELS; the caller refuses a size other than it expects; only then does ``decode``
have OpenCV decode them.

Headers read: PNG (IHDR), JPEG (the first SOFn segment), BMP, PNM (P1 to P7) and TIFF (the first
IFD's ImageWidth and ImageLength). A file in none of these forms is refused unread.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import cv2
import numpy as np

from dcsflow import RefusedPath, read_regular_file

#: the most pixels an image may claim: a 134-megapixel camera; a rig's run well below
MAX_IMAGE_PIXELS = 1 << 27
#: the largest image file read: MAX_IMAGE_PIXELS of four 16-bit channels, uncompressed
MAX_IMAGE_BYTES = 8 * MAX_IMAGE_PIXELS + (1 << 20)
#: how much of a file ``claimed_size`` reads: past a JPEG's EXIF and thumbnail to its frame header
HEAD_BYTES = 1 << 18

_PNG = b"\x89PNG\r\n\x1a\n"
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
_PNM_SIZE = re.compile(rb"\AP[1-6](?:\s+|#[^\n]*\n)+(\d+)(?:\s+|#[^\n]*\n)+(\d+)")
_PAM_SIZE = (re.compile(rb"^WIDTH\s+(\d+)", re.M), re.compile(rb"^HEIGHT\s+(\d+)", re.M))


class ImageFileError(ValueError):
    """An image file that is refused or cannot be read: ``why``, and the message naming the file."""

    def __init__(self, path, why: str):
        super().__init__(f"{path}: {why}")
        self.path, self.why = str(path), why


def header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) that an image file's bytes claim in their header; None where they are in
    none of the forms read, or the header is cut short."""
    for reader in (_png_size, _jpeg_size, _bmp_size, _pnm_size, _tiff_size):
        try:
            size = reader(data)
        except (struct.error, IndexError, ValueError):
            return None
        if size is not None:
            return size
    return None


def read_checked(path: Path) -> tuple[bytes, tuple[int, int]]:
    """The bytes of the image file at ``path`` and the (width, height) its header says, nothing
    decoded. ImageFileError naming the file where it is not a regular file, is past
    MAX_IMAGE_BYTES, its header cannot be read or says more than MAX_IMAGE_PIXELS pixels."""
    try:
        data = read_regular_file(path, MAX_IMAGE_BYTES, "an image file")
    except RefusedPath as e:  # a FIFO, a device, a file past the limit
        raise ImageFileError(path, e.why) from None
    except OSError as e:
        raise ImageFileError(path, str(e.strerror or e)) from None
    return data, _claimed(path, data)


def claimed_size(path: Path) -> tuple[int, int]:
    """The (width, height) the header of the regular image file at ``path`` says, from its first
    HEAD_BYTES alone (for a check of a whole take's cameras before any frame is read);
    ImageFileError as ``read_checked`` refuses a header."""
    try:
        with open(path, "rb") as f:
            head = f.read(HEAD_BYTES)
    except OSError as e:
        raise ImageFileError(path, str(e.strerror or e)) from None
    return _claimed(path, head)


def _claimed(path: Path, data: bytes) -> tuple[int, int]:
    """The size an image file's bytes claim, refused where it cannot be read or is past MAX_IMAGE_PIXELS."""
    claimed = header_size(data)
    if claimed is None:
        raise ImageFileError(path, "not an image whose size can be read (PNG, JPEG, BMP, PNM or TIFF)")
    w, h = claimed
    if w <= 0 or h <= 0 or w * h > MAX_IMAGE_PIXELS:
        raise ImageFileError(path, f"its header says {w}x{h} pixels; an image is 1 to {MAX_IMAGE_PIXELS:,} pixels")
    return claimed


def decode(data: bytes, path: Path) -> np.ndarray:
    """An image file's bytes decoded as ``cv2.IMREAD_UNCHANGED`` would; ImageFileError naming
    ``path`` where OpenCV cannot."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageFileError(path, "OpenCV cannot decode it")
    return img


def read_image(path: Path) -> np.ndarray:
    """The image at ``path``, refused as ``read_checked`` refuses it, else decoded."""
    return decode(read_checked(path)[0], path)


def _png_size(data: bytes) -> tuple[int, int] | None:
    if not data.startswith(_PNG):
        return None
    if data[12:16] != b"IHDR":
        raise ValueError("no IHDR")
    return struct.unpack(">II", data[16:24])


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    if not data.startswith(b"\xff\xd8"):
        return None
    at = 2
    while True:
        while data[at] == 0xFF and data[at + 1] == 0xFF:  # fill bytes
            at += 1
        if data[at] != 0xFF:
            raise ValueError("not a marker")
        marker = data[at + 1]
        if marker == 0x01 or 0xD0 <= marker <= 0xD7:  # markers without a length
            at += 2
            continue
        if marker in _JPEG_SOF:
            h, w = struct.unpack(">HH", data[at + 5:at + 9])
            return w, h
        if marker in (0xD9, 0xDA):  # the end, or the scan, before any frame header
            raise ValueError("no frame header")
        at += 2 + struct.unpack(">H", data[at + 2:at + 4])[0]


def _bmp_size(data: bytes) -> tuple[int, int] | None:
    if not data.startswith(b"BM"):
        return None
    if struct.unpack("<I", data[14:18])[0] == 12:  # the old OS/2 header: 16-bit sizes
        w, h = struct.unpack("<HH", data[18:22])
    else:
        w, h = struct.unpack("<ii", data[18:26])
    return w, abs(h)  # a negative height: rows top-down


def _pnm_size(data: bytes) -> tuple[int, int] | None:
    if data.startswith(b"P7"):
        head = data[:4096]
        found = [pattern.search(head) for pattern in _PAM_SIZE]
        if not all(found):
            raise ValueError("no WIDTH or HEIGHT")
        return int(found[0].group(1)), int(found[1].group(1))
    m = _PNM_SIZE.match(data[:4096])
    return (int(m.group(1)), int(m.group(2))) if m else None


def _tiff_size(data: bytes) -> tuple[int, int] | None:
    order = {b"II*\x00": "<", b"MM\x00*": ">"}.get(data[:4])
    if order is None:
        return None
    ifd = struct.unpack(order + "I", data[4:8])[0]
    found = {}
    for k in range(struct.unpack(order + "H", data[ifd:ifd + 2])[0]):
        tag, kind, _, value = struct.unpack(order + "HHI4s", data[ifd + 2 + 12 * k:ifd + 14 + 12 * k])
        if tag in (256, 257):
            found[tag] = struct.unpack(order + ("H" if kind == 3 else "I"), value[:2 if kind == 3 else 4])[0]
    if len(found) < 2:
        raise ValueError("no ImageWidth or ImageLength")
    return found[256], found[257]
