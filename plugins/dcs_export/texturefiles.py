"""``export.texture``: texture atlases as PNG sequences with JSON sidecars."""

from __future__ import annotations

import json

from dcsflow import FileSpec, Node, Port, StaticSpec

from .naming import DIGITS, FOLDER
from .textures import write_frame


def frame_sidecar(frame: int, labels: tuple[str, ...], values, cameras: list[str]) -> dict:
    """A frame's figures from texture.bake's stats: coverage, and each colour camera's share of the
    weight and gains (the stats' labels 'coverage', 'colour<k>.share', 'colour<k>.gain.<r|g|b>')."""
    out = {"frame": frame, "cameras": {name: {"share": 0.0, "gain": [1.0, 1.0, 1.0]} for name in cameras}}
    for label, value in zip(labels, values):
        if label == "coverage":
            out["coverage"] = round(float(value), 6)
            continue
        camera, *what = label.split(".")
        name = cameras[int(camera.removeprefix("colour"))]
        if what == ["share"]:
            out["cameras"][name]["share"] = round(float(value), 6)
        else:
            out["cameras"][name]["gain"]["rgb".index(what[1])] = round(float(value), 6)
    return out


def take_sidecar(info: dict, folder: str, digits: int, masks: bool) -> dict:
    """What the folder holds (<folder>/texture.json, and output 'folder' for the exporters whose
    materials name its files): the atlas's info, the folder and how its files are named."""
    return info | {"folder": folder, "texture": "texture.<tile>.<frame>.png", "frame_digits": digits,
                   "mask": "mask.<tile>.<frame>.png" if masks else None,
                   "rows": "each image's top row is v = 1 of its tile"}


class TextureFiles(Node):
    type = "export.texture"
    version = 2
    doc = ("Writes texture atlases as PNG sequences, <folder>/texture.<tile>.<frame>.png (8 or 16 bits, the atlas's "
           "colour space), with mask.<tile>.<frame>.png (255 where a colour camera saw the texel, from input source), "
           "a sidecar <folder>/texture.<frame>.json (coverage, each colour camera's share of the weight and gains, from "
           "input stats) and <folder>/texture.json (tiles, size, colour space, file names); its output folder is "
           "that description, for export.fbx and export.usd (input textures) to name these PNGs in their "
           "materials instead of writing their own.")
    inputs = (Port("texture", "texture", "the atlas per frame"),
              Port("info", "texture.info", "what the atlas is"),
              Port("source", "texture.source", "where each texel came from: written as masks", optional=True),
              Port("stats", "series", "texture.bake's figures per frame: written as sidecars", optional=True))
    outputs = (Port("files", "files", "the PNGs and JSON files"),
               Port("folder", "texture.files", "the folder's path in the output folder and how its files are "
                    "named (texture.json's content)"))
    params = (FOLDER, DIGITS)

    def specs(self, params, inputs, types):
        n = inputs["texture"].n_frames
        return {"files": FileSpec(n), "folder": StaticSpec(n)}

    def compute_static(self, ctx):
        return {"folder": take_sidecar(ctx.static("info"), ctx.params["folder"] or ctx.node, ctx.params["digits"],
                                       ctx.connected("source"))}

    def compute(self, ctx):
        folder, digits = ctx.params["folder"] or ctx.node, ctx.params["digits"]
        info = ctx.static("info")
        stats = ctx.read("stats") if ctx.connected("stats") else None
        for i, frame in enumerate(ctx.frames):
            write_frame(ctx, folder, frame, info, digits, masks=ctx.connected("source"))
            if stats is not None:
                with open(ctx.output_file(f"{folder}/texture.{frame:0{digits}d}.json"), "w") as fh:
                    json.dump(frame_sidecar(frame, ctx.labels("stats"), stats[i], info["cameras"]), fh, indent=1)
        if ctx.frames.start == 0:
            with open(ctx.output_file(f"{folder}/texture.json"), "w") as fh:
                json.dump(ctx.static("folder"), fh, indent=1)
        return {}
