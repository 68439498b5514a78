r"""How the certified gain grows as the domain grows: K_min curves and the sampled K heat map.

Notation as in :mod:`verify.gain.bound`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.errors import InputError
from verify.gain.bound import DEFAULT_MAX_BOXES, gain_bound
from verify.gain.domain import check_domain, omega_contains
from verify.gain.ratio import pq_coefficients, quad_argmax, reduced_frame

__all__ = ['gain_curve_delta', 'gain_curve_theta', 'GainCurve', 'GainMap', 'required_gain_map']


# ------------------------------------------------------------------- curves
@dataclass(frozen=True)
class GainCurve:
    r"""``K_min`` as one domain limit shrinks.

    Attributes
    ----------
    limit : str
        ``"delta"`` or ``"theta_lo"``.
    values : numpy.ndarray, shape (m,)
        The limit's values (decreasing).
    K_min, K_found : numpy.ndarray, shape (m,)
    status : tuple of str
    rate : float
        Fitted :math:`-d\log K_{\min}/d\log(\text{limit})` over the smallest values
        (``K ~ limit**(-rate)``).
    unbounded : bool
        Whether the fit says the supremum grows without bound as the limit shrinks
        (``rate > rate_tol`` and ``K_found`` increasing).
    """

    limit: str
    values: np.ndarray
    K_min: np.ndarray
    K_found: np.ndarray
    status: tuple
    rate: float
    unbounded: bool

    def __post_init__(self):
        """Validate and normalise the fields."""
        for n in ("values", "K_min", "K_found"):
            a = np.array(getattr(self, n), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, n, a)


def _curve(cell, limit, values, base, rate_tol, fit_points):
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 2 or np.any(values <= 0):
        raise InputError(f"{limit} values must be a 1-d array of >= 2 positive numbers")
    values = np.sort(values)[::-1]
    res = [gain_bound(cell, **{**base, limit: float(v)}) for v in values]
    Kmin = np.array([r.K_min for r in res])
    Kf = np.array([r.K_found for r in res])
    n = min(fit_points, values.size)
    sel = slice(values.size - n, values.size)
    good = np.isfinite(Kmin[sel]) & (Kmin[sel] > 0)
    if good.sum() >= 2:
        slope = np.polyfit(np.log(values[sel][good]), np.log(Kmin[sel][good]), 1)[0]
        rate = float(-slope)
    else:
        rate = math.inf if np.any(~np.isfinite(Kmin)) else math.nan
    unbounded = bool(rate > rate_tol and np.all(np.diff(Kf[sel]) > 0))
    return GainCurve(limit, values, Kmin, Kf, tuple(r.status for r in res), rate, unbounded)


def _search_options(theta_hi, speed_ratio, kind, goal_delta, rtol, max_boxes, falsifier_starts) -> dict:
    """Return the :func:`gain_bound` options shared by the points of a curve."""
    return dict(theta_hi=float(theta_hi), speed_ratio=tuple(speed_ratio), kind=kind, goal_delta=goal_delta, rtol=rtol,
                max_boxes=max_boxes, falsifier_starts=falsifier_starts)


def gain_curve_delta(cell, deltas, *, theta_lo: float, theta_hi: float = np.pi / 2, speed_ratio=(0.5, 2.0),
                     kind: str = "gradient", goal_delta: float | None = None, rtol: float = 0.05,
                     max_boxes: int = DEFAULT_MAX_BOXES, falsifier_starts: int = 12, rate_tol: float = 0.25,
                     fit_points: int = 3) -> GainCurve:
    r"""``K_min(delta)`` for shrinking vertex neighbourhoods, with the growth rate.

    Parameters
    ----------
    cell : potnav.cell.Cell
    deltas : array_like, shape (m,)
        Positive radii, ``m >= 2``.
    theta_lo : float, keyword-only
        Lower end of the orientation range (fixed along the curve).
    theta_hi, speed_ratio, kind, goal_delta, rtol, max_boxes, falsifier_starts : keyword-only
        The domain and the search of every point, as in :func:`gain_bound`.
    rate_tol : float, keyword-only
        A fitted rate above this (with ``K_found`` increasing) reports unbounded growth.
    fit_points : int, keyword-only
        Number of smallest values used in the log-log fit.

    Returns
    -------
    GainCurve

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> c = gain_curve_delta(cell, [0.35, 0.3], theta_lo=0.5, theta_hi=1.0, speed_ratio=(1.0, 1.0),
    ...                      rtol=0.3, falsifier_starts=1)
    >>> c.K_min.shape, bool(c.K_min[1] > c.K_min[0])
    ((2,), True)
    """
    base = _search_options(theta_hi, speed_ratio, kind, goal_delta, rtol, max_boxes, falsifier_starts)
    return _curve(cell, "delta", deltas, {**base, "theta_lo": float(theta_lo)}, rate_tol, fit_points)


def gain_curve_theta(cell, theta_los, *, delta: float, theta_hi: float = np.pi / 2, speed_ratio=(0.5, 2.0),
                     kind: str = "gradient", goal_delta: float | None = None, rtol: float = 0.05,
                     max_boxes: int = DEFAULT_MAX_BOXES, falsifier_starts: int = 12, rate_tol: float = 0.25,
                     fit_points: int = 3) -> GainCurve:
    r"""``K_min(theta_lo)`` for a shrinking orientation bound, with the growth rate.

    The reduction predicts rate 1 (:math:`K \sim 1/\vartheta_{lo}`) unless the speed range
    is ``{1}`` or the flow lines are straight.

    Parameters
    ----------
    cell : potnav.cell.Cell
    theta_los : array_like, shape (m,)
        Positive lower ends of the orientation range, ``m >= 2``.
    delta : float, keyword-only
        Radius of the excluded vertex neighbourhoods (fixed along the curve).
    theta_hi, speed_ratio, kind, goal_delta, rtol, max_boxes, falsifier_starts : keyword-only
        As :func:`gain_curve_delta`.
    rate_tol, fit_points : keyword-only
        As :func:`gain_curve_delta`.

    Returns
    -------
    GainCurve

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> c = gain_curve_theta(cell, [0.2, 0.1], delta=0.35, theta_hi=0.8, speed_ratio=(0.5, 2.0),
    ...                      rtol=0.3, falsifier_starts=1)
    >>> c.unbounded, bool(0.5 < c.rate < 1.5)
    (True, True)
    """
    base = _search_options(theta_hi, speed_ratio, kind, goal_delta, rtol, max_boxes, falsifier_starts)
    return _curve(cell, "theta_lo", theta_los, {**base, "delta": float(delta)}, rate_tol, fit_points)


# ------------------------------------------------------------------- heat map
@dataclass(frozen=True)
class GainMap:
    r"""Pointwise required gain :math:`\max_{\vartheta, s, \sigma} A/B` on a grid (an estimate).

    Attributes
    ----------
    x, y : numpy.ndarray, shape (nx,), (ny,)
    K : numpy.ndarray, shape (ny, nx)
        ``nan`` outside ``Omega``.
    label : str
        ``"estimate"``: sampled over ``theta``; exact over ``s`` and ``sigma``.
    """

    x: np.ndarray
    y: np.ndarray
    K: np.ndarray
    label: str = "estimate"

    def __post_init__(self):
        """Validate and normalise the fields."""
        for n in ("x", "y", "K"):
            a = np.array(getattr(self, n), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, n, a)


def required_gain_map(
    cell,
    *,
    delta: float,
    theta_lo: float,
    theta_hi: float = np.pi / 2,
    speed_ratio=(0.5, 2.0),
    kind: str = "gradient",
    goal_delta: float | None = None,
    n: int = 64,
    n_theta: int = 48,
) -> GainMap:
    r"""Return the required gain at each grid point of the cell (sampled over theta; an estimate).

    Parameters
    ----------
    cell : potnav.cell.Cell
    delta, theta_lo, theta_hi, speed_ratio, kind, goal_delta : keyword-only
        The domain, as :func:`gain_bound`.
    n : int, keyword-only
        Grid points per axis.
    n_theta : int, keyword-only
        Geometric samples of the orientation range.

    Returns
    -------
    GainMap

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> m = required_gain_map(cell, delta=0.1, theta_lo=0.2, n=8, n_theta=4)
    >>> m.K.shape, m.label
    ((8, 8), 'estimate')
    """
    delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta = check_domain(cell, delta, theta_lo, theta_hi, speed_ratio,
                                                                      kind, goal_delta)
    lo_v, hi_v = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    xs = np.linspace(lo_v[0], hi_v[0], n)
    ys = np.linspace(lo_v[1], hi_v[1], n)
    q = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1).reshape(-1, 2)
    ok = omega_contains(cell, q, delta=delta, goal_delta=goal_delta)
    K = np.full(q.shape[0], np.nan)
    if np.any(ok):
        with np.errstate(all="ignore"):
            X, DX = cell.field_and_jacobian(q[ok], kind=kind)
            M = reduced_frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1])
        M = tuple(np.broadcast_to(np.asarray(m, dtype=float), (ok.sum(),))[:, None] for m in M)
        th = np.geomspace(theta_lo, theta_hi, n_theta)[None, :] if theta_hi > theta_lo else np.array([[theta_lo]])
        c, sn = np.cos(th), np.sin(th)
        best = np.full(ok.sum(), -np.inf)
        for sigma in (1.0, -1.0):
            P, Q = pq_coefficients(M, c, sn, c / sn, sigma)
            P, Q = np.broadcast_arrays(P, Q)
            val, _ = quad_argmax(P.ravel(), Q.ravel(), s_lo, s_hi)
            best = np.maximum(best, val.reshape(P.shape).max(axis=1))
        K[ok] = np.where(np.isfinite(best), best, np.nan)  # -inf: no state (a zero of the field)
    return GainMap(xs, ys, K.reshape(n, n))
