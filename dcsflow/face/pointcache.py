"""Point cache files: 3ds Max's PC2 and LightWave's MDD, written a block of frames at a time.

PC2 (little-endian): the 12 bytes "POINTCACHE2\\0", int32 version 1, int32 points, float32 first
frame, float32 frames between samples (1), int32 samples; then float32 x, y, z per point, sample
after sample.

MDD (big-endian): int32 frames, int32 points, float32 time of each frame in seconds; then float32
x, y, z per point, frame after frame.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

PC2_MAGIC = b"POINTCACHE2\x00"


class PointCacheError(ValueError):
    """A point cache file that cannot be read; the message names the file."""


class _Writer:
    """Frames of ``points`` points appended block by block after a header, in a fixed byte order."""

    kind, dtype = "", ""

    def __init__(self, path: Path, points: int, frames: int, header: bytes):
        self.f = open(path, "wb")
        self.f.write(header)
        self.points, self.left = points, frames

    def write(self, block: np.ndarray) -> None:
        block = np.asarray(block)
        if block.ndim != 3 or block.shape[1:] != (self.points, 3) or len(block) > self.left:
            raise ValueError(f"a {self.kind} block of shape {block.shape}: expected [<= {self.left}, {self.points}, 3]")
        self.f.write(block.astype(self.dtype).tobytes())
        self.left -= len(block)

    def abandon(self) -> None:
        """Close without checking: the file is incomplete and will not be used."""
        self.f.close()

    def close(self) -> None:
        self.f.close()
        if self.left:
            raise ValueError(f"{self.kind} file closed {self.left} frames short")


class PC2Writer(_Writer):
    kind, dtype = "PC2", "<f4"

    def __init__(self, path: Path, points: int, frames: int, start_frame: float = 0.0):
        super().__init__(path, points, frames, PC2_MAGIC + struct.pack("<iiffi", 1, points, float(start_frame), 1.0,
                                                                        frames))


class MDDWriter(_Writer):
    kind, dtype = "MDD", ">f4"

    def __init__(self, path: Path, points: int, frames: int, fps: float):
        super().__init__(path, points, frames,
                         struct.pack(">ii", frames, points) + (np.arange(frames) / fps).astype(">f4").tobytes())


def write_blocks(open_writer, blocks) -> None:
    """Write blocks of frames [n, P, 3] through a writer that ``open_writer(points)`` opens on the
    first block; a failure on the way closes the file unchecked (it is never used) and re-raises."""
    writer = None
    try:
        for block in blocks:
            if writer is None:
                writer = open_writer(block.shape[1])
            writer.write(block)
    except BaseException:
        if writer is not None:
            writer.abandon()
        raise
    if writer is not None:
        writer.close()


def read_pc2(path: Path) -> tuple[np.ndarray, float, float]:
    """Samples [S, P, 3] float32, the first frame and the frames between samples."""
    data = Path(path).read_bytes()
    if data[:12] != PC2_MAGIC or len(data) < 32:
        raise PointCacheError(f"{path}: not a PC2 file (no POINTCACHE2 header)")
    version, points, start, rate, samples = struct.unpack("<iiffi", data[12:32])
    if version != 1 or len(data) != 32 + samples * points * 12:
        raise PointCacheError(f"{path}: version {version}, {samples} samples of {points} points do not fit "
                              f"its {len(data)} bytes")
    return np.frombuffer(data, "<f4", offset=32).reshape(samples, points, 3), start, rate


def read_mdd(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Frames [F, P, 3] float32 and their times in seconds [F]."""
    data = Path(path).read_bytes()
    if len(data) < 8:
        raise PointCacheError(f"{path}: too short for an MDD file")
    frames, points = struct.unpack(">ii", data[:8])
    if frames < 0 or points < 0 or len(data) != 8 + 4 * frames + frames * points * 12:
        raise PointCacheError(f"{path}: {frames} frames of {points} points do not fit its {len(data)} bytes")
    times = np.frombuffer(data, ">f4", count=frames, offset=8)
    return np.frombuffer(data, ">f4", offset=8 + 4 * frames).reshape(frames, points, 3), times
