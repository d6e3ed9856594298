"""Damage to the store's Zarr metadata (a zarr.json of an array, a ragged chunk, a static value or
the groups above them): ``status`` says which output, ``run`` refuses naming it and the remedy,
``run --repair`` recomputes it and gives back the same bytes; never a traceback."""

from __future__ import annotations

import io
import shutil
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from dcsflow.engine import cli
from conftest import store_arrays, write_graph
from test_engine import CHAIN


def _cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = cli.main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("meta")
    g = write_graph(tmp, CHAIN)
    assert _cli("run", g, "--store", tmp / "take.dcs", "--out", tmp / "out")[0] == 0
    return g, tmp / "take.dcs", tmp / "out", store_arrays(tmp / "take.dcs")


def _metadata_files(store: Path) -> list[Path]:
    return sorted((store / "nodes").rglob("zarr.json"))


@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(which=st.integers(0, 10_000), pos=st.integers(0, 10_000), value=st.integers(0, 255))
def test_one_byte_of_metadata_changed(made, tmp_path_factory, which, pos, value):
    g, original, out, before = made
    store = tmp_path_factory.mktemp("copy") / "take.dcs"
    shutil.copytree(original, store)
    files = _metadata_files(store)
    meta = files[which % len(files)]
    data = bytearray(meta.read_bytes())
    data[pos % len(data)] = value
    meta.write_bytes(bytes(data))

    code, text, err = _cli("status", g, "--store", store, "--out", out)
    assert code == 0 and "Traceback" not in err, err
    code, _, err = _cli("run", g, "--store", store, "--out", out)
    assert code in (0, 2) and "Traceback" not in err, err
    if code == 2:
        assert "zarr.json" in err and "--repair" in err, err
    code, _, err = _cli("run", g, "--store", store, "--out", out, "--repair")
    assert code == 0 and "Traceback" not in err, err
    after = store_arrays(store)
    assert after.keys() == before.keys() and all(np.array_equal(after[k], before[k]) for k in before)
    code, text, _ = _cli("status", g, "--store", store, "--out", out)
    assert code == 0 and "stale" not in text, text


def test_damaged_array_metadata_is_named_and_repaired(made, tmp_path):
    g, original, out, before = made
    store = tmp_path / "take.dcs"
    shutil.copytree(original, store)
    meta = store / "nodes" / "scaled" / "y" / "zarr.json"
    meta.write_bytes(meta.read_bytes().replace(b"{", b"\xff", 1))
    code, text, _ = _cli("status", g, "--store", store, "--out", out)
    assert code == 0 and "scaled" in text and "nodes/scaled/y/zarr.json is damaged" in text, text
    code, _, err = _cli("run", g, "--store", store, "--out", out)
    assert code == 2 and "node 'scaled' output 'y': nodes/scaled/y/zarr.json is damaged" in err, err
    code, _, err = _cli("run", g, "--store", store, "--out", out, "--repair")
    assert code == 0 and "repair: scaled output 'y'" in err, err
    after = store_arrays(store)
    assert all(np.array_equal(after[k], before[k]) for k in before)


def test_a_codec_configuration_numcodecs_refuses_is_named_and_repaired(made, tmp_path):
    """Valid JSON Zarr accepts, whose codec numcodecs cannot make (a parameter's name damaged):
    Zarr would make the codec only at the first read or write, in the middle of a run."""
    g, original, out, before = made
    store = tmp_path / "take.dcs"
    shutil.copytree(original, store)
    meta = store / "nodes" / "scaled" / "y" / "zarr.json"
    assert b'"level"' in meta.read_bytes()  # the array is pcodec's
    meta.write_bytes(meta.read_bytes().replace(b'"level"', b'" evel"'))
    code, text, _ = _cli("status", g, "--store", store, "--out", out)
    assert code == 0 and "nodes/scaled/y/zarr.json is refused by Zarr" in text and "evel" in text, text
    code, _, err = _cli("run", g, "--store", store, "--out", out)
    assert code == 2 and "node 'scaled' output 'y'" in err and "--repair" in err, err
    code, _, err = _cli("run", g, "--store", store, "--out", out, "--repair")
    assert code == 0 and "repair: scaled output 'y'" in err, err
    after = store_arrays(store)
    assert all(np.array_equal(after[k], before[k]) for k in before)


def test_a_group_metadata_missing_after_a_kill_is_written_again(made, tmp_path):
    """A run killed while Zarr made an output can leave the array's zarr.json without its node
    group's: the next run writes the group's again, no --repair needed, and loses nothing."""
    g, original, out, before = made
    store = tmp_path / "take.dcs"
    shutil.copytree(original, store)
    (store / "nodes" / "scaled" / "zarr.json").unlink()
    code, _, err = _cli("run", g, "--store", store, "--out", out)
    assert code == 0 and "Traceback" not in err, err
    after = store_arrays(store)
    assert after.keys() == before.keys() and all(np.array_equal(after[k], before[k]) for k in before)
