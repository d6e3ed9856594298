"""The take store: one Zarr v3 store per take (docs/store.md describes the layout).

::

    NAME.dcs/
      zarr.json                      root group, attrs {"dcsflow_store": 1, "frame_chunk": 25}
      nodes/<node>/<port>            dense per-frame output [F, ...], chunked along frames
      nodes/<node>/<port>/c000003/   ragged output of frame chunk 3: <field> flat [N, ...] and
                                     <field>_offsets [frames + 1] (CSR)
      nodes/<node>/<port>            static output: an array, a group of arrays, or a group whose
                                     attrs hold a JSON value
      _dcsflow/                      engine files outside Zarr: manifest/, journal.jsonl, lock

Every chunk is zstd-compressed and carries a CRC32C checksum, so a damaged chunk fails to read.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import zarr
import zarr.codecs as zc

from . import digest
from .errors import StoreError
from .node import FrameSpec

STORE_VERSION = 1
_STORAGE_CHUNK_BYTES = 8 << 20


def _codecs():
    return [zc.ZstdCodec(level=1), zc.Crc32cCodec()]


def local_path(location: str) -> Path:
    """The local folder of a store location (a path or a file:// URL)."""
    if location.startswith("file://"):
        location = location[len("file://"):]
    if "://" in location:
        raise StoreError(f"store location {location!r}: only local paths are supported for now")
    return Path(location)


def storage_chunk(frame_chunk: int, frame_bytes: int) -> int:
    """Frames per Zarr chunk: a divisor of the work-item chunk, at most about 8 MB a chunk.

    A divisor keeps every Zarr chunk inside one work item's frames, so two items never write the
    same Zarr chunk.
    """
    best = 1
    for d in range(1, frame_chunk + 1):
        if frame_chunk % d == 0 and d * max(frame_bytes, 1) <= _STORAGE_CHUNK_BYTES:
            best = d
    return best


def static_kind(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return "array"
    if isinstance(value, dict) and value and all(isinstance(v, np.ndarray) for v in value.values()):
        return "arrays"
    return "json"


def static_digest(value: Any) -> bytes:
    kind = static_kind(value)
    if kind == "array":
        return digest.of_array(value)
    if kind == "arrays":
        return digest.of_record(value)
    return digest.of_json(value)


class Store:
    """A take store opened for reading and writing node outputs."""

    def __init__(self, location: str, root: zarr.Group):
        self.location = location
        self.root = root
        self.path = local_path(location)
        self.frame_chunk: int = int(root.attrs["frame_chunk"])

    # -------------------------------------------------------------- opening

    @classmethod
    def create_or_open(cls, location: str, frame_chunk: int) -> "Store":
        path = local_path(location)
        if (path / "zarr.json").exists():
            store = cls.open(location)
            if store.frame_chunk != frame_chunk:
                raise StoreError(f"store {location} was made with frame_chunk {store.frame_chunk}, the graph "
                                 f"asks for {frame_chunk}: use another --store")
            return store
        if path.exists() and any(path.iterdir()):
            raise StoreError(f"{location} exists and is not a dcsflow store: refusing to write into it")
        root = zarr.open_group(str(path), mode="w", attributes={"dcsflow_store": STORE_VERSION, "frame_chunk": frame_chunk})
        (path / "_dcsflow").mkdir(exist_ok=True)
        return cls(location, root)

    @classmethod
    def open(cls, location: str, mode: str = "r+") -> "Store":
        path = local_path(location)
        if not (path / "zarr.json").exists():
            raise StoreError(f"{location} is not a dcsflow store (no zarr.json)")
        try:
            root = zarr.open_group(str(path), mode=mode)
        except Exception as e:
            raise StoreError(f"cannot open store {location}: {e}") from e
        if root.attrs.get("dcsflow_store") != STORE_VERSION:
            raise StoreError(f"{location} is not a dcsflow store of version {STORE_VERSION}")
        return cls(location, root)

    @property
    def engine_dir(self) -> Path:
        d = self.path / "_dcsflow"
        d.mkdir(exist_ok=True)
        return d

    @staticmethod
    def key(node: str, port: str) -> str:
        return f"nodes/{node}/{port}"

    # -------------------------------------------------------------- dense per-frame arrays

    def ensure_frames(self, node: str, port: str, spec: FrameSpec) -> bool:
        """Create or resize the array of a dense output; True if it had to be made anew."""
        key = self.key(node, port)
        shape = (spec.n_frames, *spec.frame_shape)
        frame_bytes = int(np.prod(spec.frame_shape, dtype=np.int64)) * np.dtype(spec.dtype).itemsize
        chunks = (storage_chunk(self.frame_chunk, frame_bytes), *spec.frame_shape)
        try:
            arr = self.root[key]
        except KeyError:
            arr = None
        if isinstance(arr, zarr.Array) and arr.dtype == np.dtype(spec.dtype) and arr.shape[1:] == shape[1:] \
                and arr.chunks == chunks:
            if arr.shape != shape:
                arr.resize(shape)
            return False
        if arr is not None:
            del self.root[key]
        self.root.create_array(key, shape=shape, chunks=chunks, dtype=spec.dtype, compressors=_codecs(),
                               fill_value=0, overwrite=True)
        return True

    def write_frames(self, node: str, port: str, start: int, data: np.ndarray) -> None:
        arr = self.root[self.key(node, port)]
        arr[start:start + len(data)] = data

    def read_frames(self, node: str, port: str, frames: range) -> np.ndarray:
        arr = self.root[self.key(node, port)]
        return arr[frames.start:frames.stop]

    # -------------------------------------------------------------- ragged per-frame data

    def ragged_chunk_key(self, node: str, port: str, chunk: int) -> str:
        return f"{self.key(node, port)}/c{chunk:06d}"

    def ensure_ragged(self, node: str, port: str) -> bool:
        key = self.key(node, port)
        try:
            g = self.root[key]
        except KeyError:
            g = None
        if isinstance(g, zarr.Group) and g.attrs.get("dcsflow_layout") == "ragged":
            return False
        if g is not None:
            del self.root[key]
        self.root.create_group(key, attributes={"dcsflow_layout": "ragged"})
        return True

    def write_ragged(self, node: str, port: str, chunk: int, frames: list[dict[str, np.ndarray]],
                     fields) -> None:
        """Write one frame chunk of ragged data: per field, all frames flat plus offsets."""
        g = self.root.create_group(self.ragged_chunk_key(node, port, chunk), overwrite=True,
                                   attributes={"frames": len(frames)})
        for f in fields:
            parts = [np.asarray(fr[f.name], dtype=f.dtype).reshape((-1, *f.shape)) for fr in frames]
            offsets = np.zeros(len(parts) + 1, dtype=np.int64)
            offsets[1:] = np.cumsum([len(p) for p in parts])
            flat = np.concatenate(parts) if parts else np.zeros((0, *f.shape), f.dtype)
            a = g.create_array(f.name, shape=flat.shape, chunks=(max(len(flat), 1), *f.shape), dtype=f.dtype,
                               compressors=_codecs(), fill_value=0)
            a[...] = flat
            o = g.create_array(f"{f.name}_offsets", shape=offsets.shape, chunks=offsets.shape, dtype="int64",
                               compressors=_codecs(), fill_value=0)
            o[...] = offsets

    def read_ragged(self, node: str, port: str, frames: range, fields) -> list[dict[str, np.ndarray]]:
        out = []
        fc = self.frame_chunk
        for chunk in range(frames.start // fc, (frames.stop - 1) // fc + 1 if len(frames) else 0):
            g = self.root[self.ragged_chunk_key(node, port, chunk)]
            lo, hi = max(frames.start, chunk * fc) - chunk * fc, min(frames.stop, (chunk + 1) * fc) - chunk * fc
            cols = {}
            for f in fields:
                offsets = g[f"{f.name}_offsets"][...]
                flat = g[f.name][offsets[lo]:offsets[hi]]
                cols[f.name] = (offsets[lo:hi + 1] - offsets[lo], flat)
            for i in range(hi - lo):
                out.append({name: flat[off[i]:off[i + 1]] for name, (off, flat) in cols.items()})
        return out

    # -------------------------------------------------------------- static values

    def write_static(self, node: str, port: str, value: Any) -> None:
        key = self.key(node, port)
        kind = static_kind(value)
        if kind == "array":
            a = self.root.create_array(key, shape=value.shape, chunks=value.shape or None, dtype=value.dtype,
                                       compressors=_codecs(), fill_value=0, overwrite=True,
                                       attributes={"dcsflow_static": "array"})
            a[...] = value
        elif kind == "arrays":
            g = self.root.create_group(key, overwrite=True, attributes={"dcsflow_static": "arrays"})
            for name, arr in value.items():
                a = g.create_array(name, shape=arr.shape, chunks=arr.shape or None, dtype=arr.dtype,
                                   compressors=_codecs(), fill_value=0)
                a[...] = arr
        else:
            self.root.create_group(key, overwrite=True, attributes={"dcsflow_static": "json", "value": value})

    def read_static(self, node: str, port: str) -> Any:
        obj = self.root[self.key(node, port)]
        kind = obj.attrs.get("dcsflow_static")
        if kind == "array":
            return obj[...]
        if kind == "arrays":
            return {name: a[...] for name, a in obj.arrays()}
        return obj.attrs["value"]

    def drop_node(self, node: str) -> None:
        try:
            del self.root[f"nodes/{node}"]
        except KeyError:
            pass


def remove(location: str) -> None:
    shutil.rmtree(local_path(location), ignore_errors=True)
