"""The synthetic subject's wrinkles (dcs_synthetic.wrinkles): folds driven by the expressions, as
deep and as wide as they are given, filmed by the rig as geometry (a camera's depth sees each groove
where the smooth head has none), off by default; and texture.displacement refusing a topology with
no UV layout before anything runs."""

import numpy as np
import pytest

from dcsflow.engine import cli
from dcsflow.face import ict
from dcsflow.face.surface import Surface, vertex_normals
from conftest import write_graph


@pytest.fixture(scope="module")
def fine():
    from dcs_synthetic import wrinkles
    model = ict.load()
    return model, wrinkles.of_topology({"faces": model.faces}, len(model.neutral))


def _full_depths():
    from dcs_synthetic import wrinkles
    return np.array([f.depth_mm for f in wrinkles.FOLDS])


def test_folds_follow_their_drivers_and_are_off_at_the_neutral_face():
    from dcs_synthetic import wrinkles
    names = ict.load().expression_names
    w = np.zeros((3, len(names)), np.float32)
    w[1, names.index("mouthSmile_L")] = 0.5
    w[2, names.index("browInnerUp_R")] = 2.0          # clipped to full strength
    d = wrinkles.depths(w, names)
    assert d.shape == (3, len(wrinkles.FOLDS)) and not d[0].any()
    smiling = {n for n, x in zip(wrinkles.NAMES, d[1]) if x > 0}
    assert smiling == {"crows_feet_0_L", "crows_feet_1_L", "crows_feet_2_L", "nasolabial_L"}
    assert d[1, wrinkles.NAMES.index("nasolabial_L")] == pytest.approx(0.7)
    forehead = [wrinkles.NAMES.index(f"forehead_{k}") for k in range(3)]
    assert np.allclose(d[2, forehead], [f.depth_mm for f in (wrinkles.FOLDS[k] for k in forehead)])
    assert all(0.3 <= f.depth_mm <= 1.5 and 1.0 <= f.width_mm <= 4.0 for f in wrinkles.FOLDS)


def test_a_groove_is_as_deep_and_as_wide_as_given_across_its_curve():
    from dcs_synthetic import wrinkles
    k = wrinkles.NAMES.index("nasolabial_L")
    fold, curve = wrinkles.FOLDS[k], wrinkles.curves()[k]
    middle = len(curve.points) // 2
    tangent = curve.points[middle + 1] - curve.points[middle - 1]
    across = np.cross(tangent, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    s = np.linspace(-6.0, 6.0, 241)
    depths = np.zeros(len(wrinkles.FOLDS))
    depths[k] = fold.depth_mm
    profile = wrinkles.profiles(curve.points[middle] + s[:, None] * across) @ depths
    assert profile.min() == pytest.approx(-fold.depth_mm, rel=0.02)
    half = s[profile <= -fold.depth_mm / 2]
    assert half.max() - half.min() == pytest.approx(fold.width_mm, abs=0.15)
    assert abs(profile[[0, -1]]).max() < 1e-3


def test_the_fine_head_is_the_head_where_flat_and_moves_by_the_field(fine):
    from dcs_synthetic import wrinkles
    model, head = fine
    verts = model.neutral.astype(np.float32)
    normals = vertex_normals(verts, model.faces)
    surface = Surface(verts, model.faces)
    flat = head.surface(verts, normals, np.zeros(len(wrinkles.FOLDS)))
    assert np.abs(flat[:len(verts)] - verts).max() == 0 and surface.distance(flat).max() < 1e-4
    moved = head.surface(verts, normals, _full_depths())
    offset = np.einsum("ij,ij->i", moved - flat, np.asarray(head.spread @ normals))
    assert -1.45 < offset.min() < -1.3 and offset.max() < 1e-6
    # the fine triangles share their cut edges: every edge is two triangles' but those on the cut's
    # rim (and the head's own border)
    edges = np.sort(np.concatenate([head.faces[:, [0, 1]], head.faces[:, [1, 2]], head.faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2 and (counts == 1).sum() < 0.02 * len(counts)
    assert len(head.uv) == 3 * len(head.faces) and head.uv.min() >= 0


def test_the_rig_films_the_grooves_as_depth(fine):
    """A mono camera's depth of the wrinkled head against the smooth one: deeper by the grooves
    (up to a fold's depth over the view's cosine) and the same away from them."""
    from dcs_synthetic import wrinkles
    from dcs_synthetic.rig import Renderer, Rig, build_rig
    model, head = fine
    params = {p.name: p.default for p in Rig.params}
    cam = build_rig(params)[0][0]
    verts = model.neutral.astype(np.float32)[None]
    smiling = np.zeros((1, len(wrinkles.FOLDS)), np.float32)
    smiling[0, wrinkles.NAMES.index("nasolabial_L")] = 1.4
    smiling[0, wrinkles.NAMES.index("nasolabial_R")] = 1.4
    points, topology, _ = wrinkles.film({"faces": model.faces}, verts, smiling, np.zeros((verts.shape[1], 3)))

    def depth(v, f):
        r = Renderer(v, f)
        seen, tri, uv = r.hits(cam)
        table = r.table(r.verts)
        p = np.asarray(table[0])[:, tri] + np.asarray(table[1])[:, tri] * uv[0] + np.asarray(table[2])[:, tri] * uv[1]
        out = np.full(cam.width * cam.height, np.nan)
        out[seen] = (p.T - cam.centre) @ cam.R[2]
        return out
    difference = depth(points[0], topology["faces"]) - depth(verts[0], model.faces)
    seen = np.isfinite(difference)
    assert 0.8 < np.nanmax(difference) < 1.4 / 0.3
    assert np.mean(np.abs(difference[seen]) < 0.01) > 0.9


def test_the_performance_has_no_wrinkles_unless_asked():
    from dcs_synthetic.performance import Performance
    from dcs_synthetic import wrinkles
    params = {p.name: p.default for p in Performance.params}
    assert params["wrinkles"] is False
    spec = Performance().specs(dict(params, frames=3), {}, None)["wrinkles"]
    assert spec.frame_shape == (len(wrinkles.FOLDS),) and tuple(spec.labels) == wrinkles.NAMES


#: a topology with faces and no UVs, its spec saying so (dcsflow.face.topologyspec)
PLUGIN = '''
import numpy as np
from dcsflow import Node, Port, RaggedSpec, StaticSpec, hookimpl
from dcsflow.face import ict, topologyspec


class Bare(Node):
    type = "test.bare_topology"
    doc = "The ICT head's faces without its UVs, and the mesh as a scan."
    takes_truth = True
    inputs = (Port("mesh", "mesh.sequence"),)
    outputs = (Port("topology", "mesh.topology"), Port("scan", "scan"))

    def specs(self, params, inputs, types):
        n = inputs["mesh"].n_frames
        return {"topology": StaticSpec(n, labels=topologyspec.labels({"faces": ict.mesh()[1]})), "scan": RaggedSpec(n)}

    def compute_static(self, ctx):
        return {"topology": {"faces": ict.mesh()[1]}}

    def compute(self, ctx):
        return {"scan": [{"vertices": v, "faces": ict.mesh()[1].astype(np.int32), "rgb": np.zeros((len(v), 3), np.uint8)}
                         for v in ctx.read("mesh")]}


@hookimpl
def dcsflow_node_types():
    return [Bare]
'''


def test_a_topology_without_uvs_is_refused_at_plan_time_naming_the_node(tmp_path, capsys):
    (tmp_path / "bare.py").write_text(PLUGIN)
    g = write_graph(tmp_path, f"""\
dcsflow: 1
plugins: [{tmp_path / 'bare.py'}]
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: 1}}}}
  - {{id: bare, type: test.bare_topology, truth: [mesh], inputs: {{mesh: performance.mesh}}}}
  - {{id: detail, type: texture.displacement, truth: [mesh],
     inputs: {{mesh: performance.mesh, topology: bare.topology, scan: bare.scan}}}}
""")
    assert cli.main(["run", str(g), "--store", str(tmp_path / "t.dcs"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "node 'detail'" in err and "input 'topology' has no UV layout" in err and "Traceback" not in err
