"""Meshers: one scan mesh per frame from the pods' points or depth maps.

``mesh.poisson`` (Open3D), ``mesh.screened_poisson`` (pymeshlab), ``mesh.tsdf`` (Open3D TSDF
fusion of the depth maps), and ``mesh.from_sequence`` for takes that come as a mesh sequence. The
meshers fuse the pods of a frame, drop outliers, reconstruct, trim the
surface no point supports, keep vertex colours and may decimate to a target size.
"""

from __future__ import annotations

import abc

import numpy as np

from dcsflow import Node, Param, Port, RaggedSpec, hookimpl

from . import surface

_COMMON = (
    Param("outlier_neighbours", "int", 20, "statistical outlier removal: neighbours looked at", min=0, max=200),
    Param("outlier_std", "float", 2.0, "statistical outlier removal: std ratio", min=0.1, max=10.0),
    Param("voxel_mm", "float", 0.0, "thin the fused points on this grid first (0: keep all)", min=0.0,
          max=50.0, units="mm"),
    Param("trim_mm", "float", 1.5, "drop surface farther than this from every point (unseen surface)",
          min=0.0, max=100.0, units="mm"),
    Param("target_faces", "int", 0, "decimate to about this many triangles (0: keep)", min=0, max=10_000_000),
)


class _Mesher(Node, abc.ABC):
    outputs = (Port("scan", "scan", "the frame's mesh, mm, with vertex colours"),)
    #: the reconstruction has no colours of its own: take each vertex's from the nearest point
    colour_from_points = False

    def specs(self, params, inputs, types):
        n = next(s for s in inputs.values() if s is not None).n_frames
        return {port.name: RaggedSpec(n) for port in self.outputs}

    @abc.abstractmethod
    def reconstruct(self, ctx, frame: int, points: dict) -> dict[str, surface.Surface]:
        """The frame's surface of each output before trimming."""

    def compute(self, ctx):
        p = ctx.params
        clouds = ctx.read("points")
        out = {port.name: [] for port in self.outputs}
        for i, f in enumerate(ctx.frames):
            pts = surface.clean(clouds[i], p["outlier_neighbours"], p["outlier_std"], p["voxel_mm"])
            if len(pts["xyz"]) < 100:
                raise ValueError(f"frame {f}: only {len(pts['xyz'])} points: nothing to mesh (is the rig lit?)")
            tree = surface.points_tree(pts)
            for port, s in self.reconstruct(ctx, f, pts).items():
                s = surface.trim(s, pts, p["trim_mm"], colour=self.colour_from_points, tree=tree)
                if p["target_faces"]:
                    s = surface.decimate(s, p["target_faces"])
                out[port].append(s.record())
        return out


class Poisson(_Mesher):
    type = "mesh.poisson"
    version = 1
    doc = "Poisson surface reconstruction (Open3D) of the fused, oriented points of each frame."
    inputs = (Port("points", "pointcloud", "the pods' points with normals"),)
    params = (Param("depth", "int", 9, "octree depth", min=4, max=12),
              Param("density_quantile", "float", 0.02, "drop the least supported vertices (this fraction)",
                    min=0.0, max=0.5)) + _COMMON

    def reconstruct(self, ctx, frame, points):
        return {"scan": surface.poisson(points, ctx.params["depth"], ctx.params["density_quantile"])}


class ScreenedPoisson(_Mesher):
    type = "mesh.screened_poisson"
    version = 1
    doc = "Screened Poisson reconstruction (pymeshlab) of the fused, oriented points of each frame."
    inputs = (Port("points", "pointcloud", "the pods' points with normals"),)
    params = (Param("depth", "int", 9, "octree depth", min=4, max=12),) + _COMMON

    def reconstruct(self, ctx, frame, points):
        return {"scan": surface.screened_poisson(points, ctx.params["depth"])}


class TSDF(_Mesher):
    type = "mesh.tsdf"
    version = 4
    doc = ("TSDF fusion (Open3D voxel block grid) of each pod's depth map, then marching cubes: once, for two "
           "surfaces, all that the pods see (output 'scan') and what several of them see (output 'overlap').")
    colour_from_points = True
    inputs = (Port("points", "pointcloud", "the pods' points (for trimming and colour)"),
              Port("depth", "depth", "per pod, depth in its left camera's pixels"),
              Port("calibration", "calibration", "the rig's cameras"))
    outputs = (Port("scan", "scan", "the frame's surface seen by at least 'min_views' depth maps, mm, with vertex "
                    "colours"),
               Port("overlap", "scan", "the frame's surface seen by at least 'overlap_views' depth maps (a smaller, "
                    "smoother surface where pods overlap), mm, with vertex colours"))
    params = (Param("voxel_mm_tsdf", "float", 1.0, "TSDF voxel size", min=0.1, max=20.0, units="mm"),
              Param("truncation_voxels", "float", 4.0, "truncation distance in voxels", min=1.0, max=50.0),
              Param("min_views", "int", 1, "output 'scan': keep surface seen by at least this many depth maps",
                    min=1, max=100),
              Param("overlap_views", "int", 2, "output 'overlap': keep surface seen by at least this many depth maps",
                    min=1, max=100)) + tuple(
        Param(q.name, q.kind, 0, q.doc + " (0 here: fusion averages outliers out)", min=q.min, max=q.max)
        if q.name == "outlier_neighbours" else q for q in _COMMON)

    def reconstruct(self, ctx, frame, points):
        p = ctx.params
        depth = ctx.read("depth", range(frame, frame + 1))[0]
        grid = surface.fuse(depth, ctx.static("calibration"), p["voxel_mm_tsdf"], p["truncation_voxels"])
        scan, overlap = (surface.seen_surface(grid, p[k]) for k in ("min_views", "overlap_views"))
        if scan is None:
            raise ValueError(f"frame {frame}: no surface is seen by {p['min_views']} depth maps (param min_views)")
        if overlap is None:
            ctx.warn(f"no surface is seen by {p['overlap_views']} depth maps (param overlap_views): output 'overlap' "
                     "is empty", frame)
            overlap = surface.Surface(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32),
                                      np.zeros((0, 3), np.uint8))
        return {"scan": scan, "overlap": overlap}


@hookimpl
def dcsflow_node_types():
    from .sequence import FromSequence
    return [Poisson, ScreenedPoisson, TSDF, FromSequence]


@hookimpl
def dcsflow_benchmarks():
    from . import bench
    return bench.BENCHMARKS
