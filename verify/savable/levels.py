r"""Sublevel sets certified by SOS (the S-procedure): the largest :math:`\{V \le \gamma\}` on which :math:`\dot V < 0`.

Built on :mod:`verify.savable.sos` (monomials, Gram maps, the recheck and the solve); the same
certificate rules hold: a solver status other than ``"optimal"`` never certifies a level, and
every level is rechecked without the solver.  Notation as there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from verify.savable.sos import gram_map, monomial_index, monomials, poly_vector, recheck_gram, solve_problem

__all__ = ["LevelResult", "lyapunov_level"]


@dataclass(frozen=True)
class LevelResult:
    r"""Outcome of :func:`lyapunov_level`.

    Attributes
    ----------
    gamma : float
        Largest certified level (``0`` if none): :math:`\{V \le \gamma\}` lies in the region
        where :math:`\dot V \le -\varepsilon\|x\|^2`.
    gamma_upper : float
        Smallest level tried that was not certified (bisection bracket).
    n_solves : int
    statuses : tuple of str
        Solver status of every bisection step.
    seconds : float
    """

    gamma: float
    gamma_upper: float
    n_solves: int
    statuses: tuple
    seconds: float


def lyapunov_level(V: dict, Vdot: dict, *, nvars: int, multiplier_degree: int = 2,
                   eps: float = 1e-3, gamma_max: float = 10.0, gamma_tol: float = 1e-3,
                   solver: str = "CLARABEL", eig_tol: float = 1e-7, res_tol: float = 1e-6) -> LevelResult:
    r"""Largest sublevel set :math:`\{V \le \gamma\}` on which :math:`\dot V` is negative (S-procedure).

    For a fixed :math:`\gamma` the certificate is: :math:`s` SOS (degree ``multiplier_degree``)
    and

    .. math:: -\dot V - \varepsilon\|x\|^2 - s\,(\gamma - V) \quad \text{SOS},

    so that :math:`\dot V \le -\varepsilon\|x\|^2 < 0` wherever :math:`0 < V \le \gamma`.  The
    level is found by bisection on :math:`\gamma \in [0, \gamma_{\max}]`; only rechecked
    optimal solutions count.

    Parameters
    ----------
    V : dict
        ``{exponent tuple: coefficient}`` of the Lyapunov candidate.
    Vdot : dict
        ``{exponent tuple: coefficient}`` of its derivative along the flow.
    nvars : int, keyword-only
        Number of variables.
    multiplier_degree : int, keyword-only
        Degree of the SOS multiplier ``s``.
    eps : float, keyword-only
        Margin: :math:`\dot V \le -\varepsilon\|x\|^2` is certified.
    gamma_max : float, keyword-only
        Upper end of the bisection on :math:`\gamma`.
    gamma_tol : float, keyword-only
        Bisection stops when the bracket is narrower.
    solver, eig_tol, res_tol : keyword-only
        The CVXPY solver and the recheck tolerances of every level, as for
        :func:`verify.savable.sos.sos_feasible`.

    Examples
    --------
    >>> # xdot = -x + x^3, V = x^2: Vdot = -2x^2 + 2x^4; the region of attraction is (-1, 1)
    >>> r = lyapunov_level({(2,): 1.0}, {(2,): -2.0, (4,): 2.0}, nvars=1, gamma_max=4.0)
    >>> bool(0.99 < r.gamma <= 1.0)
    True
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    degs = [sum(e) for e in list(V) + list(Vdot)]
    deg = max(max(degs), max(sum(e) for e in V) + multiplier_degree)
    deg += deg % 2
    E = monomials(nvars, deg)
    z = monomials(nvars, deg // 2)
    zs = monomials(nvars, multiplier_degree // 2)
    A = gram_map(z, E)
    As = gram_map(zs, monomials(nvars, multiplier_degree))
    Es = monomials(nvars, multiplier_degree)
    gamma_p = cp.Parameter(nonneg=True)
    Qs = cp.Variable((len(zs), len(zs)), symmetric=True)
    Q = cp.Variable((len(z), len(z)), symmetric=True)
    s_coef = As @ cp.vec(Qs, order="F")  # coefficients of s over Es
    # coef of s * V and s over E, linear in s_coef
    idx = monomial_index(E)
    SV = np.zeros((len(E), len(Es)))
    S1 = np.zeros((len(E), len(Es)))
    for j, es in enumerate(Es):
        S1[idx[tuple(int(v) for v in es)], j] = 1.0
        for ev, cv in V.items():
            SV[idx[tuple(int(a) + int(b) for a, b in zip(es, ev))], j] += float(cv)
    sq = {tuple(2 * int(i == k) for i in range(nvars)): 1.0 for k in range(nvars)}
    base = -poly_vector(Vdot, E) - eps * poly_vector(sq, E)
    target = base - gamma_p * (S1 @ s_coef) + SV @ s_coef
    prob = cp.Problem(cp.Minimize(0), [Q >> 0, Qs >> 0, A @ cp.vec(Q, order="F") == target])
    lo, hi = 0.0, float(gamma_max)
    statuses = []
    while hi - lo > gamma_tol:
        mid = 0.5 * (lo + hi)
        gamma_p.value = mid
        status, _ = solve_problem(prob, solver=solver)
        statuses.append(status)
        ok = False
        if status == "optimal" and Q.value is not None and Qs.value is not None:
            sc = As @ (0.5 * (Qs.value + Qs.value.T)).reshape(-1)
            tv = base - mid * (S1 @ sc) + SV @ sc
            me, res = recheck_gram(Q.value, tv, A)
            me_s = float(np.linalg.eigvalsh(0.5 * (Qs.value + Qs.value.T))[0])
            ok = me >= -eig_tol and res <= res_tol and me_s >= -eig_tol
        if ok:
            lo = mid
        else:
            hi = mid
    return LevelResult(lo, hi, len(statuses), tuple(statuses), time.perf_counter() - t0)
