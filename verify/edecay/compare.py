r"""The velocity-error route beside the orientation route: sampled states and the fraction each certifies.

Notation as in :mod:`verify.edecay.certificate`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from verify.edecay.certificate import EDecayCertificate
from verify.result import plain

__all__ = ['compare_routes', 'sample_states']


# ------------------------------------------------------------------ comparison
def sample_states(cell, n: int, *, speed_ratio=(0.25, 4.0), seed: int = 0) -> tuple[np.ndarray, np.ndarray, dict]:
    r"""Random states: ``q`` uniform in the cell, :math:`\dot q = s|X|R(\sigma\vartheta)\hat X`.

    :math:`\vartheta` uniform in :math:`[0, \pi]`, :math:`\sigma = \pm1`, ``s`` log-uniform in
    ``speed_ratio``; ``X`` is the gradient field.

    Parameters
    ----------
    cell : potnav.cell.Cell
    n : int
    speed_ratio : (float, float), keyword-only
    seed : int, keyword-only

    Returns
    -------
    q, qdot : numpy.ndarray, shape (n, 2)
    params : dict
        ``theta`` (unsigned, radians) and ``s``, arrays ``(n,)``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q, qd, p = sample_states(cell, 5)
    >>> q.shape, qd.shape, bool(np.all(cell.contains(q)))
    ((5, 2), (5, 2), True)
    """
    s_lo, s_hi = (float(x) for x in speed_ratio)
    if not 0 < s_lo <= s_hi < np.inf:
        raise InputError(f"need 0 < speed_ratio lo <= hi < inf, got {speed_ratio!r}")
    rng = np.random.default_rng(seed)
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    q = np.zeros((0, 2))
    while q.shape[0] < n:
        p = rng.uniform(lo, hi, size=(2 * n + 16, 2))
        q = np.concatenate([q, p[np.all(cell.distances(p) > 0, axis=-1)]])
    q = q[:n]
    theta = rng.uniform(0.0, np.pi, n)
    ang = theta * rng.choice([-1.0, 1.0], n)
    s = np.exp(rng.uniform(np.log(s_lo), np.log(s_hi), n))
    with np.errstate(all="ignore"):
        X = cell.field(q, kind="gradient")
    ca, sa = np.cos(ang), np.sin(ang)
    qd = s[:, None] * np.stack([ca * X[:, 0] - sa * X[:, 1], sa * X[:, 0] + ca * X[:, 1]], axis=-1)
    return q, qd, {"theta": theta, "s": s}


def compare_routes(cert: EDecayCertificate, *, K_values, gain=None, n_states: int = 2000,
                   speed_ratio=(0.25, 4.0), seed: int = 0) -> dict:
    r"""Fractions of random states certified by (a), (b), (b) after :math:`t^*`, and the orientation route.

    The orientation route (:func:`verify.gain.bound.gain_bound`, Lemma 3.3) certifies a state
    when it lies in ``Omega`` (``delta`` from every vertex, orientation in
    ``[theta_lo, theta_hi]``, speed ratio in range) and ``K > K_min``: then
    :math:`\eta_u` decreases, hence :math:`\dot q^TX > 0`, *while the state stays in
    Omega*; invariance of ``Omega`` is not proven (a state whose orientation drops below
    ``theta_lo`` or whose speed ratio leaves the range leaves ``Omega``).  The fractions are
    estimates over ``n_states`` samples (standard error at most :math:`0.5/\sqrt n`).

    Parameters
    ----------
    cert : EDecayCertificate
    K_values : sequence of float
        Positive gains.
    gain : verify.gain.bound.GainBound or None, keyword-only
        The orientation-route certificate of the same cell (gradient field); ``None``
        leaves that column out.
    n_states : int, keyword-only
    speed_ratio : (float, float), keyword-only
        Sampled range of :math:`|\dot q|/|X|` (see :func:`sample_states`).
    seed : int, keyword-only

    Returns
    -------
    dict
        ``states`` (how they were sampled), ``rows`` (one per ``K``: ``K``, ``exit``,
        ``aligned``, ``aligned_after``, ``exit_time_median``, ``orientation``, ``K_min``,
        and with ``gain`` also ``exit_and_orientation``, ``in_omega``,
        ``exit_given_omega``, ``aligned_given_omega``), ``notes``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> from verify.edecay.certificate import edecay_certificate
    >>> cert = edecay_certificate(cell, levels=4, rtol=0.3, falsifier_starts=0)
    >>> out = compare_routes(cert, K_values=[1.0, 10.0], n_states=200)
    >>> [r["exit"] <= s["exit"] for r, s in zip(out["rows"], out["rows"][1:])]
    [True]
    """
    K_values = [as_real(k, name="K", positive=True) for k in K_values]
    cell = cert.cell
    q, qd, p = sample_states(cell, int(n_states), speed_ratio=speed_ratio, seed=seed)
    aligned = cert.certified_aligned(q, qd)
    in_omega = None
    if gain is not None:
        from verify.gain.domain import omega_contains

        dom = gain.domain
        s_lo, s_hi = dom["speed_ratio"]
        in_omega = (omega_contains(cell, q, delta=dom["delta"]) & (p["theta"] >= dom["theta_lo"])
                    & (p["theta"] <= dom["theta_hi"]) & (p["s"] >= s_lo) & (p["s"] <= s_hi))
    rows = []
    for K in K_values:
        ex = cert.certified_exit(q, qd, K=K)
        ts = cert.alignment_time(q, qd, K=K)
        T = cert.exit_time_bound(q, qd, K=K)
        row = {"K": K, "exit": float(ex.mean()), "aligned": float(aligned.mean()),
               "aligned_after": float(np.isfinite(ts).mean()),
               "exit_time_median": float(np.median(T[np.isfinite(T)])) if np.any(np.isfinite(T)) else math.inf,
               "orientation": None, "K_min": None}
        if in_omega is not None:
            row["K_min"] = gain.K_min
            row["orientation"] = float((in_omega & (K > gain.K_min)).mean())
            row["exit_and_orientation"] = float((in_omega & (K > gain.K_min) & ex).mean())
            n_om = max(int(in_omega.sum()), 1)  # the same states, restricted to Omega
            row["in_omega"] = float(in_omega.mean())
            row["exit_given_omega"] = float((in_omega & ex).sum() / n_om)
            row["aligned_given_omega"] = float((in_omega & aligned).sum() / n_om)
        rows.append(row)
    return plain({
        "states": {"n": int(n_states), "seed": seed, "q": "uniform in the cell", "theta": "uniform [0, pi], both signs",
                   "speed_ratio": list(speed_ratio), "speed": "log-uniform"},
        "rows": rows,
        "notes": ["fractions are sample estimates (standard error <= 0.5/sqrt(n))",
                  "aligned (b) holds for every K >= 0; exit (a) and aligned_after depend on K",
                  "orientation: state in Omega and K > K_min; proves eta_u decreasing only while the state "
                  "stays in Omega (invariance of Omega is not proven)"],
    })
