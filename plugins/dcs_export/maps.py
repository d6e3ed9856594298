"""``export.maps``: maps of a UV atlas that are not colour (``texture.displacement``'s
displacement and mask) as one-channel OpenEXR images, one a UDIM tile and frame; and those files
as the USD and FBX exporters name them in their materials (their input ``maps``, this node's
output ``folder``): each textured tile's material displaced by its tile's map."""

from __future__ import annotations

import json
import posixpath

from dcsflow import FileSpec, Node, Param, Port, SpecError, StaticSpec

from .exr import EXR_PIXELS, write_exr
from .naming import DIGITS, FOLDER
from .textures import relative_to

#: the EXR channel of every map: one channel of values, as compositing and texture tools read a grey image
CHANNEL = "Y"

#: an export.maps node's folder, for the exporters whose textured materials it displaces
MAPS_INPUT = Port("maps", "texture.map_files", "the displacement maps of an export.maps node (its output 'folder'): "
                  "each textured tile's material is displaced by its tile's map (mm along the normal, scaled to the "
                  "file's units), named relative to the exported file", optional=True)


def map_file_name(kind: str, tile: int, frame: int, digits: int) -> str:
    """A map's file name in its folder: kind 'displacement' or 'mask', the UDIM tile, the frame."""
    return f"{kind}.{tile}.{frame:0{digits}d}.exr"


def check_maps_input(inputs: dict, n_frames: int) -> None:
    """SpecError unless input maps, where connected, comes with a texture (its materials are what
    the maps displace) and covers the exporter's frames."""
    maps = inputs.get("maps")
    if maps is None:
        return
    if inputs.get("texture") is None and inputs.get("textures") is None:
        raise SpecError("input 'maps' displaces the textured materials: connect input 'textures' (or 'texture' and "
                        "'texture_info') too")
    if maps.n_frames != n_frames:
        raise SpecError(f"input 'maps' has {maps.n_frames} frames, input 'mesh' {n_frames}: give both of one take")


def displacement_files(ctx, file: str, frames: range, tiles: list[int]) -> dict[int, list[str]]:
    """Each textured tile's displacement map per frame, as paths relative to the exported file (a
    path in the output folder). ValueError if the topology has no UV layout or the maps lack a tile."""
    maps = ctx.static("maps")
    if "uv" not in ctx.static("topology"):
        raise ValueError("input 'maps' is given, but the topology has no UV layout to put the maps on")
    missing = [t for t in tiles if t not in maps["tiles"]]
    if missing:
        raise ValueError(f"input 'maps' has no map of tile {', '.join(map(str, missing))}, which the textured "
                         f"materials cover (maps of tiles {maps['tiles']}): bake texture.displacement with tiles {tiles}")
    here = posixpath.dirname(file) or "."
    return {tile: [relative_to(f"{maps['folder']}/{map_file_name('displacement', tile, f, maps['frame_digits'])}",
                               here) for f in frames] for tile in tiles}


class MapFiles(Node):
    type = "export.maps"
    version = 2
    doc = ("Writes displacement maps as OpenEXR images, <folder>/displacement.<tile>.<frame>.exr (mm along the "
           "mesh's normal, positive outwards, in channel Y, float or half: 'pixel_type'), with "
           "mask.<tile>.<frame>.exr (1 where the scan was measured, 0 where the map is filled) and "
           "<folder>/maps.json (tiles, size, units, channel, file names). Each image's top row is v = 1 of its tile. "
           "Its output folder is that description, for export.usd and export.fbx (input maps) to displace their "
           "textured materials with these files.")
    inputs = (Port("displacement", "texture.displacement", "the displacement map per frame"),
              Port("mask", "texture.mask", "where it was measured: written beside it", optional=True),
              Port("info", "texture.map_info", "the maps' tiles and size (texture.displacement's info)"))
    outputs = (Port("files", "files", "the EXR images and maps.json"),
               Port("folder", "texture.map_files", "the folder's path in the output folder and how its files are "
                    "named (maps.json's content)"))
    params = (FOLDER, DIGITS,
              Param("pixel_type", "str", "half", "the EXR's pixels: half (16-bit: steps of 0.25 um up to 0.5 mm, "
                    "1 um up to 2 mm, far below a scan's noise) or float (32-bit)", choices=tuple(EXR_PIXELS)))

    def specs(self, params, inputs, types):
        displacement, mask = inputs["displacement"], inputs.get("mask")
        if mask is not None and (mask.n_frames, mask.frame_shape) != (displacement.n_frames, displacement.frame_shape):
            raise SpecError(f"input 'mask' has {mask.n_frames} frames of {list(mask.frame_shape)} (tiles, size, size), "
                            f"input 'displacement' {displacement.n_frames} of {list(displacement.frame_shape)}: "
                            "connect the mask of the node that made the maps")
        n = displacement.n_frames
        return {"files": FileSpec(n), "folder": StaticSpec(n)}

    def compute_static(self, ctx):
        info = ctx.static("info")
        if not info.get("tiles"):
            raise ValueError(f"input 'info' names no UDIM tiles ({info}): connect the info of the node that made the "
                             "maps (texture.displacement's)")
        p = ctx.params
        return {"folder": {"folder": p["folder"] or ctx.node, "tiles": list(info["tiles"]), "size": int(info["size"]),
                           "units": "mm", "channel": CHANNEL, "pixel_type": p["pixel_type"],
                           "displacement": "displacement.<tile>.<frame>.exr",
                           "mask": "mask.<tile>.<frame>.exr" if ctx.connected("mask") else None,
                           "frame_digits": p["digits"], "rows": "each image's top row is v = 1 of its tile"}}

    def compute(self, ctx):
        described = ctx.static("folder")
        folder, digits, pixel, tiles = described["folder"], described["frame_digits"], described["pixel_type"], \
            described["tiles"]
        displacement = ctx.read("displacement")
        if displacement.shape[1:] != (len(tiles), described["size"], described["size"]):
            raise ValueError(f"input 'displacement' has {displacement.shape[1]} tiles of {displacement.shape[-1]} "
                             f"texels, input 'info' names {len(tiles)} ({tiles}) of {described['size']}: connect the "
                             "info of the node that made the maps")
        mask = ctx.read("mask") if ctx.connected("mask") else None
        for i, frame in enumerate(ctx.frames):
            for k, tile in enumerate(tiles):
                write_exr(ctx.output_file(f"{folder}/{map_file_name('displacement', tile, frame, digits)}"),
                          displacement[i, k], pixel, CHANNEL)
                if mask is not None:
                    write_exr(ctx.output_file(f"{folder}/{map_file_name('mask', tile, frame, digits)}"), mask[i, k],
                              pixel, CHANNEL)
        if ctx.frames.start == 0:
            with open(ctx.output_file(f"{folder}/maps.json"), "w") as fh:
                json.dump(described, fh, indent=1)
        return {}
