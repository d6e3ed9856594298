"""``capture.images``: a real rig's output as one folder of images per camera (docs/sources.md)."""

from __future__ import annotations

from pathlib import Path

from dcsflow import RefusedPath, SpecError, regular_files

from . import imagefile
from .layout import CameraSource, check_frame_size

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".jpg", ".jpeg")


def frame_files(folder: Path, name: str) -> list[Path]:
    """The image files of camera ``name``'s folder in the take ``folder``, in name order (none where
    it has no such folder); RefusedPath where one of them is not a regular file (a FIFO, a device)."""
    d = folder / name
    return regular_files(d, IMAGE_SUFFIXES) if d.is_dir() else []


def _check_first_frame(folder: Path, cam) -> None:
    """SpecError naming the file where a camera's first image's header is unreadable, claims too
    many pixels or another size than the calibration's: a take that cannot run is refused before it
    runs (the other frames' headers are checked as each is read)."""
    path = frame_files(folder, cam.name)[0]
    try:
        width, height = imagefile.claimed_size(path)
        check_frame_size(width, height, cam, 0, str(path))
    except imagefile.ImageFileError as e:
        raise SpecError(f"camera {cam.name} frame 0: cannot read {path}: {e.why}") from None
    except ValueError as e:
        raise SpecError(str(e)) from None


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
        try:
            counts = {n: len(frame_files(folder, n)) for n in names}
        except RefusedPath as e:
            raise SpecError(str(e)) from None
        missing = [n for n, c in counts.items() if c == 0]
        if missing:
            raise SpecError(f"{folder}: no images for camera(s) {missing} (expected {folder}/<camera>/*.png)")
        for cam in cams:
            _check_first_frame(folder, cam)
        return counts

    def images(self, folder, cam, start, count):
        for frame, path in enumerate(frame_files(folder, cam.name)[start:start + count], start):
            try:
                data, (width, height) = imagefile.read_checked(path)
                check_frame_size(width, height, cam, frame, str(path))  # before decoding what it claims
                img = imagefile.decode(data, path)
            except imagefile.ImageFileError as e:
                raise ValueError(f"camera {cam.name} frame {frame}: cannot read {path}: {e.why}") from None
            yield img, str(path)
