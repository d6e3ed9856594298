"""``calibrate.board``: a rig's calibration from a take of a calibration board (docs/calibration.md)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from dcsflow import ALL_FRAMES, Node, Param, Port, SpecError, StaticSpec
from dcsflow.face.board import Board

from .inputs import MODELS, WORLDS, CameraInfo, Views

CHUNK = 16   # frames read at once


def pod_major(n_mono: int, n_colour: int, width: int, height: int) -> list[CameraInfo]:
    """The cameras of image ports, pod by pod as a calibration lists them (pod0.left, pod0.right,
    pod0.colour, pod1.left, ...): the ports hold the mono cameras pod-major, then one colour camera
    per pod (``port_index`` maps between the two)."""
    if n_mono % 2:
        raise SpecError(f"{n_mono} mono cameras: the rig's pods have a mono pair each (an even count)")
    if n_colour and n_colour != n_mono // 2:
        raise SpecError(f"{n_colour} colour cameras for {n_mono // 2} pods: one per pod, or none")
    roles = ("left", "right", "colour") if n_colour else ("left", "right")
    return [CameraInfo(f"pod{pod}.{role}", width, height, pod, role)
            for pod in range(n_mono // 2) for role in roles]


def port_index(infos: list[CameraInfo]) -> tuple[list[int], list[int]]:
    """(camera index of each mono image, camera index of each colour image), ``pod_major``'s order."""
    mono = [k for k, c in enumerate(infos) if c.role != "colour"]
    return mono, [k for k, c in enumerate(infos) if c.role == "colour"]


def detect_into(views: Views, board: Board, jobs: list[tuple[int, int, np.ndarray]], min_corners: int,
                pool: ThreadPoolExecutor) -> None:
    """The board found in each (frame, camera index, image) of ``jobs``, two images at a time
    (OpenCV's detectors let go of the interpreter)."""
    for (frame, cam, _), found in zip(jobs, pool.map(lambda job: board.detect(job[2]), jobs)):
        views.add(cam, frame, *found, min_corners)


PARAMS = (
    Param("distortion", "str", "k1k2", "the lens distortion solved: k1k2 (radial), k1k2p1p2 (and decentring), "
          "k1k2p1p2k3 (OpenCV's five)", choices=tuple(MODELS)),
    Param("min_frames", "int", 5, "frames a camera must see the board in", min=3, max=10_000),
    Param("min_corners", "int", 6, "corners a view must have to be used", min=4, max=10_000),
    Param("outlier_px", "float", 1.0, "corners farther than this from the solution are dropped", min=0.05,
          max=100.0, units="px"),
    Param("min_coverage", "float", 0.5, "warn when a camera's corners cover less of its image than this "
          "(an 8x6 grid of cells)", min=0.0, max=1.0),
    Param("world", "str", "rig", "the calibration's frame: 'rig' (origin where the cameras look, +z towards "
          "them, +y up) or 'camera' (the first camera's)", choices=WORLDS),
)


def run(board: Board, views: Views, params, pods: list[dict[str, str]] | None = None) -> tuple[dict, dict]:
    """(calibration, report) from the views, each camera solved once; with ``pods`` (role ->
    camera name, where a camera serves several pods), the calibration holds every pod's cameras.
    solve.CalibrationFailed names a camera that cannot be calibrated."""
    from . import rigfile, solve  # the solver's imports only when there is something to solve
    sol = solve.calibrate(views, board, params["distortion"], params["min_frames"], params["outlier_px"])
    return (rigfile.calibration(views.cameras, sol, params["world"], pods),
            rigfile.report(views, sol, params["min_coverage"], params["min_frames"], pods))


class CalibrateBoard(Node):
    type = "calibrate.board"
    version = 1
    doc = ("A rig's calibration from a take of a calibration board (ChArUco or checkerboard): every camera's "
           "intrinsics and distortion, and all cameras of all pods in one frame, by a joint bundle adjustment; "
           "with a report per camera (reprojection RMS, frames used, coverage).")
    inputs = (Port("mono", "images.mono", "the mono cameras' images, pod-major"),
              Port("colour", "images.colour", "the colour cameras' images, one per pod", optional=True),
              Port("board", "calibration.board", "the board filmed"))
    outputs = (Port("calibration", "calibration", "the cameras (docs/sources.md), named pod-major"),
               Port("report", "calibration.report", "how well each camera fits its views"))
    params = PARAMS

    def static_frames(self, params):
        return ALL_FRAMES

    def specs(self, params, inputs, types):
        n = inputs["mono"].n_frames
        shape = inputs["mono"].frame_shape
        colour = inputs.get("colour")
        pod_major(shape[0], colour.frame_shape[0] if colour is not None else 0, shape[2], shape[1])
        return {"calibration": StaticSpec(n), "report": StaticSpec(n)}

    def compute_static(self, ctx):
        board = Board.from_json(ctx.static("board"))
        n = ctx.n_frames
        first = ctx.read("mono", range(0, min(1, n)))
        n_colour = ctx.read("colour", range(0, 1)).shape[1] if ctx.connected("colour") else 0
        infos = pod_major(first.shape[1], n_colour, first.shape[3], first.shape[2])
        views = Views(infos)
        mono_index, colour_index = port_index(infos)
        p = ctx.params
        with ThreadPoolExecutor(2) as pool:
            for a in range(0, n, CHUNK):
                frames = range(a, min(n, a + CHUNK))
                mono = ctx.read("mono", frames)
                jobs = [(f, cam, mono[i, j]) for i, f in enumerate(frames) for j, cam in enumerate(mono_index)]
                if n_colour:
                    colour = ctx.read("colour", frames)
                    jobs += [(f, cam, colour[i, k]) for i, f in enumerate(frames) for k, cam in enumerate(colour_index)]
                jobs.sort(key=lambda job: (job[1], job[0]))
                detect_into(views, board, jobs, p["min_corners"], pool)
        from .solve import CalibrationFailed
        try:
            calib, rep = run(board, views, p)
        except CalibrationFailed as e:
            raise ValueError(str(e)) from None
        for cam in rep["cameras"]:
            for w in cam["warnings"]:
                ctx.warn(w)
        return {"calibration": calib, "report": rep}
