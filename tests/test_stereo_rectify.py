"""Rectification of any calibrated pair (converging, offset in height, either camera left) for a
depth range, checked geometrically against the cameras' own projection; and depth ranges found
from a pair's images."""

import json

import cv2
import numpy as np
import pytest

from conftest import write_graph
from dcsflow.engine import cli
from dcsflow.face.camera import Camera, calibration_json, intrinsics, look_at

from dcs_stereo.depthrange import (DepthLimit, crowding, found_range, pod_range, scene_depths, subject_depths,
                                   warn_if_left_out)
from dcs_stereo.pair import ROW_TOLERANCE_PX, PairError, pair, rotation

SIZE = 1024               # the tracker's rig: 1024 x 1024 cameras, 115 mm apart, the face 400-600 mm out
FOCAL_PX = 1400.0
BASELINE_MM = 115.0
FACE_MM = (400.0, 600.0)
DIST = np.array([-0.12, 0.06, 0.0005, -0.0003, 0.0])


def camera(name: str, centre, target, up=(0.0, 1.0, 0.0), size=SIZE, focal=FOCAL_PX, dist=DIST) -> Camera:
    R, t = look_at(np.asarray(centre, float), np.asarray(target, float), up)
    return Camera(name, size, size, intrinsics(size, size, focal), R, t, np.asarray(dist, float), 0,
                  name.split(".")[-1])


def pod(convergence_deg: float, rise_mm: float = 0.0, roll_deg: float = 0.0, size=SIZE, focal=FOCAL_PX):
    """(left, right) looking along +z, their optical axes converging by ``convergence_deg`` (each
    turned in by half), the right one ``rise_mm`` higher and rolled by ``roll_deg``."""
    half = BASELINE_MM / 2
    cross = half / np.tan(np.radians(convergence_deg / 2)) if convergence_deg else 1e7  # where the axes cross
    left = camera("pod0.left", (-half, 0, 0), (0, 0, cross), size=size, focal=focal)
    roll = np.radians(roll_deg)
    right = camera("pod0.right", (half, rise_mm, 0), (0, rise_mm, cross), (np.sin(roll), np.cos(roll), 0.0),
                   size=size, focal=focal)
    return left, right


def project(cam: Camera, world: np.ndarray) -> np.ndarray:
    rvec, _ = cv2.Rodrigues(cam.R)
    return cv2.projectPoints(world.reshape(-1, 1, 3), rvec, cam.t, cam.K, cam.dist)[0].reshape(-1, 2)


def face_points(left: Camera, right: Camera, n=400, seed=0) -> np.ndarray:
    """Random points 400-600 mm ahead of the rig (along +z) that both cameras see, well inside
    their images."""
    rng = np.random.default_rng(seed)
    world = np.stack([rng.uniform(-150, 150, 20 * n), rng.uniform(-150, 150, 20 * n),
                      rng.uniform(*FACE_MM, 20 * n)], axis=1)
    inside = np.ones(len(world), bool)
    for cam in (left, right):
        px = project(cam, world)
        inside &= np.all((px > 0.05 * cam.width) & (px < 0.95 * cam.width), axis=1) & (cam.depth_of(world) > 0)
    assert inside.sum() >= n
    return world[inside][:n]


def rectified(pr, cam: Camera, turn: np.ndarray, x0: float, world: np.ndarray) -> np.ndarray:
    """Where the pair's rectified image of ``cam`` puts world points: the rectifying rotation and
    the rectified camera matrix, without distortion."""
    q = (world @ cam.R.T + cam.t) @ turn.T
    return np.stack([pr.focal * q[:, 0] / q[:, 2] + x0, pr.focal * q[:, 1] / q[:, 2] + pr.centre[1]], axis=1)


def looked_up(maps, at: np.ndarray) -> np.ndarray:
    """The native pixels the rectified image samples at rectified positions ``at`` [n, 2]."""
    mx, my = cv2.convertMaps(*maps, cv2.CV_32FC1)
    x, y = at[:, 0].astype(np.float32).reshape(1, -1), at[:, 1].astype(np.float32).reshape(1, -1)
    return np.stack([cv2.remap(m, x, y, cv2.INTER_LINEAR).ravel() for m in (mx, my)], axis=1)


def check_rectification(left: Camera, right: Camera, near=FACE_MM[0] - 50, far=FACE_MM[1] + 50):
    """Rectify the pair for near-far and check it against points at face depths projected by each
    camera's own model (cv2.projectPoints, distortion included)."""
    world = face_points(left, right)
    pr = pair(left, right, near, far)
    rot = pr.rotation
    rl = rectified(pr, left, rot.to_rect_left, pr.centre[0], world)
    rr = rectified(pr, right, rot.to_rect_right, pr.centre[0] + pr.shift, world)
    # the maps take each point from where the camera sees it
    for maps, at, cam in ((pr.maps_left, rl, left), (pr.maps_right, rr, right)):
        assert np.abs(looked_up(maps, at) - project(cam, world)).max() <= ROW_TOLERANCE_PX
    # one row in both images
    assert np.abs(rl[:, 1] - rr[:, 1]).max() <= ROW_TOLERANCE_PX
    # positive disparities, within those searched
    matched = rl[:, 0] - rr[:, 0]
    lo, num = pr.disparity_range()
    assert num % 16 == 0 and np.all(matched + pr.shift > 0)
    assert lo <= matched.min() and matched.max() < lo + num
    # depth from disparity is the true depth (along the left camera's axis)
    z = pr.focal * pr.baseline / (matched + pr.shift)
    rect = np.stack([(rl[:, 0] - pr.centre[0]) * z / pr.focal, (rl[:, 1] - pr.centre[1]) * z / pr.focal, z], axis=1)
    assert np.allclose((rect @ pr.to_rect)[:, 2], left.depth_of(world), rtol=1e-6)
    # the face inside what the matcher matches: right of the columns it cannot match, in both images
    width, height = pr.size
    assert np.all((rl[:, 0] >= lo + num) & (rl[:, 0] < width + min(lo, 0)) & (rr[:, 0] >= 0) & (rr[:, 0] < width))
    assert np.all((rl[:, 1] >= 0) & (rl[:, 1] < height))
    return pr


@pytest.mark.parametrize("convergence_deg", [0.0, 20.0, 35.0])
def test_a_converging_pair_rectifies_with_the_face_at_positive_disparities(convergence_deg):
    pr = check_rectification(*pod(convergence_deg))
    assert pr.focal == pytest.approx(FOCAL_PX)          # the cameras' own, not a negative or shrunk one
    # zero disparity in the middle of the depth range, not where the optical axes cross
    lo, num = pr.disparity_range()
    assert abs(lo + num / 2) < 16


def test_the_depth_range_sets_the_disparities_searched():
    left, right = pod(20.0)
    wide, narrow = pair(left, right, 350, 650), pair(left, right, 450, 550)
    assert narrow.num_disparities < wide.num_disparities
    # the disparities between the limits on the axis, and more across the converging view
    expected = FOCAL_PX * BASELINE_MM * (1 / 350 - 1 / 650)
    assert expected <= wide.num_disparities <= 1.4 * expected


def test_a_pair_offset_in_height_and_rolled_rectifies():
    check_rectification(*pod(20.0, rise_mm=30.0, roll_deg=3.0))


def test_a_pair_whose_right_camera_stands_on_the_left_rectifies():
    left, right = pod(20.0)
    check_rectification(right, left)


def test_a_pair_seen_through_strong_distortion_rectifies():
    left, right = pod(35.0)
    strong = np.array([-0.3, 0.12, 0.0, 0.0, -0.02])
    check_rectification(*(Camera(c.name, c.width, c.height, c.K, c.R, c.t, strong, 0, c.role) for c in (left, right)))


@pytest.mark.parametrize("where, said", [
    ("in front", "one camera stands in front of the other"),
    ("same place", "its two cameras stand at the same place"),
])
def test_an_impossible_pair_is_an_error_naming_the_pod(where, said):
    left = camera("pod3.left", (0, 0, 0), (0, 0, 500))
    right = camera("pod3.right", (0, 0, 115) if where == "in front" else (0, 0, 0), (0, 0, 500))
    blank = np.zeros((SIZE, SIZE), np.uint8)
    with pytest.raises(PairError, match=f"pod 3 \\(pod3.left, pod3.right\\): {said}"):
        pod_range(3, left, right, blank, blank, 400.0, 600.0, lambda *a: None)
    with pytest.raises(PairError, match=said):
        rotation(left, right)


def test_a_depth_range_too_wide_to_search_is_an_error_saying_what_to_give():
    with pytest.raises(PairError, match="more than 1024: give a narrower depth range"):
        pair(*pod(20.0), 50, 5000)
    with pytest.raises(PairError, match="is empty"):
        pair(*pod(20.0), 600, 400)


def test_an_impossible_pair_stops_the_node_with_a_message_naming_the_pod(tmp_path, capsys):
    cams = [camera("pod0.left", (0, 0, 0), (0, 0, 500), size=64, focal=90),
            camera("pod0.right", (0, 0, 0), (0, 0, 500), size=64, focal=90)]
    take = tmp_path / "take"
    take.mkdir()
    (take / "calibration.json").write_text(json.dumps(calibration_json(cams)))
    noise = np.random.default_rng(0).integers(0, 255, (64, 64), dtype=np.uint8)
    for c in cams:
        (take / c.name).mkdir()
        cv2.imwrite(str(take / c.name / "000000.png"), noise)
    g = write_graph(tmp_path, f"""\
dcsflow: 1
nodes:
  - {{id: cap, type: capture.images, params: {{folder: {take}}}}}
  - {{id: stereo, type: stereo.sgbm, params: {{near_mm: 400, far_mm: 600}},
     inputs: {{mono: cap.mono, calibration: cap.calibration}}}}
""")
    code = cli.main(["run", str(g), "--store", str(tmp_path / "s.dcs"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1
    assert "PairError: pod 0 (pod0.left, pod0.right): its two cameras stand at the same place" in err
    assert "Traceback" not in err


def test_near_and_far_take_numbers_or_auto():
    limit = DepthLimit("near_mm", "float", None, min=10.0, max=100000.0)
    assert limit.check("auto", None) is None and limit.check(None, None) is None and limit.check(450, None) == 450.0
    with pytest.raises(ValueError, match="param 'near_mm' = 'near' has the wrong type: expected float in "
                                         r"\[10.0, 100000.0\] or 'auto'"):
        limit.check("near", None)
    with pytest.raises(ValueError, match="out of range"):
        limit.check(5, None)


# ---------------------------------------------------------------- depth ranges found from images

PLANE_PX = 512            # smaller cameras for the textured plane: the same field of view
PLANE_FOCAL = FOCAL_PX * PLANE_PX / SIZE


def plane_images(left: Camera, right: Camera, depth_mm: float, seed=1):
    """Both cameras' images of a randomly textured plane facing the rig at ``depth_mm`` (z in the
    rig frame), each pixel's ray (distortion undone) meeting the plane; and the left camera's
    depths of the plane where both cameras see it."""
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (1200, 1200)).astype(np.float32), (0, 0), 1.2)
    texture = cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX)
    mm_per_texel = 0.5
    images = []
    for cam in (left, right):
        rays = cam.rays(cam.pixel_grid())
        hit = cam.centre + rays * ((depth_mm - cam.centre[2]) / rays[:, 2])[:, None]
        u = (hit[:, 0] / mm_per_texel + 600).astype(np.float32).reshape(cam.height, cam.width)
        v = (hit[:, 1] / mm_per_texel + 600).astype(np.float32).reshape(cam.height, cam.width)
        images.append(cv2.remap(texture, u, v, cv2.INTER_LINEAR).astype(np.uint8))
    grid = left.pixel_grid()
    rays = left.rays(grid)
    hit = left.centre + rays * ((depth_mm - left.centre[2]) / rays[:, 2])[:, None]
    px = right.project(hit)
    seen = np.all((px >= 0) & (px < right.width), axis=1)
    return images[0], images[1], left.depth_of(hit[seen])


@pytest.mark.parametrize("depth_mm, convergence_deg", [(420.0, 20.0), (560.0, 35.0)])
def test_the_depth_range_found_from_a_textured_pair_holds_its_depth_and_no_more(depth_mm, convergence_deg):
    left, right = pod(convergence_deg, size=PLANE_PX, focal=PLANE_FOCAL)
    li, ri, true = plane_images(left, right, depth_mm)
    depths = scene_depths(rotation(left, right), li, ri)
    assert len(depths) > 100
    near, far = found_range(depths, "pod 0")
    lo, hi = np.percentile(true, [1, 99])
    assert near <= lo and far >= hi
    assert far / near < 1.6 * hi / lo      # not absurdly wide
    assert np.median(np.abs(depths - np.median(true))) < 0.05 * depth_mm


def test_a_given_limit_that_cuts_the_scene_is_warned_about_and_a_blank_pair_finds_nothing():
    left, right = pod(20.0, size=PLANE_PX, focal=PLANE_FOCAL)
    li, ri, true = plane_images(left, right, 500.0)
    warned = []
    got = pod_range(0, left, right, li, ri, float(np.percentile(true, 50)), None, lambda *a: warned.append(a))
    assert got["found"] == ["far_mm"] and got["far_mm"] > np.percentile(true, 99) and got["matches"] > 100
    (text, frame, values), = warned
    assert text.startswith("pod 0: ") and "at the near limit of its depth range" in text and "widen near_mm" in text
    assert frame == 0 and values["limit"] == "near" and values["share"] > 0.3
    blank = np.full_like(li, 128)
    warned.clear()
    got = pod_range(0, left, right, blank, blank, None, None, lambda *a: warned.append(a))
    assert got["near_mm"] is None and got["far_mm"] is None
    (text, frame, values), = warned
    assert "pod 0: only 0 features matched across the pair" in text and "give near_mm and far_mm" in text


def test_crowding_counts_the_depths_at_or_beyond_each_limit():
    depths = np.array([0.0, np.nan, 400.0, 405.0, 500.0, 590.0, 700.0])
    shares = crowding(depths, 400.0, 600.0)
    assert shares == {"near": pytest.approx(2 / 5), "far": pytest.approx(2 / 5)}


def test_a_wall_behind_the_face_is_left_out_of_the_range_found_and_said_so():
    rng = np.random.default_rng(7)
    face, wall = rng.normal(520.0, 25.0, 600), rng.normal(2500.0, 15.0, 400)
    stray = rng.uniform(150.0, 3000.0, 20)          # mismatches between the two, anywhere
    depths = np.concatenate([face, wall, stray])
    near, far = found_range(depths, "pod 0")
    lo, hi = np.percentile(face, [1, 99])
    assert near <= lo and far >= hi and far < 1000.0          # the face's range, not the room's
    assert found_range(wall, "pod 0")[0] > 1500.0              # a wall alone is the subject
    warned = []
    warn_if_left_out(lambda *a: warned.append(a), depths, subject_depths(depths), 3)
    (text, frame, values), = warned
    assert text.startswith("pod 3: ") and "outside the subject's depths" in text and "near_mm and far_mm" in text
    assert 0.35 < values["share"] < 0.45 and 2000 < values["left_out_mm"][1] < 2600
    # the wall beyond, the strays on both sides: said apart
    assert "beyond it: the background" in text and "nearer than it: mismatched features" in text
    assert 0.35 < values["beyond"] < values["share"] and 0 < values["nearer"] < 0.02
    warned.clear()
    warn_if_left_out(lambda *a: warned.append(a), face, subject_depths(face), 3)
    assert warned == []
