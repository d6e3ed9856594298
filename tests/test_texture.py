"""Textures: the UV atlas and its checks, pull-push filling, and texture.bake on a
synthetic take against the true albedo laid out by the benchmark's own rasterizer; a camera out of
balance evened out; a dropped camera image and a mesh without UVs named."""

import json
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from dcsflow import Store
from dcsflow.engine import cli
from dcsflow.face import ict
from dcsflow.face.camera import cameras_of
from dcs_texture import accuracy
from dcs_texture.atlas import AtlasError, atlas_of, check_layout
from dcs_texture.fill import pull_push
from conftest import blender_python, write_graph

SIZE = 256
TILES = (1001, 1002)

TAKE = """\
dcsflow: 1
nodes:
  - {id: performance, type: synthetic.performance, params: {frames: 2}}
  - {id: rig, type: synthetic.rig, inputs: {mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}
  - {id: bake, type: texture.bake, truth: [mesh], params: {size: %d, tiles: [1001, 1002], camera_colour_space: linear},
     inputs: {mesh: performance.mesh, topology: performance.topology, colour: rig.colour, calibration: rig.calibration}}
  - {id: atlas, type: export.texture, inputs: {texture: bake.texture, info: bake.info, source: bake.source, stats: bake.stats}}
  - {id: usd, type: export.usd, truth: [mesh],
     inputs: {mesh: performance.mesh, topology: performance.topology, texture: bake.texture, texture_info: bake.info}}
  - {id: fbx, type: export.fbx, truth: [mesh], params: {rig: cache},
     inputs: {mesh: performance.mesh, topology: performance.topology, texture: bake.texture, texture_info: bake.info}}
  - {id: wrl, type: export.vrml, truth: [mesh],
     inputs: {mesh: performance.mesh, topology: performance.topology, texture: bake.texture, texture_info: bake.info}}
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
    albedo = accuracy.srgb_codes(accuracy.at_texels(lay, topo["faces"], store.read_static("performance", "albedo")))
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
    before = blend(verts, topo["faces"], a.points, cams, images, BlendParams(camera_space="linear"))
    images[1, ..., 0] = (images[1, ..., 0] * (2 / 3)).astype(np.uint8)
    after = blend(verts, topo["faces"], a.points, cams, images, BlendParams(camera_space="linear"))
    ratio = after.gains[:, 0] / after.gains[:, 0].mean()
    assert abs(ratio[1] / np.delete(ratio, 1).mean() - 1.5) < 0.1
    # evened out, the red differs from before by one gain over the whole texture (which camera was
    # right nobody knows: the cameras' mean gain stays 1); left as it is, by where pod 1 looks
    seen = (before.weight > 0) & (before.colour[0] > 0.05)

    def spread(b) -> float:
        ratio = b.colour[0, seen] / before.colour[0, seen]
        return float(np.std(ratio) / np.mean(ratio))
    unbalanced = blend(verts, topo["faces"], a.points, cams, images, BlendParams(camera_space="linear", even_out=False))
    assert spread(after) < 0.03 and spread(unbalanced) > 2 * spread(after)


class _Context:
    """What texture.bake's compute reads, from the baked take's store: frame 0 at 64 texels a side,
    with a change to its inputs."""

    def __init__(self, store: Store, blank_camera: int | slice | None = None, drop_uv: bool = False):
        from dcs_texture.node import Bake
        self.store, self.blank, self.drop_uv = store, blank_camera, drop_uv
        self.params = {p.name: p.default for p in Bake.params} | {"size": 64, "tiles": [1001, 1002],
                                                                 "camera_colour_space": "linear"}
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


def test_a_frame_with_every_camera_blank_is_an_error_naming_it(baked):
    from dcs_texture.node import Bake
    with pytest.raises(ValueError, match="frame 0: every colour camera's image is blank"):
        Bake().compute(_Context(baked[1], blank_camera=slice(None)))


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
    pos_atlas = a.image(np.asarray(a.points.interpolate @ m.neutral.astype(np.float64)))
    pos_truth = np.zeros((*lay.triangle.shape, 3))
    pos_truth[lay.on_mesh] = accuracy.at_texels(lay, topo["faces"], m.neutral)
    assert np.median(np.linalg.norm(pos_atlas[both] - pos_truth[both], axis=1)) < 0.05


def test_a_camera_looks_at_exactly_the_blocks_that_touch_what_it_faces():
    """Runs of blocks against a brute-force check: the points of every block with a point drawing
    on a masked vertex, their rows as fancy indexing gives them, every 16th point's place."""
    import scipy.sparse as sp
    from dcs_texture.points import runs_touching, surface_points
    rng = np.random.default_rng(3)
    n, v = 5000, 300
    corners = rng.integers(0, v, (n, 3))
    interpolate = sp.csr_matrix((rng.uniform(0.1, 1, 3 * n), (np.repeat(np.arange(n), 3), corners.ravel())), (n, v))
    starts = np.sort(rng.choice(np.arange(1, n), 120, replace=False))
    points = surface_points(interpolate, np.concatenate([[0], starts]))
    for share in (0.0, 0.02, 0.3, 1.0):
        mask = rng.uniform(size=v) < share
        runs = runs_touching(points, mask)
        edges = np.concatenate([[0], starts, [n]])
        want = np.concatenate([np.arange(a, b) for a, b in zip(edges[:-1], edges[1:]) if mask[corners[a:b]].any()]
                              or [np.zeros(0, int)])
        got = runs.rows(np.arange(n))
        assert np.array_equal(got, want)
        values = rng.normal(size=(n, 4))
        assert np.array_equal(runs.rows(values), values[want])
        places, every = runs.every(16)
        assert np.array_equal(want[places], want[want % 16 == 0]) and np.array_equal(every, want[want % 16 == 0] // 16)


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


def test_export_texture_writes_png_sequences_masks_and_sidecars(baked):
    tmp, store = baked
    folder = tmp / "out" / "atlas"
    texture = store.read_frames("bake", "texture", range(0, 2))
    source = store.read_frames("bake", "source", range(0, 2))
    for f in range(2):
        for k, tile in enumerate(TILES):
            png = cv2.imread(str(folder / f"texture.{tile}.{f:06d}.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]
            assert np.array_equal(png, texture[f, k])
            mask = cv2.imread(str(folder / f"mask.{tile}.{f:06d}.png"), cv2.IMREAD_UNCHANGED)
            assert np.array_equal(mask > 0, source[f, k] > 0) and set(np.unique(mask)) <= {0, 255}
        side = json.loads((folder / f"texture.{f:06d}.json").read_text())
        stats = store.read_frames("bake", "stats", range(f, f + 1))[0]
        assert side["frame"] == f and side["coverage"] == pytest.approx(stats[0], abs=1e-6)
        assert list(side["cameras"]) == [f"pod{k}.colour" for k in range(4)]
        assert side["cameras"]["pod1.colour"]["share"] == pytest.approx(stats[2], abs=1e-6)
    info = json.loads((folder / "texture.json").read_text())
    assert info["tiles"] == list(TILES) and info["colour_space"] == "srgb" and info["size"] == SIZE


def test_usd_and_fbx_carry_a_textured_material_per_tile(baked):
    from pxr import Usd, UsdGeom, UsdShade
    from dcs_export.readback import ufbx_materials
    tmp, store = baked
    out = tmp / "out"
    topo = store.read_static("performance", "topology")
    tile_of_face = np.floor(topo["uv"][topo["faces_uv"]].mean(1)[:, 0]).astype(int)
    stage = Usd.Stage.Open(str(out / "usd.usdc"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/dcsflow/usd"))
    subsets = UsdShade.MaterialBindingAPI(mesh).GetMaterialBindSubsets()
    assert sorted(s.GetPrim().GetName() for s in subsets) == ["tile1001", "tile1002"]
    for subset in subsets:
        k = TILES.index(int(subset.GetPrim().GetName().removeprefix("tile")))
        faces = np.array(subset.GetIndicesAttr().Get())
        assert np.array_equal(np.sort(faces), np.flatnonzero(tile_of_face == k))
        material = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial()[0]
        image = UsdShade.Shader(stage.GetPrimAtPath(material.GetPath().AppendChild("texture")))
        file_attr = image.GetInput("file").GetAttr()
        assert file_attr.GetTimeSamples() == [0.0, 1.0]
        for f in range(2):
            path = out / file_attr.Get(f).path
            png = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1]
            assert np.array_equal(png, store.read_frames("bake", "texture", range(f, f + 1))[0, k])
        assert image.GetInput("wrapS").Get() == "repeat" and image.GetInput("sourceColorSpace").Get() == "sRGB"
    materials = ufbx_materials(out / "fbx.fbx")
    assert [m["name"] for m in materials] == ["fbx_tile1001", "fbx_tile1002"]
    for k, m in enumerate(materials):
        assert m["diffuse"] == f"fbx_textures/texture.{TILES[k]}.000000.png" and (out / m["diffuse"]).exists()
        assert m["faces"] == (tile_of_face == k).sum()


def test_vrml_of_the_conformed_sequence_carries_a_shape_per_tile_with_its_frame_image(baked):
    """Read back with a parser of its own (shapes, ImageTexture urls, TextureCoordinate, indices)."""
    import re
    tmp, store = baked
    topo = store.read_static("performance", "topology")
    tile_of_face = np.floor(topo["uv"][topo["faces_uv"]].mean(1)[:, 0]).astype(int)
    for f in range(2):
        text = (tmp / "out" / "wrl" / f"{f:06d}.wrl").read_text()
        urls = re.findall(r'ImageTexture \{ url "([^"]+)" \}', text)
        assert urls == [f"textures/texture.{t}.{f:06d}.png" for t in TILES]
        assert all((tmp / "out" / "wrl" / u).exists() for u in urls)
        uv = re.search(r"TextureCoordinate \{ point \[\n(.*?)\] \}", text, re.S).group(1)
        assert len(uv.strip().splitlines()) == len(topo["uv"])
        for k, block in enumerate(re.findall(r"texCoordIndex \[\n(.*?)\]", text, re.S)):
            ids = np.array([[int(v) for v in line.split(",")[:3]] for line in block.strip().splitlines()])
            assert len(ids) == (tile_of_face == k).sum() and set(np.unique(ids)) <= set(np.unique(topo["faces_uv"]))


CHEEK = 2217  # a vertex of the ICT head's right cheek (x -40, y -1, z 97 mm on the neutral), facing the front


def test_blender_renders_the_texture_from_usd_and_fbx(baked, tmp_path):
    py = blender_python()
    out = baked[0] / "out"
    job = [{"kind": kind, "path": str(out / name), "frame": 1, "png": str(tmp_path / f"{kind}.png"), "size": 160,
            "vertex": CHEEK} for kind, name in (("usd", "usd.usdc"), ("fbx", "fbx.fbx"))]
    (tmp_path / "job.json").write_text(json.dumps(job))
    script = Path(__file__).parent / "blender" / "render_texture.py"
    done = subprocess.run([str(py), str(script), str(tmp_path / "job.json"), str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    for entry, res in zip(job, json.loads((tmp_path / "out.json").read_text())):
        files = sorted(Path(i["file"]).name for i in res["images"] if i["base_color"])
        assert files == ["texture.1001.000000.png", "texture.1002.000000.png"], (entry["kind"], res["images"])
        r, g, b = res["probe_rgb"]
        # skin: red over green over blue, well above the background; a grey default would have r = g = b
        assert r > g > b and r - b > 0.05 and r > 3 * max(res["corner_rgb"]), (entry["kind"], res)


def test_the_seam_figure_sees_a_camera_out_of_balance(baked):
    """The benchmark's view-boundary figure on one frame: a camera a third darker, not evened out,
    makes the colour jump across its boundaries; evened out, it does not."""
    from dcs_texture.blend import BlendParams, blend
    from dcs_texture.colour import srgb_codes
    _, store = baked
    topo = store.read_static("performance", "topology")
    verts = store.read_frames("performance", "mesh", range(0, 1))[0]
    cams = cameras_of(store.read_static("rig", "calibration"), "colour")
    a = atlas_of(topo, len(verts), SIZE, TILES)
    lay, albedo, seen = _truth(store, 0)
    mask = np.zeros(lay.triangle.shape, bool)
    mask[lay.on_mesh] = seen
    points = np.zeros((*lay.triangle.shape, 3))
    points[lay.on_mesh] = accuracy.at_texels(lay, topo["faces"], verts)
    images = store.read_frames("rig", "colour", range(0, 1))[0].copy()
    images[1] = (images[1] * (2 / 3)).astype(np.uint8)

    def jump_ratio(even_out: bool) -> float:
        b = blend(verts, topo["faces"], a.points, cams, images, BlendParams(camera_space="linear", even_out=even_out))
        texture = a.image(srgb_codes(b.colour.T))
        source = a.image(np.where(b.weight > 0, b.best + 1, 0).astype(np.uint8))
        across, beside = accuracy.view_seams(texture.astype(np.float64), source, mask, points)
        return across / beside
    assert jump_ratio(False) > 1.5 * jump_ratio(True)
