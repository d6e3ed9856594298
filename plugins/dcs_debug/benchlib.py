"""What the debug plugin's benchmarks share: the README's demo graph of the source checkout,
stores compared array for array, a store's bytes a frame, and environment variables set for a while."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import dcsflow
from dcsflow import Store


#: the README's demo graph in the source checkout dcsflow is installed from
DEMO = Path(dcsflow.__file__).resolve().parents[1] / "graphs" / "demo.yaml"

#: the README's demo, taken as it stands (a shorter take when quick), with its intermediates kept
KEEPING_DEMO = """\
dcsflow: 1
extends: {demo}
override:
  performance:
    params: {{frames: {frames}, identity_seed: 3, expression_seed: 0}}
{keep}"""


@contextmanager
def environment(values: dict):
    """os.environ with these values while inside (what a fresh process or a Dask worker starts with)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _array_paths(group, prefix: str = "") -> dict:
    """Every array under a Zarr group, by its path."""
    out = {f"{prefix}{name}": arr for name, arr in group.arrays()}
    for name, sub in group.groups():
        out |= _array_paths(sub, f"{prefix}{name}/")
    return out


def _zarr_root(location: Path | str):
    """A store's root group, read with plain zarr (through its fsspec store at a URL)."""
    import zarr
    if "://" in str(location):
        from zarr.storage import FsspecStore
        return zarr.open_group(FsspecStore.from_url(str(location), read_only=True), mode="r")
    return zarr.open_group(str(location), mode="r")


def same_arrays(a: Path | str, b: Path | str) -> bool:
    """Whether two stores hold the same arrays, element for element (NaN equal to NaN), read one
    array at a time."""
    import numpy as np
    left, right = (_array_paths(_zarr_root(s)["nodes"]) for s in (a, b))
    return left.keys() == right.keys() and all(
        left[k].dtype == right[k].dtype
        and np.array_equal(left[k][...], right[k][...], equal_nan=left[k].dtype.kind == "f") for k in left)


def per_frame_mb(store: Store, frames: int) -> dict[str, float]:
    """MB a frame each node's outputs take in the store."""
    nodes = {name.split("/", 1)[0] for name in store.files.below("nodes") if "/" in name}
    return {n: store.stored_bytes(n) / frames / 1e6 for n in sorted(nodes)}
