r"""The falsifier of the gain search: local maximization of the symbolic A/B at explicit states of ``Omega``.

Notation as in :mod:`verify.gain.bound`.  Its value ``K_found`` is a lower bound of the
supremum (float evaluation); above the proven ``K_min`` it marks the certificate wrong.
"""

from __future__ import annotations

import numpy as np

from verify.gain.domain import omega_contains
from verify.gain.ratio import ratio_at

__all__ = ["falsify", "seeds"]


def falsify(cell, kind, seeds, delta, theta_lo, theta_hi, s_lo, s_hi, *, maxiter: int, goal_delta=None):
    """Local maximization of the symbolic A/B (scipy L-BFGS-B) from seed states.

    Parameters
    ----------
    cell : potnav.cell.Cell
    kind : {"gradient", "unit", "speed"}
    seeds : sequence of (float, float, float, float, float)
        Start states ``(x, y, theta, s, sigma)``.
    delta, theta_lo, theta_hi, s_lo, s_hi : float
        The domain ``Omega`` (:func:`verify.gain.bound.gain_bound`).
    maxiter : int, keyword-only
        Iterations per local search.
    goal_delta : float or None, keyword-only
        Goal cell: radius of the excluded goal ball.

    Returns
    -------
    (float, tuple or None)
        The best value at a state of ``Omega`` (``-inf`` if none) and its ``(q, theta, s, sigma)``.
    """
    from scipy.optimize import minimize

    xmin, ymin = cell.vertices.min(axis=0)
    xmax, ymax = cell.vertices.max(axis=0)
    L = float(max(xmax - xmin, ymax - ymin))
    best_val, best_state = -np.inf, None

    def violation(q):  # (m, 2) -> (m,)
        d = cell.distances(q)
        dv = np.sqrt(np.sum((q[:, None, :] - cell.vertices) ** 2, axis=-1))
        out = np.sum(np.maximum(-d, 0.0) ** 2, axis=-1) + np.sum(np.maximum(delta - dv, 0.0) ** 2, axis=-1)
        if cell.is_goal:
            out += np.maximum(goal_delta - np.hypot(*(q - cell.goal).T), 0.0) ** 2
        return out / L**2

    hi_b = np.array([xmax, ymax, theta_hi, s_hi])
    for x0, y0, t0, sv0, sg in seeds:
        scale = [1.0]

        def obj(z, sg=sg):
            """Objective and its forward-difference gradient from one vectorized evaluation of 5 states."""
            h = 1.5e-8 * np.maximum(1.0, np.abs(z))
            h = np.where(z + h > hi_b, -h, h)
            Z = np.vstack([z, z + np.diag(h)])
            r = ratio_at(cell, Z[:, :2], Z[:, 2], Z[:, 3], np.full(5, sg), kind=kind)
            f = np.where(np.isfinite(r), -r / scale[0] + 1e6 * violation(Z[:, :2]), 1e300)
            if not np.isfinite(r[0]):
                return 1e300, np.zeros(4)
            g = np.where(np.isfinite(r[1:]), (f[1:] - f[0]) / h, 0.0)
            return float(f[0]), g

        r0 = float(ratio_at(cell, np.array([[x0, y0]]), [t0], [sv0], [sg], kind=kind)[0])
        scale[0] = max(abs(r0), 1e-12) if np.isfinite(r0) else 1.0
        bounds = [(xmin, xmax), (ymin, ymax), (theta_lo, theta_hi), (s_lo, s_hi)]
        z0 = np.clip([x0, y0, t0, sv0], [b[0] for b in bounds], [b[1] for b in bounds])
        res = minimize(obj, z0, method="L-BFGS-B", jac=True, bounds=bounds, options={"maxiter": maxiter})
        for z in (res.x, z0):
            q = np.asarray(z[:2], dtype=float)
            if not omega_contains(cell, q, delta=delta, goal_delta=goal_delta):
                continue
            val = float(ratio_at(cell, q[None], [z[2]], [z[3]], [sg], kind=kind)[0])
            if np.isfinite(val) and val > best_val:
                best_val, best_state = val, (q.copy(), float(z[2]), float(z[3]), float(sg))
    return best_val, best_state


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
