"""How the store encodes an array: lossless compression, and fixed-point precision where a port
type allows it.

Every chunk is byte-shuffled and zstd-compressed (Blosc: the shuffle puts each byte of a number
next to the same byte of its neighbours, where floats and wide integers repeat most), and carries
a CRC32C checksum, so a damaged chunk fails to read.

A port type may give a float output or field a ``step``: the store keeps its values as integer
multiples of that step (numcodecs' FixedScaleOffset, 32-bit), which zarr turns back into floats on
reading. The step bounds what is lost (half a step) and drops the noise bits a float carries below
any precision its data has, which no lossless codec can compress. The engine rounds an output the
same way before it digests it (``kept``), and values that are not finite or do not fit 32 bits at
that step are an error, not a silent wrap.
"""

from __future__ import annotations

import warnings

import numcodecs
import numpy as np
import zarr.codecs as zc

# zarr-python warns each time it builds a numcodecs codec, on writing and on every read of the
# metadata: that they are zarr-python's own, outside the v3 spec, is known and accepted here
warnings.filterwarnings("ignore", message="Numcodecs codecs are not in the Zarr version 3 specification")

#: the largest magnitude, in steps, a fixed-point value may have (int32)
_LIMIT = float(np.iinfo(np.int32).max)


def compressors() -> list:
    return [zc.BloscCodec(cname="zstd", clevel=3, shuffle="shuffle"), zc.Crc32cCodec()]


def _fixed_point(dtype, step: float) -> dict:
    """FixedScaleOffset's config for values of ``dtype`` kept to ``step``: the store's filter and
    ``kept`` round with the same one."""
    return {"offset": 0, "scale": 1.0 / step, "dtype": np.dtype(dtype).str, "astype": "<i4"}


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
    if largest / step > _LIMIT:
        raise ValueError(f"holds {largest:g}, beyond what 32 bits keep at a step of {step:g}")
    codec = numcodecs.FixedScaleOffset(**_fixed_point(values.dtype, step))
    values = np.ascontiguousarray(values)  # the codec flattens in memory order: C order keeps the shape
    return codec.decode(codec.encode(values)).reshape(values.shape)
