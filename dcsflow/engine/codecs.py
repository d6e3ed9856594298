"""How the store encodes an array: lossless compression, and fixed-point precision where a port
type allows it.

Numbers wider than a byte (positions, normals, depth, face indices, offsets) are compressed by
pcodec, which codes each value as a small step from the ones before it: neighbouring points of a
depth map, a mesh's vertices in order and a face's corners lie close together, which a general
compressor does not see. An array whose last axis holds a few components (a point's x, y and z,
a face's corners) is written components first (``ComponentsFirst``), so that pcodec steps from x
to x, not from x to y. Images of bytes (camera images, texture atlases: the last two axes, or
three with a colour axis of 3 or 4, at least ``IMAGE_SIDE`` pixels each way) are coded as lossless
JPEG-LS (``ImagesJpegLs``, imagecodecs' CharLS), which predicts each pixel from its neighbours;
other bytes (colours per point, masks) are byte-shuffled and zstd-compressed (Blosc). Every chunk
carries a CRC32C checksum, so a damaged chunk fails to read.

A port type may give a float output or field a ``step``: the store keeps its values as integer
multiples of that step (numcodecs' FixedScaleOffset, 32-bit), which zarr turns back into floats on
reading. The step bounds what is lost (half a step) and drops the noise bits a float carries below
any precision its data has, which no lossless codec can compress. The engine rounds an output the
same way before it digests it (``kept``). Such a port type declares the values its data can take
and what the store does with others (dcsflow.engine.bounds): an output is brought within them
first (``kept_within``), so nothing it writes wraps; values that are not finite or do not fit 32
bits at the step reach ``kept`` only without bounds, and are an error there too.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numcodecs
import numpy as np
import zarr.codecs as zc
import zarr.registry
from zarr.abc.codec import ArrayArrayCodec, ArrayBytesCodec
from zarr.codecs.numcodecs import PCodec
from zarr.core.array_spec import ArraySpec

from .bounds import LIMIT, STORED_DTYPE, Bounds, bounded

# zarr-python warns each time it builds a numcodecs codec, on writing and on every read of the
# metadata: that they are zarr-python's own, outside the v3 spec, is known and accepted here
warnings.filterwarnings("ignore", message="Numcodecs codecs are not in the Zarr version 3 specification")

#: an array whose last axis is at most this long holds components (of a point, a face, a colour)
COMPONENTS = 4
#: the dtypes pcodec codes (it has no 8-bit ones)
_PCODEC_KINDS = {np.dtype(t) for t in ("int16", "int32", "int64", "uint16", "uint32", "uint64",
                                       "float16", "float32", "float64")}


class _Unconfigured:
    """A codec of dcsflow's with nothing to configure: its metadata is its name."""

    name: ClassVar[str]

    @classmethod
    def from_dict(cls, data: dict):
        return cls()

    def to_dict(self) -> dict:
        return {"name": self.name}


@dataclass(frozen=True)
class ComponentsFirst(_Unconfigured, ArrayArrayCodec):
    """Moves a chunk's last axis to the front, contiguous ([N, 3] -> [3, N]), and back on reading.

    zarr's own transpose codec hands on a view, which numcodecs' codecs flatten in memory order,
    undoing it: this one copies."""

    name = "dcsflow.components_first"
    is_fixed_size = True

    def resolve_metadata(self, chunk_spec: ArraySpec) -> ArraySpec:
        shape = chunk_spec.shape
        return ArraySpec(shape=(shape[-1], *shape[:-1]), dtype=chunk_spec.dtype, fill_value=chunk_spec.fill_value,
                         config=chunk_spec.config, prototype=chunk_spec.prototype)

    def compute_encoded_size(self, input_byte_length: int, chunk_spec: ArraySpec) -> int:
        return input_byte_length

    async def _encode_single(self, chunk_array, chunk_spec: ArraySpec):
        moved = np.ascontiguousarray(np.moveaxis(chunk_array.as_numpy_array(), -1, 0))
        return chunk_spec.prototype.nd_buffer.from_numpy_array(moved)

    async def _decode_single(self, chunk_array, chunk_spec: ArraySpec):
        back = np.ascontiguousarray(np.moveaxis(chunk_array.as_numpy_array(), 0, -1))
        return chunk_spec.prototype.nd_buffer.from_numpy_array(back)


zarr.registry.register_codec(ComponentsFirst.name, ComponentsFirst)

#: the least height and width of an image the store codes as one
IMAGE_SIDE = 8


def image_shape(dtype, chunk: tuple[int, ...]) -> tuple[int, ...] | None:
    """The shape of one image in a chunk of ``dtype`` values, [H, W] or [H, W, C], or None."""
    if np.dtype(dtype) != np.uint8:
        return None
    if len(chunk) >= 3 and chunk[-1] in (3, 4) and min(chunk[-3:-1]) >= IMAGE_SIDE:
        return tuple(chunk[-3:])
    if len(chunk) >= 2 and min(chunk[-2:]) >= IMAGE_SIDE:
        return tuple(chunk[-2:])
    return None


@dataclass(frozen=True)
class ImagesJpegLs(_Unconfigured, ArrayBytesCodec):
    """A chunk of 8-bit images as lossless JPEG-LS, one stream per image: their count and lengths
    (little-endian uint32), then the streams."""

    name = "dcsflow.images_jpegls"
    is_fixed_size = False

    def compute_encoded_size(self, input_byte_length: int, chunk_spec: ArraySpec) -> int:
        raise NotImplementedError  # zarr's protocol for a codec whose output size depends on the data

    async def _encode_single(self, chunk_array, chunk_spec: ArraySpec):
        import imagecodecs
        shape = image_shape(np.uint8, chunk_spec.shape)
        images = chunk_array.as_numpy_array().reshape(-1, *shape)
        streams = [imagecodecs.jpegls_encode(np.ascontiguousarray(im)) for im in images]
        head = np.array([len(streams), *map(len, streams)], "<u4").tobytes()
        return chunk_spec.prototype.buffer.from_bytes(head + b"".join(streams))

    async def _decode_single(self, chunk_bytes, chunk_spec: ArraySpec):
        import imagecodecs
        data = chunk_bytes.to_bytes()
        count = int(np.frombuffer(data, "<u4", 1)[0])
        ends = 4 * (count + 1) + np.cumsum(np.frombuffer(data, "<u4", count, 4), dtype=np.int64)
        starts = np.concatenate([[4 * (count + 1)], ends[:-1]])
        images = [imagecodecs.jpegls_decode(data[a:b]) for a, b in zip(starts, ends)]
        out = np.stack(images).reshape(chunk_spec.shape)
        return chunk_spec.prototype.nd_buffer.from_numpy_array(out)


zarr.registry.register_codec(ImagesJpegLs.name, ImagesJpegLs)


def compressors() -> list:
    """The compressors of an array of bytes that are not images: Blosc, then the checksum."""
    return [zc.BloscCodec(cname="zstd", clevel=3, shuffle="shuffle"), zc.Crc32cCodec()]


def _compressed_by(serializer) -> dict:
    """A serializer that compresses itself (pcodec, JPEG-LS): only the checksum after it."""
    return {"serializer": serializer, "compressors": [zc.Crc32cCodec()]}


def encoding(dtype, step: float | None, chunk: tuple[int, ...]) -> dict:
    """``create_array``'s filters, serializer and compressors for values of ``dtype`` kept to
    ``step``, in chunks of shape ``chunk``."""
    stored = STORED_DTYPE if step is not None else np.dtype(dtype)
    if step is None and image_shape(dtype, chunk) is not None:
        return {"filters": [], **_compressed_by(ImagesJpegLs())}
    if stored not in _PCODEC_KINDS:
        return {"filters": filters(dtype, step), "compressors": compressors()}
    first = [ComponentsFirst()] if len(chunk) >= 2 and chunk[-1] <= COMPONENTS else []
    return {"filters": first + filters(dtype, step), **_compressed_by(PCodec(level=8))}


def make_numcodecs(codecs) -> None:
    """Make the numcodecs codec behind each of an array's codecs (a shard's inner ones included),
    which Zarr makes only when the array is first read or written: raises what numcodecs raises
    for a configuration it refuses."""
    for codec in codecs:
        if isinstance(codec, zc.ShardingCodec):
            make_numcodecs((*codec.codecs, *codec.index_codecs))
        elif hasattr(codec, "codec_config"):  # zarr.codecs.numcodecs' wrappers
            zarr.registry.get_numcodec(codec.codec_config)


def _fixed_point(dtype, step: float) -> dict:
    """FixedScaleOffset's config for values of ``dtype`` kept to ``step``: the store's filter and
    ``kept`` round with the same one."""
    return {"offset": 0, "scale": 1.0 / step, "dtype": np.dtype(dtype).str, "astype": STORED_DTYPE.str}


def filters(dtype, step: float | None) -> list:
    """The array-to-array codecs for values of ``dtype`` kept to ``step`` (none: kept exact)."""
    if step is None:
        return []
    if np.dtype(dtype).kind != "f":
        raise ValueError(f"a step ({step}) is for float values, not {np.dtype(dtype)}")
    return [zc.FixedScaleOffset(**_fixed_point(dtype, step))]


def kept(values: np.ndarray, step: float | None) -> np.ndarray:
    """What the store gives back of ``values`` kept to ``step`` (the values themselves without
    one): the engine digests this, so that a digest is of what downstream reads. ValueError for
    values that are not finite or too large for 32 bits at that step."""
    if step is None or values.size == 0:
        return values
    largest = float(np.abs(values).max())  # NaN if any value is NaN
    if not np.isfinite(largest):
        raise ValueError("holds values that are not finite (NaN or infinity)")
    if largest / step > LIMIT:
        raise ValueError(f"holds {largest:g}, beyond what 32 bits keep at a step of {step:g}")
    codec = numcodecs.FixedScaleOffset(**_fixed_point(values.dtype, step))
    values = np.ascontiguousarray(values)  # the codec flattens in memory order: C order keeps the shape
    return codec.decode(codec.encode(values)).reshape(values.shape)


def kept_within(values: np.ndarray, step: float | None, bounds: Bounds | None) -> tuple[np.ndarray, int]:
    """What the store gives back of ``values`` kept to ``step`` within ``bounds`` (dcsflow.engine.bounds),
    and how many of them were outside the bounds (clamped to them or made holes). OutOfBounds for a
    value the bounds refuse."""
    inside, outside = bounded(values, bounds, step) if bounds is not None else (values, 0)
    return kept(inside, step), outside
