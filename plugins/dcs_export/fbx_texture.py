"""``export.fbx`` with a texture atlas: a Phong material per UDIM tile, its diffuse colour a
texture of the tile's image (the first frame's; the numbered files of every frame in the same
folder, as packages load an image sequence), on the faces whose UVs lie in the tile; with
displacement maps, its DisplacementColor (the FBX SDK's FbxSurfaceMaterial::sDisplacementColor,
which Maya's importer reads as the shading group's displacement) a texture of the tile's map."""

from __future__ import annotations

import numpy as np

from . import fbxbinary as fb
from .fbxscene import Scene, name_of, p70
from .maps import displacement_files
from .textures import faces_per_tile, texture_files, tiles_of


def _material_layer(geom: fb.Record, material_of_face: np.ndarray) -> None:
    """The geometry's material index per polygon, as layer 0's LayerElementMaterial."""
    element = fb.Record("LayerElementMaterial", [fb.i32(0)])
    element.add("Version", fb.i32(101))
    element.add("Name", fb.string(""))
    element.add("MappingInformationType", fb.string("ByPolygon"))
    element.add("ReferenceInformationType", fb.string("IndexToDirect"))
    element.add("Materials", fb.array("i", material_of_face.astype(np.int64)))
    layer = next(c for c in geom.children if c.name == "Layer")
    geom.children.insert(geom.children.index(layer), element)
    layer.add("LayerElement").children = [fb.Record("Type", [fb.string("LayerElementMaterial")]),
                                          fb.Record("TypedIndex", [fb.i32(0)])]


def add_textures(ctx, scene: Scene, mesh_id: int, geom: fb.Record, frames: range, scale: float) -> None:
    """A textured material per tile on the mesh model, its images input texture written as PNGs
    beside the FBX or those of input textures' folder; with input maps, its DisplacementColor a
    texture of the tile's displacement map (mm along the normal), DisplacementFactor ``scale``
    (file units a mm)."""
    file = ctx.params["file"] or f"{ctx.node}.fbx"
    files = texture_files(ctx, file, frames)
    tiles = tiles_of(ctx)
    maps = displacement_files(ctx, file, frames, tiles) if ctx.connected("maps") else {}
    per_tile = faces_per_tile(ctx.static("topology"), tiles)
    material_of_face = np.zeros(len(ctx.static("topology")["faces"]), np.int64)
    for k, (tile, faces) in enumerate(per_tile.items()):
        material_of_face[faces] = k
        name = f"{ctx.node}_tile{tile}"
        mid = scene.ids()
        material = fb.Record("Material", [fb.i64(mid), name_of(name, "Material"), fb.string("")])
        material.add("Version", fb.i32(102))
        material.add("ShadingModel", fb.string("phong"))
        material.add("MultiLayer", fb.i32(0))
        props = [("DiffuseColor", "Color", "", "A", 0.8, 0.8, 0.8), ("DiffuseFactor", "Number", "", "A", 1.0),
                 ("SpecularFactor", "Number", "", "A", 0.1), ("ShininessExponent", "Number", "", "A", 8.0)]
        if tile in maps:
            props += [("DisplacementColor", "Color", "", "A", 0.0, 0.0, 0.0),
                      ("DisplacementFactor", "Number", "", "A", scale)]
        material.children.append(p70(*props))
        scene.add(material)
        scene.oo(mid, mesh_id)
        scene.op(_image(scene, name, files[tile][0]), mid, "DiffuseColor")
        if tile in maps:
            scene.op(_image(scene, f"{name}_displacement", maps[tile][0]), mid, "DisplacementColor")
    _material_layer(geom, material_of_face)


def _image(scene: Scene, name: str, path: str) -> int:
    """A texture and its video of the image at ``path`` (relative to the FBX), wrapping: the
    texture's id, for a material's property to connect."""
    relative = path.removeprefix("./")
    tid, vid = scene.ids(), scene.ids()
    texture = fb.Record("Texture", [fb.i64(tid), name_of(name, "Texture"), fb.string("")])
    texture.add("Type", fb.string("TextureVideoClip"))
    texture.add("Version", fb.i32(202))
    texture.add("TextureName", name_of(name, "Texture"))
    texture.children.append(p70(("UseMaterial", "bool", "", "", 1), ("WrapModeU", "enum", "", "", 0),
                                 ("WrapModeV", "enum", "", "", 0)))
    texture.add("Media", name_of(name, "Video"))
    texture.add("FileName", fb.string(relative))
    texture.add("RelativeFilename", fb.string(relative))
    texture.add("ModelUVTranslation", fb.f64(0.0), fb.f64(0.0))
    texture.add("ModelUVScaling", fb.f64(1.0), fb.f64(1.0))
    texture.add("Texture_Alpha_Source", fb.string("None"))
    texture.add("Cropping", fb.i32(0), fb.i32(0), fb.i32(0), fb.i32(0))
    video = fb.Record("Video", [fb.i64(vid), name_of(name, "Video"), fb.string("Clip")])
    video.add("Type", fb.string("Clip"))
    video.children.append(p70(("Path", "KString", "XRefUrl", "", fb.string(relative))))
    video.add("UseMipMap", fb.i32(0))
    video.add("Filename", fb.string(relative))
    video.add("RelativeFilename", fb.string(relative))
    scene.add(texture)
    scene.add(video)
    scene.oo(vid, tid)
    return tid
