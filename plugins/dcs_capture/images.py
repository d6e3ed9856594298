"""``capture.images``: a real rig's output as one folder of images per camera (docs/sources.md)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dcsflow import FrameSpec, Node, Param, Port, SpecError, StaticSpec

from .layout import as_colour, as_mono, check_size, load_cameras

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".jpg", ".jpeg")


def frame_files(folder: Path, name: str) -> list[Path]:
    d = folder / name
    return sorted(p for p in d.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if d.is_dir() else []


class Images(Node):
    type = "capture.images"
    version = 1
    doc = "Per-camera image sequences of a take folder, with its calibration (layout in docs/sources.md)."
    outputs = (Port("mono", "images.mono", "mono cameras in calibration order"),
               Port("colour", "images.colour", "colour cameras in calibration order"),
               Port("calibration", "calibration", "the cameras, in dcsflow's calibration format"))
    params = (Param("folder", "path", None, "the take folder: one sub-folder of images per camera"),
              Param("calibration", "path", None, "calibration file or folder (default: found in the take folder)"),
              Param("first", "int", 0, "first frame to take", min=0, max=10_000_000),
              Param("frames", "int", 0, "frames to take (0: all from 'first')", min=0, max=10_000_000))

    def _layout(self, params):
        if params["folder"] is None:
            raise SpecError("param 'folder' is required")
        folder = Path(params["folder"])
        calib, mono, colour = load_cameras(folder, params["calibration"])
        names = [c.name for c in mono + colour]
        subdirs = sorted(p.name for p in folder.iterdir() if p.is_dir() and p.name != "calibration")
        extra = [d for d in subdirs if d not in names]
        if extra:
            raise SpecError(f"{folder}: folders {extra} have no camera in the calibration (it has {names})")
        counts = {n: len(frame_files(folder, n)) for n in names}
        missing = [n for n, c in counts.items() if c == 0]
        if missing:
            raise SpecError(f"{folder}: no images for camera(s) {missing} (expected {folder}/<camera>/*.png)")
        if len(set(counts.values())) > 1:
            most = max(counts.values())
            short = {n: c for n, c in counts.items() if c < most}
            raise SpecError(f"{folder}: cameras have different frame counts: {short} against {most}")
        total = next(iter(counts.values()))
        n = total - params["first"] if not params["frames"] else params["frames"]
        if n <= 0 or params["first"] + n > total:
            raise SpecError(f"{folder}: frames {params['first']}..{params['first'] + max(n, 1) - 1} asked, "
                            f"the cameras have {total}")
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
        out_m = np.zeros((len(ctx.frames), len(mono), mono[0].height, mono[0].width), np.uint8)
        out_c = np.zeros((len(ctx.frames), len(colour), mono[0].height, mono[0].width, 3), np.uint8)
        for cams, out, convert in ((mono, out_m, as_mono), (colour, out_c, as_colour)):
            for k, cam in enumerate(cams):
                files = frame_files(folder, cam.name)
                for i, f in enumerate(ctx.frames):
                    path = files[first + f]
                    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
                    if img is None:
                        raise ValueError(f"camera {cam.name} frame {f}: cannot read {path}")
                    check_size(img, cam, f, str(path))
                    out[i, k] = convert(img)
        return {"mono": out_m, "colour": out_c}
