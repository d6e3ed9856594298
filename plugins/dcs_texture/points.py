"""Points on a mesh's surface (an atlas's texels, or the vertices themselves) in blocks of
neighbouring points, so that a camera's work can skip the blocks it cannot see.

A block is a run of consecutive points; the points' order makes each block a small patch of the
surface (an atlas orders its texels by square blocks of the texture). A camera that faces none of
the vertices a block draws on sees nothing of it: each camera's points are the runs of blocks
that touch a vertex it faces, and what it gives is added back run by run, with no gathering.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow import lazy_import

sparse = lazy_import("scipy.sparse")

BLOCK = 4096  # points a block of points in their own order holds, where nothing else sets the blocks


@dataclass(frozen=True)
class SurfacePoints:
    """N points on a mesh's surface in B blocks."""
    interpolate: object    # scipy CSR [N, V]: per-vertex values to the points
    starts: np.ndarray     # [B + 1] each block's first point, then N
    touches: object        # scipy CSR [B, V]: the vertices each block's points draw on

    @property
    def n(self) -> int:
        return self.interpolate.shape[0]


def surface_points(interpolate, starts: np.ndarray | None = None) -> SurfacePoints:
    """The points an interpolation matrix (CSR [N, V]) makes, in the blocks that begin at
    ``starts`` (default: every ``BLOCK`` points)."""
    n = interpolate.shape[0]
    starts = np.arange(0, n, BLOCK) if starts is None else np.asarray(starts)
    starts = np.append(starts[starts < n], n).astype(np.int64)
    block_of = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
    members = sparse.csr_matrix((np.ones(n, np.float32), (block_of, np.arange(n))), shape=(len(starts) - 1, n))
    touches = (members @ abs(interpolate)).tocsr()
    touches.data[:] = 1.0
    return SurfacePoints(interpolate, starts, touches)


@dataclass(frozen=True)
class Runs:
    """Some of the points, as runs of consecutive ones: run r is points ``begin[r]`` to
    ``end[r]`` (exclusive), at ``offset[r]`` in arrays of just these points."""
    begin: np.ndarray
    end: np.ndarray
    offset: np.ndarray

    def rows(self, values: np.ndarray) -> np.ndarray:
        """An array's rows [n, ...] at these points (contiguous slices, no fancy indexing)."""
        if not len(self.begin):
            return values[:0]
        return np.concatenate([values[a:b] for a, b in zip(self.begin, self.end)])

    def every(self, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The points whose index is a multiple of ``step``: their places among these points and
        their indices over ``step``."""
        first = self.begin + (-self.begin) % step
        mine = [np.arange(f - a + o, b - a + o, step) for a, b, o, f in zip(self.begin, self.end, self.offset, first)]
        if not mine:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        places = np.concatenate(mine)
        return places, (np.concatenate([np.arange(f, b, step) for f, b in zip(first, self.end)]) // step)


def runs_touching(points: SurfacePoints, vertex_mask: np.ndarray) -> Runs:
    """The runs of blocks whose points draw on a vertex in the mask [V] bool."""
    blocks = np.flatnonzero(points.touches @ vertex_mask.astype(np.float32))
    if not len(blocks):
        return Runs(*(np.zeros(0, np.int64) for _ in range(3)))
    first = np.concatenate([[0], np.flatnonzero(np.diff(blocks) > 1) + 1])
    last = np.concatenate([first[1:] - 1, [len(blocks) - 1]])
    begin, end = points.starts[blocks[first]], points.starts[blocks[last] + 1]
    offset = np.concatenate([[0], np.cumsum(end - begin)[:-1]])
    return Runs(begin, end, offset)
