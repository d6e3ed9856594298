"""The three meshers on the synthetic rig's stereo at default noise, against the true surface."""

import numpy as np
import pytest
import zarr

from dcsflow.engine import cli
from dcsflow.face.scanfigures import scan_figures
from dcsflow.engine.registry import load
from dcsflow.engine.store import Store
from conftest import write_graph

GRAPH = """\
dcsflow: 1
frame_chunk: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 1}}
  - id: rig
    type: synthetic.rig
    inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}
  - {id: stereo, type: stereo.sgbm, inputs: {mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}
  - {id: poisson, type: mesh.poisson, inputs: {points: stereo.points}}
  - {id: screened, type: mesh.screened_poisson, inputs: {points: stereo.points}}
  - {id: tsdf, type: mesh.tsdf, inputs: {points: stereo.points, depth: stereo.depth, calibration: rig.calibration}}
  - {id: vrml, type: export.vrml, inputs: {scan: tsdf.scan}}
"""


@pytest.fixture(scope="module")
def mesh_store(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mesh")
    g = write_graph(tmp, GRAPH)
    assert cli.main(["run", str(g), "--store", str(tmp / "m.dcs"), "--out", str(tmp / "out")]) == 0
    return tmp / "m.dcs"


def figures(store, node, port="scan"):
    """(median, 95th percentile of the scan's distance to the true surface, the share of the seen
    face it covers, the scan) of frame 0."""
    root = zarr.open_group(str(store), mode="r")
    scan = Store.open(str(store)).read_ragged(node, port, range(0, 1), load().types.get("scan").fields)[0]
    got = scan_figures(scan, root["nodes/performance/mesh"][0], root["nodes/performance/topology/faces"][...],
                       root["nodes/rig/calibration"].attrs["value"], root["nodes/rig/depth"][0])
    return got.median_mm, got.p95_mm, got.coverage, scan


# the meshing targets: median <= 0.3 mm, 95th percentile <= 1.5 mm, 98 % of the seen face within 2 mm.
# Measured here: poisson 0.14 / 0.55 / 96.9 %, screened 0.14 / 0.55 / 96.9 %, tsdf 0.21 / 0.77 / 98.2 %,
# tsdf keeping only what two pods see 0.18 / 0.63 / 85.7 %.
@pytest.mark.slow  # Poisson meshing of the module's take: about a minute
@pytest.mark.parametrize("node,port,limits", [("poisson", "scan", (0.2, 1.0, 0.96)),
                                              ("screened", "scan", (0.2, 1.0, 0.96)),
                                              ("tsdf", "scan", (0.3, 1.5, 0.98)), ("tsdf", "overlap", (0.25, 1.0, 0.84))])
def test_mesh_against_the_true_surface(mesh_store, node, port, limits):
    median, p95, covered, scan = figures(mesh_store, node, port)
    assert median <= limits[0] and p95 <= limits[1] and covered >= limits[2]
    assert len(scan["faces"]) > 50_000 and scan["rgb"].mean() > 60


@pytest.mark.slow
def test_tsdf_min_views_counts_depth_maps(mesh_store):
    """One pod's depth map alone gives a surface seen once, and none seen twice; four give a
    surface seen twice that is smaller than the one seen once, and from the same fusion."""
    from dcs_mesh import surface
    root = zarr.open_group(str(mesh_store), mode="r")
    depth = root["nodes/stereo/depth"][0].copy()
    calib = root["nodes/rig/calibration"].attrs["value"]
    grid = surface.fuse(depth, calib, 1.0, 4.0)
    once, twice = surface.seen_surface(grid, 1), surface.seen_surface(grid, 2)
    assert 0.3 * len(once.faces) < len(twice.faces) < len(once.faces)
    depth[1:] = 0
    grid = surface.fuse(depth, calib, 1.0, 4.0)
    assert len(surface.seen_surface(grid, 1).faces) > 50_000 and surface.seen_surface(grid, 2) is None


@pytest.mark.slow
def test_vrml_export_reads_back_identically(mesh_store, tmp_path):
    folder = mesh_store.parent / "out" / "vrml"
    assert sorted(p.name for p in folder.iterdir()) == ["000000.wrl"]
    g = write_graph(tmp_path, f"dcsflow: 1\nnodes:\n  - {{id: back, type: capture.models, params: {{folder: {folder}}}}}\n")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "b.dcs"), "--out", str(tmp_path / "o")]) == 0
    fields = load().types.get("scan").fields
    a = Store.open(str(mesh_store)).read_ragged("tsdf", "scan", range(0, 1), fields)[0]
    b = Store.open(str(tmp_path / "b.dcs")).read_ragged("back", "scan", range(0, 1), fields)[0]
    for k in ("vertices", "faces", "rgb"):
        assert np.array_equal(a[k], b[k]), k


def test_a_mesh_sequence_as_scans(tmp_path):
    g = write_graph(tmp_path, """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 4}}
  - {id: scan, type: mesh.from_sequence, inputs: {mesh: performance.mesh, topology: performance.topology,
     colours: performance.albedo}, truth: [mesh]}
  - {id: grey, type: mesh.from_sequence, inputs: {mesh: performance.mesh, topology: performance.topology},
     truth: [mesh]}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "s.dcs"), "--out", str(tmp_path / "out")]) == 0
    store = Store.open(str(tmp_path / "s.dcs"), "r")
    types = load().types
    mesh = store.read_frames("performance", "mesh", range(0, 4))
    faces = store.read_static("performance", "topology")["faces"]
    albedo = store.read_static("performance", "albedo")
    scans = store.read_ragged("scan", "scan", range(0, 4), types.get("scan").fields)
    grey = store.read_ragged("grey", "scan", range(0, 4), types.get("scan").fields)
    step = next(f.step for f in types.get("scan").fields if f.name == "vertices")
    for f in range(4):  # the scan keeps the mesh's vertices to its step
        assert np.abs(scans[f]["vertices"] - mesh[f]).max() <= step / 2 + 1e-4
        assert np.array_equal(scans[f]["faces"], faces)
        assert np.array_equal(scans[f]["rgb"], albedo) and (grey[f]["rgb"] == 200).all()


COARSE = GRAPH.replace("{id: poisson, type: mesh.poisson, inputs", "{id: poisson, type: mesh.poisson, params: {depth: 7}, inputs") \
              .replace("{id: screened, type: mesh.screened_poisson, inputs",
                       "{id: screened, type: mesh.screened_poisson, params: {depth: 7}, inputs")


@pytest.mark.parametrize("node", ["poisson", "screened"])
def test_poisson_meshers_at_a_coarse_depth(coarse_store, node):
    """The fast tier's run of both Poisson meshers: octree depth 7 instead of 9, in seconds.
    Measured: poisson 0.24 / 0.99 mm / 94.2 %, screened 0.23 / 0.99 mm / 92.5 %."""
    median, p95, covered, scan = figures(coarse_store, node)
    assert len(scan["faces"]) > 10_000 and median <= 0.35 and p95 <= 1.5 and covered >= 0.9, (median, p95, covered)


@pytest.fixture(scope="module")
def coarse_store(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("coarse")
    g = write_graph(tmp, COARSE.split("  - {id: tsdf,")[0])
    assert cli.main(["run", str(g), "--store", str(tmp / "c.dcs"), "--out", str(tmp / "out")]) == 0
    return tmp / "c.dcs"


@pytest.mark.parametrize("n", [0, 1, 2000])
def test_unique_rows_is_numpys_unique_over_rows(n):
    """The scan's canonical order: the rows, first occurrences and places np.unique gives, with
    repeated rows and a negative zero among them."""
    from dcs_mesh.surface import unique_rows
    rng = np.random.default_rng(n)
    a = np.round(rng.normal(0, 3, (n, 3)), 0).astype(np.float32)
    if n:
        a = np.concatenate([a, a[::3], [[-0.0, 0.0, 1.0], [0.0, -0.0, 1.0]]]).astype(np.float32)
    want = np.unique(a, axis=0, return_index=True, return_inverse=True)
    got = unique_rows(a)
    for w, g in zip(want, got):
        assert np.array_equal(w.reshape(g.shape), g)  # numpy's inverse may come as [n, 1]
