"""Benchmark of ``landmarks.place`` on faces the fitters were not built from: seeded
identities drawn over all 100 of ICT-FaceKit's identity shapes (the fitters fit the first 30),
filmed by the synthetic rig; and the real james scan as given, turned and in metres."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import zarr

from dcsflow import Benchmark, Figure, at_most, run_graph
from dcsflow.face import ict, landmarks, ljson, meshio, placement
from dcsflow.face.surface import Surface

from dcs_synthetic import subject
from dcs_synthetic.benchtakes import placed_graph

from .common import fitter, landmark_set

OFF_MM = 3.0  # a placement this far off (RMSE) must be reported


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def _identities(count: int) -> tuple[list[float], list[float], list[float], int]:
    """Per seeded identity: landmark RMSE (mm), the landmark RMSE of the basis's best fit to the
    true neutral (the floor of a fit of the basis), and how far the neutral lies outside the fitted
    basis (mm); and how many placements over OFF_MM were silent."""
    model = subject.repo_data("ict-facekit", "ict_identities.npz")
    head = ict.load()
    _, vertex_ids = landmark_set({"landmark_set": None, "ict_landmarks": None})
    errors, floors, outside, silent = [], [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(count):
            seed = 1000 + k
            graph = Path(tmp) / f"id{seed}.yaml"
            graph.write_text(placed_graph(1, subject=f"identity_seed: {seed}, identity_sigma: 1.0, "
                                                    f"identity_model: {model}"))
            store = Path(tmp) / f"id{seed}.dcs"
            run_graph(graph, store)
            root = zarr.open_group(str(store), mode="r")
            key = root["nodes/place/keyframe"].attrs["value"]
            err = _rmse(np.array(key["xyz"]), root["nodes/performance/landmarks"][0])
            errors.append(err)
            true = root["nodes/performance/mesh"][0]
            floors.append(_rmse(subject.best_fit(true, head.identities, head.neutral)[vertex_ids], true[vertex_ids]))
            outside.append(subject.basis_residual(true, head.identities, head.neutral))
            silent += int(err > OFF_MM and key["confidence"] > 0)
    return errors, floors, outside, silent


def _turn(axis: int, degrees: float) -> np.ndarray:
    a = np.deg2rad(degrees)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = np.cos(a), -np.sin(a), np.sin(a), np.cos(a)
    return R


def _james() -> list[tuple[str, float, float, bool]]:
    """james as given, turned 90 and 180 degrees and in metres: (case, RMSE against the
    annotation, iBUG 17-67; RMSE against where it is placed as given; a check failed)."""
    folder = subject.repo_data("menpo3d-james")
    scan = meshio.read(folder / "james.obj")
    annotated = ljson.read_ibug68(folder / "james.ljson")
    _, vertex_ids = landmark_set({"landmark_set": str(landmarks.DATA / "ibug68_landmarks.yaml"),
                                  "ict_landmarks": str(landmarks.DATA / "ict_ibug68.yaml")})
    shift = np.array([300.0, -50.0, 20.0])
    out, reference = [], None
    for case, R, scale in (("as given", np.eye(3), 1.0), ("turned 90 degrees", _turn(1, 90), 1.0),
                           ("turned 180 degrees", _turn(1, 180), 1.0), ("in metres", np.eye(3), 0.001)):
        moved = (scan.vertices @ R.T + shift) * scale
        mm, _ = placement.units_of(moved)
        got, _, checks = placement.place(Surface(moved * mm, scan.faces), fitter(), vertex_ids, [])
        back = (got / (scale * mm) - shift) @ R  # into james's own frame, mm
        reference = back if reference is None else reference
        out.append((case, _rmse(back[17:], annotated[17:]), _rmse(back, reference), bool(checks.failed())))
    return out


def place(quick: bool):
    count = 4 if quick else 20
    errors, floors, outside, silent = _identities(count)
    figures = [
        at_most(f"place: landmark RMSE on {count} seeded identities over ICT's 100 (sigma 1.0), worst",
                max(errors), 1.5, "mm"),
        at_most("place: the same, median", float(np.median(errors)), 1.0, "mm"),
        Figure("the basis's best fit to each true neutral face (least squares, truth known): its landmark RMSE, "
               "median / worst", f"{np.median(floors):.2f} / {max(floors):.2f}", "mm", "(the floor of a fit of "
               "the basis)", True),
        Figure("the identities' distance outside the fitted basis (RMS of the best fit, mm): min / median / max",
               f"{min(outside):.2f} / {np.median(outside):.2f} / {max(outside):.2f}", "mm", "(for information)",
               True),
        Figure(f"place: placements more than {OFF_MM} mm off with confidence above 0", silent, "placements", "== 0",
               silent == 0),
    ]
    for case, annotated, consistent, failed in _james():
        figures += [Figure(f"place on james {case}: RMSE against the annotated iBUG 17-67 / against james as given",
                           f"{annotated:.2f} / {consistent:.2f}", "mm", "(for information)", True),
                    Figure(f"place on james {case}: every check passed", int(not failed), "bool", "== 1", not failed)]
    return figures


BENCHMARKS = [Benchmark("landmarks.place", "landmark placement on out-of-basis identities and on james in any pose "
                        "and unit", place,
              covers=("dcs_synthetic", "dcsflow.face"))]
