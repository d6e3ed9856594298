"""The store's encoding: a float output with a step comes back within half a step, the digest is of
what comes back, and what cannot be kept is an error naming the output, field and frame; every
dtype and layout comes back exact through pcodec, the components-first layout and JPEG-LS, smaller
than Blosc alone on the store's kinds of data, and plain zarr reads it in a process that has not
imported dcsflow."""

import subprocess
import sys

import numpy as np
import pytest
import zarr

from dcsflow.engine.codecs import compressors, encoding, filters, kept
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


def _size(path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def _write(path, x, step, chunks):
    a = zarr.create_array(str(path), shape=x.shape, chunks=chunks, dtype=x.dtype, fill_value=0,
                          **encoding(x.dtype, step, chunks))
    a[...] = x
    return a


@pytest.mark.parametrize("dtype, shape, step", [
    ("float32", (1000, 3), 0.01), ("float32", (6, 200, 3), None), ("float64", (7, 4, 4), None),
    ("int32", (500, 3), None), ("int64", (2, 26), None), ("uint16", (3, 40, 50), None),
    ("float32", (2, 8, 48, 64), 0.01), ("uint8", (10, 4, 3), None), ("bool", (4, 3), None),
    ("uint8", (3, 2, 40, 50), None), ("uint8", (4, 40, 50, 3), None), ("uint8", (3, 2, 30, 20, 4), None)])
def test_every_dtype_and_layout_comes_back_exact(tmp_path, dtype, shape, step):
    rng = np.random.default_rng(6)
    x = (rng.normal(0, 300, shape) if np.dtype(dtype).kind == "f" else rng.integers(0, 2 if dtype == "bool" else 200, shape))
    x = x.astype(dtype)
    chunks = (max(1, shape[0] // 3), *shape[1:])  # several chunks, the last one partial
    a = _write(tmp_path / "a.zarr", x, step, chunks)
    a[1] = x[1]  # a partial rewrite of one chunk
    back = zarr.open_array(str(tmp_path / "a.zarr"), mode="r")[...]
    assert back.dtype == x.dtype and np.array_equal(back, kept(x, step))


def test_points_and_faces_are_smaller_than_with_blosc_alone(tmp_path):
    """A depth map's points in raster order (a smooth surface with noise) and a strip mesh's faces,
    as the store's ragged fields hold them, against Blosc's byte shuffle and zstd on the same."""
    rng = np.random.default_rng(7)
    v, u = np.mgrid[0:240, 0:320].astype(np.float32)
    depth = 800 + 30 * np.sin(u / 40) * np.cos(v / 55) + rng.normal(0, 0.2, u.shape)
    points = np.stack([(u - 160) * depth / 900, (v - 120) * depth / 900, depth], -1).reshape(-1, 3).astype(np.float32)
    grid = np.arange(240 * 320).reshape(240, 320)[:-1, :-1].ravel()
    faces = np.concatenate([np.stack([grid, grid + 1, grid + 320], 1),
                            np.stack([grid + 1, grid + 321, grid + 320], 1)]).astype(np.int32)
    for name, x, step in (("points", points, 0.01), ("faces", faces, None)):
        _write(tmp_path / f"{name}.zarr", x, step, x.shape)
        blosc = zarr.create_array(str(tmp_path / f"{name}-blosc.zarr"), shape=x.shape, chunks=x.shape, dtype=x.dtype,
                                  filters=filters(x.dtype, step), compressors=compressors(), fill_value=0)
        blosc[...] = x
        ours, theirs = _size(tmp_path / f"{name}.zarr"), _size(tmp_path / f"{name}-blosc.zarr")
        assert ours < 0.8 * theirs, (name, ours, theirs)


def test_camera_images_are_smaller_than_with_blosc_alone(tmp_path):
    """8-bit images of a smooth scene with sensor noise, as the rig's cameras record them."""
    rng = np.random.default_rng(8)
    v, u = np.mgrid[0:240, 0:320]
    scene = 120 + 60 * np.sin(u / 23.0) * np.cos(v / 31.0)
    x = np.clip(scene[None, :, :, None] + rng.normal(0, 2, (4, 240, 320, 3)), 0, 255).astype(np.uint8)
    _write(tmp_path / "ours.zarr", x, None, (2, 240, 320, 3))
    blosc = zarr.create_array(str(tmp_path / "blosc.zarr"), shape=x.shape, chunks=(2, 240, 320, 3), dtype="uint8",
                              compressors=compressors(), fill_value=0)
    blosc[...] = x
    assert _size(tmp_path / "ours.zarr") < 0.8 * _size(tmp_path / "blosc.zarr")


def test_plain_zarr_reads_the_store_in_a_process_without_dcsflow(tmp_path):
    x = np.arange(300, dtype=np.float32).reshape(100, 3) / 7
    image = (np.arange(2 * 16 * 24) % 251).astype(np.uint8).reshape(2, 16, 24)
    _write(tmp_path / "a.zarr", x, 0.01, x.shape)
    _write(tmp_path / "b.zarr", image, None, image.shape)
    code = (f"import zarr; print(zarr.open_array({str(tmp_path / 'a.zarr')!r}, mode='r')[3, 1], "
            f"zarr.open_array({str(tmp_path / 'b.zarr')!r}, mode='r')[1, 9, 17])")
    done = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-1000:]
    point, pixel = done.stdout.split()
    assert abs(float(point) - kept(x, 0.01)[3, 1]) < 1e-6 and int(pixel) == image[1, 9, 17]
