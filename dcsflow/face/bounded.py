"""Bounded least squares for many frames at once: for each frame f,

    minimise  1/2 |B w_f - x_f|^2 + l1 * sum(w_f)   subject to  0 <= w_f <= 1,

(the first ``free`` columns of B unbounded and without the L1 term),

given only the Gram matrix G = B^T B [S, S] (or one per frame, where each frame has its own B) and
the projections b_f = B^T x_f [F, S] (so the cost per frame does not grow with the number of rows
of B), optionally coupled through time by
``smooth`` / 2 * sum_f |w_f - w_{f-1}|^2.

The solve is accelerated projected gradient (FISTA, Beck and Teboulle 2009) on the problem scaled
so that G has a unit diagonal, with gradient restarts (O'Donoghue and Candes 2015), vectorised
over frames and started from the unconstrained optimum put in the box. Without time coupling each
frame is polished after every stage of iterations: the reduced system on the variables the
iteration left strictly inside the box is solved exactly, and the result is kept where it
satisfies the bounds and lowers the objective; a frame whose polished weights are optimal stops.
The KKT residual (the largest projected gradient, in the scaled problem) says how close each frame
is to the exact optimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Solution:
    weights: np.ndarray     # [F, S] in [0, 1]
    kkt: np.ndarray         # [F] largest projected gradient per frame (0 at the optimum)
    iterations: int


def _scaled(gram: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Jacobi scaling d (w = d * v) and the scaled Gram matrix D G D, of one Gram matrix
    [S, S] or one per frame [F, S, S]."""
    d = 1.0 / np.sqrt(np.maximum(np.diagonal(gram, axis1=-2, axis2=-1), 1e-12))
    return d, gram * d[..., :, None] * d[..., None, :]


def _times(v: np.ndarray, gs: np.ndarray) -> np.ndarray:
    """v [F, S] times the (scaled) Gram matrix, shared [S, S] or per frame [F, S, S]."""
    return v @ gs if gs.ndim == 2 else np.einsum("fs,fst->ft", v, gs)


def _gradient(v: np.ndarray, gs: np.ndarray, bs: np.ndarray, coupling: tuple | None) -> np.ndarray:
    """The gradient in the scaled variables v (w = d v); ``coupling`` (smooth, d) adds the time
    coupling's smooth * d * (second difference of w)."""
    g = _times(v, gs) - bs
    if coupling is not None:
        smooth, d = coupling
        w = v * d
        lap = 2.0 * w
        lap[0] -= w[0]
        lap[-1] -= w[-1]
        lap[1:] -= w[:-1]
        lap[:-1] -= w[1:]
        g += smooth * d * lap
    return g


def _kkt(v: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """[F] the largest violation of the optimality conditions (a projected gradient step's size)."""
    return np.abs(np.clip(v - g, lower, upper) - v).max(axis=1)


def _fista(v: np.ndarray, gs: np.ndarray, bs: np.ndarray, lower: np.ndarray, upper: np.ndarray, step,
           coupling: tuple | None, iterations: int) -> np.ndarray:
    """``iterations`` steps of accelerated projected gradient from v, restarting the momentum of a
    frame where it points uphill."""
    y, t = v.copy(), 1.0
    step = step if np.ndim(step) == 0 else step[:, None]
    for _ in range(iterations):
        g = _gradient(y, gs, bs, coupling)
        v_new = np.clip(y - step * g, lower, upper)
        uphill = np.einsum("fs,fs->f", g, v_new - v) > 0
        t_new = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        y = v_new + ((t - 1.0) / t_new) * (v_new - v)
        y[uphill] = v_new[uphill]
        v, t = v_new, t_new
    return v


STAGES = (10, 20, 40, 80, 160, 320, 640, 1280)  # iterations between checks: a frame leaves once it is exact


def solve(gram: np.ndarray, b: np.ndarray, l1: float = 0.0, smooth: float = 0.0, tol: float = 1e-7,
          free: int = 0) -> Solution:
    """Weights [F, S] for the Gram matrix, shared [S, S] or one per frame [F, S, S], and the
    projections [F, S] (see the module).

    The iteration runs in stages; after each, without time coupling, every frame still running is
    polished, and those the polish makes optimal (KKT residual at most ``tol``) stop there."""
    gram = np.asarray(gram, np.float64)
    per_frame = gram.ndim == 3
    d, gs = _scaled(gram)
    n, s = np.shape(b)
    bounded = np.arange(s) >= free
    bs = (np.asarray(b, np.float64) - l1 * bounded) * d
    upper = np.broadcast_to(np.where(bounded, 1.0 / d, np.inf), (n, s)).copy()
    lower = np.broadcast_to(np.where(bounded, 0.0, -np.inf), (n, s)).copy()
    coupling = (smooth, np.broadcast_to(d, (n, s))) if smooth > 0 else None
    step = 1.0 / (np.linalg.eigvalsh(gs)[..., -1] + 4.0 * smooth * (d * d).max())
    # start from the unconstrained optimum put in the box
    eye = 1e-9 * np.eye(s)
    start = np.linalg.solve(gs + eye, bs[..., None])[..., 0] if per_frame else np.linalg.solve(gs + eye, bs.T).T
    v = np.clip(start, lower, upper)
    todo = np.arange(n)
    iterations = 0
    for stage in STAGES:
        at = (lambda a: a[todo]) if per_frame else (lambda a: a)
        v[todo] = _fista(v[todo], at(gs), bs[todo], lower[todo], upper[todo], at(step), coupling, stage)
        iterations += stage
        if coupling is not None:
            if _kkt(v, _gradient(v, gs, bs, coupling), lower, upper).max() <= tol:
                break
            continue
        polished = _polish(v[todo], at(gs), bs[todo], lower[todo], upper[todo])
        exact = _kkt(polished, _gradient(polished, at(gs), bs[todo], None), lower[todo], upper[todo]) <= tol
        v[todo[exact]] = polished[exact]
        todo = todo[~exact]
        if not len(todo):
            break
    kkt = _kkt(v, _gradient(v, gs, bs, coupling), lower, upper)
    w = v * d
    return Solution(np.where(bounded, np.clip(w, 0.0, 1.0), w), kkt, iterations)


def _objective(v: np.ndarray, gs: np.ndarray, bs: np.ndarray) -> np.ndarray:
    return 0.5 * np.einsum("fs,fs->f", _times(v, gs), v) - np.einsum("fs,fs->f", bs, v)


def _face_optimum(free: np.ndarray, fixed: np.ndarray, gs: np.ndarray, bs: np.ndarray) -> np.ndarray:
    """Per frame, the exact minimiser with the variables outside ``free`` held at ``fixed``."""
    s = gs.shape[-1]
    a = np.where(free[:, :, None] & free[:, None, :], gs if gs.ndim == 3 else gs[None], 0.0)
    a[:, np.arange(s), np.arange(s)] = np.where(free, np.diagonal(gs, axis1=-2, axis2=-1), 1.0)
    rhs = np.where(free, bs - _times(fixed, gs), fixed)
    return np.where(free, np.linalg.solve(a, rhs[..., None])[..., 0], fixed)


def _polish(v: np.ndarray, gs: np.ndarray, bs: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            rounds: int = 6) -> np.ndarray:
    """Each frame's exact optimum on the face of the box the iterate lies on: the reduced system
    solved, variables that leave the box held at the bound they crossed, a few times over; kept
    where it is feasible and no worse."""
    eps = 1e-9
    span = np.where(np.isfinite(upper), upper, 1.0)
    free = (v > lower + eps * span) & (v < upper - eps * span)
    fixed = np.where(v >= upper - eps * span, upper, np.where(np.isfinite(lower), lower, 0.0))
    exact = v
    for _ in range(rounds):
        try:
            exact = _face_optimum(free, fixed, gs, bs)
        except np.linalg.LinAlgError:
            return v
        low, high = free & (exact < lower), free & (exact > upper)
        if not (low | high).any():
            break
        free &= ~(low | high)
        fixed = np.where(high, upper, np.where(low, lower, fixed))
    ok = ((exact >= lower) & (exact <= upper)).all(1)
    before = _objective(v, gs, bs)
    better = ok & (_objective(exact, gs, bs) <= before + 1e-12 * np.abs(before))
    return np.where(better[:, None], exact, v)
