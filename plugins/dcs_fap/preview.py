"""The FAP pre-visualisation (the paper, section 6, figure 13): FAPs applied to a set of facial landmarks,
drawn in 3D as an outline of the facial features, front and three-quarter views side by side.

The face is the ICT head's neutral landmarks (its own FAP units); any other face's neutral
measurement can be given. Output: MP4 (``.mp4``), animated GIF (``.gif``), or a folder of PNGs.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from dcsflow.face import fap, fapfile, headpose, ict, landmarks

PANEL = 360
VIEWS = (("front", 0.0), ("three-quarter", np.deg2rad(-35.0)))
COLOURS = {"eye": (90, 200, 255), "brow": (60, 140, 255), "nose": (200, 200, 200), "lip": (90, 90, 255),
           "jaw": (160, 220, 160), "chin": (160, 220, 160), "ear": (220, 180, 120)}


def ict_face() -> tuple[landmarks.LandmarkSet, fap.NeutralFace]:
    lmset = landmarks.load_set()
    neutral = landmarks.load_placement().positions(lmset, ict.load().neutral.astype(np.float64))
    return lmset, fap.neutral_face(neutral, lmset)


def _colour(outline: str) -> tuple[int, int, int]:
    return next((c for key, c in COLOURS.items() if key in outline), (230, 230, 230))


class Drawer:
    """Draws landmark frames of one face, each view centred on the face in every frame (so a
    turning head stays in the picture) at one scale for the whole take (so the face's motion
    shows): the scale fits the largest extent any frame has in any view."""

    def __init__(self, lmset: landmarks.LandmarkSet, neutral: fap.NeutralFace, frames: np.ndarray):
        self.lmset = lmset
        self.neutral = neutral
        extent = max(self._extent(points, yaw) for points in frames for _, yaw in VIEWS)
        self.scale = 0.8 * PANEL / max(extent, 1e-6)

    def _view(self, points: np.ndarray, yaw: float) -> np.ndarray:
        """The points in a view's image plane, mm: x right, y up, about the face's own centre."""
        local = (points - self.neutral.pivot) @ self.neutral.axes.T
        rot = headpose.from_euler_xyz(np.array([[0.0, yaw, 0.0]]))[0]
        v = (local @ rot.T)[:, :2]
        known = v[np.isfinite(v).all(1)]
        centre = (known.min(0) + known.max(0)) / 2 if len(known) else np.zeros(2)
        return v - centre

    def _extent(self, points: np.ndarray, yaw: float) -> float:
        v = self._view(points, yaw)
        return float(np.nanmax(np.abs(v))) * 2 if np.isfinite(v).any() else 0.0

    def _project(self, points: np.ndarray, yaw: float) -> np.ndarray:
        v = self._view(points, yaw)
        return np.stack([PANEL / 2 + v[:, 0] * self.scale, PANEL / 2 - v[:, 1] * self.scale], 1)

    def frame(self, points: np.ndarray, caption: str) -> np.ndarray:
        panels = []
        for name, yaw in VIEWS:
            img = np.full((PANEL, PANEL, 3), 24, np.uint8)
            px = self._project(points, yaw)
            for outline, ids in self.lmset.outlines.items():
                line = px[self.lmset.indices(ids)]
                line = line[np.isfinite(line).all(1)]
                if len(line) >= 2:
                    cv2.polylines(img, [np.round(line * 16).astype(np.int32)], False, _colour(outline), 2,
                                  cv2.LINE_AA, shift=4)
            for p in px[np.isfinite(px).all(1)]:
                cv2.circle(img, tuple(np.round(p * 16).astype(int)), 2 * 16, (255, 255, 255), -1, cv2.LINE_AA, shift=4)
            cv2.putText(img, name, (10, PANEL - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (150, 150, 150), 1, cv2.LINE_AA)
            panels.append(img)
        out = np.concatenate(panels, axis=1)
        cv2.putText(out, caption, (10, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (220, 220, 220), 1, cv2.LINE_AA)
        return out


def render(faps: np.ndarray, output: str | os.PathLike, fps: float = 25.0, title: str = "",
           face: tuple[landmarks.LandmarkSet, fap.NeutralFace] | None = None) -> Path:
    """Draw FAP frames [F, 68] on a face (the ICT head by default) to an MP4, a GIF or PNG frames."""
    lmset, neutral = face or ict_face()
    points, _ = fap.decode(faps, neutral.mask, neutral, lmset)
    drawer = Drawer(lmset, neutral, points)
    out = Path(output)
    images = (drawer.frame(p, f"{title}  frame {f}/{len(points) - 1}") for f, p in enumerate(points))
    suffix = out.suffix.lower()
    if suffix == ".mp4":
        writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (2 * PANEL, PANEL))
        if not writer.isOpened():
            raise OSError(f"{out}: OpenCV cannot write MP4 here; ask for a .gif or a folder of PNGs")
        for img in images:
            writer.write(img)
        writer.release()
    elif suffix == ".gif":
        anim = cv2.Animation()
        anim.frames = list(images)
        anim.durations = [int(round(1000 / fps))] * len(anim.frames)
        if not cv2.imwriteanimation(str(out), anim):
            raise OSError(f"{out}: OpenCV could not write the GIF")
    else:
        out.mkdir(parents=True, exist_ok=True)
        for f, img in enumerate(images):
            cv2.imwrite(str(out / f"{f:06d}.png"), img)
    return out


def render_file(path: str | os.PathLike, output: str | os.PathLike | None = None, fps: float | None = None) -> Path:
    """``dcsflow preview``: a .fap file drawn on the ICT head's landmarks."""
    stream = fapfile.read(path)
    out = Path(output) if output else Path(path).with_suffix(".mp4")
    return render(stream.faps, out, fps or stream.fps or 25.0, Path(path).name)
