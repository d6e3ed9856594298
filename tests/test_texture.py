"""Textures (issue 21): the UV atlas and its checks, pull-push filling, and texture.bake on a
synthetic take against the true albedo laid out by the benchmark's own rasterizer; a camera out of
balance evened out; a dropped camera image and a mesh without UVs named."""

import numpy as np
import pytest

from dcsflow import Store
from dcsflow.engine import cli
from dcsflow.face import ict
from dcsflow.face.camera import cameras_of
from dcs_texture import accuracy
from dcs_texture.atlas import AtlasError, atlas_of, check_layout
from dcs_texture.fill import pull_push
from conftest import write_graph

SIZE = 256
TILES = (1001, 1002)

TAKE = """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 2}}
  - {id: rig, type: synthetic.rig, inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - {id: bake, type: texture.bake, truth: [mesh], params: {size: %d, tiles: [1001, 1002], colour_space: linear},
     inputs: {mesh: performance.mesh, topology: performance.topology, colour: rig.colour, calibration: rig.calibration}}
""" % SIZE


def _head_topology() -> dict:
    m = ict.load()
    return {"faces": m.faces, "uv": m.uv, "faces_uv": m.faces_uv}


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("texture")
    g = write_graph(tmp, TAKE)
    assert cli.main(["run", str(g), "--store", str(tmp / "t.dcs"), "--out", str(tmp / "out")]) == 0
    return tmp, Store.open(str(tmp / "t.dcs"), "r")


def _truth(store: Store, frame: int):
    topo = store.read_static("performance", "topology")
    lay = accuracy.layout(topo["faces_uv"], topo["uv"], SIZE, TILES)
    albedo = accuracy.at_texels(lay, topo["faces"], store.read_static("performance", "albedo"))
    verts = store.read_frames("performance", "mesh", range(frame, frame + 1))[0].astype(np.float64)
    seen = accuracy.seen(lay, topo["faces"], verts, cameras_of(store.read_static("rig", "calibration"), "colour"),
                         0.2)
    return lay, albedo, seen


def test_bake_matches_the_true_albedo_where_a_camera_sees_it(baked):
    _, store = baked
    lay, albedo, seen = _truth(store, 1)
    texture = store.read_frames("bake", "texture", range(1, 2))[0]
    source = store.read_frames("bake", "source", range(1, 2))[0]
    assert texture.shape == (2, SIZE, SIZE, 3) and texture.dtype == np.uint8
    tex = texture[lay.on_mesh].astype(np.float64)
    assert accuracy.psnr(tex[seen], albedo[seen]) > 28.0
    assert (source[lay.on_mesh][seen] > 0).mean() > 0.95
    # every texel has a colour, also those off the mesh (the fill), none of them black
    assert texture.reshape(-1, 3).max(1).min() > 20
    stats = store.read_frames("bake", "stats", range(0, 2))
    assert 0.5 < stats[1, 0] <= 1.0 and abs(stats[1, 1:5].sum() - 1.0) < 1e-6


def test_one_camera_out_of_balance_is_evened_out(baked, tmp_path):
    """The colour camera of pod 1 a third darker in red: its gain found, and the texture as before."""
    tmp, store = baked
    images = store.read_frames("rig", "colour", range(0, 1))[0].copy()
    topo = store.read_static("performance", "topology")
    from dcs_texture.atlas import atlas_of
    from dcs_texture.blend import BlendParams, blend
    cams = cameras_of(store.read_static("rig", "calibration"), "colour")
    verts = store.read_frames("performance", "mesh", range(0, 1))[0]
    a = atlas_of(topo, len(verts), SIZE, TILES)
    before = blend(verts, topo["faces"], a.weights, cams, images, BlendParams(colour_space="linear"))
    images[1, ..., 0] = (images[1, ..., 0] * (2 / 3)).astype(np.uint8)
    after = blend(verts, topo["faces"], a.weights, cams, images, BlendParams(colour_space="linear"))
    ratio = after.gains[:, 0] / after.gains[:, 0].mean()
    assert abs(ratio[1] / np.delete(ratio, 1).mean() - 1.5) < 0.1
    # evened out, the red differs from before by one gain over the whole texture (which camera was
    # right nobody knows: the cameras' mean gain stays 1); left as it is, by where pod 1 looks
    seen = (before.weight > 0) & (before.colour[:, 0] > 0.05)

    def spread(b) -> float:
        ratio = b.colour[seen, 0] / before.colour[seen, 0]
        return float(np.std(ratio) / np.mean(ratio))
    unbalanced = blend(verts, topo["faces"], a.weights, cams, images, BlendParams(colour_space="linear", even_out=False))
    assert spread(after) < 0.03 and spread(unbalanced) > 2 * spread(after)


class _Context:
    """What texture.bake's compute reads, from the baked take's store: frame 0 at 64 texels a side,
    with a change to its inputs."""

    def __init__(self, store: Store, blank_camera: int | None = None, drop_uv: bool = False):
        from dcs_texture.node import Bake
        self.store, self.blank, self.drop_uv = store, blank_camera, drop_uv
        self.params = {p.name: p.default for p in Bake.params} | {"size": 64, "tiles": [1001, 1002],
                                                                 "colour_space": "linear"}
        self.frames = range(0, 1)
        self.warnings = []

    def static(self, port):
        value = self.store.read_static("rig" if port == "calibration" else "performance", port)
        if port == "topology" and self.drop_uv:
            value = {"faces": value["faces"]}
        return value

    def read(self, port):
        if port == "mesh":
            return self.store.read_frames("performance", "mesh", range(0, 1))
        images = self.store.read_frames("rig", "colour", range(0, 1)).copy()
        if self.blank is not None:
            images[0, self.blank] = 0
        return images

    def warn(self, message, frame=None):
        self.warnings.append((frame, message))


def test_a_blank_camera_image_is_a_warning_naming_frame_and_camera(baked):
    from dcs_texture.node import Bake
    ctx = _Context(baked[1], blank_camera=2)
    out = Bake().compute(ctx)
    assert any(f == 0 and "pod2.colour" in m and "blank" in m for f, m in ctx.warnings)
    assert out["stats"][0, 1 + 2] == 0.0 and out["source"].max() <= 4 and 3 not in np.unique(out["source"])


def test_a_mesh_without_uvs_is_an_error_naming_the_input(baked):
    from dcsflow import SpecError
    from dcs_texture.node import Bake
    with pytest.raises(SpecError, match="input 'topology': the mesh has no UVs"):
        Bake().compute(_Context(baked[1], drop_uv=True))


def test_layout_checks_name_what_is_wrong():
    topo = _head_topology()
    n = len(ict.load().neutral)
    check_layout(topo, TILES, n)
    with pytest.raises(AtlasError, match="tile"):
        check_layout(topo, (1001,), n)
    with pytest.raises(AtlasError, match="no UVs"):
        check_layout({"faces": topo["faces"]}, TILES, n)
    bad = dict(topo, uv=topo["uv"].copy())
    bad["uv"][topo["faces_uv"][5, 0]] = [0.999, 0.5]
    bad["uv"][topo["faces_uv"][5, 1]] = [1.01, 0.5]
    with pytest.raises(AtlasError, match="across a UDIM tile border"):
        check_layout(bad, TILES, n)
    neg = dict(topo, uv=topo["uv"] - 0.5)
    with pytest.raises(AtlasError, match="negative"):
        check_layout(neg, TILES, n)


def test_atlas_maps_each_texel_to_its_triangle():
    """The atlas's barycentric matrix gives a texel the UV it is centred at."""
    topo = _head_topology()
    m = ict.load()
    a = atlas_of(topo, len(m.neutral), 128, TILES)
    lay = accuracy.layout(topo["faces_uv"], topo["uv"], 128, TILES)
    # the same texels, give or take the border ones the two rasterizers split differently
    mine = np.zeros(lay.triangle.shape, bool).ravel()
    mine[a.texel[a.inside]] = True
    both = mine.reshape(lay.triangle.shape) & lay.on_mesh
    assert both.sum() > 0.97 * lay.on_mesh.sum()
    # positions on the neutral head agree where both say a texel lies
    pos_atlas = a.image(np.asarray(a.weights @ m.neutral.astype(np.float64)))
    pos_truth = np.zeros((*lay.triangle.shape, 3))
    pos_truth[lay.on_mesh] = accuracy.at_texels(lay, topo["faces"], m.neutral)
    assert np.median(np.linalg.norm(pos_atlas[both] - pos_truth[both], axis=1)) < 0.05


def test_pull_push_keeps_known_texels_and_fills_the_rest():
    rng = np.random.default_rng(0)
    colour = rng.uniform(0, 1, (64, 48, 3)).astype(np.float32)
    known = (rng.uniform(size=(64, 48)) < 0.3).astype(np.float32)
    known[:, :20] = 0
    out = pull_push(colour, known)
    k = known > 0
    assert np.allclose(out[k], colour[k])
    assert np.isfinite(out).all() and out[~k].min() >= 0 and out[~k].max() <= 1
    # a hole far from everything takes the colour of what surrounds it
    flat = np.full((32, 32, 3), 0.25, np.float32)
    ring = np.ones((32, 32), np.float32)
    ring[8:24, 8:24] = 0
    assert np.allclose(pull_push(flat, ring), 0.25, atol=1e-5)
