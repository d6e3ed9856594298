"""ASCII MPEG-4 FAP files (.fap): a tolerant reader and a canonical writer.

The grammar is the one the open FAP players share (the repository's data/mpeg4/NOTES.md, section 5)::

    # comments and blank lines anywhere
    VERSION NAME FPS NFRAMES          the name may hold spaces: version = first token,
                                      frames = last, fps = the one before, name = the rest
    then per frame a mask line        68 entries of 0/1 (Greta writes 69: the last is dropped)
    and a value line                  frame number, FAP 1's fields if masked (4 integers, or one
                                      in Greta's dialect), FAP 2's (6, or one), then one value per
                                      masked FAP 3..68 in ascending order; spaces or tabs

Values are kept as read: VREng scales version-2.0 files by 1/20 when it plays them, a quirk of
that player, not of the format. Frames are kept in file order with their numbers (VREng's
eyes.fap numbers from 1). The writer emits version 2.1, one 68-entry mask per frame, 0-based
frame numbers, integers, and never FAPs 1 and 2.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dcsflow import parse_float, parsed

from .mpeg4 import N_FAPS

VISEME_FIELDS = (4, 1)      # the standard's form, Greta's single integer
#: the largest FAP value read: the head rotations are in 1e-5 rad, so ten radians; the others in
#: FAPU (about a thousandth of a face measure), so a thousand faces
MAX_FAP_VALUE = 1_000_000
#: the highest frame rate a FAP file may declare
MAX_FPS = 1000.0
EXPRESSION_FIELDS = (6, 1)


class FapFileError(ValueError):
    """A .fap file that cannot be read; the message names the file and line."""


@dataclass
class FapStream:
    faps: np.ndarray                 # [F, 68] int32, 0 where a frame's mask is off
    mask: np.ndarray                 # [F, 68] bool
    fps: float = 25.0
    name: str = "dcsflow"
    version: str = "2.1"
    frame_numbers: np.ndarray | None = None   # [F] as written in the file
    high_level: dict[int, dict[int, list[int]]] = field(default_factory=dict)  # frame -> {1 or 2: fields}
    declared_frames: int | None = None       # the header's frame count

    def __post_init__(self):
        self.faps = np.asarray(self.faps, np.int32)
        self.mask = np.asarray(self.mask, bool)
        if self.mask.ndim == 1:
            self.mask = np.broadcast_to(self.mask, self.faps.shape).copy()
        if self.faps.shape != self.mask.shape or self.faps.ndim != 2 or self.faps.shape[1] != N_FAPS:
            raise ValueError(f"FAPs {self.faps.shape} and mask {self.mask.shape} must both be [frames, 68]")
        if self.frame_numbers is None:
            self.frame_numbers = np.arange(len(self.faps))

    def __len__(self) -> int:
        return len(self.faps)


def _lines(path: Path):
    with open(path, encoding="utf-8", errors="replace") as f:
        for no, raw in enumerate(f, 1):
            text = raw.strip()
            if text and not text.startswith("#"):
                yield no, text.split()


def _int(token: str, path: Path, no: int, what: str = "value") -> int:
    """A whole number of the file, or a real one rounded (Xface reads values with atof), in plain
    ASCII (``numbers.parse_float``) and within MAX_FAP_VALUE; FapFileError naming the line."""
    value = round(parsed(parse_float, token, FapFileError, f"{path}:{no}: {what}"))
    if abs(value) > MAX_FAP_VALUE:
        raise FapFileError(f"{path}:{no}: {what} {token} is out of range: at most {MAX_FAP_VALUE:,} either way")
    return value


def read(path: str | os.PathLike) -> FapStream:
    path = Path(path)
    if not path.is_file():
        raise FapFileError(f"{path}: no such FAP file")
    lines = _lines(path)
    try:
        no, header = next(lines)
    except StopIteration:
        raise FapFileError(f"{path}: empty FAP file (no header)") from None
    header_no = no
    if len(header) < 3:
        raise FapFileError(f"{path}:{no}: the header needs 'version name fps frames', got {' '.join(header)!r}")
    version, declared = header[0], _int(header[-1], path, no, "the frame count")
    if declared < 0:
        raise FapFileError(f"{path}:{no}: the frame count {declared} is negative")
    fps = parsed(parse_float, header[-2], FapFileError, f"{path}:{no}: the frame rate")
    if not 0 < fps <= MAX_FPS:
        raise FapFileError(f"{path}:{no}: the frame rate {header[-2]} must be above 0 and at most {MAX_FPS:g} fps")
    name = " ".join(header[1:-2])

    faps, masks, numbers, high = [], [], [], {}
    for no, mask_tokens in lines:
        if len(mask_tokens) not in (N_FAPS, N_FAPS + 1) or any(t not in ("0", "1") for t in mask_tokens):
            raise FapFileError(f"{path}:{no}: expected a mask of 68 entries of 0 or 1, got {len(mask_tokens)} "
                               f"entries{'' if all(t in ('0', '1') for t in mask_tokens) else ' with other values'}")
        mask = np.array([t == "1" for t in mask_tokens[:N_FAPS]])
        try:
            vno, values = next(lines)
        except StopIteration:
            raise FapFileError(f"{path}:{no}: a mask line without its value line") from None
        n_low = int(mask[2:].sum())
        extra = len(values) - 1 - n_low
        fields = _high_level_split(mask[0], mask[1], extra)
        if fields is None:
            raise FapFileError(f"{path}:{vno}: {len(values)} values for a mask with {int(mask.sum())} FAPs set "
                               f"(expected the frame number, then one value per FAP"
                               f"{', plus the viseme fields' if mask[0] else ''}"
                               f"{', plus the expression fields' if mask[1] else ''})")
        ints = [_int(values[0], path, vno, "the frame number")] + [_int(t, path, vno) for t in values[1:]]
        if ints[0] < 0:
            raise FapFileError(f"{path}:{vno}: the frame number {ints[0]} is negative")
        frame = np.zeros(N_FAPS, np.int32)
        k = 1
        for fap_index, n_fields in ((0, fields[0]), (1, fields[1])):
            if n_fields:
                high.setdefault(len(faps), {})[fap_index + 1] = ints[k:k + n_fields]
                k += n_fields
        frame[2:][mask[2:]] = ints[k:]
        numbers.append(ints[0])
        faps.append(frame)
        masks.append(mask)
    if not faps:
        raise FapFileError(f"{path}: no frames after the header")
    if len(faps) != declared:
        raise FapFileError(f"{path}:{header_no}: the header says {declared:,} frames, the file holds {len(faps):,} "
                           f"(a mask line and a value line a frame, the last ending at line {vno})")
    return FapStream(np.stack(faps), np.stack(masks), fps, name, version, np.array(numbers), high, declared)


def _high_level_split(viseme: bool, expression: bool, extra: int) -> tuple[int, int] | None:
    """How many fields FAP 1 and FAP 2 take, from how many extra values the line has."""
    for v in (VISEME_FIELDS if viseme else (0,)):
        for e in (EXPRESSION_FIELDS if expression else (0,)):
            if v + e == extra:
                return v, e
    return None


def write(path: str | os.PathLike, stream: FapStream) -> Path:
    """Write a FAP stream canonically; written atomically (a temporary file renamed into place)."""
    path = Path(path)
    name = "_".join(stream.name.split()) or "dcsflow"
    lines = [f"2.1 {name} {stream.fps:g} {len(stream)}"]
    for f in range(len(stream)):
        mask = stream.mask[f].copy()
        mask[:2] = False
        lines.append(" ".join("1" if m else "0" for m in mask))
        lines.append(" ".join([str(f)] + [str(int(v)) for v in stream.faps[f][mask]]))
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)
    return path
