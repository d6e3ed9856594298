"""``capture.video``: a real rig's output as one video file per camera, frames in step."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec

from .layout import as_colour, as_mono, check_size, load_cameras

VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv", ".mxf")


def video_of(folder: Path, name: str) -> Path | None:
    found = [folder / f"{name}{s}" for s in VIDEO_SUFFIXES if (folder / f"{name}{s}").exists()]
    return found[0] if found else None


def frame_count(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            return -1
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()


class Video(Node):
    type = "capture.video"
    version = 1
    doc = "One video file per camera (<camera name>.avi, .mp4, ...) in a take folder with its calibration."
    outputs = (Port("mono", "images.mono", "mono cameras in calibration order"),
               Port("colour", "images.colour", "colour cameras in calibration order"),
               Port("calibration", "calibration", "the cameras, in dcsflow's calibration format"))
    params = (Param("folder", "path", None, "the take folder: <camera name>.<ext> per camera"),
              Param("calibration", "path", None, "calibration file or folder (default: found in the take folder)"),
              Param("first", "int", 0, "first frame to take", min=0, max=10_000_000),
              Param("frames", "int", 0, "frames to take (0: all from 'first')", min=0, max=10_000_000))

    def _layout(self, params):
        if params["folder"] is None:
            raise SpecError("param 'folder' is required")
        folder = Path(params["folder"])
        calib, mono, colour = load_cameras(folder, params["calibration"])
        counts = {}
        for cam in mono + colour:
            path = video_of(folder, cam.name)
            if path is None:
                raise SpecError(f"{folder}: no video for camera {cam.name} ({cam.name}{VIDEO_SUFFIXES[0]} or "
                                f"another of {', '.join(VIDEO_SUFFIXES)})")
            counts[cam.name] = frame_count(path)
            if counts[cam.name] <= 0:
                raise SpecError(f"camera {cam.name}: cannot read video {path}")
        most = max(counts.values())
        short = {n: c for n, c in counts.items() if c < most}
        if short:
            raise SpecError(f"{folder}: videos shorter than the others ({most} frames): "
                            + ", ".join(f"camera {n} has {c}" for n, c in short.items()))
        n = most - params["first"] if not params["frames"] else params["frames"]
        if n <= 0 or params["first"] + n > most:
            raise SpecError(f"{folder}: frames {params['first']}..{params['first'] + max(n, 1) - 1} asked, "
                            f"the videos have {most}")
        return folder, calib, mono, colour, n

    def specs(self, params, inputs, types):
        folder, calib, mono, colour, n = self._layout(params)
        h, w = mono[0].height, mono[0].width
        return {"mono": FrameSpec(n, (len(mono), h, w), "uint8"),
                "colour": FrameSpec(n, (len(colour), h, w, 3), "uint8"), "calibration": StaticSpec(n)}

    def compute_static(self, ctx):
        return {"calibration": self._layout(ctx.params)[1]}

    def compute(self, ctx):
        folder, _, mono, colour, _ = self._layout(ctx.params)
        first = ctx.params["first"]
        h, w = mono[0].height, mono[0].width
        out_m = np.zeros((len(ctx.frames), len(mono), h, w), np.uint8)
        out_c = np.zeros((len(ctx.frames), len(colour), h, w, 3), np.uint8)
        for cams, out, convert in ((mono, out_m, as_mono), (colour, out_c, as_colour)):
            for k, cam in enumerate(cams):
                path = video_of(folder, cam.name)
                cap = cv2.VideoCapture(str(path))
                try:
                    cap.set(cv2.CAP_PROP_POS_FRAMES, first + ctx.frames.start)
                    for i, f in enumerate(ctx.frames):
                        ok, img = cap.read()
                        if not ok:
                            raise ValueError(f"camera {cam.name} frame {f}: cannot read frame {first + f} of {path}")
                        check_size(img, cam, f, str(path))
                        out[i, k] = convert(img)
                finally:
                    cap.release()
        return {"mono": out_m, "colour": out_c}
