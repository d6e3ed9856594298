"""Texture atlases out of the store, as the exporters share them: a PNG per UDIM tile per frame
(``texture.<tile>.<frame>.png``, 8 or 16 bits, and ``mask.<tile>.<frame>.png``: 255 where a
colour camera saw the texel), and which faces each tile's material covers.

An exporter's textures are written one of two ways: into a folder of its own beside its file
(inputs ``texture`` and ``texture_info``), or once for every exporter by an ``export.texture``
node, whose folder the exporter's materials name (input ``textures``, that node's output
``folder``): the same PNGs are then not written twice, and an exporter does not run again when only
the pixels change.

Each tile gets a material of its own on the faces whose UVs lie in it, its image wrapping
(repeat): a package that knows nothing of UDIM reads u in 1..2 of tile 1002 as its image's 0..1,
so the textures show in any package without help."""

from __future__ import annotations

import posixpath
from pathlib import PurePosixPath

import cv2
import numpy as np

from dcsflow import Port, SpecError
from dcsflow.face import threads, topologyspec

from . import png

TEXTURE_INPUTS = (
    Port("texture", "texture", "a texture atlas per frame (texture.bake), written beside the file with a "
         "material per UDIM tile", optional=True),
    Port("texture_info", "texture.info", "what the atlas is (texture.bake's info), with input texture",
         optional=True),
)


#: an export.texture node's folder, for exporters whose materials name its PNGs instead of writing their own
SHARED_TEXTURES = Port("textures", "texture.files", "the folder of PNGs an export.texture node writes (its output "
                       "'folder'): the materials name its files, relative to the exported file, and none are "
                       "written beside it (in place of inputs texture and texture_info)", optional=True)


def check_texture_inputs(inputs: dict) -> None:
    """SpecError unless inputs texture and texture_info come together (and, where the node has
    input textures, not with it)."""
    have = {p for p in ("texture", "texture_info") if inputs.get(p) is not None}
    if len(have) == 1:
        raise SpecError("inputs 'texture' and 'texture_info' go together: connect both or neither")
    if have and inputs.get("textures") is not None:
        raise SpecError("input 'textures' (an export.texture node's folder, shared) or inputs 'texture' and "
                        "'texture_info' (PNGs of its own beside the file): connect one, not both")


def file_name(kind: str, tile: int, frame: int, digits: int) -> str:
    """A texture file's name in its folder: kind 'texture' or 'mask', the UDIM tile, the frame."""
    return f"{kind}.{tile}.{frame:0{digits}d}.png"


def textured(ctx) -> bool:
    """Whether the exporter is given a texture, its own or an export.texture node's folder."""
    return ctx.connected("texture") or ctx.connected("textures")


def tiles_of(ctx) -> list[int]:
    """The texture's UDIM tiles, from whichever texture input the exporter is given."""
    return (ctx.static("textures") if ctx.connected("textures") else ctx.static("texture_info"))["tiles"]


def texture_files(ctx, file: str, frames: range) -> dict[int, list[str]]:
    """Each tile's PNG per frame, as paths relative to the exported file (a path in the output
    folder): those of input textures' folder, or written now into <file stem>_textures/."""
    if not ctx.connected("textures"):
        return write_beside(ctx, file, frames)
    shared = ctx.static("textures")
    check_topology(ctx.static("topology"), shared["tiles"])
    here = posixpath.dirname(file) or "."
    return {tile: [relative_to(f"{shared['folder']}/{file_name('texture', tile, f, shared['frame_digits'])}", here)
                   for f in frames] for tile in shared["tiles"]}


def relative_to(path: str, start: str) -> str:
    """A path of the output folder relative to folder ``start`` of it, anchored (./ or ../), as
    USD resolves a path relative to its layer."""
    rel = posixpath.relpath(path, start)
    return rel if rel.startswith("../") else f"./{rel}"


#: PNG encoding runs beside the reads (cv2.imencode lets go of the GIL): two tiles at a time
_ENCODING = threads.pool(2, "png")


def write_frame(ctx, folder: str, frame: int, info: dict, digits: int, masks: bool) -> None:
    """One frame's tiles (and, with ``masks``, where a camera saw each texel) as PNGs in the output
    folder's sub-folder ``folder``. The files this item's last run wrote from the same input frames
    are kept as they are, unread; a file another run left there with the same pixels is kept too."""
    kinds = ("texture", "mask") if masks else ("texture",)
    names = [f"{folder}/{file_name(kind, tile, frame, digits)}" for tile in info["tiles"] for kind in kinds]
    inputs = ("texture", "source") if masks else ("texture",)
    # every name is asked (a list, not a generator): a file kept is dropped again if written below
    if all(frame in ctx.unchanged_frames(port) for port in inputs) and all([ctx.keep_file(n) for n in names]):
        return
    texture = ctx.read("texture", range(frame, frame + 1))[0]
    source = ctx.read("source", range(frame, frame + 1))[0] if masks else None
    jobs = []
    for k, tile in enumerate(info["tiles"]):
        images = [("texture", cv2.cvtColor(texture[k], cv2.COLOR_RGB2BGR))]  # OpenCV writes BGR
        if source is not None:
            images.append(("mask", np.where(source[k] > 0, 255, 0).astype(np.uint8)))
        for kind, image in images:
            name = f"{folder}/{file_name(kind, tile, frame, digits)}"
            jobs.append((name, _ENCODING.submit(png.encoded, image, ctx.previous_file(name))))
    for name, job in jobs:
        ctx.output_file(name).write_bytes(job.result())


def faces_per_tile(topology: dict, tiles: list[int]) -> dict[int, np.ndarray]:
    """The faces whose UVs lie in each tile (by their UV centre)."""
    tile = topologyspec.face_tiles(topology)
    return {t: np.flatnonzero(tile == t) for t in tiles}


def check_topology(topology: dict, tiles: list[int]) -> None:
    """ValueError unless the topology has UVs and every face lies in one of the tiles."""
    if "uv" not in topology:
        raise ValueError("input 'texture' is given, but the topology has no UVs to put it on")
    per_tile = faces_per_tile(topology, tiles)
    covered = sum(len(f) for f in per_tile.values())
    if covered != len(topology["faces"]):
        raise ValueError(f"{len(topology['faces']) - covered} faces have UVs outside the texture's tiles {tiles}")


def write_beside(ctx, file: str, frames: range) -> dict[int, list[str]]:
    """Input texture written frame by frame into <file stem>_textures/ beside an exported file (a
    path in the output folder): each tile's PNG per frame, as paths relative to the file."""
    here = PurePosixPath(file)
    return write_into(ctx, here.with_name(here.stem + "_textures"), frames)


def write_into(ctx, folder: PurePosixPath, frames: range) -> dict[int, list[str]]:
    """Input texture written frame by frame into a folder of the output folder: each tile's PNG per
    frame, as paths relative to the folder's parent."""
    info = ctx.static("texture_info")
    check_topology(ctx.static("topology"), info["tiles"])
    digits = max(6, len(str(frames.stop - 1)))
    for frame in frames:
        write_frame(ctx, str(folder), frame, info, digits, masks=False)
    return {tile: [f"./{folder.name}/{file_name('texture', tile, f, digits)}" for f in frames] for tile in info["tiles"]}
