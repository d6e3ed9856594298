"""``export.maps``: maps of a UV atlas that are not colour (``texture.displacement``'s
displacement and mask) as one-channel OpenEXR images, one a UDIM tile and frame."""

from __future__ import annotations

import json

from dcsflow import FileSpec, Node, Param, Port

from .exr import EXR_PIXELS, write_exr
from .naming import DIGITS, FOLDER

#: the EXR channel of every map: one channel of values, as compositing and texture tools read a grey image
CHANNEL = "Y"


class MapFiles(Node):
    type = "export.maps"
    version = 1
    doc = ("Writes displacement maps as OpenEXR images, <folder>/displacement.<tile>.<frame>.exr (mm along the "
           "mesh's normal, positive outwards, in channel Y, float or half: 'pixel_type'), with "
           "mask.<tile>.<frame>.exr (1 where the scan was measured, 0 where the map is filled) and "
           "<folder>/maps.json (tiles, size, units, channel, file names). Each image's top row is v = 1 of its tile.")
    inputs = (Port("displacement", "texture.displacement", "the displacement map per frame"),
              Port("mask", "texture.mask", "where it was measured: written beside it", optional=True),
              Port("info", "texture.map_info", "the maps' tiles and size (texture.displacement's info)"))
    outputs = (Port("files", "files", "the EXR images and maps.json"),)
    params = (FOLDER, DIGITS,
              Param("pixel_type", "str", "half", "the EXR's pixels: half (16-bit: steps of 0.25 um up to 0.5 mm, "
                    "1 um up to 2 mm, far below a scan's noise) or float (32-bit)", choices=tuple(EXR_PIXELS)))

    def specs(self, params, inputs, types):
        return {"files": FileSpec(inputs["displacement"].n_frames)}

    def compute(self, ctx):
        folder, digits, pixel = ctx.params["folder"] or ctx.node, ctx.params["digits"], ctx.params["pixel_type"]
        tiles = list(ctx.static("info")["tiles"])
        displacement = ctx.read("displacement")
        if displacement.shape[1] != len(tiles):
            raise ValueError(f"input 'displacement' has {displacement.shape[1]} tiles, input 'info' names "
                             f"{len(tiles)} ({tiles}): connect the info of the node that made the maps")
        mask = ctx.read("mask") if ctx.connected("mask") else None
        for i, frame in enumerate(ctx.frames):
            for k, tile in enumerate(tiles):
                name = f"{tile}.{frame:0{digits}d}.exr"
                write_exr(ctx.output_file(f"{folder}/displacement.{name}"), displacement[i, k], pixel, CHANNEL)
                if mask is not None:
                    write_exr(ctx.output_file(f"{folder}/mask.{name}"), mask[i, k], pixel, CHANNEL)
        if ctx.frames.start == 0:
            with open(ctx.output_file(f"{folder}/maps.json"), "w") as fh:
                json.dump({"tiles": tiles, "size": int(displacement.shape[-1]), "units": "mm", "channel": CHANNEL,
                           "pixel_type": pixel, "displacement": "displacement.<tile>.<frame>.exr",
                           "mask": "mask.<tile>.<frame>.exr" if mask is not None else None, "frame_digits": digits,
                           "rows": "each image's top row is v = 1 of its tile"}, fh, indent=1)
        return {}
