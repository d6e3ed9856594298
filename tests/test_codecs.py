"""The store's precision: a float output with a step comes back within half a step, the digest is of
what comes back, and what cannot be kept is an error naming the output, field and frame."""

import numpy as np
import pytest
import zarr

from dcsflow.engine.codecs import compressors, filters, kept
from dcsflow.engine.types import Field
from dcsflow.engine.workitem import _record


def test_kept_values_are_within_half_a_step_and_stable():
    rng = np.random.default_rng(3)
    x = (rng.normal(0, 300, (5000, 3))).astype(np.float32)
    k = kept(x, 0.01)
    assert k.dtype == np.float32 and k.shape == x.shape
    assert np.abs(k - x).max() <= 0.005 + 1e-4
    assert np.abs(k - x).max() > 0.004  # it does round
    assert np.array_equal(kept(k, 0.01), k)
    assert kept(x, None) is x
    assert np.array_equal(kept(np.asfortranarray(x), 0.01), k)  # memory order does not scramble it


def test_the_store_reads_back_exactly_what_kept_gives(tmp_path):
    rng = np.random.default_rng(4)
    x = (800 + rng.normal(0, 20, (4, 64, 64))).astype(np.float32)
    a = zarr.create_array(str(tmp_path / "a.zarr"), shape=x.shape, chunks=x.shape, dtype="float32",
                          filters=filters("float32", 0.01), compressors=compressors(), fill_value=0)
    a[...] = x
    assert np.array_equal(zarr.open_array(str(tmp_path / "a.zarr"), mode="r")[...], kept(x, 0.01))


def test_a_step_makes_noisy_floats_smaller_on_disk(tmp_path):
    rng = np.random.default_rng(5)
    x = (800 + np.cumsum(rng.normal(0, 0.05, (8, 128, 128)), axis=2)).astype(np.float32)

    def size(step):
        path = tmp_path / f"s{step}.zarr"
        a = zarr.create_array(str(path), shape=x.shape, chunks=x.shape, dtype="float32",
                              filters=filters("float32", step), compressors=compressors(), fill_value=0)
        a[...] = x
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())

    assert size(0.01) < 0.7 * size(None)


@pytest.mark.parametrize("bad, said", [(np.nan, "not finite"), (np.inf, "not finite"), (3e7, "32 bits")])
def test_what_cannot_be_kept_names_the_output_field_and_frame(bad, said):
    fields = (Field("xyz", "float32", (3,), 0.01), Field("pod", "uint8"))
    xyz = np.zeros((4, 3), np.float32)
    xyz[2, 1] = bad
    with pytest.raises(ValueError) as e:
        _record("points", fields, 17, {"xyz": xyz, "pod": np.zeros(4, np.uint8)})
    assert all(s in str(e.value) for s in ("'points'", "'xyz'", "frame 17", said)), str(e.value)


def test_a_step_is_for_floats_only():
    with pytest.raises(ValueError, match="float"):
        filters("int32", 0.5)
