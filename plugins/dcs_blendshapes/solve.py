"""``blendshapes.solve``: per-frame weights of a blend-shape set from a conformed mesh sequence (every
vertex of the set's region, along its normal, and the landmark vertices in 3D) or from landmarks
alone (the set's landmark vertices), the head pose solved with them (dcsflow.face.blendfit,
dcsflow.face.bounded)."""

from __future__ import annotations

import numpy as np

from dcsflow import FrameSpec, Local, Node, Param, Port, SpecError, StaticSpec, Window
from dcsflow.face import blendfit, headpose, landmarks, surface, vertexmap

from .common import SHAPE_PARAMS, outline, shape_set

SMOOTH_HALO = 12  # frames read either side of an item when weights are coupled through time


class Solve(Node):
    type = "blendshapes.solve"
    version = 1
    doc = ("Solves each frame's weights in [0, 1] of a blend-shape set (the ICT expressions, a folder of OBJ targets "
           "or an FBX's shapes) that best explain a conformed mesh (input mesh) or the landmarks alone (input "
           "landmarks), with the head pose taken out and refined with the weights; bounded least squares with an "
           "optional L1 term and time coupling. Each frame's fit RMS (mm) says how far to trust it.")
    inputs = (
        Port("mesh", "mesh.sequence", "a mesh on the set's topology per frame, mm (conform.rbf, filter.gaussian)",
             optional=True),
        Port("landmarks", "landmarks", "landmarks per frame, mm, for the solve from landmarks alone", optional=True),
        Port("pose", "pose", "the head pose per frame (fap.encode's): the start the pose is refined from; "
             "else fitted to the neutral frame", optional=True),
    )
    outputs = (
        Port("weights", "series", "each shape's weight per frame, in [0, 1], named by the shapes"),
        Port("fit_mm", "series", "each frame's RMS distance of the fitted points from the re-made face, mm"),
        Port("pose", "pose", "the head pose the weights are solved in: the neutral frame's head to this frame"),
        Port("shapes", "mesh.shapes", "the set's targets turned into the head's frame, and the subject's neutral "
             "(the neutral frame in that frame), and the neutral of the points fitted: what export.fbx and "
             "export.usd play the weights on"),
    )
    params = SHAPE_PARAMS + (
        Param("neutral_frame", "int", 0, "the frame whose face is neutral (all weights 0)", min=0, max=10_000_000),
        Param("l1", "float", 0.0, "L1 weight (mm^2 per unit weight): larger values leave more shapes at 0",
              min=0.0, max=1e6),
        Param("smooth", "float", 0.0, "time coupling (mm^2 per unit weight change between frames squared); "
              f"above 0 each item reads {SMOOTH_HALO} frames either side", min=0.0, max=1e6),
        Param("pose_rounds", "int", 2, "Gauss-Newton rounds refining the pose with the weights (0: the pose input "
              "as it is)", min=0, max=20),
        Param("region", "path", None, "the vertices fitted (.npy flags or ids, or a text file of ids); default: the "
              "set's region (the ICT face with the ears, or every vertex a target moves)"),
        Param("landmark_placement", "path", None, "each landmark's vertex on the set's mesh, for input landmarks "
              "and landmark_weight (default: the built-in ICT placement)"),
        Param("landmark_weight", "float", 15.0, "input mesh: how much each landmark vertex, fitted in 3D, counts "
              "against a region vertex, fitted along its normal only (the conformer's vertices lie on the "
              "surface but slide along it; its landmark vertices are where the landmarks were tracked); 0: the "
              "surface alone", min=0.0, max=1000.0),
        Param("max_fit_mm", "float", 1.0, "a frame fitted worse than this (RMS, mm) gets a warning", min=0.0,
              max=1000.0, units="mm"),
    )

    def footprint(self, params):
        return Window(SMOOTH_HALO, coupled=True) if params["smooth"] > 0 else Local()

    def static_frames(self, params):
        return [params["neutral_frame"]]

    def _source(self, inputs) -> str:
        given = [p for p in ("mesh", "landmarks") if inputs.get(p) is not None]
        if len(given) != 1:
            raise SpecError("connect exactly one of inputs 'mesh' (a conformed mesh) and 'landmarks'")
        return given[0]

    def _rows(self, params, n_vertices: int, source: str, labels, default_region=None) -> np.ndarray:
        """The set's vertices the solve fits: the region (param, else ``default_region``), or each
        landmark's vertex; SpecError naming the file."""
        try:
            if source == "landmarks":
                placement = landmarks.load_placement(params["landmark_placement"] or landmarks.ICT_PLACEMENT,
                                                     n_vertices)
                return placement.vertex_ids(landmarks.LandmarkSet.from_ids(labels))
            if params["region"]:
                return np.flatnonzero(vertexmap.flags(params["region"], n_vertices, "region"))
        except (landmarks.LandmarkFileError, vertexmap.VertexMapError, KeyError) as e:
            raise SpecError(str(e)) from None
        return np.flatnonzero(default_region) if default_region is not None else np.arange(0)

    @staticmethod
    def _mark_rows(params, n_vertices: int) -> np.ndarray:
        """The landmark vertices of the set's mesh (the built-in set at param landmark_placement)."""
        try:
            return landmarks.set_on_model(landmarks.DEFAULT_SET, params["landmark_placement"] or
                                          landmarks.ICT_PLACEMENT, n_vertices)[1]
        except landmarks.LandmarkFileError as e:
            raise SpecError(f"param 'landmark_placement' (for landmark_weight > 0): {e}") from None

    def _set_rows(self, ctx, source: str) -> tuple:
        shapes = shape_set(ctx.params)
        return shapes, self._rows(ctx.params, len(shapes.neutral), source, ctx.labels(source), shapes.region)

    def specs(self, params, inputs, types):
        source = self._source(inputs)
        spec = inputs[source]
        names, n_vertices = outline(params)
        if source == "mesh" and spec.frame_shape != (n_vertices, 3):
            raise SpecError(f"input 'mesh' has {spec.frame_shape[0]} vertices a frame, the shape set "
                            f"{params['shapes']} {n_vertices}: the mesh must be on the set's topology")
        if source == "landmarks" and not spec.labels:
            raise SpecError("input 'landmarks' does not name its landmarks")
        self._rows(params, n_vertices, source, spec.labels)
        if source == "mesh" and params["landmark_weight"] > 0:
            self._mark_rows(params, n_vertices)
        n = spec.n_frames
        if params["neutral_frame"] >= n:
            raise SpecError(f"param 'neutral_frame' = {params['neutral_frame']}, but the take has {n} frames")
        return {"weights": FrameSpec(n, (len(names),), "float32", labels=names),
                "fit_mm": FrameSpec(n, (), "float32"), "pose": FrameSpec(n, (4, 4), "float64"),
                "shapes": StaticSpec(n, labels=names)}

    def compute_static(self, ctx):
        source = "mesh" if ctx.connected("mesh") else "landmarks"
        shapes, rows = self._set_rows(ctx, source)
        f = ctx.params["neutral_frame"]
        read = ctx.read(source, range(f, f + 1)).astype(np.float64)
        if ctx.connected("pose"):
            read = headpose.to_head(read, ctx.read("pose", range(f, f + 1)))
        read = read[0]
        neutral = read[rows] if source == "mesh" else read
        if not np.isfinite(neutral).all():
            raise ValueError(f"frame {f} (param 'neutral_frame') has unknown points: the neutral must be complete")
        rot = blendfit.orientation(shapes, rows, neutral)
        deltas = (shapes.deltas.astype(np.float64) @ rot.T).astype(np.float32)
        if source == "mesh":
            whole = read
        else:  # the set's own neutral, placed on the landmarks
            set_pose = headpose.fit_poses(shapes.neutral[rows] @ rot.T, neutral[None])[0]
            whole = headpose.from_head((shapes.neutral @ rot.T)[None], set_pose[None])[0]
        hidden = [n for n, d in zip(shapes.names, deltas[:, rows]) if np.linalg.norm(d, axis=1).max() <=
                  blendfit.VISIBLE_MM]
        if hidden:
            ctx.warn(f"shapes {hidden} move no fitted point more than {blendfit.VISIBLE_MM} mm: they cannot be "
                     f"seen, and their weights stay 0")
        return {"shapes": {"deltas": deltas, "neutral": whole.astype(np.float32),
                           "fitted_neutral": neutral.astype(np.float32)}}

    def _fit_mesh(self, p, basis, static, points: np.ndarray, rows: np.ndarray, poses: np.ndarray | None):
        """The surface fit of the frames whose mesh is known; NaN for the others (the warning names them)."""
        shapes = shape_set(p)
        known = np.isfinite(points).all(axis=(1, 2))
        n = len(points)
        weights, rms = np.full((n, len(shapes.names)), np.nan), np.full(n, np.nan)
        out_poses = np.full((n, 4, 4), np.nan) if poses is None else poses.copy()
        if not known.any():
            return weights, out_poses, rms
        good = points[known]
        marks = None
        if p["landmark_weight"] > 0:
            ids = self._mark_rows(p, len(shapes.neutral))
            marks = blendfit.Marks(blendfit.from_rotated(np.asarray(static["deltas"])[:, ids],
                                                         np.asarray(static["neutral"])[ids], like=basis),
                                   good[:, ids], p["landmark_weight"])
        normals = surface.vertex_normals(good, shapes.faces)[:, rows]
        weights[known], out_poses[known], rms[known] = blendfit.fit_surface(
            basis, good[:, rows], normals, marks, None if poses is None else poses[known], p["l1"], p["smooth"],
            p["pose_rounds"])
        return weights, out_poses, rms

    def compute(self, ctx):
        source = "mesh" if ctx.connected("mesh") else "landmarks"
        p = ctx.params
        (window,) = ctx.allowed(source)
        _, rows = self._set_rows(ctx, source)
        static = ctx.static("shapes")
        basis = blendfit.from_rotated(np.asarray(static["deltas"])[:, rows], np.asarray(static["fitted_neutral"]))
        points = ctx.read(source).astype(np.float64)
        poses = ctx.read("pose").astype(np.float64) if ctx.connected("pose") else None
        if source == "landmarks":
            weights, poses, rms = blendfit.fit(basis, points, poses, p["l1"], p["smooth"], p["pose_rounds"])
        else:
            weights, poses, rms = self._fit_mesh(p, basis, static, points, rows, poses)
        keep = slice(ctx.frames.start - window.start, ctx.frames.stop - window.start)
        weights, poses, rms = weights[keep], poses[keep], rms[keep]
        for k in np.flatnonzero(~(rms <= p["max_fit_mm"])):
            what = "has too few known points" if np.isnan(rms[k]) else f"is fitted to {rms[k]:.2f} mm RMS"
            ctx.warn(f"the face {what} (param max_fit_mm {p['max_fit_mm']}): its weights are not to be trusted",
                     ctx.frames.start + int(k))
        return {"weights": weights.astype(np.float32), "fit_mm": rms.astype(np.float32), "pose": poses}
