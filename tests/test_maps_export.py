"""Displacement maps in the USD and FBX exports: export.maps' folder (input maps) displaces each
textured tile's material, read back by pxr and ufbx; bad input is refused naming the node; and
Blender's importers, with tests/blender/render_texture.py's wiring, find each map feeding the
material's displacement."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dcsflow.engine import cli
from conftest import blender_python, write_graph

TILES = (1001, 1002)
SIZE = 16

#: a flat grey atlas and a known displacement per frame (frame f, tile k: f + k / 10 mm at every
#: texel), with both infos: what texture.bake and texture.displacement give, without baking
PLUGIN = f'''
import numpy as np
from dcsflow import FrameSpec, Node, Param, Port, StaticSpec, hookimpl


class Maps(Node):
    type = "test.maps"
    doc = "A grey atlas and known displacement maps of a mesh sequence's frames."
    inputs = (Port("mesh", "mesh.sequence"),)
    outputs = (Port("texture", "texture"), Port("info", "texture.info"),
               Port("displacement", "texture.displacement"), Port("map_info", "texture.map_info"))
    params = (Param("map_tiles", "list", {list(TILES)}, "the maps' tiles", item_kind="int", min=1001, max=1999),)

    def specs(self, params, inputs, types):
        n, t = inputs["mesh"].n_frames, len(params["map_tiles"])
        return {{"texture": FrameSpec(n, ({len(TILES)}, {SIZE}, {SIZE}, 3), "uint8"), "info": StaticSpec(n),
                "displacement": FrameSpec(n, (t, {SIZE}, {SIZE}), "float32"), "map_info": StaticSpec(n)}}

    def compute_static(self, ctx):
        return {{"info": {{"tiles": {list(TILES)}, "size": {SIZE}, "bit_depth": 8, "colour_space": "srgb",
                         "cameras": []}},
                "map_info": {{"tiles": list(ctx.params["map_tiles"]), "size": {SIZE}}}}}

    def compute(self, ctx):
        n, t = len(ctx.frames), len(ctx.params["map_tiles"])
        value = np.array([[f + k / 10 for k in range(t)] for f in ctx.frames], np.float32)
        return {{"texture": np.full((n, {len(TILES)}, {SIZE}, {SIZE}, 3), 128, np.uint8),
                "displacement": np.broadcast_to(value[:, :, None, None], (n, t, {SIZE}, {SIZE})).copy()}}


@hookimpl
def dcsflow_node_types():
    return [Maps]
'''

GRAPH = """\
dcsflow: 1
plugins: [{plugin}]
nodes:
  - {{id: performance, type: synthetic.performance, params: {{frames: 2}}}}
  - {{id: source, type: test.maps, truth: [mesh], params: {{map_tiles: {map_tiles}}}, inputs: {{mesh: performance.mesh}}}}
  - {{id: textures, type: export.texture, inputs: {{texture: source.texture, info: source.info}}}}
  - {{id: maps, type: export.maps, params: {{pixel_type: float}}, inputs: {{displacement: source.displacement,
     info: source.map_info}}}}
  - {{id: usd, type: export.usd, inputs: {{mesh: performance.mesh, topology: performance.topology,
     {texture}maps: maps.folder}}}}
  - {{id: fbx, type: export.fbx, params: {{rig: cache}}, inputs: {{mesh: performance.mesh,
     topology: performance.topology, {texture}maps: maps.folder}}}}
"""


def _run(tmp: Path, map_tiles=list(TILES), texture="textures: textures.folder, ") -> int:
    (tmp / "maps_source.py").write_text(PLUGIN)
    graph = write_graph(tmp, GRAPH.format(plugin=tmp / "maps_source.py", map_tiles=map_tiles, texture=texture))
    return cli.main(["run", str(graph), "--store", str(tmp / "t.dcs"), "--out", str(tmp / "out")])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("maps_export")
    assert _run(tmp) == 0
    return tmp / "out"


def test_usd_materials_take_each_tiles_map_as_their_displacement(exported):
    """pxr: each tile's UsdPreviewSurface has its displacement fed by a raw UsdUVTexture of the
    tile's map, its file time-sampled per frame, scaled to the stage's cm; the material's
    displacement output is connected."""
    import OpenEXR
    from pxr import Usd, UsdShade
    stage = Usd.Stage.Open(str(exported / "usd.usdc"))
    for k, tile in enumerate(TILES):
        material = UsdShade.Material(stage.GetPrimAtPath(f"/dcsflow/usd_looks/tile{tile}"))
        assert material.GetDisplacementOutput().GetConnectedSource()[0].GetPath().name == "surface"
        surface = UsdShade.Shader(stage.GetPrimAtPath(material.GetPath().AppendChild("surface")))
        source, output, _ = surface.GetInput("displacement").GetConnectedSource()
        image = UsdShade.Shader(source.GetPrim())
        assert (image.GetIdAttr().Get(), output) == ("UsdUVTexture", "r")
        assert image.GetInput("sourceColorSpace").Get() == "raw"
        assert tuple(image.GetInput("scale").Get()) == pytest.approx((0.1,) * 4)   # mm to the stage's cm
        file_attr = image.GetInput("file").GetAttr()
        assert file_attr.GetTimeSamples() == [0.0, 1.0]
        for f in range(2):
            assert file_attr.Get(f).path == f"./maps/displacement.{tile}.{f:06d}.exr"
            with OpenEXR.File(str(exported / file_attr.Get(f).path)) as exr:
                assert np.all(exr.channels()["Y"].pixels == np.float32(f + k / 10))


def test_fbx_materials_take_each_tiles_map_as_their_displacement_colour(exported):
    """ufbx: each tile's material has a DisplacementColor texture of the tile's first map and a
    DisplacementFactor of the file's cm a mm; the diffuse texture stays."""
    from dcs_export.readback import ufbx_materials
    materials = ufbx_materials(exported / "fbx.fbx")
    assert [m["name"] for m in materials] == [f"fbx_tile{t}" for t in TILES]
    for m, tile in zip(materials, TILES):
        assert m["displacement"] == f"maps/displacement.{tile}.000000.exr" and (exported / m["displacement"]).exists()
        assert m["displacement_factor"] == pytest.approx(0.1)
        assert m["diffuse"] == f"textures/texture.{tile}.000000.png"
    assert json.loads((exported / "maps" / "maps.json").read_text())["tiles"] == list(TILES)


def test_maps_without_a_texture_are_refused_before_running_naming_the_node(tmp_path, capsys):
    assert _run(tmp_path, texture="") == 2
    err = capsys.readouterr().err
    assert "node 'usd'" in err and "input 'maps'" in err and "Traceback" not in err


def test_maps_missing_a_textured_tile_fail_naming_the_node_and_the_tile(tmp_path, capsys):
    assert _run(tmp_path, map_tiles=[1001]) == 1
    err = capsys.readouterr().err
    assert "usd" in err and "no map of tile 1002" in err


@pytest.mark.slow
def test_blender_finds_each_map_feeding_the_materials_displacement(exported, tmp_path):
    """Blender's USD and FBX importers, and render_texture.py's wiring of what they leave out:
    every material's displacement is an image node of its tile's map."""
    py = blender_python()
    script = Path(__file__).parent / "blender" / "render_texture.py"
    job = [{"kind": kind, "path": str(exported / name), "frame": 1, "png": str(tmp_path / f"{kind}.png"), "size": 64,
            "vertex": 0, "maps": True} for kind, name in (("usd", "usd.usdc"), ("fbx", "fbx.fbx"))]
    (tmp_path / "job.json").write_text(json.dumps(job))
    subprocess.run([str(py), str(script), str(tmp_path / "job.json"), str(tmp_path / "out.json")], check=True,
                   capture_output=True, timeout=300)
    for kind, result in zip(("usd", "fbx"), json.loads((tmp_path / "out.json").read_text())):
        relief = sorted((Path(r["file"]).name, r["material"], r["scale"]) for r in result["displacement"])
        # Blender's importers load a texture's first file (USD's time samples and FBX's numbered files unread)
        assert [(name, material) for name, material, _ in relief] == [
            (f"displacement.{t}.000000.exr", f"{'fbx_' if kind == 'fbx' else ''}tile{t}") for t in TILES], kind
        assert [scale for _, _, scale in relief] == pytest.approx([0.1] * len(TILES))   # mm to the file's cm
