"""``capture.video``: a real rig's output as one video file per camera, frames in step."""

from __future__ import annotations

from pathlib import Path

import cv2

from dcsflow import RefusedPath, SpecError, check_regular_file

from .layout import CameraSource

VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv", ".mxf")


def video_of(folder: Path, name: str) -> Path | None:
    found = [folder / f"{name}{s}" for s in VIDEO_SUFFIXES if (folder / f"{name}{s}").exists()]
    return found[0] if found else None


class Video(CameraSource):
    type = "capture.video"
    version = 1
    doc = "One video file per camera (<camera name>.avi, .mp4, ...) in a take folder with its calibration."

    def frame_counts(self, folder, cams):
        counts = {}
        for cam in cams:
            path = video_of(folder, cam.name)
            if path is None:
                raise SpecError(f"{folder}: no video for camera {cam.name} ({cam.name}{VIDEO_SUFFIXES[0]} or "
                                f"another of {', '.join(VIDEO_SUFFIXES)})")
            try:
                check_regular_file(path)  # OpenCV would wait on a FIFO for ever
            except RefusedPath as e:
                raise SpecError(str(e)) from None
            cap = cv2.VideoCapture(str(path))
            counts[cam.name] = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
            cap.release()
            if counts[cam.name] <= 0:
                raise SpecError(f"camera {cam.name}: cannot read video {path}")
        return counts

    def recorded_fps(self, folder, cams):
        """The first camera's video's frame rate (the rig films in step)."""
        cap = cv2.VideoCapture(str(video_of(folder, cams[0].name)))
        fps = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
        cap.release()
        return fps if 0.0 < fps <= 1000.0 else None

    def images(self, folder, cam, start, count):
        path = video_of(folder, cam.name)
        cap = cv2.VideoCapture(str(path))
        try:
            cap.set(cv2.CAP_PROP_POS_FRAMES, start)
            for i in range(count):
                ok, img = cap.read()
                if not ok:
                    raise ValueError(f"camera {cam.name} frame {start + i}: cannot read frame {start + i} of {path}")
                yield img, str(path)
        finally:
            cap.release()
