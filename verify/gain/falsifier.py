r"""The falsifier of the gain search: local maximization of the symbolic A/B at explicit states of ``Omega``.

Notation as in :mod:`verify.gain.bound`.  Its value ``K_found`` is a lower bound of the
supremum (float evaluation); above the proven ``K_min`` it marks the certificate wrong.
"""

from __future__ import annotations

import numpy as np

from verify.gain.domain import omega_contains
from verify.gain.ratio import ratio_at

__all__ = ["falsify", "seeds"]


def _bounds(cell, theta_lo, theta_hi, s_lo, s_hi):
    """Box bounds ``(lo, hi)`` of ``(x, y, theta, s)`` and the cell's size ``L``."""
    xmin, ymin = cell.vertices.min(axis=0)
    xmax, ymax = cell.vertices.max(axis=0)
    lo = np.array([xmin, ymin, theta_lo, s_lo], dtype=float)
    hi = np.array([xmax, ymax, theta_hi, s_hi], dtype=float)
    return lo, hi, float(max(xmax - xmin, ymax - ymin))


class _Objective:
    """Penalized, scaled ``-A/B`` with forward-difference gradients: many states in one field evaluation."""

    def __init__(self, cell, kind, delta, goal_delta, hi_b, L):
        self.cell, self.kind, self.delta, self.goal_delta, self.hi_b, self.L = cell, kind, delta, goal_delta, hi_b, L

    def violation(self, q):  # (m, 2) -> (m,)
        cell = self.cell
        d = cell.distances(q)
        dv = np.sqrt(np.sum((q[:, None, :] - cell.vertices) ** 2, axis=-1))
        out = np.sum(np.maximum(-d, 0.0) ** 2, axis=-1) + np.sum(np.maximum(self.delta - dv, 0.0) ** 2, axis=-1)
        if cell.is_goal:
            out += np.maximum(self.goal_delta - np.hypot(*(q - cell.goal).T), 0.0) ** 2
        return out / self.L**2

    def __call__(self, Z, sg, scale):
        """Objectives ``(n,)`` and gradients ``(n, 4)`` at states ``Z (n, 4)`` with signs ``sg`` and scales ``(n,)``."""
        n = Z.shape[0]
        h = 1.5e-8 * np.maximum(1.0, np.abs(Z))
        h = np.where(Z + h > self.hi_b, -h, h)
        P = np.concatenate([Z[:, None, :], Z[:, None, :] + h[:, :, None] * np.eye(4)], axis=1).reshape(-1, 4)
        r = ratio_at(self.cell, P[:, :2], P[:, 2], P[:, 3], np.repeat(sg, 5), kind=self.kind).reshape(n, 5)
        f = np.where(np.isfinite(r), -r / scale[:, None] + 1e6 * self.violation(P[:, :2]).reshape(n, 5), 1e300)
        g = np.where(np.isfinite(r[:, 1:]), (f[:, 1:] - f[:, :1]) / h, 0.0)
        g[~np.isfinite(r[:, 0])] = 0.0
        return f[:, 0], g


def _ascend(obj, Z, sg, scale, lo_b, hi_b, steps):
    """Batched projected descent on ``obj`` from every row of ``Z``: a step per state, grown on success, halved on failure."""
    f, g = obj(Z, sg, scale)
    width = hi_b - lo_b
    step = np.full(Z.shape[0], 0.05)
    for _ in range(steps):
        d = -g * width
        norm = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
        Zn = np.clip(Z + (step / norm)[:, None] * d * width, lo_b, hi_b)
        fn, gn = obj(Zn, sg, scale)
        better = fn < f
        Z[better], f[better], g[better] = Zn[better], fn[better], gn[better]
        step = np.where(better, 1.5 * step, 0.5 * step)
    return Z, f


def falsify(cell, kind, seeds, delta, theta_lo, theta_hi, s_lo, s_hi, *, maxiter: int, goal_delta=None,
            steps: int = 20, polish: int = 2):
    """Batched descent of the penalized symbolic ``-A/B`` from all seeds at once, then L-BFGS-B from the best.

    Every seed takes ``steps`` projected steps together (one field evaluation of all seeds
    per step); the ``polish`` best end states are refined by scipy's L-BFGS-B.

    Parameters
    ----------
    cell : potnav.cell.Cell
    kind : {"gradient", "unit", "speed"}
    seeds : sequence of (float, float, float, float, float)
        Start states ``(x, y, theta, s, sigma)``.
    delta, theta_lo, theta_hi, s_lo, s_hi : float
        The domain ``Omega`` (:func:`verify.gain.bound.gain_bound`).
    maxiter : int, keyword-only
        Iterations per L-BFGS-B refinement.
    goal_delta : float or None, keyword-only
        Goal cell: radius of the excluded goal ball.
    steps : int, keyword-only
        Batched steps of every seed.
    polish : int, keyword-only
        End states refined by L-BFGS-B.

    Returns
    -------
    (float, tuple or None)
        The best value at a state of ``Omega`` (``-inf`` if none) and its ``(q, theta, s, sigma)``.
    """
    from scipy.optimize import minimize

    if len(seeds) == 0:
        return -np.inf, None
    lo_b, hi_b, L = _bounds(cell, theta_lo, theta_hi, s_lo, s_hi)
    obj = _Objective(cell, kind, delta, goal_delta, hi_b, L)
    S = np.asarray(seeds, dtype=float).reshape(-1, 5)
    Z0, sg = np.clip(S[:, :4], lo_b, hi_b), S[:, 4].copy()
    r0 = ratio_at(cell, Z0[:, :2], Z0[:, 2], Z0[:, 3], sg, kind=kind)
    scale = np.where(np.isfinite(r0), np.maximum(np.abs(r0), 1e-12), 1.0)
    Z, f = _ascend(obj, Z0.copy(), sg, scale, lo_b, hi_b, steps)
    rows, signs = [Z, Z0], [sg, sg]
    for j in np.argsort(f, kind="stable")[:polish]:
        def one(z, j=j):
            fz, gz = obj(z[None], sg[j:j + 1], scale[j:j + 1])
            return float(fz[0]), gz[0]

        res = minimize(one, Z[j], method="L-BFGS-B", jac=True, bounds=list(zip(lo_b, hi_b)), options={"maxiter": maxiter})
        rows.append(res.x[None])
        signs.append(sg[j:j + 1])
    Zc, sc = np.concatenate(rows), np.concatenate(signs)
    ok = omega_contains(cell, Zc[:, :2], delta=delta, goal_delta=goal_delta)
    if not np.any(ok):
        return -np.inf, None
    Zc, sc = Zc[ok], sc[ok]
    val = ratio_at(cell, Zc[:, :2], Zc[:, 2], Zc[:, 3], sc, kind=kind)
    val = np.where(np.isfinite(val), val, -np.inf)
    k = int(np.argmax(val))
    if not np.isfinite(val[k]):
        return -np.inf, None
    return float(val[k]), (Zc[k, :2].copy(), float(Zc[k, 2]), float(Zc[k, 3]), float(sc[k]))


def seeds(cell, top, incumbent, *, delta, goal_delta, theta, speed, starts: int, seed: int) -> list:
    """Start states of :func:`falsify`: the best box samples, the incumbent, and random states of ``Omega``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    top : sequence of (float, numpy.ndarray, float, float, float)
        The best samples ``(value, q, theta, s, sigma)``; those with a finite value are used.
    incumbent : tuple
        ``(q, theta, s, sigma)`` of the best sample of the search.
    delta, goal_delta : float, keyword-only
        The excluded balls of ``Omega``.
    theta, speed : (float, float), keyword-only
        Orientation and speed-ratio ranges.
    starts : int, keyword-only
        ``max(starts // 2, 1)`` random states are added.
    seed : int, keyword-only
        Seed of the random states.

    Returns
    -------
    list of (float, float, float, float, float)
        ``(x, y, theta, s, sigma)``.
    """
    rng = np.random.default_rng(seed)
    out = [(q[0], q[1], th, sv, sg) for v, q, th, sv, sg in top if np.isfinite(v)]
    out.append((incumbent[0][0], incumbent[0][1], *incumbent[1:]))
    n_rand = max(starts // 2, 1)
    lo_v, hi_v = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    pts = rng.uniform(lo_v, hi_v, size=(64 * n_rand, 2))
    pts = pts[omega_contains(cell, pts, delta=delta, goal_delta=goal_delta)][:n_rand]
    for p in pts:
        out.append((p[0], p[1], float(rng.uniform(*theta)), float(rng.uniform(*speed)),
                    float(rng.choice([-1.0, 1.0]))))
    return out
