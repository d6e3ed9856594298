"""Benchmarks of the calibration: a synthetic board take of 40 frames calibrated against
the rig's true calibration, beside OpenCV's per-camera calibrateCamera as its tutorial runs it;
then stereo and the scans of a face filmed by the same rig, with the calibration found and with
the true one, against the true depth and the true face. And a converging rig of three cameras
whose middle one serves two pods, filmed as a take folder at 1024 x 1024 and calibrated as
``dcsflow calibrate`` does it, each camera solved once."""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from dcsflow import Benchmark, Figure, Store, at_most, run_graph
from dcsflow.face.board import Board
from dcsflow.face.camera import Camera, cameras_of, intrinsics, look_at, shared_form
from dcsflow.face.porttypes import named

from . import accuracy

FRAMES = 40
FACE_FRAMES = 2
SHARED_SIZE = 1024      # px a side of the converging rig's cameras
#: the converging rig's pods: two stereo pairs sharing the middle camera, and the middle camera
#: alone as a colour pod (every camera is a colour camera)
SHARED_PODS = [{"left": "left", "right": "middle", "colour": "left"},
               {"left": "middle", "right": "right", "colour": "right"}, {"colour": "middle"}]
#: the converging rig's board take: the board's front swept over 60 degrees (the rig spans 30),
#: with the synthetic board's tilts and rolls, its centre wandering 250 mm in each axis (to the
#: corners of every camera's image); seen through the synthetic rig's sensor (docs/sources.md)
SHARED_MOTION = {"motion_seed": 0, "yaw_deg": 60.0, "tilt_deg": 35.0, "roll_deg": 30.0, "travel_mm": 250.0}
SHARED_SENSOR = {"blur_px": 0.5, "shot_noise": 0.25, "read_noise_dn": 1.5, "noise_seed": 0}


def _graph() -> str:
    return f"""\
dcsflow: 1
nodes:
  - {{id: board, type: synthetic.board, params: {{frames: {FRAMES}}}}}
  - {{id: board_rig, type: synthetic.rig, inputs: {{board: board.board, board_pose: board.pose}}}}
  - {{id: calibrate, type: calibrate.board, inputs: {{mono: board_rig.mono, colour: board_rig.colour, board: board.board}}}}
  - {{id: decentred, type: calibrate.board, params: {{distortion: k1k2p1p2}},
     inputs: {{mono: board_rig.mono, colour: board_rig.colour, board: board.board}}}}
  - {{id: performance, type: synthetic.performance, params: {{frames: {FACE_FRAMES}}}}}
  - {{id: rig, type: synthetic.rig, inputs: {{mesh: performance.mesh, topology: performance.topology, albedo: performance.albedo}}}}
  - {{id: stereo_true, type: stereo.sgbm, inputs: {{mono: rig.mono, colour: rig.colour, calibration: rig.calibration}}}}
  - {{id: stereo_found, type: stereo.sgbm, inputs: {{mono: rig.mono, colour: rig.colour, calibration: calibrate.calibration}}}}
  - {{id: scan_true, type: mesh.tsdf, inputs: {{points: stereo_true.points, depth: stereo_true.depth, calibration: rig.calibration}}}}
  - {{id: scan_found, type: mesh.tsdf, inputs: {{points: stereo_found.points, depth: stereo_found.depth, calibration: calibrate.calibration}}}}
"""


def _opencv_peer(store: Store, board: Board) -> tuple[list, float]:
    """Each camera calibrated alone by cv2.calibrateCamera from its ChArUco corners (OpenCV's
    calibration tutorial), with the same distortion model: (K, dist) per camera, and seconds."""
    mono, colour = (store.read_frames("board_rig", p, range(0, FRAMES)) for p in ("mono", "colour"))
    truth = cameras_of(store.read_static("board_rig", "calibration"))
    corners = board.corners().astype(np.float32)
    t0, out = time.perf_counter(), []
    for cam in truth:
        stack = colour[:, cam.pod] if cam.role == "colour" else mono[:, 2 * cam.pod + (cam.role == "right")]
        obj, img = [], []
        for frame in stack:
            ids, px = board.detect(frame)
            if len(ids) >= 6:
                obj.append(corners[ids])
                img.append(px.astype(np.float32))
        _, K, dist, _, _ = cv2.calibrateCamera(obj, img, (cam.width, cam.height), None, None,
                                               flags=cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3)
        out.append((K, dist.ravel()[:5]))
    return out, time.perf_counter() - t0


def _depth_error(store: Store, node: str) -> float:
    """Median |depth - true depth| (mm) over the pixels where both are known, in every pod's left camera."""
    depth = store.read_frames(node, "depth", range(0, FACE_FRAMES))
    true = store.read_frames("rig", "depth", range(0, FACE_FRAMES))[:, 0::2]
    both = (depth > 0) & (true > 0)
    return float(np.median(np.abs(depth[both] - true[both])))


def _scan_error(store: Store, node: str, to_truth: np.ndarray) -> float:
    """Median distance (mm) of the scan's vertices, moved into the true rig's frame, to the true face."""
    import open3d as o3d
    faces = store.read_static("performance", "topology")["faces"]
    meshes = store.read_frames("performance", "mesh", range(0, FACE_FRAMES))
    out = []
    for f in range(FACE_FRAMES):
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(meshes[f].astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
        v = store.read_ragged(node, "scan", range(f, f + 1), named("scan").fields)[0]["vertices"].astype(np.float64)
        v = v @ to_truth[:3, :3].T + to_truth[:3, 3]
        out.append(scene.compute_distance(o3d.core.Tensor(v.astype(np.float32))).numpy())
    return float(np.median(np.concatenate(out)))


def _worst(rows: list[dict], key: str) -> tuple[float, str]:
    row = max(rows, key=lambda r: r[key])
    return row[key], row["name"]


def converging_rig(size: int) -> list[Camera]:
    """Three cameras, left, middle and right, 800 mm from the synthetic rig's target and 15
    degrees apart around it, looking at it: the synthetic rig's lens (a field of 22 degrees, k1
    -0.06, k2 0.02) on a square sensor of ``size`` pixels a side."""
    from dcs_synthetic.rig import TARGET
    K = intrinsics(size, size, size / 2 / np.tan(np.deg2rad(11.0)))
    cams = []
    for name, yaw in (("left", -15.0), ("middle", 0.0), ("right", 15.0)):
        a = np.deg2rad(yaw)
        R, t = look_at(TARGET + 800.0 * np.array([np.sin(a), 0.0, np.cos(a)]), TARGET)
        cams.append(Camera(name, size, size, K, R, t, np.array([-0.06, 0.02, 0.0, 0.0, 0.0])))
    return cams


def write_board_take(folder: Path, cams: list[Camera], pods: list[dict], frames: int) -> Board:
    """A board take folder filmed by ``cams`` (synthetic.board's default board moved as
    SHARED_MOTION, seen through SHARED_SENSOR): a folder of PNGs per camera, board.json and
    pods.json; the board."""
    from dcs_synthetic.board import board_poses
    from dcs_synthetic.boardview import board_view
    from dcs_synthetic.optics import sensor
    from dcs_synthetic.rig import TARGET
    board = Board()
    poses = board_poses(board, {"frames": frames, **SHARED_MOTION}, TARGET)
    p = {**SHARED_SENSOR, "width": cams[0].width, "height": cams[0].height}

    def shoot(job: tuple[int, int]) -> None:
        frame, k = job
        light, _ = board_view(cams[k], board, poses[frame])
        seed = int(np.random.default_rng([p["noise_seed"], frame, k]).integers(2**31))
        cv2.imwrite(str(folder / cams[k].name / f"{frame:06d}.png"), sensor(np.repeat(light[..., None], 3, 2), p, seed))
    for cam in cams:
        (folder / cam.name).mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(shoot, [(f, k) for k in range(len(cams)) for f in range(frames)]))
    (folder / "board.json").write_text(json.dumps(board.to_json()))
    (folder / "pods.json").write_text(json.dumps({"pods": pods}))
    return board


def _shared_rig() -> list[Figure]:
    """The converging rig's take (40 frames at SHARED_SIZE) calibrated as ``dcsflow calibrate``
    does, the board found in the images it reads back: the accuracy of each camera of the rig
    against the truth, and the cameras solved."""
    from . import node
    from .commands import read_pods, read_take
    truth = converging_rig(SHARED_SIZE)
    params = {p.name: p.default for p in node.PARAMS}
    with tempfile.TemporaryDirectory() as d:
        take = Path(d)
        board = write_board_take(take, truth, SHARED_PODS, FRAMES)
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            views, pods = read_take(take, board, params["min_corners"], read_pods(take, None))
        calib, report = node.run(board, views, params, pods)
        seconds = time.perf_counter() - t0
    found = cameras_of(shared_form(calib))
    rows = accuracy.compare(found, truth)
    figures = [Figure("converging rig, cameras solved (left, middle, right; the middle in 3 pods)",
                      len(report["cameras"]), "", "== 3", len(report["cameras"]) == 3)]
    for key, limit, unit, label in _ACCURACY:
        value, name = _worst(rows, key)
        figures.append(at_most(f"converging rig, {label}, worst of 3 cameras ({name})", value, limit, unit))
    return figures + [
        Figure("converging rig, reprojection RMS over every corner kept", round(report["rms_px"], 3), "px", "", True),
        at_most(f"converging rig, dcsflow calibrate seconds, 3 cameras of {SHARED_SIZE} x {SHARED_SIZE} from "
                f"{FRAMES} frames, reading included", seconds, 60.0, "s")]


#: the accuracy rows: (compare's key, the gate, unit, label)
_ACCURACY = (("focal_pct", 0.2, "%", "focal length error"),
             ("principal_px", 1.0, "px", "principal point error"),
             ("distortion_px", 0.2, "px", "distortion error, worst pixel of the image"),
             ("position_mm", 1.0, "mm", "camera position error (rigs aligned)"),
             ("rotation_deg", 0.1, "deg", "camera rotation error (rigs aligned)"))


def calibration(quick: bool) -> list[Figure]:
    """The 12 cameras of the default 4-pod rig, and the 3 of the converging rig whose middle
    camera serves several pods."""
    return _pod_rig() + _shared_rig()


def _pod_rig() -> list[Figure]:
    """The 12 cameras of the default 4-pod rig from 40 frames of a ChArUco board (default noise)."""
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "c.yaml").write_text(_graph())
        summary = run_graph(tmp / "c.yaml", tmp / "c.dcs")
        store = Store.open(str(tmp / "c.dcs"))
        truth = cameras_of(store.read_static("board_rig", "calibration"))
        found = cameras_of(store.read_static("calibrate", "calibration"))
        report = store.read_static("calibrate", "report")
        rows = accuracy.compare(found, truth)
        decentred = accuracy.compare(cameras_of(store.read_static("decentred", "calibration")), truth)
        board = Board.from_json(store.read_static("board", "board"))
        peer, peer_s = _opencv_peer(store, board)
        peer_rows = accuracy.compare([Camera(c.name, c.width, c.height, K, c.R, c.t, dist, c.pod, c.role)
                                      for c, (K, dist) in zip(truth, peer)], truth)
        to_truth = accuracy.alignment(found, truth)
        depth = {n: _depth_error(store, f"stereo_{n}") for n in ("true", "found")}
        scan = {n: _scan_error(store, f"scan_{n}", to_truth if n == "found" else np.eye(4)) for n in ("true", "found")}
    seconds = summary.nodes["calibrate"].seconds
    figures = []
    for key, limit, unit, label in _ACCURACY:
        value, name = _worst(rows, key)
        peer_value, _ = _worst(peer_rows, key) if key in ("focal_pct", "principal_px", "distortion_px") else (None, "")
        figures.append(at_most(f"{label}, worst of 12 cameras ({name})", value, limit, unit))
        if peer_value is not None:
            figures.append(Figure("  the same for cv2.calibrateCamera per camera", round(peer_value, 4), unit, "", True))
            figures.append(Figure("  the same solving the decentring terms too (distortion: k1k2p1p2)",
                                  round(_worst(decentred, key)[0], 4), unit, "", True))
    figures += [
        Figure("reprojection RMS over every corner kept", round(report["rms_px"], 3), "px", "", True),
        Figure("views dropped as outliers", sum(len(c["frames_dropped"]) for c in report["cameras"]), "",
               f"of {sum(len(c['frames_used']) + len(c['frames_dropped']) for c in report['cameras'])}", True),
        at_most("calibrate.board seconds, 12 cameras from 40 frames", seconds, 60.0, "s"),
        Figure("  cv2.calibrateCamera per camera, detection included", round(peer_s, 1), "s", "", True),
        Figure("stereo depth median error: true calibration", round(depth["true"], 4), "mm", "", True),
        at_most("stereo depth median error: calibration found, less the true one's", depth["found"] - depth["true"],
                0.05, "mm"),
        Figure("scan median distance to the true face: true calibration", round(scan["true"], 4), "mm", "", True),
        at_most("scan median distance to the true face: calibration found, less the true one's",
                scan["found"] - scan["true"], 0.05, "mm"),
    ]
    return figures


BENCHMARKS = [Benchmark("calibrate.board", "a rig calibrated from a synthetic ChArUco take against its true "
                        "calibration, and stereo and scans with it against the true calibration's; a converging "
                        "rig whose middle camera serves several pods, calibrated from its take folder", calibration,
              covers=("dcs_synthetic", "dcs_stereo", "dcs_mesh", "dcsflow.face.camera", "dcsflow.face.board",
                      "dcsflow.face.calibfiles"))]
