r"""SOS inner estimates of the savable set of one cell (MATH §6) and their validation on fresh samples.

:func:`fit_savable_sos` fits the polynomial ``p`` of :math:`\{p(z) \ge 0\}` to labelled samples
(:class:`SOSEstimate`); :func:`validate_estimate` estimates its savability on fresh samples with a
Clopper-Pearson bound (:class:`Validation`).  :func:`verify.savable.estimate.estimate_savable`
runs both.  Notation as in :mod:`verify.savable.estimate`.

SOS inner estimate (MATH §6)
----------------------------
With the coefficients of ``p`` as variables: :math:`g_i - p` SOS for every face line ``i``
and :math:`g_V - p` SOS (so :math:`p \le g_i` everywhere and :math:`\{p \ge 0\}` lies in the
cell and the speed disk -- *containment is proven*, up to the recheck tolerances);
:math:`p(z_j) \le -m` at unsavable samples; maximise :math:`\sum_j \min(p(z_j), 0)` over
savable samples.  The dynamics enter only through the labels, so savability of
:math:`\{p \ge 0\}` is *estimated*, on fresh samples, with a Clopper-Pearson bound.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_real, readonly
from potnav.errors import InputError
from potnav.save import braking_margin
from verify.savable.labels import (
    clopper_pearson_upper,
    label_closed_form,
    sample_states,
)
from verify.savable.sos import (
    gram_map,
    monomial_values,
    monomials,
    recheck_gram,
    solve_problem,
)

__all__ = ["SOSEstimate", "Validation", "fit_savable_sos", "validate_estimate"]

log = logging.getLogger(__name__)


def _frame(cell, V_max):
    v = np.asarray(cell.vertices, dtype=float)
    c = v.mean(axis=0)
    ell = 0.5 * float(np.ptp(v, axis=0).max())
    return c, ell, float(V_max)


def _normalise(q, qdot, frame):
    c, ell, V = frame
    return np.concatenate([(np.asarray(q) - c) / ell, np.asarray(qdot) / V], axis=-1)


@dataclass(frozen=True)
class SOSEstimate:
    r"""Inner estimate :math:`\{p \ge 0\}` of a savable set from :func:`fit_savable_sos`.

    Attributes
    ----------
    status : str
        ``"certified"`` (solver optimal and every Gram recheck passed: containment in the
        cell and the speed disk holds within the tolerances), ``"uncertified"`` (optimal,
        a recheck failed) or ``"failed"`` (solver status not ``"optimal"``; never a
        certificate).
    solver, solver_status : str
    degree : int
    exponents : ndarray (M, 4) int
    coefficients : ndarray (M,) or None
        Of ``p`` in the normalised variables ``z`` (read-only).
    center, scale, V_max : ndarray (2,), float, float
        The normalisation :math:`z = ((q - c)/\ell, \dot q/V_{\max})`.
    min_eigs, residuals : ndarray (L + 1,)
        Per SOS constraint (face lines, then the speed disk): smallest Gram eigenvalue and
        coefficient residual (``nan`` without a solution).
    eig_tol, res_tol, margin : float
    n_savable, n_unsavable : int
        Training samples.
    seconds : float
        Time in the solver.
    level : float
        The estimate is :math:`\{p \ge \mathrm{level}\}` (``0``, or a level calibrated on
        held-out samples by :func:`estimate_savable`; a higher level only shrinks the set,
        so containment stays proven).
    grams : tuple of ndarray (N, N)
        The Gram matrix of every SOS constraint (empty without a solution).
    targets : ndarray (L + 1, M) or None
        The polynomials ``g_k`` over ``exponents`` (``g_k - p = z^T Q_k z`` up to the residuals).
    """

    status: str
    solver: str
    solver_status: str
    degree: int
    exponents: np.ndarray
    coefficients: np.ndarray | None
    center: np.ndarray
    scale: float
    V_max: float
    min_eigs: np.ndarray
    residuals: np.ndarray
    eig_tol: float
    res_tol: float
    margin: float
    n_savable: int
    n_unsavable: int
    seconds: float
    level: float = 0.0
    grams: tuple = ()
    targets: np.ndarray | None = None

    @property
    def certified(self) -> bool:
        """Whether containment is certified (solver optimal and rechecks passed)."""
        return self.status == "certified"

    def value(self, q, qdot) -> np.ndarray:
        """:math:`p` at states ``(q, qdot)`` ``(..., 2)`` each; ``(...,)`` (``nan`` without a solution).

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions, map units.
        qdot : array_like, shape (..., 2)
            Velocities, map units/s.
        """
        z = _normalise(q, qdot, (self.center, self.scale, self.V_max))
        if self.coefficients is None:
            return np.full(z.shape[:-1], np.nan)
        return monomial_values(self.exponents, z) @ self.coefficients

    def contains(self, q, qdot) -> np.ndarray:
        r"""Membership in :math:`\{p \ge \mathrm{level}\}`, ``(...,)`` bool (``False`` if uncertified).

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions, map units.
        qdot : array_like, shape (..., 2)
            Velocities, map units/s.
        """
        val = self.value(q, qdot)
        return (val >= max(self.level, 0.0)) & self.certified


def fit_savable_sos(cell, q, qdot, labels, *, V_max: float, degree: int = 4, margin: float = 1e-2,
                    solver: str = "CLARABEL", eig_tol: float = 1e-7, res_tol: float = 1e-6,
                    solver_options: dict | None = None) -> SOSEstimate:
    r"""Return the SOS program of MATH §6 (module notes) for labelled samples.

    Parameters
    ----------
    cell : Cell
    q, qdot : array_like (M, 2)
        Training states.
    labels : array_like (M,) bool
        Savable or not.
    V_max : float, keyword-only
    degree : int, keyword-only
        Even degree of ``p`` (2, 4, 6).
    margin : float, keyword-only
        ``m``: :math:`p \le -m` at unsavable samples (normalised units).
    solver : {"CLARABEL", "SCS"}, keyword-only
    eig_tol, res_tol : float, keyword-only
        Recheck tolerances (:func:`verify.savable.sos.recheck_gram`).
    solver_options : dict, optional, keyword-only
        Passed to the solver (e.g. ``{"max_iters": 100}`` for SCS).

    Returns
    -------
    SOSEstimate

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q, v = sample_states(cell, 60, V_max=1.0, rng=np.random.default_rng(1))
    >>> est = fit_savable_sos(cell, q, v, label_closed_form(cell, q, v, U_max=1.0), V_max=1.0, degree=2)
    >>> est.status, bool(est.residuals.max() <= est.res_tol)
    ('certified', True)
    """
    import cvxpy as cp

    if degree < 2 or degree % 2:
        raise InputError(f"degree must be even and >= 2, got {degree}")
    V = as_real(V_max, name="V_max", positive=True)
    frame = _frame(cell, V)
    c0, ell, _ = frame
    labels = np.asarray(labels, dtype=bool).reshape(-1)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    z = _normalise(q, np.asarray(qdot, dtype=float).reshape(-1, 2), frame)
    if len(z) != len(labels):
        raise InputError(f"{len(z)} states but {len(labels)} labels")
    E = monomials(4, degree)
    basis = monomials(4, degree // 2)
    A = gram_map(basis, E)
    idx = {tuple(e): i for i, e in enumerate(E.tolist())}
    # face functions g_i(z) = n_i . (c0 + ell x) / ell - o_i / ell
    n = np.asarray(cell.normals, dtype=float)
    o = np.asarray(cell.offsets, dtype=float)
    targets = []
    for k in range(len(o)):
        g = np.zeros(len(E))
        g[idx[(0, 0, 0, 0)]] = (n[k] @ c0 - o[k]) / ell
        g[idx[(1, 0, 0, 0)]] = n[k, 0]
        g[idx[(0, 1, 0, 0)]] = n[k, 1]
        targets.append(g)
    g = np.zeros(len(E))
    g[idx[(0, 0, 0, 0)]] = 1.0
    g[idx[(0, 0, 2, 0)]] = -1.0
    g[idx[(0, 0, 0, 2)]] = -1.0
    targets.append(g)
    pc = cp.Variable(len(E))
    Qs = [cp.Variable((len(basis), len(basis)), symmetric=True) for _ in targets]
    cons = []
    for Qk, gk in zip(Qs, targets):
        cons += [Qk >> 0, A @ cp.vec(Qk, order="F") == gk - pc]
    Phi = monomial_values(E, z)
    if (~labels).any():
        cons.append(Phi[~labels] @ pc <= -float(margin))
    obj = cp.sum(cp.minimum(Phi[labels] @ pc, 0)) if labels.any() else cp.Constant(0.0)
    prob = cp.Problem(cp.Maximize(obj), cons)
    status, secs = solve_problem(prob, solver=solver, solver_options=solver_options)
    L1 = len(targets)
    me = np.full(L1, np.nan)
    rs = np.full(L1, np.nan)
    coef, grams = None, ()
    if status == "optimal" and pc.value is not None:
        coef = np.array(pc.value, dtype=float)
        grams = tuple(readonly(0.5 * (Qk.value + Qk.value.T)) for Qk in Qs if Qk.value is not None)
        for k, (Qk, gk) in enumerate(zip(Qs, targets)):
            me[k], rs[k] = recheck_gram(Qk.value if Qk.value is not None else np.full((1, 1), np.nan),
                                        gk - coef, A)
        ok = bool(np.all(me >= -eig_tol) and np.all(rs <= res_tol))
        st = "certified" if ok else "uncertified"
    else:
        st = "failed"
    log.info("SOS degree %d: solver %s status %s in %.2f s", degree, solver, status, secs)
    return SOSEstimate(
        status=st, solver=solver, solver_status=status, degree=int(degree), exponents=E,
        coefficients=None if coef is None else readonly(coef), center=readonly(c0), scale=ell,
        V_max=V, min_eigs=readonly(me), residuals=readonly(rs), eig_tol=float(eig_tol),
        res_tol=float(res_tol), margin=float(margin), n_savable=int(labels.sum()),
        n_unsavable=int((~labels).sum()), seconds=secs,
        grams=grams if coef is not None and len(grams) == L1 else (), targets=readonly(np.array(targets)),
    )


@dataclass(frozen=True)
class Validation:
    r"""Fresh-sample validation of an inner estimate.

    Attributes
    ----------
    n : int
        Fresh samples.
    n_inside : int
        Samples in :math:`\{p \ge 0\}`.
    false_positives : int
        Samples inside labelled unsavable.
    fp_rate, fp_upper : float
        ``false_positives / n_inside`` and its Clopper-Pearson upper bound at ``confidence``.
    coverage : float
        Fraction of the savable samples inside.
    coverage_braking : float
        Fraction of the samples in the MATH §5 braking set ``B`` inside.
    confidence : float
    counterexample : tuple or None
        ``(q, qdot)`` of one false positive.
    """

    n: int
    n_inside: int
    false_positives: int
    fp_rate: float
    fp_upper: float
    coverage: float
    coverage_braking: float
    confidence: float
    counterexample: tuple | None


def validate_estimate(est: SOSEstimate, cell, *, U_max: float, n: int, rng: np.random.Generator,
                      confidence: float = 0.99, labeller=None) -> Validation:
    """Check an estimate on ``n`` fresh samples (labels from ``labeller``, default closed form).

    ``labeller(cell, q, qdot, U_max=...)`` returns savable labels (e.g.
    :func:`label_by_simulation` for other Save policies).

    Parameters
    ----------
    est : SOSEstimate
        The estimate to validate.
    cell : potnav.cell.Cell
        Its cell.
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.
    n : int, keyword-only
        Number of fresh samples.
    rng : numpy.random.Generator, keyword-only
        Source of the samples.
    confidence : float, keyword-only
        Confidence level of the Clopper-Pearson bound, in (0, 1).
    labeller : callable, optional, keyword-only
        ``labeller(cell, q, qdot, U_max=...)`` -> bool labels; default
        :func:`verify.savable.labels.label_closed_form`.
    """
    labeller = label_closed_form if labeller is None else labeller
    q, v = sample_states(cell, n, V_max=est.V_max, rng=rng)
    lab = np.asarray(labeller(cell, q, v, U_max=U_max), dtype=bool)
    inside = est.contains(q, v)
    fp = inside & ~lab
    nin, nfp = int(inside.sum()), int(fp.sum())
    B = braking_margin(cell, q, v, U_max=U_max) >= 0
    cex = None
    if nfp:
        j = int(np.flatnonzero(fp)[0])
        cex = (q[j].tolist(), v[j].tolist())
    return Validation(
        n=int(n), n_inside=nin, false_positives=nfp, fp_rate=nfp / nin if nin else 0.0,
        fp_upper=clopper_pearson_upper(nfp, nin, confidence=confidence),
        coverage=float(inside[lab].mean()) if lab.any() else 0.0,
        coverage_braking=float(inside[B].mean()) if B.any() else 0.0,
        confidence=float(confidence), counterexample=cex,
    )
