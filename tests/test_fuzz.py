"""Bad input, fuzzed (hypothesis): random graph files and params, and corrupted .fap files and
meshes. Never a traceback; a store a run leaves behind always opens and agrees with itself."""

from __future__ import annotations

import io
import shutil
import tempfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from dcsflow.engine import cli
from dcsflow.face import fapfile
from dcsflow.face.meshio import MeshReadError, read as read_mesh, write_vrml
from dcsflow.engine.store import Store
from conftest import REPO_DATA

FAP_FILES = sorted((REPO_DATA / "fap-files").glob("*.fap"))
TYPES = ["debug.ramp", "debug.scale", "debug.square", "debug.add", "debug.moving_average", "debug.relative",
         "debug.cumulative", "debug.mean", "debug.points", "debug.count", "debug.summary", "debug.fail",
         "no.such_type", "", 7]
IDS = ["src", "a", "b", "c", "d"]
PARAM_NAMES = ["frames", "width", "seed", "factor", "offset", "radius", "reference", "keyframes", "fail_at",
               "separator", "filename", "unknown_param"]
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))

scalars = st.one_of(st.none(), st.booleans(), st.integers(-5, 120), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=6), st.sampled_from([",", ";", "../x", "/etc/passwd", "1e9"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=4), inner, max_size=3)),
                      max_leaves=6)
refs = st.one_of(st.builds(lambda n, p: f"{n}.{p}", st.sampled_from(IDS), st.sampled_from(["y", "points", "mean", "q"])),
                 values)
node = st.fixed_dictionaries(
    {"id": st.one_of(st.sampled_from(IDS), values), "type": st.sampled_from(TYPES)},
    optional={"params": st.one_of(st.dictionaries(st.sampled_from(PARAM_NAMES), values, max_size=3), values),
              "inputs": st.one_of(st.dictionaries(st.sampled_from(["x", "a", "b", "points", "z"]), refs, max_size=2),
                                  values)})
graph_doc = st.one_of(
    st.fixed_dictionaries({"dcsflow": st.sampled_from([1, 1, 1, 2, "1", None]),
                           "nodes": st.one_of(st.lists(node, min_size=1, max_size=5), values)},
                          optional={"frame_chunk": st.one_of(st.integers(-2, 40), values),
                                    "retries": st.one_of(st.integers(-1, 12), values),
                                    "plugins": values, "extends": values, "override": values, "other": values}),
    values)


def _cli(*args) -> tuple[int, str]:
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        code = cli.main([str(a) for a in args])
    return code, err.getvalue()


@FUZZ
@given(doc=graph_doc, as_text=st.booleans(), garble=st.binary(max_size=8))
def test_random_graph_files(doc, as_text, garble):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        text = yaml.safe_dump(doc) if as_text else yaml.safe_dump(doc) + garble.decode("latin-1")
        g = tmp / "g.yaml"
        g.write_text(text)
        store, out = tmp / "g.dcs", tmp / "out"
        code, err = _cli("run", g, "--store", store, "--out", out)
        assert code in (0, 1, 2) and "Traceback" not in err, err
        if code == 2:
            assert err.startswith("error:") or "\nerror:" in err, err
        if (store / "zarr.json").exists():
            Store.open(str(store), "r")
            assert _cli("status", g, "--store", store, "--out", out)[0] == 0
            again, err2 = _cli("run", g, "--store", store, "--out", out, "--json")
            assert again == code and "Traceback" not in err2, err2
        shutil.rmtree(store, ignore_errors=True)


def _mutate(data: bytes, edits: list[tuple[int, int]], cut: int | None) -> bytes:
    b = bytearray(data)
    for pos, value in edits:
        b[pos % len(b)] = value
    return bytes(b[:cut]) if cut is not None else bytes(b)


edits = st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(0, 255)), max_size=12)


@FUZZ
@given(which=st.sampled_from(FAP_FILES), changes=edits, cut=st.one_of(st.none(), st.integers(0, 3000)))
def test_corrupted_fap_files(which, changes, cut):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / which.name
        path.write_bytes(_mutate(which.read_bytes(), changes, cut))
        try:
            stream = fapfile.read(path)
        except fapfile.FapFileError as e:
            assert path.name in str(e)
            code, err = _cli("preview", path, "-o", Path(tmp) / "frames")  # the command says so, exit 2
            assert code == 2 and "Traceback" not in err and path.name in err, err
        else:
            assert stream.faps.shape[1] == 68 and stream.mask.shape == stream.faps.shape


def _small_meshes(folder: Path) -> list[Path]:
    import open3d as o3d
    sphere = o3d.geometry.TriangleMesh.create_sphere(20.0, resolution=6)
    v, f = np.asarray(sphere.vertices, np.float32), np.asarray(sphere.triangles, np.int32)
    rgb = (np.abs(v) * 10 % 255).astype(np.uint8)
    sphere.vertex_colors = o3d.utility.Vector3dVector(rgb / 255.0)
    paths = [folder / "m.wrl", folder / "m.obj", folder / "m.ply"]
    write_vrml(paths[0], v, f, rgb)
    o3d.io.write_triangle_mesh(str(paths[1]), sphere)
    o3d.io.write_triangle_mesh(str(paths[2]), sphere, write_ascii=True)
    return paths


@FUZZ
@given(kind=st.integers(0, 2), changes=edits, cut=st.one_of(st.none(), st.integers(0, 4000)))
def test_corrupted_meshes(kind, changes, cut):
    start = Path.cwd()
    with tempfile.TemporaryDirectory() as tmp:
        src = _small_meshes(Path(tmp))[kind]
        bad = src.with_name("bad" + src.suffix)
        bad.write_bytes(_mutate(src.read_bytes(), changes, cut))
        try:
            mesh = read_mesh(bad)
        except MeshReadError as e:
            assert bad.name in str(e)
        else:
            assert mesh.faces.ndim == 2 and mesh.faces.shape[1] == 3
            assert len(mesh.faces) == 0 or (mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices))
    assert Path.cwd() == start  # pymeshlab's importer moved the process into the file's folder
