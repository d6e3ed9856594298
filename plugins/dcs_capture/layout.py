"""What the capture sources share: a take folder's calibration, its cameras in order, and the
node that reads images of every camera frame by frame. A camera of the rig that serves several
pods (``Camera.rig_camera``) has one folder or video, read once per frame for all of them."""

from __future__ import annotations

import abc
from dataclasses import replace
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, RefusedPath, SpecError, StaticSpec, check_folder
from dcsflow.face.calibfiles import read_calibration
from dcsflow.face.camera import CalibrationError, Camera, cameras_of

CALIBRATION_NAMES = ("calibration.json", "calibration.yaml", "calibration.yml", "calibration.xml", "calibration")


def find_calibration(folder: Path, given: str | None) -> Path:
    if given:
        return Path(given)
    for name in CALIBRATION_NAMES:
        if (folder / name).exists():
            return folder / name
    raise SpecError(f"{folder}: no calibration ({', '.join(CALIBRATION_NAMES)}); give the 'calibration' param")


def load_cameras(folder: Path, given: str | None) -> tuple[dict, list[Camera], list[Camera]]:
    """(calibration JSON, mono cameras in order, colour cameras in order); SpecError naming the file."""
    try:
        calib = read_calibration(find_calibration(folder, given))
    except CalibrationError as e:
        raise SpecError(str(e))
    cams = cameras_of(calib)
    mono = [c for c in cams if c.role in ("left", "right")]
    colour = [c for c in cams if c.role == "colour"]
    others = [c.name for c in cams if c.role not in ("left", "right", "colour")]
    if others:
        raise SpecError(f"calibration cameras {others} have no role: name them <pod>.left, <pod>.right or "
                        "<pod>.colour, or give 'role' in the calibration")
    if not mono:
        raise SpecError("the calibration has no mono (left/right) camera")
    sizes = {(c.width, c.height) for c in cams}
    if len(sizes) > 1:
        raise SpecError(f"cameras differ in image size {sorted(sizes)}: one size per take is supported")
    return calib, mono, colour


def rig_cameras(cams: list[Camera]) -> list[Camera]:
    """The rig's cameras behind the pods' cameras, each once, named as its folder or video."""
    rig: dict[str, Camera] = {}
    for c in cams:
        rig.setdefault(c.rig_camera, replace(c, name=c.rig_camera))
    return list(rig.values())


def as_mono(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def as_colour(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB) if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def check_frame_size(width: int, height: int, cam: Camera, frame: int, source: str) -> None:
    """ValueError naming the camera and frame where an image's size is not the calibration's."""
    if height != cam.height or width != cam.width:
        raise ValueError(f"camera {cam.name} frame {frame}: {source} is {width}x{height}, "
                         f"the calibration says {cam.width}x{cam.height}")


def check_size(img: np.ndarray, cam: Camera, frame: int, source: str) -> None:
    check_frame_size(img.shape[1], img.shape[0], cam, frame, source)
    if img.dtype != np.uint8:
        raise ValueError(f"camera {cam.name} frame {frame}: {source} holds {img.dtype} pixels; 8-bit images are supported")


class CameraSource(Node, abc.ABC):
    """A take folder with a calibration and the images of every camera, in calibration order."""

    outputs = (Port("mono", "images.mono", "mono cameras in calibration order"),
               Port("colour", "images.colour", "colour cameras in calibration order"),
               Port("calibration", "calibration", "the cameras, in dcsflow's calibration format"))
    params = (Param("folder", "path", None, "the take folder"),
              Param("calibration", "path", None, "calibration file or folder (default: found in the take folder)"),
              Param("first", "int", 0, "first frame to take", min=0, max=10_000_000),
              Param("frames", "int", 0, "frames to take (0: all from 'first')", min=0, max=10_000_000),
              Param("fps", "float", None, "the take's frame rate (default: what the files say, else 25, the "
                    "paper's rig)", min=0.1, max=1000.0, units="Hz"))

    def recorded_fps(self, folder: Path, cams: list[Camera]) -> float | None:
        """The frame rate the take's files record, where they record one."""
        return None

    @abc.abstractmethod
    def frame_counts(self, folder: Path, cams: list[Camera]) -> dict[str, int]:
        """Frames each of the rig's cameras (``rig_cameras``) has; SpecError for what the folder lacks."""

    @abc.abstractmethod
    def images(self, folder: Path, cam: Camera, start: int, count: int) -> Iterator[tuple[np.ndarray, str]]:
        """The images of one of the rig's cameras (``rig_cameras``) from frame ``start`` (of the
        folder), with where each came from."""

    def layout(self, params):
        if params["folder"] is None:
            raise SpecError("param 'folder' is required")
        folder = Path(params["folder"])
        try:
            check_folder(folder)
        except RefusedPath as e:
            raise SpecError(str(e)) from None
        calib, mono, colour = load_cameras(folder, params["calibration"])
        counts = self.frame_counts(folder, rig_cameras(mono + colour))
        most = max(counts.values())
        short = {n: c for n, c in counts.items() if c < most}
        if short:
            raise SpecError(f"{folder}: cameras have different frame counts: {short} against {most}")
        first = params["first"]
        n = params["frames"] or most - first
        if n <= 0 or first + n > most:
            raise SpecError(f"{folder}: frames {first}..{first + max(n, 1) - 1} asked, the cameras have {most}")
        return folder, calib, mono, colour, n

    def specs(self, params, inputs, types):
        folder, calib, mono, colour, n = self.layout(params)
        h, w = mono[0].height, mono[0].width
        fps = params["fps"] or self.recorded_fps(folder, rig_cameras(mono + colour)) or 25.0
        return {"mono": FrameSpec(n, (len(mono), h, w), "uint8", fps=fps),
                "colour": FrameSpec(n, (len(colour), h, w, 3), "uint8", fps=fps), "calibration": StaticSpec(n)}

    def compute_static(self, ctx):
        return {"calibration": self.layout(ctx.params)[1]}

    def compute(self, ctx):
        folder, _, mono, colour, _ = self.layout(ctx.params)
        first = ctx.params["first"]
        h, w = mono[0].height, mono[0].width
        out_m = np.zeros((len(ctx.frames), len(mono), h, w), np.uint8)
        out_c = np.zeros((len(ctx.frames), len(colour), h, w, 3), np.uint8)
        uses: dict[str, list] = {}   # rig camera -> (output, index, conversion) of each pod's camera it is
        for cams, out, convert in ((mono, out_m, as_mono), (colour, out_c, as_colour)):
            for k, cam in enumerate(cams):
                uses.setdefault(cam.rig_camera, []).append((out, k, convert))
        for cam in rig_cameras(mono + colour):
            images = self.images(folder, cam, first + ctx.frames.start, len(ctx.frames))
            for i, (f, (img, source)) in enumerate(zip(ctx.frames, images)):
                check_size(img, cam, f, source)
                for out, k, convert in uses[cam.name]:
                    out[i, k] = convert(img)
        return {"mono": out_m, "colour": out_c}
