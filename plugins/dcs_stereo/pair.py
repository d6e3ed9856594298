"""A pod's stereo pair rectified for a depth range: one rotation for both cameras, the region
both see between the near and far depths, the images' maps and the disparities to search, each
checked after rectifying.

The rotation turns both cameras to look along the mean of their optical axes with their rows
along the baseline (from the left camera to the right one), whatever their toe-in, height or
order: a pair whose right camera stands to the left of the left one is rectified upside down, and
its disparities stay positive. The rectified focal length is the cameras' own; the rectified
images hold what both cameras see between the near and far depths, with the columns the matcher
cannot match (the first ``minDisparity + numDisparities``, the last ``-minDisparity``) beside it.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import cv2
import numpy as np

from dcsflow.face.camera import Camera

MAX_DISPARITIES = 1024    # a depth range needing more is refused
MARGIN_PX = 4             # the disparities searched reach this far beyond the depth range's
ROW_TOLERANCE_PX = 0.5    # a point seen by both cameras lies on rows this close after rectifying
MAX_AREA = 4.0            # the rectified image at most this many times the native one (else a shorter focal length)
GRID = 64                 # native pixels per side sampled for the region both cameras see
DEPTH_STEPS = 9           # depths sampled between near and far for that region
CHECK_POINTS = 64         # the region's points projected to check the rectification
_SIDEWAYS = 0.5           # the baseline's largest cosine with the mean optical axis
_PRECISE = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)


class PairError(ValueError):
    """A pod's pair cannot give depth as asked: its calibration or its depth range."""


@dataclass(frozen=True)
class Rotation:
    """The rectifying rotation of a pair, whatever the depth range."""
    left: Camera
    right: Camera
    to_rect_left: np.ndarray    # [3, 3] left camera frame -> rectified frame
    to_rect_right: np.ndarray   # [3, 3] right camera frame -> rectified frame (about its own centre)
    baseline: float             # mm, along the rectified x axis
    focal: float                # px: the cameras' own focal length


@dataclass(frozen=True)
class Pair:
    """A pair rectified for a depth range: true disparity = matched disparity + ``shift``."""
    rotation: Rotation
    near: float                 # mm along the left camera's axis
    far: float
    focal: float                # px, both rectified images
    centre: tuple[float, float]  # (cx, cy) of the rectified left image; the right one's cx is cx + shift
    shift: float
    size: tuple[int, int]       # (width, height) of the rectified images
    min_disparity: int
    num_disparities: int        # a multiple of 16
    maps_left: tuple[np.ndarray, np.ndarray]
    maps_right: tuple[np.ndarray, np.ndarray]
    back: tuple[np.ndarray, np.ndarray]  # for each native left pixel, where it is in the rectified image
    back_fixed: tuple[np.ndarray, np.ndarray]  # the same as OpenCV's fixed-point maps (remap is 3x faster)

    @property
    def left(self) -> Camera:
        return self.rotation.left

    @property
    def baseline(self) -> float:
        return self.rotation.baseline

    @property
    def to_rect(self) -> np.ndarray:
        return self.rotation.to_rect_left

    def disparity_range(self) -> tuple[int, int]:
        """(minDisparity, numDisparities) to search, of the shifted pair."""
        return self.min_disparity, self.num_disparities


def normalised(cam: Camera, turn: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Rectified normalised coordinates [n, 2] (x / z, y / z) of a camera's native pixels [n, 2],
    its frame turned by ``turn`` into the rectified one; NaN where a pixel's ray does not point
    ahead of the rectified frame."""
    xy = cv2.undistortPoints(np.asarray(pixels, np.float64).reshape(-1, 1, 2), cam.K, cam.dist,
                             criteria=_PRECISE).reshape(-1, 2)
    ray = np.concatenate([xy, np.ones((len(xy), 1))], axis=1) @ turn.T
    ahead = ray[:, 2] > 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ahead[:, None], ray[:, :2] / ray[:, 2:3], np.nan)


def _rotation(left: Camera, right: Camera) -> Rotation:
    baseline = right.centre - left.centre
    length = float(np.linalg.norm(baseline))
    if not np.isfinite(length) or length < 1e-6:
        raise PairError("its two cameras stand at the same place: no baseline to rectify along")
    x = baseline / length
    axis = left.R[2] + right.R[2]   # the optical axes in the rig frame, summed
    if np.linalg.norm(axis) < 1e-6:
        raise PairError("its two cameras look in opposite directions")
    axis /= np.linalg.norm(axis)
    if abs(float(axis @ x)) > _SIDEWAYS:
        raise PairError("one camera stands in front of the other, not beside it: the line between them runs "
                        f"{np.degrees(np.arccos(abs(float(axis @ x)))):.0f} degrees off the cameras' view "
                        f"({np.degrees(np.arccos(_SIDEWAYS)):.0f} at least needed)")
    z = axis - (axis @ x) * x
    z /= np.linalg.norm(z)
    to_rect = np.stack([x, np.cross(z, x), z])     # rig frame -> rectified frame, image y down
    focal = float(np.mean([left.K[0, 0], left.K[1, 1], right.K[0, 0], right.K[1, 1]]))
    return Rotation(left, right, to_rect @ left.R.T, to_rect @ right.R.T, length, focal)


@dataclass(frozen=True)
class Region:
    """Points both cameras see with a depth in range: rectified normalised coordinates."""
    left_x: np.ndarray
    right_x: np.ndarray
    y: np.ndarray
    world: np.ndarray           # [n, 3] the same points in the rig frame (mm)

    @property
    def disparity(self) -> np.ndarray:
        return self.left_x - self.right_x


def _region(rot: Rotation, near: float, far: float) -> Region:
    """Samples of what both cameras see with a depth along the left camera's axis from near to far."""
    left, right = rot.left, rot.right
    xs, ys = np.linspace(0, left.width - 1, GRID), np.linspace(0, left.height - 1, GRID)
    px = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    xy = cv2.undistortPoints(px.reshape(-1, 1, 2), left.K, left.dist, criteria=_PRECISE).reshape(-1, 2)
    # the pixels whose undistorted ray projects back onto them (strong distortion folds the corners)
    back = left.project((np.concatenate([xy, np.ones((len(xy), 1))], axis=1) - left.t) @ left.R)
    xy = xy[np.abs(back - px).max(axis=1) < 0.1]
    depths = np.geomspace(near, far, DEPTH_STEPS)
    cam = (np.concatenate([xy, np.ones((len(xy), 1))], axis=1)[:, None, :] * depths[None, :, None]).reshape(-1, 3)
    world = (cam - left.t) @ left.R
    seen = _seen_by(right, world)
    rect = cam[seen] @ rot.to_rect_left.T
    ahead = rect[:, 2] > 1e-6
    rect, world = rect[ahead], world[seen][ahead]
    return Region(rect[:, 0] / rect[:, 2], (rect[:, 0] - rot.baseline) / rect[:, 2], rect[:, 1] / rect[:, 2], world)


def _seen_by(cam: Camera, world: np.ndarray) -> np.ndarray:
    """Which world points a camera sees: ahead of it, inside its image, where its distortion can
    be undone (the projection undistorts back to the point's own ray)."""
    q = world @ cam.R.T + cam.t
    ahead = q[:, 2] > 1e-6
    out = np.zeros(len(world), bool)
    if not ahead.any():
        return out
    px = cam.project(world[ahead])
    inside = (px[:, 0] >= -0.5) & (px[:, 0] <= cam.width - 0.5) & (px[:, 1] >= -0.5) & (px[:, 1] <= cam.height - 0.5)
    ray = q[ahead][:, :2] / q[ahead][:, 2:3]
    undone = np.full(len(px), np.inf)
    if inside.any():
        xy = cv2.undistortPoints(px[inside].reshape(-1, 1, 2), cam.K, cam.dist, criteria=_PRECISE).reshape(-1, 2)
        undone[inside] = np.abs(xy - ray[inside]).max(axis=1)
    out[np.flatnonzero(ahead)] = inside & (undone < 1e-4)
    return out


@dataclass(frozen=True)
class _Layout:
    focal: float
    centre: tuple[float, float]
    shift: float
    size: tuple[int, int]
    min_disparity: int
    num_disparities: int


def _layout(region: Region, focal: float, pad: float) -> _Layout:
    """Where the region goes in the rectified images at this focal length: the shift that puts the
    middle of its disparities at zero, the disparities to search, and the images' size."""
    d = region.disparity * focal
    shift = float(d.min() + d.max()) / 2
    lo = int(np.floor(d.min() - shift)) - MARGIN_PX
    num = int(np.ceil((np.ceil(d.max() - shift) + MARGIN_PX + 1 - lo) / 16.0) * 16)
    hi = lo + num
    left = (focal * region.left_x.min() - pad, focal * region.left_x.max() + pad)
    right = (focal * region.right_x.min() + shift - pad, focal * region.right_x.max() + shift + pad)
    cx = max(hi - left[0], -right[0])
    width = int(np.ceil(max(cx + left[1] + max(0, -lo), cx + right[1]))) + 1
    top, bottom = focal * region.y.min() - pad, focal * region.y.max() + pad
    return _Layout(focal, (float(cx), float(-top)), shift, (width, int(np.ceil(bottom - top)) + 1), lo, num)


def _fit(region: Region, rot: Rotation) -> _Layout:
    """The layout at the cameras' focal length, or a shorter one that keeps the rectified image
    within MAX_AREA of the native one."""
    native = rot.left.width * rot.left.height
    focal = rot.focal
    for _ in range(4):
        pad = max(rot.left.width, rot.left.height) / (GRID - 1) * focal / rot.focal + 1  # a sample's spacing
        lay = _layout(region, focal, pad)
        area = lay.size[0] * lay.size[1]
        if area <= MAX_AREA * native:
            return lay
        focal *= 0.98 * np.sqrt(MAX_AREA * native / area)
    return lay


def _maps(cam: Camera, turn: np.ndarray, K: np.ndarray, size: tuple[int, int]):
    """OpenCV's fixed-point remap maps from the rectified image to the camera's; -1 (outside) for
    the rectified pixels whose ray points behind the camera."""
    mx, my = cv2.initUndistortRectifyMap(cam.K, cam.dist, turn, K, size, cv2.CV_32FC1)
    ray_z = turn.T[2] @ np.linalg.inv(K)             # the camera-frame z of each rectified pixel's ray, linear
    xs, ys = np.arange(size[0], dtype=np.float64), np.arange(size[1], dtype=np.float64)
    behind = (ray_z[0] * xs[None, :] + ray_z[1] * ys[:, None] + ray_z[2]) <= 1e-6
    mx[behind], my[behind] = -1, -1
    return (mx, my), cv2.convertMaps(mx, my, cv2.CV_16SC2)


def _check(pair: Pair, region: Region, maps: tuple) -> None:
    """PairError unless the rectified pair holds: a finite positive focal length, and points seen
    by both cameras (the region's, projected by each camera's own model) on one row, inside what
    the matcher matches, at a disparity it searches, where the maps look them up."""
    if not (np.isfinite(pair.focal) and pair.focal > 0 and np.isfinite(pair.shift)):
        raise PairError(f"rectifying gives focal length {pair.focal:g} px and shift {pair.shift:g} px")
    rot = pair.rotation
    picks = region.world[np.linspace(0, len(region.world) - 1, min(CHECK_POINTS, len(region.world))).astype(int)]
    f, (cx, cy) = pair.focal, pair.centre
    sides = []
    for cam, turn, x0 in ((rot.left, rot.to_rect_left, cx), (rot.right, rot.to_rect_right, cx + pair.shift)):
        native = cam.project(picks)
        K = np.array([[f, 0, x0], [0, f, cy], [0, 0, 1]])
        rect = cv2.undistortPoints(native.reshape(-1, 1, 2), cam.K, cam.dist, R=turn, P=K,
                                   criteria=_PRECISE).reshape(-1, 2)
        sides.append((cam, native, rect))
    (_, _, left), (_, _, right) = sides
    apart = np.abs(left[:, 1] - right[:, 1])
    if not np.all(apart <= ROW_TOLERANCE_PX):
        k = int(np.argmax(np.where(np.isfinite(apart), apart, np.inf)))
        raise PairError(f"after rectifying, the point at {_mm(picks[k])} lies on rows {left[k, 1]:.1f} and "
                        f"{right[k, 1]:.1f} of the two images ({apart[k]:.2f} px apart, {ROW_TOLERANCE_PX} allowed)")
    d = left[:, 0] - right[:, 0]
    lo, hi = pair.min_disparity, pair.min_disparity + pair.num_disparities
    width, height = pair.size
    bad = ((d < lo) | (d >= hi) | (left[:, 0] < hi) | (left[:, 0] >= width + min(lo, 0)) | (right[:, 0] < 0)
           | (right[:, 0] >= width) | (left[:, 1] < 0) | (left[:, 1] >= height))
    if bad.any():
        k = int(np.argmax(bad))
        raise PairError(f"after rectifying, the point at {_mm(picks[k])} falls at column {left[k, 0]:.1f}, row "
                        f"{left[k, 1]:.1f}, disparity {d[k]:.1f} px, outside what is matched (columns {hi} to "
                        f"{width + min(lo, 0)} of {width}, rows 0 to {height}, disparities {lo} to {hi})")
    for (cam, native, rect), (mx, my) in zip(sides, maps):
        off = np.abs(np.stack([_bilinear(mx, rect), _bilinear(my, rect)], axis=1) - native).max(axis=1)
        if not np.all(off <= ROW_TOLERANCE_PX):
            k = int(np.argmax(np.where(np.isfinite(off), off, np.inf)))
            raise PairError(f"camera '{cam.name}': the rectified image takes the point at {_mm(picks[k])} from "
                            f"{off[k]:.2f} px beside where the camera sees it ({ROW_TOLERANCE_PX} px allowed): its "
                            "distortion cannot be undone there")


def _bilinear(image: np.ndarray, at: np.ndarray) -> np.ndarray:
    out = cv2.remap(image, at[:, 0].astype(np.float32).reshape(1, -1), at[:, 1].astype(np.float32).reshape(1, -1),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    return out.ravel().astype(np.float64)


def _mm(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.0f}" for v in point) + ") mm"


@functools.lru_cache(maxsize=16)
def _cached_rotation(left_json: str, right_json: str) -> tuple[Rotation, np.ndarray]:
    """The rotation and every native left pixel's rectified normalised coordinates [H, W, 2]
    (undistorting every pixel takes OpenCV a while: once per calibration)."""
    left, right = Camera.from_json(json.loads(left_json)), Camera.from_json(json.loads(right_json))
    rot = _rotation(left, right)
    return rot, normalised(left, rot.to_rect_left, left.pixel_grid()).reshape(left.height, left.width, 2)


def rotation(left: Camera, right: Camera) -> Rotation:
    """The pair's rectifying rotation, made once per process per calibration; PairError if the
    cameras cannot be rectified."""
    return _cached_rotation(_key(left), _key(right))[0]


def _key(cam: Camera) -> str:
    return json.dumps(cam.to_json(), sort_keys=True)


def _pair(left_json: str, right_json: str, near: float, far: float) -> Pair:
    rot, pixels = _cached_rotation(left_json, right_json)
    region = _region(rot, near, far)
    if len(region.world) == 0:
        raise PairError(f"its cameras see nothing in common between {near:g} and {far:g} mm")
    lay = _fit(region, rot)
    if lay.num_disparities > MAX_DISPARITIES:
        raise PairError(f"its depth range {near:g} to {far:g} mm spans {lay.num_disparities} disparities, more than "
                        f"{MAX_DISPARITIES}: give a narrower depth range (near_mm, far_mm)")
    f, (cx, cy) = lay.focal, lay.centre
    K_left = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1]])
    K_right = np.array([[f, 0, cx + lay.shift], [0, f, cy], [0, 0, 1]])
    float_left, maps_left = _maps(rot.left, rot.to_rect_left, K_left, lay.size)
    float_right, maps_right = _maps(rot.right, rot.to_rect_right, K_right, lay.size)
    known = np.isfinite(pixels[..., 0])
    back = (np.where(known, f * pixels[..., 0] + cx, -10).astype(np.float32),
            np.where(known, f * pixels[..., 1] + cy, -10).astype(np.float32))
    out = Pair(rot, near, far, f, (cx, cy), lay.shift, lay.size, lay.min_disparity, lay.num_disparities,
               maps_left, maps_right, back, cv2.convertMaps(*back, cv2.CV_16SC2))
    _check(out, region, (float_left, float_right))
    return out


_cached_pair = functools.lru_cache(maxsize=16)(_pair)


def pair(left: Camera, right: Camera, near: float, far: float) -> Pair:
    """The pair rectified for depths from near to far (mm along the left camera's axis), made once
    per process per calibration and range (the maps take a while); PairError if it cannot be."""
    if not 0 < near < far:
        raise PairError(f"the depth range {near:g} to {far:g} mm is empty")
    return _cached_pair(_key(left), _key(right), float(near), float(far))


def unpaired(calibration: dict) -> list[str]:
    """The pods that have one mono camera without its partner, in words."""
    cams = [Camera.from_json(c) for c in calibration["cameras"]]
    out = []
    for p in sorted({c.pod for c in cams}):
        roles = {c.role for c in cams if c.pod == p} & {"left", "right"}
        if len(roles) == 1:
            have = roles.pop()
            out.append(f"pod {p} has a {have} camera and no {'right' if have == 'left' else 'left'} one")
    return out


def pods(calibration: dict) -> list[tuple[int, Camera, Camera, Camera | None]]:
    """(pod, left, right, colour or None) for every pod with a stereo pair, in pod order."""
    cams = [Camera.from_json(c) for c in calibration["cameras"]]
    out = []
    for p in sorted({c.pod for c in cams}):
        by_role = {c.role: c for c in cams if c.pod == p}
        if "left" in by_role and "right" in by_role:
            out.append((p, by_role["left"], by_role["right"], by_role.get("colour")))
    return out
