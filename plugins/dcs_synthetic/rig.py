"""``synthetic.rig``: the 3D-DCS of the paper (section 2) rendered on the CPU by ray casting.

Pods of two monochrome cameras (a horizontal stereo pair) and one colour camera, 640x480, spread
over an arc in front of the head. Each pod has a slide projector throwing a random-dot pattern:
the mono cameras see the dots (from every projector) on the skin under dim room light; the colour
cameras see the skin's albedo under their strobe, without dots. Optics blur, shot and read
noise and 8-bit quantisation follow; lenses have radial distortion, which the calibration gives.

Other rigs, off by default: pods whose cameras are turned in by a given angle (``toe_in_deg``),
colour from each pod's left camera (``colour_at``), and a textured wall behind the head
(``background_mm``, subject.background_wall) that stereo sees beyond the depths it searches.

A row of colour cameras shared between pods (``layout: row``): ``pods + 1`` cameras in a line
across the head's front, ``baseline_mm`` apart, each neighbouring pair a pod, so that a camera
inside the row is the right camera of one pod and the left of the next. Each camera is rendered
once a frame, in colour (the skin's albedo under the room light and any projectors' dots), and its
pods' mono images are that image's grey, as ``capture.images`` makes them from a take folder; the
calibration names each pod's cameras by the rig camera they are (``Camera.rig_camera``, the
shared form of dcsflow.face.camera).

The skin's detail (``skin_detail``, off by default): the albedo every camera sees, colour and mono,
multiplied at each ray's hit by the seeded texture of pores, freckles and mottling of
dcs_synthetic.skin, read in the head's UV atlas at the hit (the topology's ``uv`` and
``faces_uv`` interpolated by its barycentric coordinates, so the detail moves with the skin),
prefiltered to the camera's pixel. It is the rig's, not the performance's, because it is finer
than the vertices the performance's per-vertex albedo lives on: only a hit has a point between
them.

The subject's wrinkles (input ``wrinkles``: synthetic.performance's fold depths per frame): the head
cut finer near its folds and moved by them (dcs_synthetic.wrinkles), so the cameras, the projectors'
light and shadows and the true depth all see the grooves as geometry.

Where a camera's ray meets the inside of the head (through the eye sockets or an open mouth of
the skin-only model) the pixel counts as unseen: depth 0 and dark, as an eye or mouth interior
would not be measured by stereo either.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

# Open3D's OpenMP threads otherwise spin for a while after each ray cast, taking the cores from
# the NumPy shading that follows (measured: projecting 1.6k points went from 0.8 ms to 13 ms).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from dcsflow.face import threads
from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec, lazy_import
from dcsflow.face.board import Board
from dcsflow.face.camera import (Camera, calibration_json, cameras_of, intrinsics, look_at, pixel_rays, pod_cameras,
                                 shared_form)
from dcsflow.face.sampling import sample
from dcsflow.face.surface import vertex_normals

from . import boardview, skin, subject, wrinkles
from .optics import sensor

o3d = lazy_import("open3d")

TARGET = np.array([0.0, 10.0, 60.0])  # the point of the head the pods aim at (mm, head frame)
_POOL = threads.pool(2, "rig")


LAYOUTS = ("arc", "corners", "row")
COLOUR_PLACES = ("above", "left")
CORNER_ELEVATION_DEG = 20.0   # the corners layout's high and low pods, above and below eye level


def pod_directions(params) -> list[tuple[float, float]]:
    """(azimuth, elevation) in radians of each pod seen from the head. 'arc': spread over
    ``arc_deg`` in front of the head, alternately a little above and below eye level. 'corners':
    the paper's 3D-DCS (section 2), pods in pairs on the corners of a square, one high and one low
    at each corner, the two front corners first."""
    n = params["pods"]
    if params["layout"] == "arc":
        arc = np.deg2rad(params["arc_deg"])
        return [(-arc / 2 + arc * (i + 0.5) / n, np.deg2rad(8.0 if i % 2 else -4.0)) for i in range(n)]
    corners = np.deg2rad([-45.0, 45.0, -135.0, 135.0])[:n // 2]
    high_low = np.deg2rad([CORNER_ELEVATION_DEG, -CORNER_ELEVATION_DEG])
    return [(float(az), float(el)) for az in corners for el in high_low]


def mono_lens(params) -> tuple[np.ndarray, np.ndarray]:
    """(K, distortion) of the rig's mono lenses."""
    f_px = params["focal_mm"] / (params["pixel_um"] / 1000.0)
    return intrinsics(params["width"], params["height"], f_px), np.array([params["k1"], params["k2"], 0.0, 0.0, 0.0])


def projector(name: str, pod: int, position: np.ndarray, params) -> Camera:
    """A pod's dot projector at ``position``, aimed at the target."""
    R, t = look_at(position, TARGET)
    res = params["projector_px"]
    return Camera(name, res, res, intrinsics(res, res, res / 2 / np.tan(np.deg2rad(14))), R, t, np.zeros(5), pod,
                  "projector")


def build_rig(params) -> tuple[list[Camera], list[Camera]]:
    """Cameras (pod-major: left, right, colour) and one projector per pod."""
    if params["layout"] == "row":
        return row_rig(params)
    w, h = params["width"], params["height"]
    K, dist = mono_lens(params)
    cams, projs = [], []
    for i, (az, el) in enumerate(pod_directions(params)):
        d = params["distance_mm"]
        centre = TARGET + d * np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
        R0, _ = look_at(centre, TARGET)
        right, up = R0[0], -R0[1]
        b = params["baseline_mm"] / 2
        left, right_cam = (mono_pose(centre, R0[2], side * right, b, params) for side in (-1, 1))
        above = look_at(centre + 0.5 * b * up, TARGET), dist * 0.5
        colour = (left, dist) if params["colour_at"] == "left" else above
        for role, (R, t), lens in (("left", left, dist), ("right", right_cam, dist), ("colour", *colour)):
            cams.append(Camera(f"pod{i}.{role}", w, h, K, R, t, lens, i, role))
        projs.append(projector(f"pod{i}.projector", i, centre - 1.2 * b * up, params))
    return cams, projs


def row_pods(names: list[str]) -> list[dict[str, str]]:
    """The pods of a row of cameras (named left to right): each neighbouring pair a pod, its colour
    camera its left one; the last camera, left of no pod, a pod of its colour camera alone."""
    pairs = [{"left": a, "right": b, "colour": a} for a, b in zip(names, names[1:])]
    return pairs + [{"colour": names[-1]}]


def row_rig(params) -> tuple[list[Camera], list[Camera]]:
    """The ``row`` layout: ``pods + 1`` cameras named ``camera0``, ``camera1``, ... from left to
    right, in a line across the head's front ``distance_mm`` from the target, ``baseline_mm``
    apart, all aimed at one point: the target, or with ``toe_in_deg`` the point where the end
    cameras' axes cross when each is turned in by that angle (the middle of an odd row looks
    straight ahead). Every pod's cameras (``row_pods``, camera.pod_cameras) and one projector per
    stereo pod, below the middle of its pair."""
    K, dist = mono_lens(params)
    count, spacing = params["pods"] + 1, params["baseline_mm"]
    centre = TARGET + np.array([0.0, 0.0, params["distance_mm"]])
    R0, _ = look_at(centre, TARGET)
    right, up, axis = R0[0], -R0[1], R0[2]
    turn = params["toe_in_deg"]
    half_width = spacing * (count - 1) / 2
    aim = TARGET if turn is None else centre + axis * half_width / max(np.tan(np.deg2rad(turn)), 1e-9)
    positions = [centre + (k * spacing - half_width) * right for k in range(count)]
    rig = {f"camera{k}": Camera(f"camera{k}", params["width"], params["height"], K, *look_at(x, aim), dist)
           for k, x in enumerate(positions)}
    cams = pod_cameras(rig, row_pods(list(rig)))
    projs = [projector(f"pod{i}.projector", i, (a + b) / 2 - 0.6 * spacing * up, params)
             for i, (a, b) in enumerate(zip(positions, positions[1:]))]
    return cams, projs


def mono_pose(centre: np.ndarray, axis: np.ndarray, side: np.ndarray, half_baseline: float,
              params) -> tuple[np.ndarray, np.ndarray]:
    """R, t of the mono camera at ``centre + half_baseline * side`` (``side`` a unit vector across
    the pod's axis): aimed at the target, or with ``toe_in_deg`` given, turned in by that angle from
    the pod's axis (towards the other camera), so that the pair's axes cross that far along it."""
    position = centre + half_baseline * side
    if params["toe_in_deg"] is None:
        return look_at(position, TARGET)
    turn = np.deg2rad(params["toe_in_deg"])
    return look_at(position, position + np.cos(turn) * axis - np.sin(turn) * side)


def background(params) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The textured wall ``background_mm`` behind the head (subject.background_wall), or None."""
    if params["background_mm"] <= 0:
        return None
    return subject.background_wall((float(TARGET[0]), float(TARGET[1]), float(TARGET[2] - params["background_mm"])))


@functools.lru_cache(maxsize=4)
def dot_slide(seed: int, size: int, density: float, dot_px: float) -> np.ndarray:
    """A random-dot slide [size, size] float32 in [0, 1]: round dots of radius dot_px."""
    rng = np.random.default_rng(seed)
    count = int(density * size * size / (np.pi * dot_px * dot_px))
    img = np.zeros((size, size), np.float32)
    xy = rng.uniform(0, size, (count, 2))
    # each dot splatted by its sub-pixel position, then shaped by a small Gaussian
    xi, yi = np.floor(xy).astype(int).T
    np.add.at(img, (yi.clip(0, size - 1), xi.clip(0, size - 1)), 1.0)
    img = cv2.GaussianBlur(img, (0, 0), dot_px * 0.6)
    return np.clip(img / img.max() * 2.5, 0, 1).astype(np.float32)


def pinhole(cams: list[Camera], points: np.ndarray) -> np.ndarray:
    """Pixels [P, n, 2] of points in cameras without distortion (the projectors), in float32."""
    out = np.empty((len(cams), len(points), 2), np.float32)
    x, y, z = (np.ascontiguousarray(points[:, k]) for k in range(3))
    for j, c in enumerate(cams):
        # written out per row of the projection matrix: a 3-column matmul costs more through BLAS
        P = (c.K @ np.hstack([c.R, c.t[:, None]])).astype(np.float32)
        w = x * P[2, 0] + y * P[2, 1] + z * P[2, 2] + P[2, 3]
        out[j, :, 0] = (x * P[0, 0] + y * P[0, 1] + z * P[0, 2] + P[0, 3]) / w
        out[j, :, 1] = (x * P[1, 0] + y * P[1, 1] + z * P[1, 2] + P[1, 3]) / w
    return out


def room_light(hits: np.ndarray, first_lit: int, projs: list[Camera], slide: np.ndarray, p) -> np.ndarray:
    """The light [n] on the surface points a camera sees (``hits`` [k, n]: their positions in the
    first three rows, from row ``first_lit`` on how much each projector lights them): the dots of
    every projector times ``projector_power``, plus the room light ``ambient``."""
    dots = np.zeros(hits.shape[1], np.float32)
    for j, px in enumerate(pinhole(projs, hits[:3].T)):
        dots += sample(slide, px) * hits[first_lit + j]
    dots *= p["projector_power"]
    dots += p["ambient"]
    return dots


def axial_depth(cam: Camera, hits: np.ndarray) -> np.ndarray:
    """The depth [n] along a camera's optical axis of the points (``hits``' first three rows) it sees."""
    centre, axis = cam.centre.astype(np.float32), cam.R[2].astype(np.float32)
    return (hits[0] - centre[0]) * axis[0] + (hits[1] - centre[1]) * axis[1] + (hits[2] - centre[2]) * axis[2]


def interpolate(table, tri: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """A per-triangle table (Renderer.table) at barycentric uv [2, n] of triangles tri [n]: [k, n]."""
    first, du, dv = (np.take(t, tri, axis=1) for t in table)
    du *= uv[0]
    dv *= uv[1]
    first += du
    first += dv
    return first


def corner_table(values: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values [U, k] of each triangle's corners by their own indices corners [F, 3] (the atlas'
    faces_uv), laid out as Renderer.table lays out per-vertex values."""
    c = np.take(np.asarray(values, np.float32).T, corners, axis=1)  # [k, F, 3]
    return (np.ascontiguousarray(c[..., 0]), np.ascontiguousarray(c[..., 1] - c[..., 0]),
            np.ascontiguousarray(c[..., 2] - c[..., 0]))


class Renderer:
    """One frame's scene, cast from every camera of the rig."""

    def __init__(self, verts: np.ndarray, faces: np.ndarray):
        self.verts, self.faces = verts.astype(np.float32), faces
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(self.verts), o3d.core.Tensor(faces.astype(np.uint32)))
        self.normals = vertex_normals(self.verts, faces)
        corners = np.take(self.verts, faces, axis=0)
        self._corner = corners[:, 0]
        self._face_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])

    def table(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-vertex values [V, k] laid out per triangle, ready for interpolation by barycentric
        (u, v): the value at each triangle's first corner and the differences to the other two,
        three arrays [k, F] (a row per value, so that each value is contiguous once gathered)."""
        return corner_table(values, self.faces)

    def cast(self, cam: Camera, table) -> tuple[np.ndarray, np.ndarray]:
        """What a camera sees: the pixel indices seen [n] and the table's values [k, n]
        interpolated at the surface point each of them sees. A hit on a back face (the inside of
        the head, through a hole) is unseen."""
        pixels, tri, uv = self.hits(cam)
        return pixels, interpolate(table, tri, uv)

    def hits(self, cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pixel indices a camera sees the surface at [n], the triangle each sees [n] and the
        barycentric (u, v) [2, n] of the point on it."""
        # only the rows of pixels the mesh spans (with a margin): the rest see nothing
        py = cam.project(self.verts[::7])[:, 1]
        y0, y1 = (int(np.clip(v, 0, cam.height)) for v in (np.floor(py.min()) - 4, np.ceil(py.max()) + 5))
        band = pixel_rays(cam)[y0 * cam.width:y1 * cam.width]
        ans = self.scene.cast_rays(o3d.core.Tensor.from_numpy(band))
        ids = ans["primitive_ids"].numpy()
        # every ray leaves the camera centre, so a triangle faces all of them or none; a miss has
        # the invalid id 2**32 - 1, which the clip sends to the last entry, False
        facing = np.einsum("ij,ij->i", self._face_normal, self._corner - cam.centre.astype(np.float32)) < 0
        hit = np.flatnonzero(np.take(np.append(facing, False), ids, mode="clip"))
        tri = np.take(ids, hit)
        uv = np.take(ans["primitive_uvs"].numpy(), hit, axis=0).T.copy()
        return hit + y0 * cam.width, tri, uv

    def facing(self, point: np.ndarray) -> np.ndarray:
        """[V] per vertex: the cosine between its normal and the direction to a point, 0 if negative."""
        to = np.asarray(point, np.float32)[None] - self.verts
        cos = np.einsum("ij,ij->i", self.normals, to) / np.linalg.norm(to, axis=1)
        return np.clip(cos, 0.0, 1.0)

    def lit_by(self, projectors: list[Camera]) -> np.ndarray:
        """[V, P] per vertex: cosine to each projector times its visibility (shadow rays)."""
        out = np.zeros((len(self.verts), len(projectors)), np.float32)
        start = self.verts + 0.05 * self.normals
        for j, p in enumerate(projectors):
            to = p.centre[None].astype(np.float32) - self.verts
            dist = np.linalg.norm(to, axis=1, keepdims=True)
            rays = np.concatenate([start, to / dist], axis=1).astype(np.float32)
            blocked = self.scene.test_occlusions(o3d.core.Tensor(rays), tnear=0.01, tfar=float(dist.max())).numpy()
            out[:, j] = np.where(blocked, 0.0, self.facing(p.centre))
        return out


@dataclass(frozen=True)
class SkinDetail:
    """The skin's texture (dcs_synthetic.skin) and where each of the head's triangles lies in its
    atlas; the triangles past ``head_faces`` (the wall) have none."""
    texture: skin.Texture
    atlas: tuple[np.ndarray, np.ndarray, np.ndarray]
    head_faces: int

    @classmethod
    def of(cls, topology: dict, head_faces: int, params) -> "SkinDetail":
        if "uv" not in topology or "faces_uv" not in topology:
            raise ValueError("param 'skin_detail' needs the input 'topology' to carry the head's UV atlas "
                             "('uv' and 'faces_uv', as synthetic.performance's does)")
        return cls(skin.texture(params["skin_seed"]), corner_table(topology["uv"], topology["faces_uv"]), head_faces)

    def apply(self, values: np.ndarray, tri: np.ndarray, uv: np.ndarray, cam: Camera, head: np.ndarray) -> None:
        """Multiplies the colours [3, n] (or greys [1, n]) a camera sees at triangles tri [n],
        barycentric uv [2, n], by the texture there, prefiltered to the camera's pixel at the
        head's distance (its vertices ``head``' mean depth)."""
        on = None if tri.max(initial=0) < self.head_faces else np.flatnonzero(tri < self.head_faces)
        if on is not None:
            tri, uv = tri[on], uv[:, on]
        footprint = float((head.mean(0) - cam.centre) @ cam.R[2]) / cam.K[0, 0]
        factor = skin.factors(self.texture, interpolate(self.atlas, tri, uv), footprint, grey=len(values) == 1)
        if on is None:
            values *= factor
        else:
            values[:, on] *= factor


def film_row(r: Renderer, calib: dict, projs: list[Camera], slide: np.ndarray, rgb: np.ndarray,
             detail: SkinDetail | None, n_head: int, p, frame: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One frame of the ``row`` layout: (mono [2 pods, H, W], colour [cameras, H, W, 3], true depth
    [2 pods, H, W]), each of the rig's cameras rendered once, in colour (the albedo ``rgb`` [V, 3]
    under ``room_light``), and its pods' mono images its grey; its true depth serves each of them."""
    rig = [Camera.from_json(c) for c in shared_form(calib)["cameras"]]
    lit = projs if p["projector_power"] > 0 else []
    table = r.table(np.concatenate([r.verts, rgb, r.lit_by(lit)], axis=1))
    h, w = p["height"], p["width"]
    images, depths = {}, {}

    def shoot(k: int) -> None:
        cam = rig[k]
        seen, tri, uv = r.hits(cam)
        a = interpolate(table, tri, uv)
        light = a[3:6] * room_light(a, 6, lit, slide, p)
        if detail is not None:
            detail.apply(light, tri, uv, cam, r.verts[:n_head])
        value = np.zeros((h * w, 3), np.float32)
        value[seen] = light.T
        seed = int(np.random.default_rng([p["noise_seed"], frame, k]).integers(2**31))
        images[cam.name] = sensor(value.reshape(h, w, 3), p, seed)
        depths[cam.name] = np.zeros(h * w, np.float32)
        depths[cam.name][seen] = axial_depth(cam, a)

    list(_POOL.map(shoot, range(len(rig))))   # two cameras at a time, as Rig.compute
    cams = cameras_of(calib)
    mono = [c.rig_camera for c in cams if c.role != "colour"]
    return (np.stack([cv2.cvtColor(images[c], cv2.COLOR_RGB2GRAY) for c in mono]),
            np.stack([images[c.rig_camera] for c in cams if c.role == "colour"]),
            np.stack([depths[c].reshape(h, w) for c in mono]))


class Rig(Node):
    type = "synthetic.rig"
    version = 3
    doc = ("The paper's 3D Dynamic Capture System, rendered: pods of two mono cameras and a colour camera "
           "with random-dot projectors, real intrinsics, distortion, blur and sensor noise; with true depth.")
    takes_truth = True  # it films the true subject: that is what a simulator is for
    inputs = (Port("mesh", "mesh.sequence", "the subject per frame, mm", optional=True),
              Port("topology", "mesh.topology", "its faces (with 'mesh')", optional=True),
              Port("albedo", "mesh.colours", "its colour per vertex", optional=True),
              Port("wrinkles", "series", "its folds' depths per frame (synthetic.performance's 'wrinkles'), filmed as "
                   "geometry finer than the mesh (dcs_synthetic.wrinkles)", optional=True),
              Port("board", "calibration.board", "a calibration board to film instead of a subject "
                   "(synthetic.board; with 'board_pose')", optional=True),
              Port("board_pose", "board.pose", "the board's pose per frame", optional=True))
    outputs = (Port("mono", "images.mono", "mono cameras, pod-major (pod0.left, pod0.right, pod1.left, ...)"),
               Port("colour", "images.colour", "colour cameras, one per pod (layout 'row': one per camera)"),
               Port("depth", "depth", "true depth per mono camera (mm along the optical axis, 0 unseen)", truth=True),
               Port("calibration", "calibration", "cameras and projectors (docs/sources.md)"))
    params = (
        Param("pods", "int", 4, "pods of 2 mono + 1 colour camera (layout 'row': the pairs of pods + 1 cameras)",
              min=2, max=8),
        Param("width", "int", 640, "image width", min=64, max=4096, units="px"),
        Param("height", "int", 480, "image height", min=48, max=4096, units="px"),
        Param("focal_mm", "float", 12.0, "lens focal length", min=2.0, max=200.0, units="mm"),
        Param("pixel_um", "float", 7.4, "pixel pitch (Sony XC55: 7.4 um)", min=1.0, max=30.0, units="um"),
        Param("k1", "float", -0.06, "radial distortion k1 of the mono lenses", min=-1.0, max=1.0),
        Param("k2", "float", 0.02, "radial distortion k2 of the mono lenses", min=-1.0, max=1.0),
        Param("distance_mm", "float", 800.0, "distance from the pods to the head", min=200.0, max=5000.0, units="mm"),
        Param("baseline_mm", "float", 120.0, "distance between a pod's two mono cameras", min=10.0, max=1000.0,
              units="mm"),
        Param("toe_in_deg", "float", None, "each mono camera turned in by this angle from its pod's axis, towards "
              "the other (a converging pair: their axes cross baseline / 2 / tan(toe_in) along it; layout 'row': the "
              "end cameras turned in by it, every camera aimed where their axes cross); absent: each camera aims at "
              "the head", min=0.0, max=45.0, units="deg"),
        Param("colour_at", "str", "above", "where each pod's colour camera stands: 'above' the pair (the paper's "
              "pods) or at the 'left' mono camera, seeing as it does (a rig of colour cameras that give stereo too); layout 'row': "
              "every camera is a colour camera, this param unused", choices=COLOUR_PLACES),
        Param("background_mm", "float", 0.0, "a textured wall this far behind the head, facing the rig (0: none, the "
              "unlit backdrop)", min=0.0, max=20000.0, units="mm"),
        Param("layout", "str", "arc", "where the pods stand: 'arc' (over arc_deg in front of the head) or "
              "'corners' (the paper's: two pods on each corner of a square, one high, one low; pods 4 or 8) or 'row' "
              "(pods + 1 colour cameras in a line baseline_mm apart, each neighbouring pair a pod, so that a camera "
              "inside the row serves two pods; rendered once each, the pods' mono images their grey)",
              choices=LAYOUTS),
        Param("arc_deg", "float", 150.0, "the arc in front of the head the pods spread over", min=0.0, max=360.0,
              units="deg"),
        Param("projector_px", "int", 1024, "resolution of the dot slide", min=128, max=8192, units="px"),
        Param("dot_density", "float", 0.35, "fraction of the slide covered by dots", min=0.01, max=1.0),
        Param("dot_px", "float", 1.3, "dot radius on the slide", min=0.5, max=20.0, units="px"),
        Param("pattern_seed", "int", 7, "seed of the dot pattern", min=0, max=2**31),
        Param("projector_power", "float", 0.8, "dot brightness on white skin (1 = full scale)", min=0.0, max=4.0),
        Param("ambient", "float", 0.12, "room light seen by the mono cameras", min=0.0, max=1.0),
        Param("strobe", "float", 0.85, "strobe light at each colour camera", min=0.0, max=2.0),
        Param("blur_px", "float", 0.5, "optics blur (Gaussian sigma)", min=0.0, max=10.0, units="px"),
        Param("read_noise_dn", "float", 1.5, "read noise (standard deviation)", min=0.0, max=50.0, units="DN"),
        Param("shot_noise", "float", 0.25, "shot noise: variance in DN^2 per DN of signal", min=0.0, max=10.0),
        Param("noise_seed", "int", 0, "seed of the sensor noise", min=0, max=2**31),
        Param("skin_detail", "bool", False, "the skin's detail finer than the mesh (pores, freckles, mottling; "
              "dcs_synthetic.skin) on the albedo every camera sees, carried by the topology's UV atlas"),
        Param("skin_seed", "int", 0, "seed of the skin's detail", min=0, max=2**31),
    )

    def specs(self, params, inputs, types):
        if params["layout"] == "corners" and params["pods"] not in (4, 8):
            raise SpecError(f"layout 'corners' puts two pods on each corner of a square: pods 4 (the front corners) "
                            f"or 8, not {params['pods']}")
        subject, board = inputs.get("mesh") is not None, inputs.get("board_pose") is not None
        if subject == board:
            raise SpecError("give the rig a subject to film (inputs 'mesh' and 'topology') or a calibration board "
                            "(inputs 'board' and 'board_pose'), one of them")
        if subject and inputs.get("topology") is None:
            raise SpecError("input 'mesh' needs input 'topology' (its faces)")
        if board and inputs.get("board") is None:
            raise SpecError("input 'board_pose' needs input 'board' (what the board looks like)")
        n = (inputs["mesh"] if subject else inputs["board_pose"]).n_frames
        if board and params["layout"] == "row":
            raise SpecError("layout 'row' films a subject: give the rig inputs 'mesh' and 'topology', not a board")
        p, h, w = params["pods"], params["height"], params["width"]
        colours = p + 1 if params["layout"] == "row" else p
        return {"mono": FrameSpec(n, (2 * p, h, w), "uint8"), "colour": FrameSpec(n, (colours, h, w, 3), "uint8"),
                "depth": FrameSpec(n, (2 * p, h, w), "float32"), "calibration": StaticSpec(n)}

    def compute_static(self, ctx):
        cams, projs = build_rig(ctx.params)
        return {"calibration": calibration_json(cams, projs)}

    def compute(self, ctx):
        p = ctx.params
        calib = ctx.static("calibration")
        cams = cameras_of(calib)
        if ctx.connected("board_pose"):
            return boardview.film(cams, Board.from_json(ctx.static("board")), ctx.read("board_pose"), ctx.frames, p)
        projs = [Camera.from_json(c) for c in calib["projectors"]]
        faces = ctx.static("topology")["faces"]
        meshes = ctx.read("mesh")
        albedo = ctx.static("albedo")
        if albedo is not None and len(albedo) != meshes.shape[1]:
            raise ValueError(f"albedo has {len(albedo)} vertices, the mesh {meshes.shape[1]}")
        rgb = albedo.astype(np.float32) / 255.0 if albedo is not None else np.full((meshes.shape[1], 3), 0.7, np.float32)
        topology = ctx.static("topology")
        if ctx.connected("wrinkles"):  # the head cut finer near its folds, moved by them
            meshes, topology, rgb = wrinkles.film(topology, meshes, ctx.read("wrinkles"), rgb)
            faces = topology["faces"]
        grey = rgb @ skin.LUMA
        detail = SkinDetail.of(topology, len(faces), p) if p["skin_detail"] else None
        wall, n_head = background(p), meshes.shape[1]
        if wall is not None:
            faces = np.concatenate([faces, wall[1] + meshes.shape[1]])
            grey = np.concatenate([grey, wall[2]])
            rgb = np.concatenate([rgb, np.repeat(wall[2][:, None], 3, axis=1)])
        slide = dot_slide(p["pattern_seed"], p["projector_px"], p["dot_density"], p["dot_px"])
        n, h, w = len(ctx.frames), p["height"], p["width"]
        mono = np.zeros((n, 2 * p["pods"], h, w), np.uint8)
        colour = np.zeros((n, sum(c.role == "colour" for c in cams), h, w, 3), np.uint8)
        depth = np.zeros((n, 2 * p["pods"], h, w), np.float32)
        mono_index = {c.name: j for j, c in enumerate(c for c in cams if c.role != "colour")}
        colour_index = {c.name: j for j, c in enumerate(c for c in cams if c.role == "colour")}
        for i, frame in enumerate(ctx.frames):
            r = Renderer(meshes[i] if wall is None else np.concatenate([meshes[i], wall[0]]), faces)
            if p["layout"] == "row":
                mono[i], colour[i], depth[i] = film_row(r, calib, projs, slide, rgb, detail, n_head, p, frame)
                continue
            # per triangle: position, albedo and light per projector for the mono cameras
            mono_table = r.table(np.concatenate([r.verts, grey[:, None], r.lit_by(projs)], axis=1))

            def shoot(k: int) -> None:
                cam = cams[k]
                seed = int(np.random.default_rng([p["noise_seed"], frame, k]).integers(2**31))
                if cam.role == "colour":
                    # the strobe sits at the camera: the albedo shaded by the cosine to it, per vertex
                    seen, tri, uv = r.hits(cam)
                    a = interpolate(r.table(rgb * (p["strobe"] * r.facing(cam.centre))[:, None]), tri, uv)
                    if detail is not None:
                        detail.apply(a, tri, uv, cam, r.verts[:n_head])
                    value = np.zeros((h * w, 3), np.float32)
                    value[seen] = a.T
                    colour[i, colour_index[cam.name]] = sensor(value.reshape(h, w, 3), p, seed)
                    return
                seen, tri, uv = r.hits(cam)
                a = interpolate(mono_table, tri, uv)
                dots = room_light(a, 4, projs, slide, p)
                dots *= a[3]
                if detail is not None:
                    detail.apply(dots[None], tri, uv, cam, r.verts[:n_head])
                value = np.zeros(h * w, np.float32)
                value[seen] = dots
                m = mono_index[cam.name]
                mono[i, m] = sensor(value.reshape(h, w), p, seed)
                depth[i, m].flat[seen] = axial_depth(cam, a)

            # Two cameras at a time: while Open3D casts one camera's rays (without the GIL), the
            # other camera shades. Each camera writes its own images and draws from its own seeded
            # noise: the result does not depend on the order.
            list(_POOL.map(shoot, range(len(cams))))
        return {"mono": mono, "colour": colour, "depth": depth}
