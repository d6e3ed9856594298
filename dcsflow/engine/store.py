"""The take store: one Zarr v3 store per take (docs/store.md describes the layout).

::

    NAME.dcs/
      zarr.json                      root group, attrs {"dcsflow_store": 1, "frame_chunk": 25}
      nodes/<node>/<port>            dense per-frame output [F, ...], chunked along frames
      nodes/<node>/<port>/c000003/   ragged output of frame chunk 3: <field> flat [N, ...] per
                                     field, offsets [fields, frames + 1] (CSR)
      nodes/<node>/<port>            static output: an array, a group of arrays, or a group whose
                                     attrs hold a JSON value
      _dcsflow/                      engine files outside Zarr: manifest/, journal, lock

The store sits in a local folder or at a URL (dcsflow.engine.folder): Zarr reaches a URL through
its fsspec store. How each array is encoded (compression, checksums, fixed-point precision): dcsflow.engine.codecs.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from typing import Any

import numpy as np
import zarr
from zarr.core.group import GroupMetadata
from zarr.core.metadata.v3 import ArrayV3Metadata

from . import digest
from .codecs import encoding, make_numcodecs
from .errors import StoreError
from .folder import reached
from .node import FrameSpec

STORE_VERSION = 1
_STORAGE_CHUNK_BYTES = 8 << 20
#: rows of a ragged field's Zarr chunk at the least: pcodec compresses fewer less well
_RAGGED_ROWS = 65536


def _zarr_store(folder, mode: str):
    """What Zarr opens for a store's folder: the local folder, or Zarr's fsspec store at its URL."""
    if folder.local is not None:
        return str(folder.local)
    from zarr.storage import FsspecStore
    return FsspecStore.from_url(folder.url, storage_options={"use_listings_cache": False}, read_only=mode == "r")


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


def ragged_chunks(rows: int, frames: int) -> tuple[int, int | None]:
    """Rows per Zarr chunk of a ragged field holding ``rows`` for ``frames`` frames, and rows per
    shard (None: no shard). About one frame's rows a chunk (at least ``_RAGGED_ROWS``), all in one
    shard, so that reading one frame decodes a chunk or two, not every frame of the frame chunk,
    and the field is still one file; one chunk when that holds it all."""
    inner = max(_RAGGED_ROWS, -(-rows // max(frames, 1)))
    if inner >= rows:
        return max(rows, 1), None
    return inner, -(-rows // inner) * inner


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


def _frame_attributes(spec: FrameSpec) -> dict:
    """What a dense array's attributes say of it: its labels and, where known, its frame rate."""
    return {"labels": list(spec.labels)} | ({"fps": spec.fps} if spec.fps else {})


class Store:
    """A take store opened for reading and writing node outputs."""

    def __init__(self, location: str, root: zarr.Group, files):
        self.location = location
        self.root = root
        self.files = files
        self.frame_chunk: int = int(root.attrs["frame_chunk"])
        self._arrays: dict[str, tuple[tuple, zarr.Array]] = {}

    def _array(self, key: str) -> zarr.Array:
        """An array handle, reused while its metadata file is unchanged (opening one costs about
        a millisecond locally; a stat costs microseconds, and Zarr replaces metadata files
        whole)."""
        stamp = self.files.stamp(f"{key}/zarr.json")
        if stamp is None:
            raise KeyError(key)
        hit = self._arrays.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
        arr = self.root[key]
        self._arrays[key] = (stamp, arr)
        return arr

    # -------------------------------------------------------------- opening

    @classmethod
    def create_or_open(cls, location: str, frame_chunk: int) -> "Store":
        folder, found = _found(location)
        if found:
            store = cls._opened(location, folder, "r+")
            if store.frame_chunk != frame_chunk:
                raise StoreError(f"store {location} was made with frame_chunk {store.frame_chunk}, the graph "
                                 f"asks for {frame_chunk}: use another --store")
            return store
        root = zarr.open_group(_zarr_store(folder, "w"), mode="w",
                               attributes={"dcsflow_store": STORE_VERSION, "frame_chunk": frame_chunk})
        return cls(location, root, folder)

    @classmethod
    def open(cls, location: str, mode: str = "r+") -> "Store":
        folder = reached(location)
        if not folder.exists("zarr.json"):
            raise StoreError(f"{location} is not a dcsflow store (no zarr.json)")
        return cls._opened(location, folder, mode)

    @classmethod
    def existing(cls, location: str, mode: str = "r+") -> "Store | None":
        """The store at a location, or None where none is there yet (nothing, or an empty folder);
        StoreError where the location holds something else."""
        folder, found = _found(location)
        return cls._opened(location, folder, mode) if found else None

    @classmethod
    def _opened(cls, location: str, folder, mode: str) -> "Store":
        try:
            root = zarr.open_group(_zarr_store(folder, mode), mode=mode)
        except Exception as e:
            raise StoreError(f"cannot open store {location}: {e}") from e
        if root.attrs.get("dcsflow_store") != STORE_VERSION:
            raise StoreError(f"{location} is not a dcsflow store of version {STORE_VERSION}")
        return cls(location, root, folder)

    @property
    def engine_dir(self):
        """The folder of the engine's own files (dcsflow.engine.folder)."""
        return self.files.child("_dcsflow")

    @staticmethod
    def key(node: str, port: str) -> str:
        return f"nodes/{node}/{port}"

    # -------------------------------------------------------------- metadata

    def _groups_above(self, node: str) -> list[str]:
        """The metadata files of the plain groups an output sits in: nodes/ and nodes/<node>/."""
        return ["nodes/zarr.json", f"nodes/{node}/zarr.json"]

    def damaged_metadata(self, node: str, port: str) -> str | None:
        """Why an output's Zarr metadata cannot be trusted (a zarr.json, its own or of the groups
        it sits in, that is not UTF-8 JSON of a Zarr v3 node, or that Zarr refuses), or None; a
        missing output is not damaged."""
        key = self.key(node, port)
        inside = sorted(f"{key}/{name}" for name in self.files.below(key) if name.rsplit("/", 1)[-1] == "zarr.json")
        if not inside and not self.files.exists(key):
            return None
        for meta in self._groups_above(node) + inside:
            why = _metadata_problem(self.files, meta)
            if why:
                return f"{meta} {why}"
        try:
            self.root[self.key(node, port)]
        except Exception as e:  # noqa: BLE001 - whatever Zarr finds wrong in its own metadata
            return f"{self.key(node, port)}/zarr.json is refused by Zarr ({type(e).__name__}: {e})"
        return None

    def mend_groups(self, node: str, damaged: bool = False) -> list[str]:
        """Write anew the metadata of the plain groups above a node's outputs (they hold nothing
        but "this is a group") where it is missing from a folder that is there (a run killed
        while Zarr made an output, which writes the array's metadata before its groups'), and with
        ``damaged`` where it is damaged: the damaged files mended."""
        mended = []
        for meta in self._groups_above(node):
            why = _metadata_problem(self.files, meta)
            if why == "is missing":
                if not self.files.child(meta.rsplit("/", 1)[0]).empty():
                    self.files.write(meta, json.dumps(GROUP_METADATA, indent=2).encode())
            elif why and damaged:
                self.files.write(meta, json.dumps(GROUP_METADATA, indent=2).encode())
                mended.append(meta)
        return mended

    def drop_output(self, node: str, port: str) -> None:
        """Delete an output whole (its metadata is damaged): the driver makes it anew."""
        self.files.remove(self.key(node, port))
        self._arrays = {k: v for k, v in self._arrays.items() if not k.startswith(self.key(node, port))}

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
            attributes = _frame_attributes(spec)
            if {k: arr.attrs.get(k) for k in ("labels", "fps")} != {k: attributes.get(k) for k in ("labels", "fps")}:
                arr.attrs.update(attributes)
                if spec.fps is None:
                    arr.attrs.pop("fps", None)
            return False
        if arr is not None:
            del self.root[key]
        self.root.create_array(key, shape=shape, chunks=chunks, dtype=spec.dtype, fill_value=0, overwrite=True,
                               attributes=_frame_attributes(spec), **encoding(spec.dtype, spec.step, chunks))
        return True

    def stored_bytes(self, node: str) -> int:
        """The bytes a node's outputs take on disk: its arrays' chunks and metadata, dense, ragged
        and static alike (0 for a node not in the store)."""
        return sum(self.files.sizes(f"nodes/{node}").values())

    def labels(self, node: str, port: str) -> tuple[str, ...]:
        """The names of the first frame dimension of a dense output (landmark ids), or ()."""
        return tuple(self._array(self.key(node, port)).attrs.get("labels", ()))

    def rate(self, node: str, port: str) -> float | None:
        """The frame rate of a dense output, where its source gave one."""
        return self._array(self.key(node, port)).attrs.get("fps")

    def write_frames(self, node: str, port: str, start: int, data: np.ndarray) -> None:
        self._array(self.key(node, port))[start:start + len(data)] = data

    def read_frames(self, node: str, port: str, frames: range) -> np.ndarray:
        self._refuse_dropped(node, port, frames)
        with _reading(self, node, port, frames):
            return self._array(self.key(node, port))[frames.start:frames.stop]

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
        """Write one frame chunk of ragged data: per field all frames flat (``ragged_chunks``), and
        one ``offsets`` array [fields, frames + 1] whose row i gives field i's frame boundaries (CSR)."""
        g = self.root.create_group(self.ragged_chunk_key(node, port, chunk), overwrite=True,
                                   attributes={"frames": len(frames), "fields": [f.name for f in fields]})
        offsets = np.zeros((len(fields), len(frames) + 1), dtype=np.int64)
        for i, f in enumerate(fields):
            parts = [np.asarray(fr[f.name], dtype=f.dtype).reshape((-1, *f.shape)) for fr in frames]
            offsets[i, 1:] = np.cumsum([len(p) for p in parts])
            flat = np.concatenate(parts) if parts else np.zeros((0, *f.shape), f.dtype)
            rows, shard = ragged_chunks(len(flat), len(frames))
            chunks = (rows, *f.shape)
            a = g.create_array(f.name, shape=flat.shape, chunks=chunks, shards=shard and (shard, *f.shape),
                               dtype=f.dtype, fill_value=0, **encoding(f.dtype, f.step, chunks))
            if flat.size:
                a[...] = flat
        o = g.create_array("offsets", shape=offsets.shape, chunks=offsets.shape, dtype="int64", fill_value=0,
                           **encoding("int64", None, offsets.shape))
        o[...] = offsets

    def read_ragged(self, node: str, port: str, frames: range, fields) -> list[dict[str, np.ndarray]]:
        self._refuse_dropped(node, port, frames)
        with _reading(self, node, port, frames):
            return self._read_ragged(node, port, frames, fields)

    def _read_ragged(self, node: str, port: str, frames: range, fields) -> list[dict[str, np.ndarray]]:
        out = []
        fc = self.frame_chunk
        for chunk in range(frames.start // fc, (frames.stop - 1) // fc + 1 if len(frames) else 0):
            key = self.ragged_chunk_key(node, port, chunk)
            offsets = self._array(f"{key}/offsets")[...]
            lo, hi = max(frames.start, chunk * fc) - chunk * fc, min(frames.stop, (chunk + 1) * fc) - chunk * fc
            cols = {}
            for i, f in enumerate(fields):
                off = offsets[i]
                flat = self._array(f"{key}/{f.name}")[off[lo]:off[hi]] if off[hi] > off[lo] else \
                    np.zeros((0, *f.shape), f.dtype)
                cols[f.name] = (off[lo:hi + 1] - off[lo], flat)
            for j in range(hi - lo):
                out.append({name: flat[off[j]:off[j + 1]] for name, (off, flat) in cols.items()})
        return out

    # -------------------------------------------------------------- dropped intermediates

    def dropped(self, node: str, port: str) -> list[tuple[int, int]]:
        """The frame spans [a, b) of a per-frame output whose data was dropped (``keep: false``),
        as its attribute ``dcsflow_dropped`` lists them."""
        try:
            spans = self._array(self.key(node, port)).attrs.get("dcsflow_dropped", [])
        except KeyError:
            return []
        return [(a, b) for a, b in spans]

    def drop_frames(self, node: str, port: str, a: int, b: int) -> None:
        """Drop frames [a, b) of a per-frame output (whole Zarr chunks: the frames of work items).
        The attribute says so first, so a crash between the two leaves data marked dropped, which
        is recomputed when read, never data that reads as zeros."""
        key = self.key(node, port)
        obj = self._array(key)
        obj.attrs["dcsflow_dropped"] = [list(s) for s in _merged(self.dropped(node, port) + [(a, b)])]
        if isinstance(obj, zarr.Array):
            per = obj.chunks[0]
            doomed = [f"{key}/c/{k}" for k in range(a // per, -(-b // per))]
        else:
            fc = self.frame_chunk
            doomed = [self.ragged_chunk_key(node, port, k) for k in range(a // fc, -(-b // fc))]
        for name in doomed:  # a chunk folder, or the chunk file of a one-dimensional array
            self.files.remove(name)
        self._arrays = {k: v for k, v in self._arrays.items() if not k.startswith(f"{key}/c")}

    def restored(self, node: str, port: str, a: int, b: int) -> None:
        """Frames [a, b) of a dropped output were written again."""
        left = [(x, y) for s in self.dropped(node, port) for x, y in _minus(s, (a, b))]
        obj = self._array(self.key(node, port))
        if left:
            obj.attrs["dcsflow_dropped"] = [list(s) for s in left]
        elif "dcsflow_dropped" in obj.attrs:
            del obj.attrs["dcsflow_dropped"]

    def _refuse_dropped(self, node: str, port: str, frames: range) -> None:
        for a, b in self.dropped(node, port):
            if a < frames.stop and frames.start < b:
                raise StoreError(f"{self.location}: node '{node}' output '{port}', frames {max(a, frames.start)}-"
                                 f"{min(b, frames.stop) - 1}: dropped (the graph keeps it only while it is needed: "
                                 "keep: false); a run that needs it computes it again")

    # -------------------------------------------------------------- static values

    def write_static(self, node: str, port: str, value: Any) -> None:
        key = self.key(node, port)
        kind = static_kind(value)
        if kind == "array":
            a = self.root.create_array(key, shape=value.shape, chunks=value.shape or None, dtype=value.dtype,
                                       fill_value=0, overwrite=True, attributes={"dcsflow_static": "array"},
                                       **encoding(value.dtype, None, value.shape))
            a[...] = value
        elif kind == "arrays":
            g = self.root.create_group(key, overwrite=True, attributes={"dcsflow_static": "arrays"})
            for name, arr in value.items():
                a = g.create_array(name, shape=arr.shape, chunks=arr.shape or None, dtype=arr.dtype, fill_value=0,
                                   **encoding(arr.dtype, None, arr.shape))
                a[...] = arr
        else:
            self.root.create_group(key, overwrite=True, attributes={"dcsflow_static": "json", "value": value})

    def read_static(self, node: str, port: str) -> Any:
        with _reading(self, node, port, None):
            return self._read_static(node, port)

    def _read_static(self, node: str, port: str) -> Any:
        obj = self.root[self.key(node, port)]
        kind = obj.attrs.get("dcsflow_static")
        if kind == "array":
            return obj[...]
        if kind == "arrays":
            return {name: a[...] for name, a in obj.arrays()}
        return obj.attrs["value"]


def _found(location: str) -> tuple:
    """The folder of a location, reached, and whether a store is in it; StoreError where it holds
    something else (files that are not a store's), which no run may write into."""
    folder = reached(location)
    if folder.exists("zarr.json"):
        return folder, True
    if not folder.empty():
        raise StoreError(f"{location} exists and is not a dcsflow store: refusing to write into it")
    return folder, False


#: the metadata of a plain Zarr v3 group, which is all the groups above a node's outputs hold
GROUP_METADATA = {"attributes": {}, "zarr_format": 3, "node_type": "group"}


def _metadata_problem(files, meta: str) -> str | None:
    try:
        doc = json.loads(files.read(meta).decode("utf-8"))
    except FileNotFoundError:
        return "is missing"
    except (OSError, ValueError) as e:
        return f"is damaged ({type(e).__name__}: {e})"
    if not (isinstance(doc, dict) and doc.get("zarr_format") == 3 and doc.get("node_type") in ("array", "group")):
        return "is not the metadata of a Zarr v3 array or group"
    try:  # Zarr's own reading of it
        if doc["node_type"] == "array":
            make_numcodecs(ArrayV3Metadata.from_dict(doc).codecs)
        else:
            GroupMetadata.from_dict(doc)
    except Exception as e:  # noqa: BLE001 - whatever Zarr finds wrong in its own metadata
        return f"is refused by Zarr ({type(e).__name__}: {e})"
    return None


def _merged(spans: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out: list[list[int]] = []
    for a, b in sorted(spans):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def _minus(span: tuple[int, int], cut: tuple[int, int]) -> list[tuple[int, int]]:
    (a, b), (c, d) = span, cut
    return [(x, y) for x, y in ((a, min(b, c)), (max(a, d), b)) if x < y]


@contextmanager
def _reading(store: Store, node: str, port: str, frames: range | None):
    """A chunk that fails its checksum or does not decode: a StoreError naming what is damaged."""
    try:
        yield
    except (ValueError, TypeError, RuntimeError, OSError) as e:
        where = "its static value" if frames is None else f"frames {frames.start}-{frames.stop - 1}"
        raise StoreError(f"{store.location}: node '{node}' output '{port}', {where}: damaged in the store "
                         f"({type(e).__name__}: {e}); `dcsflow run GRAPH --repair` recomputes it") from e
