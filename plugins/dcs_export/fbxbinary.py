"""The binary FBX container (version 7.4): a tree of named records, each with typed properties.

This module knows only the container: how records and properties are laid out in bytes. What
the records mean (a scene's objects and connections) is the exporter's business
(plugins/dcs_export/fbx.py).

Layout (little-endian), as documented by Blender's and ufbx's FBX readers:
- header: "Kaydara FBX Binary  \\0", 0x1a 0x00, uint32 version;
- a record: uint32 end offset (absolute), uint32 property count, uint32 property bytes, uint8
  name length, the name, the properties, then the child records and a 13-byte null record when
  there are children (or no properties);
- a property: a type code then its value: C bool (1 byte), Y int16, I int32, L int64, F float32,
  D float64, S string and R raw bytes (uint32 length first), and the arrays b i l f d (uint32
  count, uint32 encoding 0 raw or 1 zlib, uint32 byte length, the data);
- after the top-level records, a null record and the footer.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

VERSION = 7400
MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
NULL_RECORD = b"\x00" * 13
FOOTER_ID = bytes.fromhex("fabcab09d0c8d466b176fb831cf7267e")
FOOTER_END = bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")
_ARRAYS = {"b": np.bool_, "i": "<i4", "l": "<i8", "f": "<f4", "d": "<f8"}
_COMPRESS_OVER = 1 << 12  # arrays larger than this many bytes are deflated


@dataclass(frozen=True)
class Prop:
    """A typed property: code is one of C Y I L F D S R b i l f d."""

    code: str
    value: object


def i32(v) -> Prop:
    return Prop("I", int(v))


def i64(v) -> Prop:
    return Prop("L", int(v))


def f64(v) -> Prop:
    return Prop("D", float(v))


def boolean(v) -> Prop:
    return Prop("C", bool(v))


def string(v: str | bytes) -> Prop:
    return Prop("S", v.encode("utf-8") if isinstance(v, str) else v)


def raw(v: bytes) -> Prop:
    return Prop("R", bytes(v))


def array(code: str, values) -> Prop:
    return Prop(code, np.ascontiguousarray(values, _ARRAYS[code]).ravel())


@dataclass
class Record:
    name: str
    props: list[Prop] = field(default_factory=list)
    children: list["Record"] = field(default_factory=list)

    def add(self, name: str, *props: Prop) -> "Record":
        """A child record, appended and returned (to add its own children)."""
        child = Record(name, list(props))
        self.children.append(child)
        return child


def _prop_bytes(p: Prop) -> bytes:
    c, v = p.code, p.value
    if c == "C":
        return b"C" + struct.pack("<?", v)
    if c == "Y":
        return b"Y" + struct.pack("<h", v)
    if c == "I":
        return b"I" + struct.pack("<i", v)
    if c == "L":
        return b"L" + struct.pack("<q", v)
    if c == "F":
        return b"F" + struct.pack("<f", v)
    if c == "D":
        return b"D" + struct.pack("<d", v)
    if c in "SR":
        return c.encode() + struct.pack("<I", len(v)) + v
    if c in _ARRAYS:
        data = v.astype(_ARRAYS[c]).tobytes() if c != "b" else v.astype(np.uint8).tobytes()
        encoding = 0
        if len(data) > _COMPRESS_OVER:
            data, encoding = zlib.compress(data, 1), 1
        return c.encode() + struct.pack("<III", len(v), encoding, len(data)) + data
    raise ValueError(f"unknown FBX property type {c!r}")


def _write_record(out: io.BytesIO, rec: Record) -> None:
    props = b"".join(_prop_bytes(p) for p in rec.props)
    name = rec.name.encode("ascii")
    start = out.tell()
    out.write(b"\x00" * 12)  # end offset, count and length: patched below
    out.write(struct.pack("<B", len(name)) + name + props)
    for child in rec.children:
        _write_record(out, child)
    if rec.children or not rec.props:
        out.write(NULL_RECORD)
    end = out.tell()
    out.seek(start)
    out.write(struct.pack("<III", end, len(rec.props), len(props)))
    out.seek(end)


def to_bytes(records: list[Record]) -> bytes:
    out = io.BytesIO()
    out.write(MAGIC + struct.pack("<I", VERSION))
    for rec in records:
        _write_record(out, rec)
    out.write(NULL_RECORD)
    out.write(FOOTER_ID + b"\x00" * 4)
    pad = (16 - out.tell() % 16) or 16
    out.write(b"\x00" * pad + struct.pack("<I", VERSION) + b"\x00" * 120 + FOOTER_END)
    return out.getvalue()


def write(path: Path, records: list[Record]) -> None:
    Path(path).write_bytes(to_bytes(records))
