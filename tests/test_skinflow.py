"""conform.skinflow: the mesh moved along the skin to where the colour images see it."""

import numpy as np
import pytest
import zarr

from dcsflow import run_graph
from dcsflow.face import ict
from dcsflow.face.camera import cameras_of
from dcsflow.face.conform import laplacian
from dcsflow.face.surface import Surface, vertex_normals
from dcs_conform import skinflow
from dcs_conform.skinflow import SkinFlow
from dcs_synthetic.subject import out_of_basis

FILMED = f"""\
dcsflow: 1
nodes:
  - id: performance
    type: synthetic.performance
    params: {{frames: 2, fps: 1.0, {out_of_basis()}}}
  - id: rig
    type: synthetic.rig
    params: {{pods: 2, arc_deg: 60.0, width: 320, height: 240, pixel_um: 14.8, skin_detail: true}}
    inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
"""


@pytest.fixture(scope="module")
def filmed(tmp_path_factory):
    """Two frames a second apart of the subject outside the fitters' basis filmed by two pods (320 x 240) with the
    skin's detail."""
    tmp = tmp_path_factory.mktemp("skinflow")
    (tmp / "g.yaml").write_text(FILMED)
    run_graph(tmp / "g.yaml", tmp / "g.dcs")
    return zarr.open_group(str(tmp / "g.dcs"), mode="r")


def slid(mesh: np.ndarray, faces: np.ndarray, size_mm: float) -> np.ndarray:
    """The mesh slid along itself by a smooth field of about size_mm (a wave over the face), each
    vertex put back on the true surface: a conformed mesh that is on the skin, at the wrong place."""
    normals = vertex_normals(mesh, faces)
    wave = np.stack([np.sin(mesh[:, 1] / 25.0), np.cos(mesh[:, 0] / 30.0), np.zeros(len(mesh))], axis=1)
    along = wave - np.einsum("ij,ij->i", wave, normals)[:, None] * normals
    return Surface(mesh, faces).closest(mesh + size_mm * along)[0]


def along_rmse(got, true, faces, region):
    off = got - true
    n = vertex_normals(true, faces)
    t = off - np.einsum("ij,ij->i", off, n)[:, None] * n
    return float(np.sqrt(np.mean(np.sum(t[region] ** 2, axis=1))))


def test_the_mesh_slid_along_the_skin_comes_back_where_the_images_see_it(filmed):
    """The subject's true mesh of frame 1 slid 1.5 mm along the skin, its true frame 0 as the anchor
    and its true surface as the scan: the images bring the face's vertices most of the way back,
    along the surface, and leave them on it."""
    faces = filmed["nodes/performance/topology/faces"][...].astype(np.int64)
    truth = filmed["nodes/performance/mesh"][...].astype(np.float64)
    cams = cameras_of(filmed["nodes/rig/calibration"].attrs["value"], "colour")
    imgs = [[skinflow.grey(im) for im in filmed["nodes/rig/colour"][f]] for f in (0, 1)]
    p = {q.name: q.default for q in SkinFlow.params}
    start = slid(truth[1], faces, 1.5)
    surface = Surface(truth[1], faces)
    anchor_views = skinflow.all_views(truth[0], faces, cams, p["min_view_cos"])
    weights, offsets = skinflow.tracks(p, start, faces, cams, surface, truth[0], imgs[0], anchor_views, imgs[1])
    moved = skinflow.moved_along(p, start, faces, surface, laplacian(len(start), faces), weights, offsets)
    face = np.arange(len(start)) < ict.FACE_VERTICES
    assert np.sqrt(np.mean(np.sum((truth[1] - truth[0])[face] ** 2, axis=1))) > 2.0  # the face moved between
    seen = face & (anchor_views.max(0) > 0)
    before, after = along_rmse(start, truth[1], faces, seen), along_rmse(moved, truth[1], faces, seen)
    assert np.mean(weights[seen] > 0) > 0.5
    assert before > 1.0 and after < 0.5 * before, (before, after)
    assert np.percentile(surface.distance(moved[seen]), 95) < 0.05  # on the surface still


def test_items_past_the_anchors_chunk_read_their_own_frames_and_the_anchor(tmp_path):
    """In items of one frame, frame 1's item reads its inputs at frame 1 and at the anchor, frame 0:
    the node runs there as in one item, and leaves the anchor's mesh as it was given."""
    graph = FILMED.replace("dcsflow: 1\n", "dcsflow: 1\nframe_chunk: 1\n") + """\
  - id: stereo
    type: stereo.sgbm
    inputs: {mono: rig.mono, colour: rig.colour, calibration: rig.calibration}
  - id: scan
    type: mesh.tsdf
    inputs: {points: stereo.points, depth: stereo.depth, calibration: rig.calibration}
  - id: skinflow
    type: conform.skinflow
    truth: [mesh]   # the true mesh stands for a conformed one
    inputs: {mesh: performance.mesh, topology: performance.topology, scan: scan.scan, colour: rig.colour,
             calibration: rig.calibration}
"""
    (tmp_path / "g.yaml").write_text(graph)
    summary = run_graph(tmp_path / "g.yaml", tmp_path / "g.dcs")
    assert summary.nodes["skinflow"].ran == 2
    root = zarr.open_group(str(tmp_path / "g.dcs"), mode="r")
    given, got = root["nodes/performance/mesh"][...], root["nodes/skinflow/mesh"][...]
    assert np.array_equal(got[0], given[0].astype(np.float32))
    assert root["nodes/skinflow/fit"][1, 0] > 0.3  # frame 1 tracked from the anchor
    assert np.percentile(np.linalg.norm(got[1] - given[1], axis=1), 95) < 2.0
