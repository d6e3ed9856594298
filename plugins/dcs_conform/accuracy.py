"""Conformed meshes against a known truth, in the terms issue 7 sets (for benchmarks and tests)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dcsflow.face.surface import Surface

SEEN_MM = 2.0  # a true vertex within this of the scan is one the pods saw


@dataclass(frozen=True)
class Accuracy:
    median: float       # mm, conformed vertex to the true surface, over the seen face
    p95: float          # mm, the same, 95th percentile
    vertex_rmse: float  # mm, conformed vertex to its own true vertex, over the seen face
    seen: float         # fraction of the face's vertices seen

    def figures(self) -> dict:
        return {k: round(float(v), 4) for k, v in self.__dict__.items()}


def seen_face(truth: np.ndarray, scan: Surface, face: np.ndarray) -> np.ndarray:
    """[V] bool: vertices of the face (mask) whose true position lies within SEEN_MM of the scan."""
    if scan.empty:
        return np.zeros(len(truth), bool)
    near = np.linalg.norm(scan.closest(truth)[0] - truth, axis=1) <= SEEN_MM
    return face & near


def measure(conformed: np.ndarray, truth: np.ndarray, faces: np.ndarray, scans: list[Surface],
            face: np.ndarray) -> Accuracy:
    """Conformed vertices [F, V, 3] against the true ones [F, V, 3] (same topology, faces [T, 3]),
    over the vertices of ``face`` [V] bool that each frame's scan covers."""
    dist, err, seen = [], [], []
    for got, true, scan in zip(conformed.astype(np.float64), truth.astype(np.float64), scans):
        s = seen_face(true, scan, face)
        surface = Surface(true, faces)
        dist.append(np.linalg.norm(surface.closest(got[s])[0] - got[s], axis=1))
        err.append(np.linalg.norm(got[s] - true[s], axis=1))
        seen.append(s.sum() / max(face.sum(), 1))
    d, e = np.concatenate(dist), np.concatenate(err)
    return Accuracy(float(np.median(d)), float(np.percentile(d, 95)), float(np.sqrt(np.mean(e ** 2))),
                    float(np.mean(seen)))
