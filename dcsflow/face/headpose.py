"""Rigid head pose: the neutral orientation, per-frame rotations by SVD, and Euler angles.

Following sections 5.2 and 5.3 of the paper (docs/design.md, References). All functions are
vectorised over frames; positions are rows (``[..., 3]``), so a rotation R applies as ``x @ R.T``.
"""

from __future__ import annotations

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / n


def neutral_axes(x_vectors: np.ndarray, z_vectors: np.ndarray) -> np.ndarray:
    """The head's axes from vectors expected along x and along z (the paper, section 5.2).

    p = the normalised sum of the x vectors, q likewise for z; r = p x q, q = r x p. The result is
    the rotation A whose rows are the head's x, y, z axes in rig coordinates (so ``x @ A.T`` maps
    rig directions into the head frame). As +x is the face's left and +z forward, r = p x q points
    down (-y): the head's y axis is -r.
    """
    p = _unit(np.sum(x_vectors, axis=0))
    q = _unit(np.sum(z_vectors, axis=0))
    r = np.cross(p, q)
    if np.linalg.norm(r) < 1e-9:
        raise ValueError("the x and z orientation vectors are parallel")
    r = _unit(r)
    q = np.cross(r, p)
    return np.stack([p, -r, q])


def rotation_to_key(key: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotations [F, 3, 3] taking each frame's rigid points back to the key frame's (the paper, section 5.3).

    ``key`` [N, 3] and ``current`` [F, N, 3] are rigid points with the pivot already subtracted.
    c = 1/N sum x1 x2^T; c = u w v^T; R = u D v^T with D = diag(1, 1, 1 / det(u v^T)), so that
    R is a proper rotation. NaN rows give NaN rotations.
    """
    c = np.einsum("ni,fnj->fij", key, current) / key.shape[0]
    u, _, vt = np.linalg.svd(c)
    det = np.linalg.det(u @ vt)
    d = np.ones((len(c), 3))
    d[:, 2] = 1.0 / det
    return (u * d[:, None, :]) @ vt


def euler_xyz(rot: np.ndarray) -> np.ndarray:
    """Angles [F, 3] (rad) about x, y, z (pitch, yaw, roll) with rot = Rz(roll) Ry(yaw) Rx(pitch)."""
    pitch = np.arctan2(rot[:, 2, 1], rot[:, 2, 2])
    yaw = np.arcsin(np.clip(-rot[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    return np.stack([pitch, yaw, roll], axis=-1)


def from_euler_xyz(angles: np.ndarray) -> np.ndarray:
    """[F, 3, 3] = Rz(roll) Ry(yaw) Rx(pitch) from angles [F, 3] (rad) about x, y, z."""
    x, y, z = angles[:, 0], angles[:, 1], angles[:, 2]
    cx, sx, cy, sy, cz, sz = np.cos(x), np.sin(x), np.cos(y), np.sin(y), np.cos(z), np.sin(z)
    one, zero = np.ones_like(x), np.zeros_like(x)
    rx = np.stack([one, zero, zero, zero, cx, -sx, zero, sx, cx], -1).reshape(-1, 3, 3)
    ry = np.stack([cy, zero, sy, zero, one, zero, -sy, zero, cy], -1).reshape(-1, 3, 3)
    rz = np.stack([cz, -sz, zero, sz, cz, zero, zero, zero, one], -1).reshape(-1, 3, 3)
    return rz @ ry @ rx


def to_head(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Points [F, N, 3] in the rig taken into the head's frame: the inverse of each frame's pose
    [F, 4, 4] (head to rig) applied."""
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    return np.einsum("fji,fnj->fni", R, points - t[:, None])


def from_head(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Points [F, N, 3] in the head's frame put in the rig by each frame's pose [F, 4, 4]."""
    return np.einsum("fij,fnj->fni", poses[:, :3, :3], points) + poses[:, None, :3, 3]


def fit_poses(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Poses [F, 4, 4] taking points src to dst in the least-squares sense (Kabsch), per frame of
    src [F, N, 3] (or one set [N, 3] for all) and dst [F, N, 3]."""
    src = np.broadcast_to(src, dst.shape)
    cs, cd = src.mean(1), dst.mean(1)
    u, _, vt = np.linalg.svd(np.einsum("fni,fnj->fij", src - cs[:, None], dst - cd[:, None]))
    d = np.sign(np.linalg.det(np.swapaxes(vt, 1, 2) @ np.swapaxes(u, 1, 2)))
    fix = np.ones((len(dst), 3))
    fix[:, 2] = d
    rot = np.swapaxes(vt, 1, 2) @ (fix[:, :, None] * np.swapaxes(u, 1, 2))
    pose = np.tile(np.eye(4), (len(dst), 1, 1))
    pose[:, :3, :3] = rot
    pose[:, :3, 3] = cd - np.einsum("fij,fj->fi", rot, cs)
    return pose
