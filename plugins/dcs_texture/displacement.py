"""``texture.displacement``: what each frame's scan sees finer than the head's mesh, as a
displacement map in the head's UV atlas.

The problem: a conformed head (the ICT head's 11,248 vertices lie 2 to 3 mm apart) keeps the
scan's shape only down to its own vertex spacing; the wrinkles, pores and creases the scan holds
between the vertices are lost. The map keeps them the way renderers take them back: as a signed
distance along the mesh's normal at every texel (a displacement map, Cook, *Shade Trees*,
SIGGRAPH 1984; its capture from scans as in Krishnamurthy and Levoy, *Fitting Smooth Surfaces to
Dense Polygon Meshes*, SIGGRAPH 1996, section 6).

The algorithm, per frame: each texel of the atlas (``atlas``: the texel's triangle and its
barycentric weights) is a point on the mesh and a normal there, both interpolated from the
triangle's vertices (the normal renormalised, as a renderer's smooth shading has it). The
normal's line is searched both ways at once: one ray along the normal from ``max_mm`` behind the
point (Open3D's ``RaycastingScene``, against that frame's scan), its first hit within
``2 max_mm`` the texel's displacement, positive where the scan lies outside the mesh. Where only
one scan sheet crosses that segment (everywhere but where two surfaces meet within ``max_mm``:
closed lips and eyelids), that is the nearest hit either way, for half the rays of a cast each
way; where two do, it is the one behind. A hit on a scan triangle more oblique to the normal than ``min_cos``
does not count (a grazing hit measures the scan's slope, not its distance: the side of a nostril,
the scan's own ragged border). Texels without a counted hit (no pod saw the skin there, or the
scan is farther than ``max_mm``) are marked 0 in the mask and filled from their neighbours by
pull-push, as ``texture.bake`` fills its unseen texels, so that the chart's gutters and the holes
read as the measured skin around them, never as a step. Rays are cast only for the blocks of
texels that draw on a vertex the scan comes within ``max_mm`` plus the longest edge at the vertex
of: a texel is within its triangle's longest edge of each corner, so no texel the scan reaches is
left out.

The residual: the map reads the scan's distance to the mesh, so the scan's own noise (0.1 to 0.2
mm on a stereo scan) is in it; it measures the conformer's misfit too (a mean or a slow trend over
a region is the mesh sitting off the scan, which ``stats`` gives per frame as the mean and RMS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face.surface import Surface, vertex_normals

from .atlas import Atlas
from .blend import POOL
from .fill import fill_holes
from .node import ATLAS_GUTTER, ATLAS_SIZE, ATLAS_TILES, LOW_COVERAGE, atlas_for, check_layout_spec, check_tiles
from .points import SurfacePoints, runs_touching

STAT_LABELS = ("coverage", "mean_mm", "rms_mm")


@dataclass(frozen=True)
class Measured:
    """A frame's displacement at the atlas's N texels: mm along the normal [N] float32 (NaN where
    no hit counts) and the cosine between the normal and the scan triangle hit [N] float32 (0
    there)."""
    distance: np.ndarray
    cos: np.ndarray


def _reach(verts: np.ndarray, faces: np.ndarray, scan: Surface, max_mm: float) -> np.ndarray:
    """[V] bool: the vertices the scan comes within reach of: ``max_mm`` plus the longest edge at
    the vertex (a point of a triangle lies within its longest edge of each of its corners)."""
    corners = verts[faces]
    edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    longest = np.zeros(len(verts), np.float32)
    for k in range(3):
        np.maximum.at(longest, faces[:, k], edges)
    return scan.distance(verts) <= max_mm + longest


def _hits(scan: Surface, points: np.ndarray, normals: np.ndarray, max_mm: float,
          min_cos: float) -> tuple[np.ndarray, np.ndarray]:
    """The signed distance [n] (NaN for none) from each point to the first scan surface on its
    normal's line from ``max_mm`` behind it to ``max_mm`` ahead (one ray each, cast from behind),
    and the cosine between the normal and the triangle hit [n] (0 for none)."""
    rays = np.empty((len(points), 6), np.float32)
    np.multiply(normals, np.float32(-max_mm), out=rays[:, :3])
    rays[:, :3] += points
    rays[:, 3:] = normals
    ans = scan.scene.cast_rays(rays)
    t = ans["t_hit"].numpy()
    cos = np.abs(np.einsum("ij,ij->i", ans["primitive_normals"].numpy(), normals))
    counted = (t <= 2.0 * max_mm) & (cos >= min_cos)   # a NaN normal (a degenerate triangle) counts as grazing
    return (np.where(counted, t - np.float32(max_mm), np.nan).astype(np.float32),
            np.where(counted, cos, 0.0).astype(np.float32))


def measure(verts: np.ndarray, faces: np.ndarray, points: SurfacePoints, scan: Surface, max_mm: float,
            min_cos: float) -> Measured:
    """A frame's mesh (verts [V, 3], faces [F, 3]) against its scan at the surface points (an
    atlas's texels): each point's signed distance along the mesh's interpolated normal."""
    distance = np.full(points.n, np.nan, np.float32)
    cos = np.zeros(points.n, np.float32)
    if scan.empty:
        return Measured(distance, cos)
    verts = np.ascontiguousarray(verts, np.float32)
    runs = runs_touching(points, _reach(verts, faces, scan, max_mm))
    if not len(runs.begin):
        return Measured(distance, cos)
    # every point interpolated in one product, then the runs' rows taken: quicker than a product per run
    both = runs.rows(np.asarray(points.interpolate @ np.hstack([verts, vertex_normals(verts, faces)]).astype(np.float32),
                                np.float32))
    normals = both[:, 3:]
    normals /= np.maximum(np.sqrt(np.einsum("ij,ij->i", normals, normals))[:, None], np.float32(1e-12))
    d, c = _hits(scan, both[:, :3], normals, max_mm, min_cos)
    for a, b, o in zip(runs.begin, runs.end, runs.offset):
        distance[a:b], cos[a:b] = d[o:o + b - a], c[o:o + b - a]
    return Measured(distance, cos)


def maps(atlas: Atlas, m: Measured) -> tuple[np.ndarray, np.ndarray]:
    """The displacement map [tiles, S, S] float32 mm, its holes and the texels off the mesh filled
    by pull-push weighted by the hits' cosines, and the mask [tiles, S, S] uint8 (1 where a hit
    counted)."""
    known = np.isfinite(m.distance)
    laid = atlas.planes([np.where(known, m.distance, 0.0).astype(np.float32), m.cos])
    mask = atlas.image(known.astype(np.uint8))

    def tile(t: int) -> np.ndarray:
        return fill_holes(laid[:1, t], mask[t] > 0, laid[1, t])[0]
    return np.stack(list(POOL.map(tile, range(len(atlas.tiles))))), mask


def frame_stats(atlas: Atlas, m: Measured) -> np.ndarray:
    """Coverage (the fraction of the texels inside the UV charts with a hit), and the mean and RMS
    displacement (mm) over the hits (0 with none)."""
    hit = np.isfinite(m.distance)
    coverage = float(hit[atlas.inside].mean()) if atlas.inside.any() else 0.0
    d = m.distance[hit].astype(np.float64)
    return np.array([coverage, d.mean() if len(d) else 0.0, np.sqrt(np.mean(d * d)) if len(d) else 0.0])


class Displacement(Node):
    type = "texture.displacement"
    version = 1
    doc = ("Each frame's displacement map of a fixed-topology mesh (the conformed or smoothed head) in its UV atlas: "
           "at every texel the signed distance (mm, positive outwards) along the mesh's interpolated normal to the "
           "frame's scan, the first hit of one ray cast from 'max_mm' behind, within 2 'max_mm'; texels with no hit marked 0 in 'mask' "
           "and filled from their neighbours (pull-push), gutters too.")
    inputs = (Port("mesh", "mesh.sequence", "the mesh per frame, mm, in the scan's frame"),
              Port("topology", "mesh.topology", "its faces and UV layout"),
              Port("scan", "scan", "the scan mesh per frame (scan.scan, or scan.overlap: where pods overlap)"))
    outputs = (Port("displacement", "texture.displacement", "the displacement map per frame, mm along the normal"),
               Port("info", "texture.map_info", "its tiles, in the order of the maps, and size"),
               Port("mask", "texture.mask", "1 where the scan was hit, 0 where the map is filled"),
               Port("stats", "series", "coverage (the fraction of texels on the mesh the scan was hit at), mean and "
                    "RMS displacement over them (mm: a mean far from 0 is the mesh sitting off the scan)"))
    params = (
        ATLAS_SIZE, ATLAS_TILES,
        Param("max_mm", "float", 3.0, "the farthest a scan hit along the normal counts, each way: the finest detail "
              "is well within it, a scan farther off is another surface (the other lip, a hair) or the mesh's misfit",
              min=0.01, max=50.0, units="mm"),
        Param("min_cos", "float", 0.3, "hits on scan triangles more oblique to the normal than this cosine do not "
              "count (0.3: 73 degrees): they measure the scan's slope, not its distance", min=0.0, max=0.99),
        ATLAS_GUTTER,
    )

    def specs(self, params, inputs, types):
        check_tiles(params)
        check_layout_spec(inputs["topology"], params)
        mesh, scan = inputs["mesh"], inputs["scan"]
        if mesh.n_frames != scan.n_frames:
            raise SpecError(f"input 'mesh' has {mesh.n_frames} frames, input 'scan' {scan.n_frames}: give both of "
                            "one take")
        n = mesh.n_frames
        shape = (len(params["tiles"]), params["size"], params["size"])
        return {"info": StaticSpec(n), "displacement": FrameSpec(n, shape, "float32", fps=mesh.fps),
                "mask": FrameSpec(n, shape, "uint8", fps=mesh.fps),
                "stats": FrameSpec(n, (len(STAT_LABELS),), "float64", labels=STAT_LABELS, fps=mesh.fps)}

    def compute_static(self, ctx):
        return {"info": {"tiles": list(ctx.params["tiles"]), "size": ctx.params["size"]}}

    def compute(self, ctx):
        p = ctx.params
        topology = ctx.static("topology")
        meshes, scans = ctx.read("mesh"), ctx.read("scan")
        atlas = atlas_for(topology, meshes.shape[1], p)
        faces = np.asarray(topology["faces"])
        n = len(ctx.frames)
        displacement = np.zeros((n, *atlas.shape), np.float32)
        mask = np.zeros((n, *atlas.shape), np.uint8)
        stats = np.zeros((n, len(STAT_LABELS)))
        for i, (frame, scan) in enumerate(zip(ctx.frames, scans)):
            surface = Surface(scan["vertices"], scan["faces"])
            if surface.empty:
                ctx.warn("the scan is empty: the displacement map is filled with 0", frame=frame)
            m = measure(meshes[i], faces, atlas.points, surface, p["max_mm"], p["min_cos"])
            displacement[i], mask[i] = maps(atlas, m)
            stats[i] = frame_stats(atlas, m)
            if not surface.empty and stats[i, 0] < LOW_COVERAGE:
                ctx.warn(f"the scan was hit at only {stats[i, 0]:.0%} of the texels within {p['max_mm']:g} mm: are "
                         f"the mesh and the scan in the same frame and units?", frame=frame, values={"coverage": stats[i, 0]})
        return {"displacement": displacement, "mask": mask, "stats": stats}
