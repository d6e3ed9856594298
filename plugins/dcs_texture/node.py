"""``texture.bake``: every frame's texture atlas of a fixed-topology mesh, from the colour cameras.

For each frame: the atlas's texels (``atlas``) placed on the frame's mesh, each texel's colour
blended from the colour cameras that see it (``blend``), the texels no camera sees filled from
their neighbours (``fill``), and where each texel came from (``texture.source``).
"""

from __future__ import annotations


import cv2
import numpy as np

from dcsflow.face import threads, topologyspec
from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face.camera import cameras_of

from .atlas import Atlas, AtlasError, atlas_of
from .blend import LIGHTS, POOL, BlendParams, blend
from .colour import COLOUR_SPACES, srgb_codes
from .fill import fill_holes
from .views import ViewParams

BLANK_DN = 2  # an image no pixel of which is brighter than this holds nothing (a dropped frame)
LOW_COVERAGE = 0.1  # a frame whose texels the cameras see less of than this is out of their view

_LAYING = threads.pool(1, "texture-images")


def live_cameras(ctx, frame: int, cams, images: np.ndarray) -> list[int]:
    """The cameras whose image of the frame holds something; a warning naming each blank one."""
    live = [k for k in range(len(cams)) if images[k].max() > BLANK_DN]
    for k in sorted(set(range(len(cams))) - set(live)):
        ctx.warn(f"camera {cams[k].name}: the image is blank (a dropped frame?): coloured from the other cameras",
                 frame=frame)
    return live


def check_cameras(cams, images: np.ndarray) -> None:
    if images.shape[1] != len(cams):
        raise ValueError(f"input 'colour' has {images.shape[1]} cameras, the calibration {len(cams)} colour "
                         f"cameras ({[c.name for c in cams]})")


def stat_labels(n_cameras: int) -> list[str]:
    """The per-frame figures of a bake: coverage, then each colour camera's share of the weight and
    its gains (cameras by index among the calibration's colour cameras)."""
    out = ["coverage"] + [f"colour{k}.share" for k in range(n_cameras)]
    return out + [f"colour{k}.gain.{ch}" for k in range(n_cameras) for ch in "rgb"]


#: how colour is taken from the cameras, for atlases and scans alike
BLEND_PARAMS = (
    Param("camera_colour_space", "str", "srgb", "how the colour cameras' images encode light: 'srgb' (cameras' "
          "usual output) or 'linear' (raw; synthetic.rig's); what dcsflow writes is sRGB", choices=COLOUR_SPACES),
    Param("light", "str", "camera", "the light the colour cameras see by: 'camera' (a strobe or ring flash at "
          "each colour camera, as the paper's rig: its shading is divided out) or 'none' (taken as it is)",
          choices=LIGHTS),
    Param("even_out", "bool", True, "even out the colour cameras' gains per channel where they see the same skin"),
    Param("min_cos", "float", 0.25, "views more grazing than this cosine to the surface do not count (0.25: 75 degrees; "
          "grazing views blur the skin and their shading divides out worst, and where two of them meet they leave a seam)",
          min=0.0, max=0.99),
    Param("angle_power", "float", 2.0, "a view's weight grows as the cosine to the surface to this power",
          min=0.0, max=16.0),
    Param("depth_tol_mm", "float", 2.0, "a camera sees a texel when the texel's depth is within this of the "
          "mesh's depth at its pixel (plus a pixel's slope)", min=0.01, max=100.0, units="mm"),
    Param("feather_px", "float", 12.0, "a view's weight rises over this many pixels from the mesh's silhouette "
          "and depth edges in its image", min=0.0, max=200.0, units="px"),
)


#: the atlas's params, for every node that lays out values in a mesh's UV atlas
ATLAS_SIZE = Param("size", "int", 1024, "texels along each tile's side", min=16, max=16384, units="px")
ATLAS_TILES = Param("tiles", "list", [1001], "the UDIM tiles of the layout, in the texture's order (1001: u, v in "
                    "0..1; 1002: u in 1..2; the ICT head uses 1001 and 1002)", item_kind="int", min=1001, max=1999)
ATLAS_GUTTER = Param("gutter", "int", 2, "texels around each UV chart that take its border's values (for "
                     "filtered lookups)", min=0, max=64, units="px")


def check_tiles(params) -> None:
    """SpecError unless param 'tiles' lists distinct UDIM tiles."""
    if len(set(params["tiles"])) != len(params["tiles"]) or not params["tiles"]:
        raise SpecError(f"param 'tiles' {params['tiles']} must list distinct UDIM tiles")


def check_layout_spec(topology, params) -> None:
    """SpecError at plan time, naming input 'topology', where its spec's labels say it has no UV
    layout or reaches tiles param 'tiles' leaves out (dcsflow.face.topologyspec; a spec without
    labels is checked when the item reads the data, by ``atlas_for``)."""
    if topology is None or not topology.labels:
        return
    if not topologyspec.has_uvs(topology.labels):
        raise SpecError("input 'topology' has no UV layout (no 'uv' and 'faces_uv'): texture a generic with one "
                        "(the ICT head has one; an OBJ generic needs 'vt' coordinates)")
    missing = sorted(set(topologyspec.tiles(topology.labels)) - set(params["tiles"]))
    if missing:
        raise SpecError(f"input 'topology' has UVs in UDIM tile(s) {missing}, which param 'tiles' {list(params['tiles'])} "
                        f"does not list: add them (tile 1001 is u, v in 0..1, 1002 u in 1..2)")


def atlas_for(topology: dict, n_vertices: int, p) -> Atlas:
    """The atlas the params 'size', 'tiles' and 'gutter' make of a topology; SpecError naming input
    'topology' for a layout that cannot be laid out so."""
    try:
        return atlas_of(topology, n_vertices, p["size"], tuple(p["tiles"]), p["gutter"])
    except AtlasError as e:
        raise SpecError(f"input 'topology': {e}") from None


def blend_params(p) -> BlendParams:
    return BlendParams(ViewParams(p["min_cos"], p["angle_power"], p["depth_tol_mm"], p["feather_px"]),
                       p["light"], p["camera_colour_space"], p["even_out"])


def _images(atlas, b, bits: int, cameras: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A frame's texture [tiles, S, S, 3] in sRGB codes of ``bits`` bits, its holes filled (in
    linear light), and its source [tiles, S, S] (0 filled, k camera ``cameras[k - 1]``), from its
    blend at the atlas's texels."""
    known = b.weight > 0
    typical = float(np.median(b.weight[known][::16])) if known.any() else 1.0   # every 16th: as good a median
    sure = b.weight / max(typical, 1e-12)
    laid = atlas.planes([*b.colour, np.clip(sure, 0.0, 1.0)])

    def tile(t: int) -> np.ndarray:
        return cv2.merge(list(srgb_codes(fill_holes(laid[:3, t], laid[3, t] > 0, laid[3, t]), bits)))
    source = atlas.image(np.where(known, cameras[np.maximum(b.best, 0)] + 1, 0).astype(np.uint8))
    return np.stack(list(POOL.map(tile, range(len(atlas.tiles))))), source


class Bake(Node):
    type = "texture.bake"
    version = 2
    doc = ("Each frame's texture atlas of a fixed-topology mesh (the conformed head) from the colour cameras: texels "
           "blended from the views that see them (depth-tested, weighted by angle and distance, feathered at depth "
           "edges), the strobe's shading and the cameras' colour balance evened out, unseen texels filled from "
           "their neighbours (pull-push) and marked in 'source'.")
    inputs = (Port("mesh", "mesh.sequence", "the mesh per frame, mm, in the calibration's frame"),
              Port("topology", "mesh.topology", "its faces and UV layout"),
              Port("colour", "images.colour", "the colour cameras' images"),
              Port("calibration", "calibration", "the rig's cameras"))
    outputs = (Port("texture", "texture", "the texture atlas per frame"),
               Port("info", "texture.info", "its tiles, size, bit depth, colour space and colour cameras"),
               Port("source", "texture.source", "where each texel came from"),
               Port("stats", "series", "coverage (the fraction of texels on the mesh a camera saw), each colour "
                    "camera's share of the weight and its gains per channel"))
    params = (
        ATLAS_SIZE, ATLAS_TILES,
        Param("bit_depth", "int", 8, "bits per channel of the texture: 8 or 16", choices=(8, 16)),
    ) + BLEND_PARAMS + (
        Param("feather_texels", "float", 8.0, "a view's weight also rises over this many texels from where it "
              "stops on the surface (an occlusion by an eyelid or a nostril's rim, a grazing cut-off)", min=0.0,
              max=256.0, units="px"),
        ATLAS_GUTTER,
    )

    def specs(self, params, inputs, types):
        mesh, colour = inputs["mesh"], inputs["colour"]
        check_tiles(params)
        check_layout_spec(inputs["topology"], params)
        n = min(mesh.n_frames, colour.n_frames)
        s, t = params["size"], len(params["tiles"])
        dtype = "uint16" if params["bit_depth"] == 16 else "uint8"
        cams = colour.frame_shape[0]
        return {"texture": FrameSpec(n, (t, s, s, 3), dtype, fps=mesh.fps),
                "source": FrameSpec(n, (t, s, s), "uint8", fps=mesh.fps), "info": StaticSpec(n),
                "stats": FrameSpec(n, (len(stat_labels(cams)),), "float64", labels=stat_labels(cams), fps=mesh.fps)}

    def compute_static(self, ctx):
        p = ctx.params
        return {"info": {"tiles": list(p["tiles"]), "size": p["size"], "bit_depth": p["bit_depth"],
                         "colour_space": "srgb",
                         "cameras": [c.name for c in cameras_of(ctx.static("calibration"), "colour")]}}

    def compute(self, ctx):
        p = ctx.params
        cams = cameras_of(ctx.static("calibration"), "colour")
        topology = ctx.static("topology")
        meshes, images = ctx.read("mesh"), ctx.read("colour")
        check_cameras(cams, images)
        atlas = atlas_for(topology, meshes.shape[1], p)
        bp = blend_params(p)
        n = len(ctx.frames)
        texture = np.zeros((n, *atlas.shape, 3), np.uint16 if p["bit_depth"] == 16 else np.uint8)
        source = np.zeros((n, *atlas.shape), np.uint8)
        stats = np.zeros((n, len(stat_labels(len(cams)))), np.float64)
        def images_of(i: int, b, live: list[int]) -> None:
            texture[i], source[i] = _images(atlas, b, p["bit_depth"], np.asarray(live, np.int16))
        laying = None   # a frame's images are laid out while the next frame is blended
        for i, frame in enumerate(ctx.frames):
            live = live_cameras(ctx, frame, cams, images[i])
            if not live:
                raise ValueError(f"frame {frame}: every colour camera's image is blank: nothing to texture from")
            b = blend(meshes[i], topology["faces"], atlas.points, [cams[k] for k in live], images[i, live], bp,
                      soften=lambda points, w: atlas.soften(points, w, p["feather_texels"]))
            if laying is not None:
                laying.result()
            laying = _LAYING.submit(images_of, i, b, live)
            known = b.weight > 0
            coverage = known[atlas.inside].mean() if atlas.inside.any() else 0.0
            if coverage < LOW_COVERAGE:
                ctx.warn(f"only {coverage:.0%} of the texture's texels were seen by a colour camera: is the mesh in "
                         f"the calibration's frame and units?", frame=frame)
            share = np.zeros(len(cams))
            gains = np.ones((len(cams), 3))
            share[live], gains[live] = b.share, b.gains
            stats[i] = np.concatenate([[coverage], share, gains.ravel()])
        if laying is not None:
            laying.result()
        return {"texture": texture, "source": source, "stats": stats}
