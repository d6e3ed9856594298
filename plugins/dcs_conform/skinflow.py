"""``conform.skinflow``: the conformed mesh moved along the skin to where the colour images see it.

The problem. A conformer started from a fitted head (conform.nicp from landmarks.track's head)
puts each vertex on the scan, but where on the scan is the fitted basis's guess: on a face the
basis cannot make, the vertices slide along the skin by a millimetre or two while the distance to
the surface stays small. The scan fixes the normal direction only; the skin's own texture (pores,
freckles, mottling) in the colour images fixes the tangential one.

The algorithm, per frame f, given the anchor frame a (param 'neutral_frame'):

1. every vertex of the mesh that a colour camera sees at both a and f (facing it by at least
   'min_view_cos', not hidden by the mesh itself, inside the image) is followed by pyramidal
   Lucas-Kanade optical flow (J.-Y. Bouguet, *Pyramidal Implementation of the Lucas Kanade Feature
   Tracker*, Intel, 2000) from where the anchor's mesh projects in the anchor's image into frame f's
   image, started where frame f's mesh projects: the search is the residual slide, a few pixels;
2. a track is kept when the flow back lands within 'fb_max_px' of its start (forward-backward
   check: Z. Kalal, K. Mikolajczyk, J. Matas, *Forward-Backward Error: Automatic Detection of
   Tracking Failures*, ICPR 2010) and the two patches correlate by at
   least 'min_correlation' (normalised cross-correlation): occlusion, the eyes closing over what
   the anchor saw and lips parting fail one or the other;
3. each kept pixel is lifted to 3D where its ray meets the frame's scan; a lift farther than
   'max_shift_mm' from the vertex is dropped; the cameras' lifts are averaged, weighted by the
   track's quality and the square of the cosine between the surface and the view (a grazing view
   smears the skin over few pixels);
4. the offsets, less their part along the mesh's normal, are spread over the whole mesh by the
   smooth field u minimising sum_v w_v |u_v - d_v|^2 + 'smoothness' * sum_edges |u_i - u_j|^2
   + 'hold' * sum_v |u_v|^2 (one sparse solve of the mesh's graph Laplacian): untracked vertices
   follow their tracked neighbours and, far from any, stay where they were;
5. the moved vertices near the scan keep their height over it: the scan is found along each
   vertex's normal before and after the move (a ray cast, which cannot jump across a fold to
   another sheet of the scan as the closest point can) and the vertex follows its change.

Every frame is computed from itself and the anchor alone (a reference footprint: frames run in
parallel, an edit of one frame recomputes that frame only). The anchor frame is returned as given.

The residual. The anchor's own slide is carried into every frame (the images say which skin a
vertex sat on at the anchor, not which it should have); what is corrected is the drift the frames
add to it. On the synthetic subject outside the basis nearly all of conform.nicp's along-surface
error is the anchor's own slide, and most of the drift left is where no track passes the checks
(the lips and around an open mouth): docs/performance.md, conform.skinflow, gives the figures.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.sparse as sp

from dcsflow import FrameSpec, Node, Param, Port, Reference, SpecError
from dcsflow.face.camera import Camera, cameras_of
from dcsflow.face.conform import factorise, laplacian
from dcsflow.face.surface import Surface, vertex_normals

LK_LEVELS = 2
PATCH = 11  # px, the side of the patches correlated
EDGE_PX = 12  # px, a vertex projecting nearer the image's edge than this is not tracked


def grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


def patches(img: np.ndarray, points: np.ndarray, size: int = PATCH) -> np.ndarray:
    """[n, size * size] patches of a grey image around sub-pixel points [n, 2] (bilinear)."""
    r = np.arange(size, dtype=np.float32) - (size - 1) / 2
    dx, dy = np.meshgrid(r, r)
    mx = (points[:, 0:1].astype(np.float32) + dx.ravel()[None]).astype(np.float32)
    my = (points[:, 1:2].astype(np.float32) + dy.ravel()[None]).astype(np.float32)
    return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)


def correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise normalised cross-correlation of patches [n, k] (0 where either is flat)."""
    a = a - a.mean(1, keepdims=True)
    b = b - b.mean(1, keepdims=True)
    den = np.sqrt((a * a).sum(1) * (b * b).sum(1))
    return np.where(den > 1e-6, (a * b).sum(1) / np.maximum(den, 1e-6), 0.0)


def flow(a: np.ndarray, b: np.ndarray, pa: np.ndarray, guess: np.ndarray, window: int
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points pa [n, 2] of grey image a found in b, started at guess: (points in b, forward-backward
    error px (inf where either way failed), patch correlation)."""
    lk = dict(winSize=(window, window), maxLevel=LK_LEVELS, flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
    pa = pa.astype(np.float32).reshape(-1, 1, 2)
    pb, ok, _ = cv2.calcOpticalFlowPyrLK(a, b, pa, guess.astype(np.float32).reshape(-1, 1, 2).copy(), **lk)
    back, ok2, _ = cv2.calcOpticalFlowPyrLK(b, a, pb, pa.copy(), **lk)
    fb = np.linalg.norm((back - pa).reshape(-1, 2), axis=1).astype(np.float64)
    fb[(ok.ravel() == 0) | (ok2.ravel() == 0)] = np.inf
    pb = pb.reshape(-1, 2)
    return pb, fb, correlation(patches(a, pa.reshape(-1, 2)), patches(b, pb))


def views(vertices: np.ndarray, normals: np.ndarray, own: Surface, cam: Camera, min_cos: float) -> np.ndarray:
    """[V] the cosine between each vertex's normal and its view from the camera, 0 where the camera
    does not see it: facing it less than min_cos, hidden by the mesh itself, or off the image."""
    to = cam.centre - vertices
    dist = np.linalg.norm(to, axis=1)
    to = to / dist[:, None]
    cos = np.einsum("ij,ij->i", to, normals)
    px = cam.project(vertices)
    inside = ((px[:, 0] > EDGE_PX) & (px[:, 0] < cam.width - EDGE_PX) & (px[:, 1] > EDGE_PX)
              & (px[:, 1] < cam.height - EDGE_PX))
    seen = (cos > min_cos) & inside
    idx = np.flatnonzero(seen)
    hit = own.hit(vertices[idx] + 0.5 * to[idx], to[idx])
    seen[idx] = hit > dist[idx] - 1.0
    return np.where(seen, cos, 0.0)


def all_views(vertices: np.ndarray, faces: np.ndarray, cams: list[Camera], min_cos: float) -> np.ndarray:
    """[cameras, V] each camera's view cosine of each vertex of a mesh (0: unseen)."""
    normals = vertex_normals(vertices, faces)
    own = Surface(vertices, faces)
    return np.array([views(vertices, normals, own, c, min_cos) for c in cams])


def smooth_field(L, weights: np.ndarray, offsets: np.ndarray, smoothness: float, hold: float) -> np.ndarray:
    """The field u [V, 3] minimising sum w |u - d|^2 + smoothness * u'Lu + hold * |u|^2."""
    A = sp.diags(weights + hold) + smoothness * L
    return factorise(A).solve(weights[:, None] * offsets)


def tracks(p, mesh, faces, cams, surface, anchor, anchor_imgs, anchor_views, imgs) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex the summed weight of its kept tracks [V] and their weighted mean offset from the
    vertex to the lifted track [V, 3] (0 where none)."""
    frame_views = all_views(mesh, faces, cams, p["min_view_cos"])
    total = np.zeros(len(mesh))
    summed = np.zeros((len(mesh), 3))
    for c, cam in enumerate(cams):
        idx = np.flatnonzero((anchor_views[c] > 0) & (frame_views[c] > 0))
        if not len(idx):
            continue
        got, fb, ncc = flow(anchor_imgs[c], imgs[c], cam.project(anchor[idx]), cam.project(mesh[idx]),
                            p["window_px"])
        good = (fb <= p["fb_max_px"]) & (ncc >= p["min_correlation"])
        idx, got, fb, ncc = idx[good], got[good], fb[good], ncc[good]
        rays = cam.rays(got)
        t = surface.hit(cam.centre, rays)
        lifted = cam.centre + t[:, None] * rays
        offset = lifted - mesh[idx]
        near = np.isfinite(t) & (np.linalg.norm(offset, axis=1) <= p["max_shift_mm"])
        w = (ncc * np.exp(-(fb / p["fb_max_px"]) ** 2) * frame_views[c, idx] ** 2)[near]
        np.add.at(total, idx[near], w)
        np.add.at(summed, idx[near], w[:, None] * offset[near])
    offsets = np.where(total[:, None] > 0, summed / np.maximum(total, 1e-12)[:, None], 0.0)
    return total, offsets


def scan_along_normal(surface: Surface, points: np.ndarray, normals: np.ndarray, reach: float) -> np.ndarray:
    """[n] where the scan crosses each point's normal line, as a signed distance along the normal
    within +-reach of the point (NaN where it does not): a ray cast, which unlike the closest
    point cannot jump across a fold to another sheet of the scan."""
    t = surface.hit(points - reach * normals, normals) - reach
    return np.where(np.abs(t) <= reach, t, np.nan)


def moved_along(p, mesh, faces, surface, L, weights, offsets) -> np.ndarray:
    """The mesh moved by the smooth tangential field through the offsets, its vertices near the scan
    kept at their height over it (measured along the normal before and after the move)."""
    normals = vertex_normals(mesh, faces)

    def tangential(d):
        return d - np.einsum("ij,ij->i", d, normals)[:, None] * normals
    u = tangential(smooth_field(L, np.minimum(weights, 1.0), tangential(offsets), p["smoothness"], p["hold"]))
    moved = mesh + u
    if p["on_scan_mm"] > 0:
        rise = (scan_along_normal(surface, moved, normals, p["on_scan_mm"])
                - scan_along_normal(surface, mesh, normals, p["on_scan_mm"]))
        ok = np.isfinite(rise)
        moved[ok] += rise[ok, None] * normals[ok]
    return moved


class SkinFlow(Node):
    type = "conform.skinflow"
    version = 1
    doc = ("Moves a conformed mesh along the skin to where the colour cameras see it: each visible vertex's piece "
           "of skin followed by optical flow from the anchor frame (param 'neutral_frame') into the frame, started "
           "where the mesh projects, checked forward-backward and by patch correlation, lifted onto the scan, and "
           "spread over the mesh as a smooth tangential field, kept at its height over the scan. Each frame from itself and the "
           "anchor alone.")
    inputs = (Port("mesh", "mesh.sequence", "the conformed mesh per frame (conform.nicp's), mm"),
              Port("topology", "mesh.topology", "its faces"),
              Port("scan", "scan", "the scan each frame's mesh was conformed to"),
              Port("colour", "images.colour", "the colour cameras (they see the skin, not the projectors' dots)"),
              Port("calibration", "calibration"))
    outputs = (Port("mesh", "mesh.sequence", "the mesh moved along the skin, mm"),
               Port("fit", "series", "per frame: share of the mesh's vertices tracked, RMS of the move (mm); the "
                    "anchor frame 1, 0"))
    params = (
        Param("neutral_frame", "int", 0, "the anchor frame every frame's skin is followed from (the take's "
              "neutral frame: one value for the graph's nodes, a YAML anchor)", min=0, max=10_000_000),
        Param("window_px", "int", 15, "side of the Lucas-Kanade window", min=5, max=101, units="px"),
        Param("fb_max_px", "float", 0.5, "largest forward-backward error of a kept track", min=0.01, max=20.0,
              units="px"),
        Param("min_correlation", "float", 0.8, "least patch correlation of a kept track", min=-1.0, max=1.0),
        Param("min_view_cos", "float", 0.4, "a camera tracks a vertex it faces at least this much (cosine of the "
              "angle between the normal and the view)", min=0.0, max=1.0),
        Param("max_shift_mm", "float", 4.0, "farthest a lifted track may lie from its vertex", min=0.1, max=50.0,
              units="mm"),
        Param("smoothness", "float", 5.0, "pull between neighbouring vertices' moves against 1 for a tracked "
              "vertex's own", min=0.0, max=1e4),
        Param("hold", "float", 0.01, "pull of every vertex towards not moving, against 1 for a tracked vertex's "
              "own: far from any track the mesh stays as given", min=1e-6, max=1e3),
        Param("on_scan_mm", "float", 1.0, "vertices whose normal meets the scan this close, before and after the "
              "move, keep their height over it (0: the move stays in each vertex's tangent plane)", min=0.0,
              max=20.0, units="mm"),
    )

    def footprint(self, params):
        return Reference((params["neutral_frame"],))

    def specs(self, params, inputs, types):
        mesh = inputs["mesh"]
        n = mesh.n_frames
        if params["neutral_frame"] >= n:
            raise SpecError(f"param 'neutral_frame' = {params['neutral_frame']}, but the take has {n} frames")
        for port in ("scan", "colour"):
            if inputs[port].n_frames != n:
                raise SpecError(f"input '{port}' has {inputs[port].n_frames} frames, 'mesh' {n}")
        return {"mesh": FrameSpec(n, tuple(mesh.frame_shape), "float32"), "fit": FrameSpec(n, (2,), "float64")}

    def compute(self, ctx):
        p = ctx.params
        a = p["neutral_frame"]
        faces = np.asarray(ctx.static("topology")["faces"], np.int64)
        cams = cameras_of(ctx.static("calibration"), "colour")
        anchor = ctx.read("mesh", range(a, a + 1))[0].astype(np.float64)
        anchor_imgs = [grey(im) for im in ctx.read("colour", range(a, a + 1))[0]]
        anchor_views = all_views(anchor, faces, cams, p["min_view_cos"])
        L = laplacian(len(anchor), faces)
        own = ctx.frames  # the item's frames: past the anchor's chunk, the inputs are read there and at the anchor
        meshes = ctx.read("mesh", own)
        out = meshes.astype(np.float32).copy()
        fit = np.zeros((len(own), 2))
        for i, (f, scan, colour) in enumerate(zip(own, ctx.read("scan", own), ctx.read("colour", own))):
            if f == a:
                fit[i] = 1.0, 0.0  # the anchor is where it is
                continue
            mesh = meshes[i].astype(np.float64)
            surface = Surface(scan["vertices"], scan["faces"])
            if surface.empty:
                ctx.warn("the scan is empty: the mesh is left as conformed", f)
                continue
            weights, offsets = tracks(p, mesh, faces, cams, surface, anchor, anchor_imgs, anchor_views,
                                      [grey(im) for im in colour])
            if not weights.any():
                ctx.warn("no vertex tracked from the anchor frame in any colour camera: the mesh is left as "
                         "conformed", f, {"anchor": a})
                continue
            moved = moved_along(p, mesh, faces, surface, L, weights, offsets)
            out[i] = moved
            fit[i] = np.mean(weights > 0), np.sqrt(np.mean(np.sum((moved - mesh) ** 2, axis=1)))
        return {"mesh": out, "fit": fit}
