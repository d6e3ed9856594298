"""PLY headers: the elements a file claims (``element vertex 1000``), checked against its body.

A PLY file's header gives each element's count, and its body holds exactly that many records:
in ASCII one line a record, in binary each record's properties back to back (a list property
is its count, then that many items). A body with fewer records is damaged; one with more
carries data no reader shows, which pymeshlab drops without a word. ``count_problem`` says
which, naming the header's line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_SIZES = {"char": 1, "uchar": 1, "short": 2, "ushort": 2, "int": 4, "uint": 4, "float": 4, "double": 8,
          "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float32": 4, "float64": 8}
_KINDS = {1: "u1", 2: "u2", 4: "u4", 8: "u8"}


@dataclass
class Element:
    name: str
    count: int
    line: int                                          # the header line that declares it
    #: its properties in order: (bytes, None) for a number, (count's bytes, item's bytes) for a list
    properties: list[tuple[int, int | None]] = field(default_factory=list)

    @property
    def fixed(self) -> int:
        """Bytes of its number properties (a list's count and items aside)."""
        return sum(size for size, item in self.properties if item is None)

    @property
    def lists(self) -> list[tuple[int, int]]:
        return [(size, item) for size, item in self.properties if item is not None]


class PlyHeaderError(ValueError):
    """A PLY header that cannot be read; the message names the file and line."""


def read_header(data: bytes, path) -> tuple[str, list[Element], int]:
    """(format, elements, offset of the body) of a PLY file's bytes."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise PlyHeaderError(f"{path}: not a PLY file (no 'ply' ... 'end_header')")
    body = data.index(b"\n", end) + 1 if b"\n" in data[end:] else len(data)
    fmt, elements = "", []
    for no, raw in enumerate(data[:end].decode("ascii", "replace").splitlines(), 1):
        words = raw.split()
        if not words or words[0] in ("ply", "comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isascii() and words[2].isdigit():
            elements.append(Element(words[1], int(words[2]), no))
        elif words[0] == "property" and elements and _property(elements[-1], words):
            continue
        else:
            raise PlyHeaderError(f"{path}:{no}: cannot read the header line {raw.strip()!r}")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise PlyHeaderError(f"{path}: the header gives no format ascii, binary_little_endian or binary_big_endian")
    return fmt, elements, body


def _property(element: Element, words: list[str]) -> bool:
    """Add a header's property line to its element; False where the line is not one."""
    if len(words) == 3 and words[1] in _SIZES:
        element.properties.append((_SIZES[words[1]], None))
        return True
    if len(words) == 5 and words[1] == "list" and words[2] in _SIZES and words[3] in _SIZES:
        element.properties.append((_SIZES[words[2]], _SIZES[words[3]]))
        return True
    return False


def count_problem(data: bytes, path) -> str | None:
    """Where the body of a PLY file (its bytes, read from ``path``) does not hold the records its
    header claims, in words naming the file and line, or None. PlyHeaderError for a header that
    cannot be read."""
    fmt, elements, offset = read_header(data, path)
    claimed = ", ".join(f"{e.count:,} '{e.name}' (line {e.line})" for e in elements) or "no elements"
    if fmt == "ascii":
        records = sum(1 for line in data[offset:].splitlines() if line.strip())
        expected = sum(e.count for e in elements)
        if records != expected:
            return (f"{path}:{elements[0].line if elements else 1}: the header claims {claimed}: {expected:,} "
                    f"lines of records, and the body after end_header holds {records:,}")
        return None
    order = "<" if fmt == "binary_little_endian" else ">"
    for e in elements:
        end = _records_end(data, offset, e, order)
        if end is None or end > len(data):
            return f"{path}:{e.line}: the header claims {e.count:,} '{e.name}' records, and the body ends before the last"
        offset = end
    if offset != len(data):
        return (f"{path}:{elements[-1].line if elements else 1}: the header claims {claimed}, and {len(data) - offset:,} "
                "bytes follow the last of them")
    return None


def _records_end(data: bytes, offset: int, e: Element, order: str) -> int | None:
    """The byte after element ``e``'s records from ``offset``; None where the body ends first."""
    if not e.lists:
        return offset + e.count * e.fixed
    if len(e.lists) == 1 and e.count:       # the usual face element: records of one length
        (count_size, item_size), = e.lists
        at = next(i for i, (_, item) in enumerate(e.properties) if item is not None)
        before = sum(size for size, _ in e.properties[:at])      # the numbers ahead of the list
        first = _count_at(data, offset + before, count_size, order)
        if first is None:
            return None
        stride = e.fixed + count_size + first * item_size
        if offset + e.count * stride <= len(data):
            counts = np.ndarray(e.count, f"{order}{_KINDS[count_size]}", data, offset + before, stride)
            if (counts == first).all():
                return offset + e.count * stride
    for _ in range(e.count):                # records of differing lengths: walked one by one
        for size, item in e.properties:
            n = 0 if item is None else _count_at(data, offset, size, order)
            if n is None:
                return None
            offset += size + n * (item or 0)
    return offset


def _count_at(data: bytes, offset: int, size: int, order: str) -> int | None:
    if offset + size > len(data):
        return None
    return int.from_bytes(data[offset:offset + size], "little" if order == "<" else "big")
