"""Fitting the generic head (ICT) to a frame's scan: rigid pose, identity and expression weights.

A Gauss-Newton fit over closest points (ICP in the model's own shape space): each iteration pairs
sample vertices of the posed model with their closest points on the scan, drops pairs that land
off the scan's edge or face the other way, and solves for a small change of rotation, translation,
expression weights (in [0, 1]) and identity weights under Gaussian priors. Optional terms pull
chosen model vertices to 3D targets (manual landmark edits) or to 2D observations in calibrated
cameras (optical-flow tracks), each with its own standard deviation.

Positions are rows in mm; the model frame is the head model's (+y up, +z forward).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import cv2
import numpy as np

from .camera import Camera
from .surface import Surface, vertex_normals
from .ict import HeadModel


@dataclass(frozen=True)
class FitState:
    rotation: np.ndarray     # [3, 3] model -> rig
    translation: np.ndarray  # [3] mm
    identity: np.ndarray     # [I]
    weights: np.ndarray      # [E] in [0, 1]

    def vector(self) -> np.ndarray:
        """As one float vector (rotation row-major, translation, identity, weights) for storing."""
        return np.concatenate([self.rotation.ravel(), self.translation, self.identity, self.weights])

    @classmethod
    def from_vector(cls, v: np.ndarray, n_identity: int) -> "FitState":
        v = np.asarray(v, np.float64)
        return cls(v[:9].reshape(3, 3), v[9:12], v[12:12 + n_identity], v[12 + n_identity:])

    @staticmethod
    def size(model: HeadModel) -> int:
        return FitState.length(len(model.identities), len(model.expression_names))

    @staticmethod
    def length(n_identity: int, n_expression: int) -> int:
        """The length of the vector of a fit with this many identity and expression weights."""
        return 12 + n_identity + n_expression


@dataclass(frozen=True)
class Observation:
    """A model vertex seen at a pixel of a camera (pixel as the camera records it, distorted)."""

    camera: Camera
    vertex: int
    pixel: np.ndarray  # [2]
    sigma_px: float

    @functools.cached_property
    def normalised(self) -> np.ndarray:
        """The pixel undistorted, in normalised image coordinates (x/z, y/z) [2]."""
        c = self.camera
        return cv2.undistortPoints(self.pixel.reshape(1, 1, 2).astype(np.float64), c.K, c.dist).ravel()


class HeadFitter:
    """Fits a head model to scans; ``samples`` are the model vertices matched to the scan."""

    def __init__(self, model: HeadModel, samples: np.ndarray, scan_sigma_mm: float = 0.5,
                 weight_sigma: float = 1.0, identity_sigma: float = 1.0):
        self.model = model
        self.samples = np.asarray(samples, np.int64)
        self.scan_sigma = scan_sigma_mm
        self.weight_sigma = weight_sigma
        self.identity_sigma = identity_sigma

    # ------------------------------------------------------------------ the model

    def local(self, state: FitState, ids: np.ndarray | None = None) -> np.ndarray:
        m = self.model
        if ids is None:
            base = m.neutral.astype(np.float64)
            ident, expr = m.identities, m.expressions
        else:
            base = m.neutral[ids].astype(np.float64)
            ident, expr = m.identities[:, ids], m.expressions[:, ids]
        out = base + np.tensordot(state.identity, ident[:len(state.identity)], axes=1)
        return out + np.tensordot(state.weights, expr, axes=1)

    def world(self, state: FitState, ids: np.ndarray | None = None) -> np.ndarray:
        return self.local(state, ids) @ state.rotation.T + state.translation

    def neutral_state(self, rotation: np.ndarray, translation: np.ndarray) -> FitState:
        m = self.model
        return FitState(np.asarray(rotation, float), np.asarray(translation, float),
                        np.zeros(len(m.identities)), np.zeros(len(m.expression_names)))

    # ------------------------------------------------------------------ fitting

    def pairs(self, surface: Surface, state: FitState, max_distance: float):
        """Sample vertices matched to the scan: (sample indices, scan points, scan normals)."""
        world = self.world(state, self.samples)
        normals = vertex_normals(self.world(state), self.model.faces)[self.samples]
        s, n = surface.closest(world)
        d = world - s
        dist = np.linalg.norm(d, axis=1)
        # off the scan's edge the closest point is on a boundary and d leans away from the normal
        along = np.abs(np.einsum("ij,ij->i", d, n)) >= 0.8 * dist
        ok = np.isfinite(dist) & (dist < max_distance) & (np.einsum("ij,ij->i", normals, n) > 0.5) \
            & (along | (dist < 0.5))
        k = np.flatnonzero(ok)
        return k, s[k], n[k]

    def fit(self, surface: Surface, state: FitState, *, identity: bool = False, expression: bool = True,
            iterations: int = 8, max_distance: float = 6.0, targets: tuple[np.ndarray, np.ndarray, float] | None = None,
            observations: list[Observation] = ()) -> tuple[FitState, float]:
        """Refine a state; returns it with the RMS point-to-plane distance (mm) of the last pairs.

        ``targets``: (vertex ids [k], positions [k, 3], sigma mm) the fit must pass near.
        ``observations``: pixels of model vertices; each weighs as Huber's loss at 2 sigma, so a
        track that went astray pulls little.
        """
        m = self.model
        n_id = len(state.identity) if identity else 0
        n_w = len(state.weights) if expression else 0
        rms = np.inf
        for it in range(iterations):
            k, s, n = self.pairs(surface, state, max_distance if it else 2 * max_distance)
            rows, res = [], []
            if len(k):
                ids = self.samples[k]
                q = self.local(state, ids) @ state.rotation.T
                v = q + state.translation
                r = np.einsum("ij,ij->i", v - s, n)
                rms = float(np.sqrt(np.mean(r * r)))
                huber = np.minimum(1.0, 1.0 / np.maximum(np.abs(r) / (2 * self.scan_sigma), 1e-9))
                w = np.sqrt(huber) / self.scan_sigma
                mrot = n @ state.rotation  # R^T n per row
                J = [np.cross(q, n), n]
                if n_id:
                    J.append(np.einsum("jik,ik->ij", m.identities[:n_id, ids], mrot))
                if n_w:
                    J.append(np.einsum("eik,ik->ie", m.expressions[:, ids], mrot))
                rows.append(np.concatenate(J, axis=1) * w[:, None])
                res.append(r * w)
            if targets is not None and len(targets[0]):
                tid, tpos, tsig = targets
                q = self.local(state, tid) @ state.rotation.T
                r = (q + state.translation - tpos).ravel() / tsig
                rows.append(self._point_jacobian(state, tid, q, n_id, n_w).reshape(-1, 6 + n_id + n_w) / tsig)
                res.append(r)
            if observations:
                jr, rr = self._view_terms(state, observations, n_id, n_w)
                rows.append(jr)
                res.append(rr)
            if not rows:
                break
            J = np.concatenate(rows)
            r = np.concatenate(res)
            prior = np.concatenate([np.zeros(6), np.full(n_id, 1 / self.identity_sigma ** 2),
                                    np.full(n_w, 1 / self.weight_sigma ** 2)])
            current = np.concatenate([np.zeros(6), state.identity[:n_id], state.weights[:n_w]])
            H = J.T @ J + np.diag(prior + 1e-6)
            g = J.T @ r + prior * current
            delta = -np.linalg.solve(H, g)
            state = self._step(state, delta, n_id, n_w)
            if np.abs(delta[:3]).max() < 1e-6 and np.abs(delta[3:6]).max() < 1e-4 and it > 1:
                break
        return state, rms

    def _point_jacobian(self, state, ids, q, n_id, n_w) -> np.ndarray:
        """d(world position) / d(params) per vertex: [k, 3, 6 + n_id + n_w]."""
        m = self.model
        k = len(ids)
        J = np.zeros((k, 3, 6 + n_id + n_w))
        # d(exp(w) q)/dw = -[q]x
        J[:, 0, 1], J[:, 0, 2] = q[:, 2], -q[:, 1]
        J[:, 1, 0], J[:, 1, 2] = -q[:, 2], q[:, 0]
        J[:, 2, 0], J[:, 2, 1] = q[:, 1], -q[:, 0]
        J[:, :, 3:6] = np.eye(3)
        if n_id:
            J[:, :, 6:6 + n_id] = np.einsum("ab,jib->iaj", state.rotation, m.identities[:n_id, ids])
        if n_w:
            J[:, :, 6 + n_id:] = np.einsum("ab,eib->iae", state.rotation, m.expressions[:, ids])
        return J

    def _view_terms(self, state, observations, n_id, n_w):
        ids = np.array([o.vertex for o in observations])
        q = self.local(state, ids) @ state.rotation.T
        v = q + state.translation
        Jv = self._point_jacobian(state, ids, q, n_id, n_w)
        rows, res = [], []
        for i, o in enumerate(observations):
            c = o.camera
            p = c.R @ v[i] + c.t
            f = c.K[0, 0] / o.sigma_px
            r = (p[:2] / p[2] - o.normalised) * f
            huber = np.sqrt(min(1.0, 2.0 / max(float(np.linalg.norm(r)), 1e-9)))
            dproj = np.array([[1 / p[2], 0, -p[0] / p[2] ** 2], [0, 1 / p[2], -p[1] / p[2] ** 2]]) @ c.R
            rows.append(huber * f * dproj @ Jv[i])
            res.append(huber * r)
        return np.concatenate(rows), np.concatenate(res)

    @staticmethod
    def _step(state: FitState, delta: np.ndarray, n_id: int, n_w: int) -> FitState:
        rot, _ = cv2.Rodrigues(delta[:3].reshape(3, 1))
        identity = state.identity.copy()
        weights = state.weights.copy()
        if n_id:
            identity[:n_id] += delta[6:6 + n_id]
        if n_w:
            weights = np.clip(weights + delta[6 + n_id:], 0.0, 1.0)
        return replace(state, rotation=rot @ state.rotation, translation=state.translation + delta[3:6],
                       identity=identity, weights=weights)
