"""What the capture sources share: a take folder's calibration and its cameras in order."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dcsflow import SpecError
from dcsflow.camera import CalibrationError, Camera, cameras_of, read_calibration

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


def as_mono(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def as_colour(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB) if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def check_size(img: np.ndarray, cam: Camera, frame: int, source: str) -> None:
    if img.shape[0] != cam.height or img.shape[1] != cam.width:
        raise ValueError(f"camera {cam.name} frame {frame}: {source} is {img.shape[1]}x{img.shape[0]}, "
                         f"the calibration says {cam.width}x{cam.height}")
    if img.dtype != np.uint8:
        raise ValueError(f"camera {cam.name} frame {frame}: {source} holds {img.dtype} pixels; 8-bit images are supported")
