"""What a calibration run produces from a solution: dcsflow's calibration (docs/sources.md) in the
frame asked for, and the report of how well it fits its take. The solution holds each camera of
the rig once; given the take's pods (role -> camera name, where a camera serves several pods),
the calibration holds every pod's cameras (``camera.pod_cameras``)."""

from __future__ import annotations

import numpy as np

from dcsflow.face.camera import Camera, calibration_json, pod_cameras

from .inputs import CameraInfo, Views
from .solve import Solution, rig_frame
COVERAGE_CELLS = (8, 6)   # the image's grid for coverage: a cell is covered if a corner was seen in it


def calibration(infos: list[CameraInfo], sol: Solution, world: str, pods: list[dict[str, str]] | None = None) -> dict:
    """The cameras in dcsflow's calibration format, or with ``pods`` every pod's cameras;
    ``world`` 'camera' keeps the first camera's frame, 'rig' moves to ``solve.rig_frame`` (the
    subject's place, facing the cameras, +y up)."""
    to_old = rig_frame(sol.R, sol.t) if world == "rig" else np.eye(4)
    cams = []
    for c, info in enumerate(infos):
        # x_cam = R x_old + t and x_old = A x_new + b give x_cam = (R A) x_new + (R b + t)
        R = sol.R[c] @ to_old[:3, :3]
        t = sol.R[c] @ to_old[:3, 3] + sol.t[c]
        cams.append(Camera(info.name, info.width, info.height, sol.K[c], R, t, sol.dist[c], info.pod, info.role))
    return calibration_json(cams if pods is None else pod_cameras({c.name: c for c in cams}, pods))


def covered_cells(pixels: np.ndarray, width: int, height: int) -> set[tuple[int, int]]:
    """The cells (column, row) of the image's COVERAGE_CELLS grid in which some corner was seen."""
    cols, rows = COVERAGE_CELLS
    cx = np.clip((pixels[:, 0] / width * cols).astype(int), 0, cols - 1)
    cy = np.clip((pixels[:, 1] / height * rows).astype(int), 0, rows - 1)
    return set(zip(cx.tolist(), cy.tolist()))


def coverage(pixels: np.ndarray, width: int, height: int) -> float:
    """The fraction of the image's COVERAGE_CELLS grid in which some corner was seen."""
    return len(covered_cells(pixels, width, height)) / (COVERAGE_CELLS[0] * COVERAGE_CELLS[1])


def report(views: Views, sol: Solution, min_coverage: float, min_frames: int,
           pods: list[dict[str, str]] | None = None) -> dict:
    """Per camera: reprojection RMS over the corners kept, the frames used and dropped, corners,
    coverage, warnings (a camera whose corners covered less than ``min_coverage`` of its image,
    or that kept fewer than twice ``min_frames`` frames); per pod, its stereo pair's baseline and
    convergence; and the rig's RMS over every corner kept."""
    cameras, all_err = [], []
    for c, info in enumerate(views.cameras):
        keys = [k for k in sol.residuals if k[0] == c]
        used = [k[1] for k in keys if sol.inliers[k].any()]
        err = np.concatenate([sol.residuals[k][sol.inliers[k]] for k in keys])
        seen = np.concatenate([views.seen[k][1] for k in keys])
        rms = float(np.sqrt((err ** 2).sum(axis=1).mean())) if len(err) else float("nan")
        cover = coverage(seen, info.width, info.height)
        warnings = []
        if cover < min_coverage:
            warnings.append(f"camera '{info.name}': the board's corners covered {100 * cover:.0f} % of the image "
                            f"(under {100 * min_coverage:.0f} %): the distortion far from them is a guess; film the "
                            "board in this camera's corners and edges")
        if len(used) < 2 * min_frames:
            warnings.append(f"camera '{info.name}': {len(used)} frames of the board kept (under {2 * min_frames}): "
                            "its calibration rests on few views; film the board facing it more often")
        cameras.append({"name": info.name, "rms_px": rms, "frames_used": used,
                        "frames_dropped": sorted(set(k[1] for k in keys) - set(used)),
                        "corners": int(sum(sol.inliers[k].sum() for k in keys)), "coverage": cover,
                        "warnings": warnings})
        all_err.append(err)
    err = np.concatenate(all_err)
    return {"rms_px": float(np.sqrt((err ** 2).sum(axis=1).mean())), "cameras": cameras,
            "pods": stereo_pairs(views, sol, pods), "frames": sorted(sol.board)}


def stereo_pairs(views: Views, sol: Solution, pods: list[dict[str, str]] | None = None) -> list[dict]:
    """Each pod's mono pair: its baseline (mm, between the camera centres) and the angle (degrees)
    between the two optical axes, from the solution; the pods those of the cameras' names, or
    ``pods``."""
    centres = -np.einsum("cji,cj->ci", sol.R, sol.t)
    if pods is None:
        by_role = {(c.pod, c.role): k for k, c in enumerate(views.cameras)}
    else:
        index = {c.name: k for k, c in enumerate(views.cameras)}
        by_role = {(i, role): index[name] for i, pod in enumerate(pods) for role, name in pod.items()}
    out = []
    for pod in sorted({p for p, _ in by_role}):
        if (pod, "left") in by_role and (pod, "right") in by_role:
            a, b = by_role[pod, "left"], by_role[pod, "right"]
            cos = float(np.clip(sol.R[a][2] @ sol.R[b][2], -1.0, 1.0))
            out.append({"pod": pod, "baseline_mm": float(np.linalg.norm(centres[a] - centres[b])),
                        "convergence_deg": float(np.degrees(np.arccos(cos)))})
    return out
