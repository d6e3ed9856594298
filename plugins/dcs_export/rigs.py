"""The rigs ``export.fbx`` carries a mesh sequence with, as arrays (so tests can evaluate them as
any package would): a skin of landmark joints fitted to the exact motion, and one blend shape per
FAP built on the neutral mesh. Everything is in the head's frame; a pose [4, 4] takes it out."""

from __future__ import annotations

import numpy as np

from dcsflow.face.conform import SurfaceSpline
from dcsflow.face import fap, headpose, landmarks

SIGMA_MM = 20.0   # reach of a joint's weights
HEAD_MM = 45.0    # the head joint's constant distance: beyond it the head outweighs a landmark joint
KEEP = 4          # joints a vertex is bound to


def from_head(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Points [N, 3] in the head's frame put in the rig by one pose [4, 4]."""
    return headpose.from_head(points[None], pose[None])[0]


def skin_weights(rest: np.ndarray, joints: np.ndarray, keep: int = KEEP) -> np.ndarray:
    """[V, J + 1] weights of each vertex on the joints and, last, the head: a Gaussian of the
    distance (mm), the ``keep`` strongest kept, each row summing to 1."""
    d = np.linalg.norm(rest[:, None] - joints[None], axis=2)
    w = np.exp(-0.5 * (np.c_[d, np.full(len(rest), HEAD_MM)] / SIGMA_MM) ** 2)
    cut = np.sort(w, axis=1)[:, -keep][:, None]
    w = np.where(w >= cut, w, 0.0)
    return w / w.sum(1, keepdims=True)


class Skin:
    """Joints at landmarks on a rest mesh (head frame, mm), whose translations are fitted per frame
    so that linear blend skinning reproduces the exact vertices in the least-squares sense."""

    def __init__(self, rest: np.ndarray, joints: np.ndarray):
        self.rest, self.joints = rest, joints
        self.weights = skin_weights(rest, joints)
        W = self.weights[:, :-1]
        self._fit = np.linalg.solve(W.T @ W + 1e-6 * np.eye(W.shape[1]), W.T)

    def deltas(self, head_frames: np.ndarray) -> np.ndarray:
        """Joint displacements [F, J, 3] that best reproduce vertices [F, V, 3] (head frame)."""
        return np.einsum("jv,fvk->fjk", self._fit, head_frames - self.rest[None])

    def evaluate(self, deltas: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The skinned vertices [V, 3] in the rig for one frame's joint displacements [J, 3]."""
        return from_head(self.rest + self.weights[:, :-1] @ deltas, pose)


def fap_shapes(rest: np.ndarray, faces: np.ndarray, lmset: landmarks.LandmarkSet, vertex_ids: np.ndarray,
               mask: np.ndarray, amount: float) -> dict[int, np.ndarray]:
    """Per FAP number of the mask (head rotation aside): the displacement [V, 3] (mm) of the rest
    mesh when that FAP is ``amount`` units: its feature point moved by the FAP decoder on the
    rest mesh's own neutral face, the rest following the smoothest bending with every other
    landmark held."""
    target = fap.neutral_face(rest[vertex_ids], lmset)
    spline = SurfaceSpline(rest, faces, vertex_ids)
    used = np.ones(len(vertex_ids), bool)
    base, _ = fap.decode(np.zeros((1, 68)), mask, target, lmset)
    out = {}
    for number in np.flatnonzero(mask) + 1:
        if number in (48, 49, 50):
            continue
        unit = np.zeros((1, 68))
        unit[0, number - 1] = amount
        moved, _ = fap.decode(unit, mask, target, lmset)
        if np.abs(moved[0] - base[0]).max() > 0:
            out[int(number)] = spline.bend(moved[0] - base[0], used)
    return out


def evaluate_shapes(rest: np.ndarray, shapes: dict[int, np.ndarray], faps: np.ndarray, amount: float,
                    pose: np.ndarray) -> np.ndarray:
    """The blend-shape rig's vertices [V, 3] in the rig for one frame's FAPs [68]."""
    out = rest.copy()
    for number, delta in shapes.items():
        out += (faps[number - 1] / amount) * delta
    return from_head(out, pose)
