"""``capture.images``: a real rig's output as one folder of images per camera (docs/sources.md)."""

from __future__ import annotations

from pathlib import Path

import cv2

from dcsflow import SpecError

from .layout import CameraSource

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".jpg", ".jpeg")


def frame_files(folder: Path, name: str) -> list[Path]:
    d = folder / name
    return sorted(p for p in d.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if d.is_dir() else []


class Images(CameraSource):
    type = "capture.images"
    version = 1
    doc = "Per-camera image sequences of a take folder, with its calibration (layout in docs/sources.md)."

    def frame_counts(self, folder, cams):
        names = [c.name for c in cams]
        subdirs = sorted(p.name for p in folder.iterdir() if p.is_dir() and p.name != "calibration")
        extra = [d for d in subdirs if d not in names]
        if extra:
            raise SpecError(f"{folder}: folders {extra} have no camera in the calibration (it has {names})")
        counts = {n: len(frame_files(folder, n)) for n in names}
        missing = [n for n, c in counts.items() if c == 0]
        if missing:
            raise SpecError(f"{folder}: no images for camera(s) {missing} (expected {folder}/<camera>/*.png)")
        return counts

    def images(self, folder, cam, start, count):
        for i, path in enumerate(frame_files(folder, cam.name)[start:start + count]):
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise ValueError(f"camera {cam.name} frame {start + i}: cannot read {path}")
            yield img, str(path)
