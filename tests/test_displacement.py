"""texture.displacement: on a take whose scan is the true mesh displaced along its normals by a
known smooth field (0.5 mm), the map baked against the undisplaced mesh reads the field back, the
mask marks where the scan has a hole, and bad input is named; export.maps writes the maps as
OpenEXR."""

import json

import numpy as np
import pytest

from dcsflow import Store
from dcsflow.engine import cli
from dcs_texture import accuracy
from conftest import write_graph

SIZE = 96
TILES = (1001, 1002)
AMPLITUDE_MM = 0.5
HOLE_X_MM = 45.0   # the scan has no faces beyond this x (the subject's one cheek and ear)

#: a scan per frame: the input mesh displaced along its own normals (the test's own, area-weighted)
#: by a smooth field of wavelengths 20 to 30 mm, its faces beyond x = HOLE_X_MM left out
PLUGIN = f'''
import numpy as np
from dcsflow import Node, Port, RaggedSpec, hookimpl


def field(v):
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return {AMPLITUDE_MM} * np.sin(2 * np.pi * x / 23.0) * np.cos(2 * np.pi * y / 29.0 + 0.3 * np.sin(z / 9.0))


def normals(v, f):
    n = np.zeros_like(v)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for k in range(3):
        np.add.at(n, f[:, k], cross)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


class Displaced(Node):
    type = "test.displaced"
    doc = "The mesh displaced along its normals by a known field, as a scan with a hole."
    takes_truth = True
    inputs = (Port("mesh", "mesh.sequence"), Port("topology", "mesh.topology"))
    outputs = (Port("scan", "scan"),)

    def specs(self, params, inputs, types):
        return {{"scan": RaggedSpec(inputs["mesh"].n_frames)}}

    def compute(self, ctx):
        f = np.asarray(ctx.static("topology")["faces"])
        out = []
        for v in ctx.read("mesh").astype(np.float64):
            moved = v + field(v)[:, None] * normals(v, f)
            kept = f[(v[f][:, :, 0] <= {HOLE_X_MM}).all(1)]
            out.append({{"vertices": moved.astype(np.float32), "faces": kept.astype(np.int32),
                        "rgb": np.zeros((len(v), 3), np.uint8)}})
        return {{"scan": out}}


@hookimpl
def dcsflow_node_types():
    return [Displaced]
'''

GRAPH = """\
dcsflow: 1
plugins: [{plugin}]
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: 1}}}}
  - {{id: scan, type: test.displaced, truth: [mesh], inputs: {{mesh: performance.mesh, topology: performance.topology}}}}
  - {{id: detail, type: texture.displacement, truth: [mesh], params: {{size: {size}, tiles: {tiles}, max_mm: 1.0}},
     inputs: {{mesh: performance.mesh, topology: performance.topology, scan: scan.scan}}}}
  - {{id: maps, type: export.maps, params: {{pixel_type: {pixel}}}, inputs: {{displacement: detail.displacement, mask: detail.mask,
     info: detail.info}}}}
"""


def _graph(tmp, tiles=list(TILES), pixel="float"):
    (tmp / "displaced.py").write_text(PLUGIN)
    return write_graph(tmp, GRAPH.format(plugin=tmp / "displaced.py", size=SIZE, tiles=tiles, pixel=pixel))


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("displacement")
    assert cli.main(["run", str(_graph(tmp)), "--store", str(tmp / "t.dcs"), "--out", str(tmp / "out")]) == 0
    return tmp, Store.open(str(tmp / "t.dcs"), "r")


def _field(v: np.ndarray) -> np.ndarray:
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return AMPLITUDE_MM * np.sin(2 * np.pi * x / 23.0) * np.cos(2 * np.pi * y / 29.0 + 0.3 * np.sin(z / 9.0))


def test_the_map_reads_the_known_field_back_and_the_mask_marks_the_hole(baked):
    _, store = baked
    topo = store.read_static("performance", "topology")
    verts = store.read_frames("performance", "mesh", range(0, 1))[0].astype(np.float64)
    faces = np.asarray(topo["faces"])
    lay = accuracy.layout(np.asarray(topo["faces_uv"]), np.asarray(topo["uv"]), SIZE, TILES)
    truth = accuracy.at_texels(lay, faces, _field(verts)[:, None])[:, 0]
    x = accuracy.at_texels(lay, faces, verts[:, :1])[:, 0]
    corners_x = verts[faces[lay.triangle[lay.on_mesh]], 0]                # [n, 3]
    displacement = store.read_frames("detail", "displacement", range(0, 1))[0]
    mask = store.read_frames("detail", "mask", range(0, 1))[0]
    assert displacement.shape == (len(TILES), SIZE, SIZE) and displacement.dtype == np.float32
    assert np.isfinite(displacement).all() and np.abs(displacement).max() <= AMPLITUDE_MM + 0.05
    d, m = displacement[lay.on_mesh].astype(np.float64), mask[lay.on_mesh] > 0
    in_scan = (corners_x <= HOLE_X_MM).all(1)
    covered = m & in_scan
    assert covered.sum() > 0.9 * in_scan.sum()
    rmse = np.sqrt(np.mean((d[covered] - truth[covered]) ** 2))
    assert rmse < 0.05, rmse
    assert truth[covered].std() > 0.15   # the field is there to read: a map of zeros would fail
    # the hole: nothing measured beyond it, and the map filled there from around it
    beyond = (corners_x > HOLE_X_MM + 1.0).all(1)
    assert beyond.sum() > 100 and not m[beyond].any() and x[beyond].min() > HOLE_X_MM
    stats = store.read_frames("detail", "stats", range(0, 1))[0]
    assert 0.5 < stats[0] < 1.0 and abs(stats[1]) < 0.1 and 0.2 < stats[2] < AMPLITUDE_MM


def test_export_maps_writes_one_exr_per_tile_and_frame(baked):
    import OpenEXR
    tmp, store = baked
    displacement = store.read_frames("detail", "displacement", range(0, 1))[0]
    mask = store.read_frames("detail", "mask", range(0, 1))[0]
    for k, tile in enumerate(TILES):
        with OpenEXR.File(str(tmp / "out" / "maps" / f"displacement.{tile}.000000.exr")) as exr:
            d = exr.channels()["Y"].pixels
        with OpenEXR.File(str(tmp / "out" / "maps" / f"mask.{tile}.000000.exr")) as exr:
            m = exr.channels()["Y"].pixels
        assert d.dtype == np.float32 and np.array_equal(d, displacement[k])
        assert np.array_equal(m, mask[k].astype(np.float32))
    info = json.loads((tmp / "out" / "maps" / "maps.json").read_text())
    assert info["tiles"] == list(TILES) and info["units"] == "mm" and info["pixel_type"] == "float"


def test_a_topology_without_uvs_and_a_tile_left_out_are_named(tmp_path, capsys):
    """A layout the atlas cannot hold is found at plan time from the topology's spec (exit 2, the
    node, the input and the tile named), or where a spec says nothing when the item reads the data
    (``atlas_for``); tiles that are no list of tiles are bad params (exit 2, before anything runs)."""
    from dcs_texture.displacement import Displacement
    from dcs_texture.node import atlas_for
    from dcsflow import SpecError
    params = {p.name: p.default for p in Displacement.params}
    with pytest.raises(SpecError, match="input 'topology'.*no UVs"):
        atlas_for({"faces": np.zeros((1, 3), np.int32)}, 3, params)
    g = _graph(tmp_path, tiles=[1001])
    assert cli.main(["run", str(g), "--store", str(tmp_path / "t.dcs"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "node 'detail'" in err and "1002" in err and "param 'tiles'" in err and "Traceback" not in err
    g = _graph(tmp_path, tiles=[])
    assert cli.main(["run", str(g), "--store", str(tmp_path / "u.dcs"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "node 'detail'" in err and "param 'tiles'" in err and "Traceback" not in err
