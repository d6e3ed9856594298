"""Benchmarks of the blend-shape solve: the weights solved from a synthetic take's
conformed and smoothed mesh (and from its tracked landmarks alone) against the performance's true
weights, the face re-made from them against the mesh they were solved from, and the solve's
speed against scipy's lsq_linear run per frame as its documentation shows."""

from __future__ import annotations

import time

import numpy as np
import zarr

from dcsflow import Benchmark, Figure, at_least, at_most
from dcsflow.face import bounded, ict, shapeset

SPEED_FRAMES = 400   # frames our solver does at once
PEER_FRAMES = 8      # frames lsq_linear does, one at a time


def _remade(root, node: str) -> np.ndarray:
    """The face the stored weights, shapes and pose make, [F, V, 3] in the rig (mm): written out here
    from the stored arrays, not by the solver's code."""
    shapes = root[f"nodes/{node}/shapes"]
    deltas, neutral = shapes["deltas"][...].astype(np.float64), shapes["neutral"][...].astype(np.float64)
    w = root[f"nodes/{node}/weights"][...].astype(np.float64)
    pose = root[f"nodes/{node}/pose"][...]
    local = neutral[None] + np.tensordot(w, deltas, axes=1)
    return np.einsum("fij,fvj->fvi", pose[:, :3, :3], local) + pose[:, None, :3, 3]


def _expression_error(root, mesh: np.ndarray, pose: np.ndarray, face: np.ndarray) -> float:
    """RMSE of a mesh sequence's motion from its first (neutral) frame, in its head's frame, against
    the truth's in the true head's frame: how well the expression is carried, whatever the
    neutral frame's own error."""
    from dcsflow.face import headpose
    true_pose = root["nodes/performance/pose"][...]
    truth = headpose.to_head(root["nodes/performance/mesh"][...].astype(np.float64), true_pose)
    local = headpose.to_head(mesh, pose)
    err = (local - local[:1]) - (truth - truth[:1])
    return float(np.sqrt(np.mean(np.sum(err[:, face] ** 2, axis=-1))))


def _weight_figures(label: str, got: np.ndarray, truth: np.ndarray, names, seen: np.ndarray,
                    gate: bool) -> list[Figure]:
    err = np.abs(got[:, seen] - truth[:, seen])
    moved = truth[:, seen].max(0) > 0.05
    per_shape = ", ".join(f"{n} {e:.3f}" for n, e in sorted(zip(np.array(names)[seen], err.mean(0)),
                                                               key=lambda t: -t[1])[:8])
    mean, p95 = float(err.mean()), float(np.percentile(err, 95))
    figures = [Figure(f"{label}: worst shapes' mean absolute error: {per_shape}", round(float(err.mean(0).max()), 4),
                      "", "reported", True)]
    if moved.any():
        figures.append(Figure(f"{label}: mean absolute weight error over the {moved.sum()} shapes the take moves",
                              round(float(err[:, moved].mean()), 4), "", "reported", True))
    if gate:
        return [at_most(f"{label}: mean absolute weight error ({seen.sum()} visible shapes x {len(got)} frames)",
                        mean, 0.03, ""),
                at_most(f"{label}: 95th percentile of the absolute weight error", p95, 0.08, "")] + figures
    return [Figure(f"{label}: mean absolute weight error ({seen.sum()} visible shapes)", round(mean, 4), "",
                   "reported", True),
            Figure(f"{label}: 95th percentile of the absolute weight error", round(p95, 4), "", "reported",
                   True)] + figures


def accuracy(quick: bool) -> list[Figure]:
    """On a subject outside the fitters' basis (its expressions bent out of the solved set's span),
    then on one made of it, the best case."""
    from dcs_synthetic.subject import out_of_basis
    return (_accuracy(15 if quick else 100, out_of_basis(), "out-of-basis subject", True)
            + _accuracy(15 if quick else 50, "identity_seed: 3", "best case, a subject of the solved basis", False))


def _accuracy(frames: int, subject: str, label: str, gated: bool) -> list[Figure]:
    from dcs_synthetic.benchtakes import conformed_take
    face = np.arange(ict.outline()[0]) < ict.FACE_VERTICES
    store, summary = conformed_take(frames, subject)
    root = zarr.open_group(str(store), mode="r")
    truth = root["nodes/performance/weights"][...].astype(np.float64)
    names = tuple(root["nodes/solve/weights"].attrs["labels"])
    seen = np.linalg.norm(shapeset.ict_set().deltas[:, face], axis=2).max(1) > 0.2
    remade = _remade(root, "solve")
    smoothed = root["nodes/smooth/output"][...].astype(np.float64)

    def rmse(a, b):
        return float(np.sqrt(np.mean(np.sum((a[:, face] - b[:, face]) ** 2, axis=-1))))

    seconds = summary.nodes["solve"].seconds
    remade_rmse = rmse(remade, smoothed)
    figures = _weight_figures(f"{label}: from the conformed, smoothed mesh ({frames} frames)",
                              root["nodes/solve/weights"][...], truth, names, seen, gated)
    figures += [
        at_most(f"{label}: the face re-made from the weights against the conformed, smoothed mesh, vertex RMSE "
                "over the face region", remade_rmse, 0.3, "mm") if gated else
        Figure(f"{label}: the face re-made against the conformed, smoothed mesh, vertex RMSE",
               round(remade_rmse, 4), "mm", "reported", True),
        Figure(f"{label}: the conformed, smoothed surface's distance from the re-made face along its normals, "
               "RMS over the face region (the solve's fit_mm)", round(float(np.sqrt(np.mean(
                   root["nodes/solve/fit_mm"][...] ** 2))), 4), "mm", "reported", True),
        Figure(f"{label}: the expression re-made (each frame's displacement from the neutral frame, head pose "
               "out) against the true one, vertex RMSE over the face region", round(_expression_error(
                   root, remade, root["nodes/solve/pose"][...], face), 4), "mm", "reported", True),
        Figure(f"{label}: the conformed, smoothed mesh's expression against the true one, likewise",
               round(_expression_error(root, smoothed, root["nodes/faps/pose"][...], face), 4), "mm",
               "reported", True)]
    figures += _floor(root, label, truth, names, seen, rmse)
    figures += _weight_figures(f"{label}: from the tracked landmarks alone",
                               root["nodes/solve_landmarks/weights"][...], truth, names, seen, False)
    figures.append(Figure(f"{label}: blendshapes.solve in the graph: seconds a frame (pose refinement included)",
                          round(seconds / frames, 4), "s", "reported", True))
    return figures


def _floor(root, label: str, truth: np.ndarray, names, seen: np.ndarray, rmse) -> list[Figure]:
    """The same solve run on the true mesh and pose: what no conformer can improve on, since the
    subject's expressions lie outside the set's span by construction."""
    mesh = root["nodes/performance/mesh"][...].astype(np.float64)
    return _weight_figures(f"{label}: floor, solved from the true mesh", root["nodes/solve_truth/weights"][...],
                           truth, names, seen, False) + [
        Figure(f"{label}: floor, the face re-made from the true mesh's weights against the true mesh, vertex RMSE "
               "over the face region", round(rmse(_remade(root, "solve_truth"), mesh), 4), "mm", "reported", True)]


def _head_frames(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n frames of the ICT head (all 11,248 vertices) in seeded expressions, and the shape matrix."""
    s = shapeset.ict_set()
    rng = np.random.default_rng(5)
    w = np.clip(rng.uniform(-0.8, 0.8, (n, len(s.names))), 0.0, 1.0)
    flat = s.deltas.reshape(len(s.names), -1).astype(np.float64)
    x = w @ flat + rng.normal(0.0, 0.2, (n, flat.shape[1]))  # a fifth of a mm of noise per coordinate
    return x, flat


def speed(quick: bool) -> list[Figure]:
    from scipy.optimize import lsq_linear
    n = 100 if quick else SPEED_FRAMES
    x, flat = _head_frames(n)
    gram = flat @ flat.T
    t0 = time.perf_counter()
    ours = bounded.solve(gram, x @ flat.T).weights
    ours_fps = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    peer = np.array([lsq_linear(flat.T, x[f], bounds=(0.0, 1.0)).x for f in range(PEER_FRAMES)])
    peer_fps = PEER_FRAMES / (time.perf_counter() - t0)

    def cost(w, f):
        r = flat.T @ w - x[f]
        return 0.5 * r @ r

    worse = max((cost(ours[f], f) - cost(peer[f], f)) / cost(peer[f], f) for f in range(PEER_FRAMES))
    return [at_least(f"solve of {flat.shape[0]} shapes on {flat.shape[1] // 3} vertices: frames a second "
                     f"({n} frames at once, projection included)", ours_fps, 2000.0, "frames/s"),
            at_least("the same against scipy.optimize.lsq_linear(bounds=(0, 1)) per frame: times faster",
                     ours_fps / peer_fps, 20.0, "x"),
            at_most("its cost above lsq_linear's, relative, worst of the frames both solve (equal error)", worse,
                    1e-6, ""),
            Figure("the largest weight difference from lsq_linear's", round(float(np.abs(ours[:PEER_FRAMES] - peer)
                                                                              .max()), 6), "", "reported", True)]


BENCHMARKS = [
    Benchmark("blendshapes.accuracy", "blend-shape weights solved from a synthetic take's conformed mesh and its "
              "landmarks, against the true weights", accuracy,
              covers=("dcs_conform", "dcs_filter", "dcs_fap", "dcs_synthetic", "dcs_stereo", "dcs_mesh",
                      "dcs_landmarks", "dcsflow.face")),
    Benchmark("blendshapes.speed", "the bounded solve of 57 shapes on the ICT head against lsq_linear", speed,
              covers=("dcsflow.face.bounded",)),
]
