r"""Savable sets under speed and acceleration limits: labels, SOS inner estimates, hand-offs.

MATH.md §5-6 and paper §III-D.  States are ``(q, qdot)``; ``q`` in a convex cell, the speed
at most :math:`V_{\max}`, and the Save policy brakes with :math:`\|u\| \le U_{\max}`.

Notation
--------
==============  ===========================================================================
symbol          meaning
==============  ===========================================================================
``U_max``       acceleration limit
``V_max``       speed limit; states are sampled in the cell times the speed disk
``z``           normalised state :math:`((q - c)/\ell, \dot q/V_{\max})`, 4 variables;
                ``c`` the cell's vertex mean, :math:`\ell` half its largest extent
``p``           the polynomial of the inner estimate :math:`\{p(z) \ge 0\}`, degree ``d``
``g_i``         face function :math:`d_i(q)/\ell` (affine) of supporting line ``i``; also
                :math:`g_{V} = 1 - \|\dot q\|^2/V_{\max}^2`
``Q``           Gram matrix of an SOS constraint (:mod:`verify.sos`)
``m``           margin: :math:`p \le -m` at the unsavable samples
``e``           velocity error :math:`\dot q - X(q)` (goal policy)
``rank``        highest domain of a target cell holding an exit state (:data:`DOMAINS`:
                ``-1`` none, ``0`` save, ``1`` intermediate, ``2`` nominal)
``K``           gain of the nominal policy :math:`u = K(X - \dot q) + DX\,\dot q` (eq. 3)
==============  ===========================================================================

Labels
------
*Savable* means: the braking path never crosses an inlet face before it stops; leaving
through the outlet face first counts as savable (the state is then in the next cell, and
the hand-off check covers it).  Labels come either from the closed form
(:func:`potnav.save.braking_outcome`: the path is a straight segment, the exact oracle) or
from a batched numerical simulation through :func:`potnav.simulate.simulate` with the Save
policy object (the general method, for policies without a closed form).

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
import math
import time
from dataclasses import dataclass, replace

import numpy as np
import shapely
from scipy.stats import beta as beta_dist

from potnav.arrays import as_real, readonly
from potnav.errors import InputError
from potnav.save import INLET, SavePolicy, braking_margin, braking_outcome, inlet_lines, nominal_limits
from verify.result import CheckResult
from verify.sos import gram_map, monomial_values, monomials, recheck_gram, solve_problem

__all__ = [
    "clopper_pearson_upper",
    "sample_states",
    "label_closed_form",
    "label_by_simulation",
    "SOSEstimate",
    "fit_savable_sos",
    "Validation",
    "validate_estimate",
    "SavableReport",
    "estimate_savable",
    "slice_headings",
    "savable_slices",
    "DOMAINS",
    "handoff_domains",
    "check_handoffs",
    "goal_safe_error",
]

log = logging.getLogger(__name__)


def clopper_pearson_upper(k: int, n: int, *, confidence: float = 0.99) -> float:
    r"""One-sided Clopper-Pearson upper bound on a rate from ``k`` events in ``n`` trials.

    Examples
    --------
    >>> round(clopper_pearson_upper(0, 1000, confidence=0.99), 5)   # about -ln(0.01)/n
    0.00459
    >>> clopper_pearson_upper(0, 0)
    1.0
    """
    if n <= 0:
        return 1.0
    if k >= n:
        return 1.0
    return float(beta_dist.ppf(confidence, k + 1, n - k))


def sample_states(cell, n: int, *, V_max: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    r"""``n`` states uniform in the cell times the speed disk :math:`\|\dot q\| \le V_{\max}`.

    Positions: a triangle fan on the (convex) cell, triangles chosen by area, then uniform
    barycentric coordinates.  Velocities: uniform in the disk.

    Returns
    -------
    q, qdot : ndarray (n, 2)

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q, v = sample_states(cell, 100, V_max=2.0, rng=np.random.default_rng(0))
    >>> bool(cell.contains(q).all() and (np.hypot(*v.T) <= 2.0).all())
    True
    """
    V = as_real(V_max, name="V_max", positive=True)
    v = np.asarray(cell.vertices, dtype=float)
    a, b, c = v[0], v[1:-1], v[2:]
    area = 0.5 * np.abs((b[:, 0] - a[0]) * (c[:, 1] - a[1]) - (b[:, 1] - a[1]) * (c[:, 0] - a[0]))
    k = rng.choice(len(area), size=n, p=area / area.sum())
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    q = (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b[k] + (r1 * r2)[:, None] * c[k]
    rad = V * np.sqrt(rng.random(n))
    th = 2 * np.pi * rng.random(n)
    return q, np.stack([rad * np.cos(th), rad * np.sin(th)], axis=-1)


def label_closed_form(cell, q, qdot, *, U_max: float) -> np.ndarray:
    """Exact braking labels (savable, outlet allowed), ``(...,)`` bool.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> label_closed_form(cell, [[0.5, 0.5]] * 2, [[0, 5.0], [5.0, 0]], U_max=1.0).tolist()
    [True, False]
    """
    return braking_outcome(cell, q, qdot, U_max=U_max) != INLET


def _sim_deployment(cell):
    """The cell plus a triangle glued on its outlet (on face 0 for the goal cell).

    Returns the deployment, the index of ``cell`` in it, and whether leaving into the
    triangle is allowed (the outlet).
    """
    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace

    v = np.asarray(cell.vertices, dtype=float)
    face = 0 if cell.outlet is None else int(cell.outlet)
    a, b = v[face], v[(face + 1) % len(v)]
    e = b - a
    apex = 0.5 * (a + b) + np.array([e[1], -e[0]])
    tri = np.array([b, a, apex])
    geom = shapely.union_all([shapely.Polygon(v), shapely.Polygon(tri)])
    fs = FreeSpace(geom, cells=(v, tri))
    dep = deploy(fs, tri.mean(axis=0), method="given")
    inside = v.mean(axis=0)
    ci = int(dep.locate(inside))
    return dep, ci, cell.outlet is not None


@dataclass(frozen=True, eq=False)
class _OnCell:
    """Run ``policy`` with the caller's ``cell`` in place of its copy ``twin`` in the deployment."""

    policy: object
    cell: object
    twin: object

    @property
    def order(self) -> int:
        return self.policy.order

    def rhs(self, cell, y):
        return self.policy.rhs(self.cell if cell is self.twin else cell, y)


def label_by_simulation(cell, q, qdot, *, U_max: float, policy=None, rest_speed: float | None = None,
                        rtol: float = 1e-9, atol: float = 1e-12, t_extra: float = 30.0) -> np.ndarray:
    r"""Savability labels by batched numerical simulation (:func:`potnav.simulate.simulate`).

    The cell is embedded in a two-cell deployment (a triangle glued on the outlet).  A
    trajectory is savable when it stays in the cell until the time limit (it stopped), or
    when its first cell change is into the triangle through the outlet (goal cell: the
    triangle is glued on face 0, an inlet face, so that is unsavable).

    Parameters
    ----------
    cell : Cell
    q, qdot : array_like (M, 2)
        States; ``q`` strictly inside the cell.
    U_max : float, keyword-only
    policy : optional, keyword-only
        Any policy object with ``order == 2`` and ``rhs(cell, y)`` that stops the robot;
        default ``SavePolicy(U_max=U_max, rest_speed=rest_speed)``.
    rest_speed : float, optional, keyword-only
        Linear zone of the braking law, default ``1e-3`` times the largest start speed:
        the right-hand side stays Lipschitz and the path lengthens by
        :math:`\varepsilon^2/(2U_{\max})` only (:class:`potnav.save.SavePolicy`).
    rtol, atol : float, keyword-only
        Integration tolerances.
    t_extra : float, keyword-only
        The time limit is the longest braking time plus ``t_extra`` relaxation times
        :math:`\varepsilon/U_{\max}` of the linear zone.

    Returns
    -------
    ndarray (M,) bool
    """
    from potnav.simulate import simulate

    U = as_real(U_max, name="U_max", positive=True)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    qdot = np.asarray(qdot, dtype=float).reshape(-1, 2)
    vmax = float(np.max(np.hypot(*qdot.T))) if len(qdot) else 0.0
    eps = (1e-3 * vmax if vmax > 0 else 1e-6) if rest_speed is None else float(rest_speed)
    if policy is None:
        policy = SavePolicy(U_max=U, rest_speed=eps)
    dep, ci, outlet_ok = _sim_deployment(cell)
    policy = _OnCell(policy, cell, dep.cells[ci])  # the goal cell's copy has an outlet; use the original
    t_max = 1.1 * vmax / U + t_extra * eps / U + 1e-12
    res = simulate(dep, q, velocities=qdot, policy=policy, t_max=t_max, rtol=rtol, atol=atol,
                   record=False)
    first = np.array([s[1] if len(s) > 1 else -1 for s in res.cells])
    stayed = (first < 0) & (res.status == "timed_out")
    moved_out = (first >= 0) & (first != ci)
    return stayed | (moved_out & outlet_ok)


# ------------------------------------------------------------------------------- SOS estimate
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

    @property
    def certified(self) -> bool:
        """Whether containment is certified (solver optimal and rechecks passed)."""
        return self.status == "certified"

    def value(self, q, qdot) -> np.ndarray:
        """:math:`p` at states ``(q, qdot)`` ``(..., 2)`` each; ``(...,)`` (``nan`` without a solution)."""
        z = _normalise(q, qdot, (self.center, self.scale, self.V_max))
        if self.coefficients is None:
            return np.full(z.shape[:-1], np.nan)
        return monomial_values(self.exponents, z) @ self.coefficients

    def contains(self, q, qdot) -> np.ndarray:
        r"""Membership in :math:`\{p \ge \mathrm{level}\}`, ``(...,)`` bool (``False`` if uncertified)."""
        val = self.value(q, qdot)
        return (val >= max(self.level, 0.0)) & self.certified


def fit_savable_sos(cell, q, qdot, labels, *, V_max: float, degree: int = 4, margin: float = 1e-2,
                    solver: str = "CLARABEL", eig_tol: float = 1e-7, res_tol: float = 1e-6,
                    solver_options: dict | None = None) -> SOSEstimate:
    r"""The SOS program of MATH §6 (module notes) for labelled samples.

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
        Recheck tolerances (:func:`verify.sos.recheck_gram`).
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
    status, secs = solve_problem(prob, solver=solver, **(solver_options or {}))
    L1 = len(targets)
    me = np.full(L1, np.nan)
    rs = np.full(L1, np.nan)
    coef = None
    if status == "optimal" and pc.value is not None:
        coef = np.array(pc.value, dtype=float)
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


@dataclass(frozen=True)
class SavableReport:
    r"""Everything :func:`estimate_savable` measured for one cell.

    Attributes
    ----------
    estimate : SOSEstimate
    validation : Validation or None
        ``None`` unless the estimate is certified.
    savable_fraction : float
        Fraction of the training samples labelled savable (by ``label_method``, at the
        training deceleration :math:`(1 - \lambda)U_{\max}`).
    label_seconds, samples_per_second : float
        Labelling time and rate of the training samples.
    label_method : str
    exact_fraction : float
        Fraction of the training samples savable by braking at :math:`U_{\max}`, closed form
        (:func:`label_closed_form`, exact for braking).
    braking_fraction : float
        Fraction of the training samples in the MATH §5 braking set ``B`` at :math:`U_{\max}`.
    label_agreement : float
        Fraction of training labels equal to the closed-form labels at the training
        deceleration (``1`` for closed-form labels; the accuracy of simulated ones).
    U_max, label_margin : float
        The validation deceleration and the training buffer :math:`\lambda`.
    q, qdot, labels : ndarray (n_train, 2), (n_train, 2), (n_train,)
        The training samples and labels (read-only).
    attempts : tuple of (str, str, str)
        ``(solver, solver status, SOS status)`` of every solver tried, in order (the
        estimate is the last one's).
    """

    estimate: SOSEstimate
    validation: Validation | None
    savable_fraction: float
    label_seconds: float
    samples_per_second: float
    label_method: str
    exact_fraction: float = math.nan
    braking_fraction: float = math.nan
    label_agreement: float = math.nan
    U_max: float = math.nan
    label_margin: float = 0.0
    q: np.ndarray | None = None
    qdot: np.ndarray | None = None
    labels: np.ndarray | None = None
    attempts: tuple = ()

    def check(self, *, cell_index: int = 0) -> CheckResult:
        """The result as a :class:`verify.result.CheckResult` (``savable.sos``)."""
        est, val = self.estimate, self.validation
        ev = {"degree": est.degree, "solver": est.solver, "solver_status": est.solver_status,
              "min_eigs": est.min_eigs, "residuals": est.residuals, "eig_tol": est.eig_tol,
              "res_tol": est.res_tol, "label_method": self.label_method,
              "level": est.level, "margin": est.margin, "attempts": [list(a) for a in self.attempts]}
        if est.status != "certified":
            return CheckResult("savable.sos", "failed", "sos+sampling",
                               f"SOS inner estimate not certified ({est.status}, solver {est.solver_status})",
                               ev, cells=(cell_index,))
        ev.update({"n_fresh": val.n, "n_inside": val.n_inside, "false_positives": val.false_positives,
                   "fp_upper": val.fp_upper, "confidence": val.confidence, "coverage": val.coverage,
                   "coverage_braking": val.coverage_braking})
        if val.false_positives:
            ev["counterexample"] = {"q": val.counterexample[0], "qdot": val.counterexample[1]}
            return CheckResult("savable.sos", "falsified", "sos+sampling",
                               f"{val.false_positives} fresh states in {{p >= 0}} are unsavable",
                               ev, cells=(cell_index,))
        return CheckResult("savable.sos", "estimated", "sos+sampling",
                           f"containment proven; unsavable rate <= {val.fp_upper:.3g} at "
                           f"{val.confidence:.0%}; covers {val.coverage:.1%} of savable states",
                           ev, cells=(cell_index,))

    def entry(self) -> dict:
        r"""The per-cell ``savable`` entry of the certificate (plain data, named fields).

        Keys: ``status`` (of :meth:`check`); the sampling (``U_max``, ``V_max``,
        ``label_method``, ``label_margin``, ``n_train``, ``savable_fraction``,
        ``exact_fraction``, ``braking_fraction``, ``label_agreement``);
        the SOS step (``degree``, ``solver``, ``solver_status``, ``sos_status``, ``eig_tol``,
        ``res_tol``, ``margin``, ``level``, ``min_eigs`` and ``residuals`` per SOS constraint
        -- face lines then the speed disk --); the validation (``n_fresh``,
        ``n_inside``, ``coverage``, ``coverage_braking``, ``false_positives``, ``fp_upper``,
        ``confidence``, ``counterexample`` ``{q, qdot}``; ``None`` without a certified estimate).
        No timings (they are in :mod:`verify.savable_bench`): the entry, like :meth:`check`'s
        evidence, depends only on the inputs and the seed.
        """
        est, val = self.estimate, self.validation
        doc = {"status": self.check().status, "U_max": self.U_max, "V_max": est.V_max,
               "label_method": self.label_method, "label_margin": self.label_margin,
               "n_train": est.n_savable + est.n_unsavable, "savable_fraction": self.savable_fraction,
               "exact_fraction": self.exact_fraction, "braking_fraction": self.braking_fraction,
               "label_agreement": self.label_agreement,
               "degree": est.degree, "solver": est.solver, "solver_status": est.solver_status,
               "sos_status": est.status, "eig_tol": est.eig_tol, "res_tol": est.res_tol,
               "margin": est.margin, "level": est.level, "min_eigs": est.min_eigs.tolist(),
               "residuals": est.residuals.tolist(), "attempts": [list(a) for a in self.attempts]}
        keys = ("n_fresh", "n_inside", "coverage", "coverage_braking", "false_positives", "fp_upper",
                "confidence", "counterexample")
        if val is None:
            doc.update(dict.fromkeys(keys))
        else:
            cex = None if val.counterexample is None else {"q": val.counterexample[0],
                                                          "qdot": val.counterexample[1]}
            doc.update(zip(keys, (val.n, val.n_inside, val.coverage, val.coverage_braking,
                                  val.false_positives, val.fp_upper, val.confidence, cex)))
        return doc


def estimate_savable(cell, *, U_max: float, V_max: float, degree: int = 4, n_train: int = 1000,
                     n_fresh: int = 4000, n_calibrate: int = 0, seed: int = 0,
                     label_method: str = "closed_form", margin: float = 0.1, label_margin: float = 0.0,
                     solver: str = "CLARABEL", confidence: float = 0.99,
                     eig_tol: float = 1e-7, res_tol: float = 1e-6) -> SavableReport:
    r"""Sample, label, fit the SOS inner estimate and validate it on fresh samples.

    Parameters
    ----------
    cell : Cell
    U_max, V_max : float, keyword-only
    degree : int, keyword-only
    n_train, n_fresh : int, keyword-only
    n_calibrate : int, keyword-only
        Held-out samples (closed-form labels) that raise the level above the largest
        :math:`p` of an unsavable one (``0``: level ``0``).
    seed : int, keyword-only
        Seed of the ``numpy.random.Generator`` (training and fresh samples are independent).
    label_method : {"closed_form", "simulation"}, keyword-only
        Labels of the training samples (fresh samples: closed form, the exact oracle).
    label_margin : float, keyword-only
        In ``[0, 1)``: training and calibration labels use the weaker deceleration
        :math:`(1 - \lambda)U_{\max}`.  Braking paths then are longer and contain the true
        ones as prefixes, so those labels are a subset of the true savable labels (a buffer
        against false positives); validation always uses :math:`U_{\max}`.
    solver : str or sequence of str, keyword-only
        Solver, or solvers tried in order until one gives a certified estimate (e.g.
        ``("CLARABEL", "SCS")``: a second solver when the first one's status is not
        ``optimal`` or its Gram recheck fails); every attempt is in ``attempts``.
    margin, confidence, eig_tol, res_tol : keyword-only
        As in :func:`fit_savable_sos` and :func:`validate_estimate`.

    Returns
    -------
    SavableReport
    """
    if label_method not in ("closed_form", "simulation"):
        raise InputError(f"label_method must be 'closed_form' or 'simulation', got {label_method!r}")
    if not 0.0 <= label_margin < 1.0:
        raise InputError(f"label_margin must be in [0, 1), got {label_margin}")
    U_train = as_real(U_max, name="U_max", positive=True) * (1.0 - label_margin)
    rng_train, rng_fresh, rng_cal = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    q, v = sample_states(cell, n_train, V_max=V_max, rng=rng_train)
    t0 = time.perf_counter()
    if label_method == "closed_form":
        lab = label_closed_form(cell, q, v, U_max=U_train)
    else:
        lab = label_by_simulation(cell, q, v, U_max=U_train)
    secs = time.perf_counter() - t0
    attempts = []
    for s_ in ((solver,) if isinstance(solver, str) else tuple(solver)):
        est = fit_savable_sos(cell, q, v, lab, V_max=V_max, degree=degree, margin=margin, solver=s_,
                              eig_tol=eig_tol, res_tol=res_tol)
        attempts.append((s_, est.solver_status, est.status))
        if est.certified:
            break
    if not attempts:
        raise InputError("give at least one solver")
    if est.certified and n_calibrate > 0:
        qc, vc = sample_states(cell, n_calibrate, V_max=V_max, rng=rng_cal)
        pc = est.value(qc, vc)[~label_closed_form(cell, qc, vc, U_max=U_train)]
        if len(pc) and pc.max() >= 0:
            est = replace(est, level=float(np.nextafter(pc.max(), np.inf)))
    val = None
    if est.certified:
        val = validate_estimate(est, cell, U_max=U_max, n=n_fresh, rng=rng_fresh, confidence=confidence)
    U = float(U_max)
    return SavableReport(
        est, val, float(lab.mean()), secs, n_train / secs if secs > 0 else math.inf, label_method,
        exact_fraction=float(label_closed_form(cell, q, v, U_max=U).mean()),
        braking_fraction=float((braking_margin(cell, q, v, U_max=U) >= 0).mean()),
        label_agreement=float((lab == label_closed_form(cell, q, v, U_max=U_train)).mean()),
        U_max=U, label_margin=float(label_margin), q=readonly(q), qdot=readonly(v), labels=readonly(lab),
        attempts=tuple(attempts))


# ---------------------------------------------------------------------------- slice figures
def slice_headings(cell) -> tuple[float, float]:
    r"""Two headings (radians, in :math:`[0, 2\pi)`) for slices: out through the reference face, and back.

    The reference face is the outlet (face 0 in the goal cell); the first heading is its
    outward normal (toward the outlet), the second the opposite one (toward the inlets).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> [round(h, 6) for h in slice_headings(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1))]
    [0.0, 3.141593]
    """
    face = 0 if cell.outlet is None else int(cell.outlet)
    n = np.asarray(cell.normals, dtype=float)[int(cell.face_line[face])]
    h = float(np.arctan2(-n[1], -n[0])) % (2 * np.pi)
    return h, (h + np.pi) % (2 * np.pi)


def savable_slices(cell, report: SavableReport, *, speeds=(0.25, 0.5, 0.75, 1.0), headings=None,
                   n_grid: int = 64, heading_window: float = np.pi / 8, speed_window: float = 0.125) -> dict:
    r"""Fixed-velocity slices of the savable sets over the cell's q-plane (data for a figure).

    For every heading :math:`h` and speed :math:`s = f\,V_{\max}` (``f`` in ``speeds``) the
    velocity is :math:`\dot q = s(\cos h, \sin h)` and, on an ``n_grid`` square grid over the
    cell's bounding box (``nan``/``False`` outside the cell):

    * ``exact``: savable by braking at ``U_max`` (:func:`label_closed_form`, the exact set);
    * ``braking``: the margin of the MATH §5 set ``B`` (:func:`potnav.save.braking_margin`,
      ``B`` is where it is ``>= 0``; an inner estimate of the exact set);
    * ``sos``: :math:`p - \mathrm{level}` of the SOS estimate (``None`` if uncertified), whose
      zero contour bounds the estimate;
    * ``dots``/``dot_savable``: the training samples whose heading is within
      ``heading_window`` and speed within ``speed_window`` :math:`V_{\max}` of the slice, with
      their labels.

    Parameters
    ----------
    cell : Cell
    report : SavableReport
        From :func:`estimate_savable` (its training samples and estimate).
    speeds : sequence of float, keyword-only
        Fractions of :math:`V_{\max}`.
    headings : sequence of float, optional, keyword-only
        Radians; default :func:`slice_headings`.
    n_grid : int, keyword-only
    heading_window, speed_window : float, keyword-only

    Returns
    -------
    dict
        ``grid_x``, ``grid_y`` ``(n_grid, n_grid)``, ``inside`` bool, ``U_max``, ``V_max``,
        ``level`` and ``panels``: a list (headings outer, speeds inner) of dicts ``speed``,
        ``heading``, ``exact`` (bool grid), ``braking``, ``sos`` (float grids; ``sos`` ``None``
        if uncertified),
        ``dots`` ``(k, 2)``, ``dot_savable`` ``(k,)``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> rep = estimate_savable(cell, U_max=1.0, V_max=1.0, degree=2, n_train=100, n_fresh=100)
    >>> sl = savable_slices(cell, rep, speeds=(1.0,), n_grid=11)
    >>> len(sl["panels"]), sl["panels"][0]["exact"].shape
    (2, (11, 11))
    """
    est = report.estimate
    V, U = est.V_max, report.U_max
    if report.q is None:
        raise InputError("the report carries no training samples")
    heads = slice_headings(cell) if headings is None else tuple(float(h) for h in headings)
    v = np.asarray(cell.vertices, dtype=float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n_grid), np.linspace(lo[1], hi[1], n_grid))
    g = np.stack([gx, gy], axis=-1)
    inside = cell.contains(g)
    sp = np.hypot(*np.asarray(report.qdot).T)
    ang = np.arctan2(report.qdot[:, 1], report.qdot[:, 0])
    panels = []
    for h in heads:
        w = np.array([np.cos(h), np.sin(h)])
        near_h = np.abs(np.angle(np.exp(1j * (ang - h)))) <= heading_window
        for f in speeds:
            qd = np.broadcast_to(f * V * w, g.shape)
            sos = None
            if est.certified:
                sos = np.where(inside, est.value(g, qd) - max(est.level, 0.0), np.nan)
            near = near_h & (np.abs(sp - f * V) <= speed_window * V)
            panels.append({
                "speed": float(f * V), "heading": float(h),
                "exact": label_closed_form(cell, g, qd, U_max=U) & inside,
                "braking": braking_margin(cell, g, qd, U_max=U),
                "sos": sos, "dots": np.array(report.q[near]), "dot_savable": np.array(report.labels[near]),
            })
    return {"grid_x": gx, "grid_y": gy, "inside": inside, "U_max": U, "V_max": V, "level": est.level,
            "panels": panels}


# ------------------------------------------------------------------------------ hand-offs
#: Domains of a cell's modes, lowest first (MATH §5, :mod:`verify.automaton`): the braking
#: savable set ``S``; ``intermediate`` = ``S`` and :math:`\|\dot q\| \le V_{\max}`; ``nominal``
#: = that and :math:`\|u_{nom}\| \le U_{\max}` (eq. 3 with the cell's field and gain ``K``).
DOMAINS = ("save", "intermediate", "nominal")


def _domain_scores(cell, q, qdot, *, U_max, V_max, K, kind):
    """Per state and domain, how far it is from failing: ``(..., 3)``; ``>= -tol`` holds (lengths/speeds/accels)."""
    marg = braking_margin(cell, q, qdot, U_max=U_max)
    lim = nominal_limits(cell, q, qdot, K=K, kind=kind, U_max=U_max, V_max=V_max)
    speed = np.minimum(marg, V_max - lim.speed)
    return np.stack([marg, speed, np.minimum(speed, U_max - lim.u_norm)], axis=-1)


def handoff_domains(cell, q, qdot, *, U_max: float, V_max: float, K: float, kind: str = "unit",
                    tol: float = 1e-9) -> np.ndarray:
    r"""The highest domain of ``cell`` holding each state: rank ``(...,)`` int.

    ``-1``: none (not braking-savable), ``0``: ``save`` only (:math:`S`), ``1``:
    ``intermediate`` (:math:`S` and :math:`\|\dot q\| \le V_{\max}`), ``2``: ``nominal``
    (that and :math:`\|K(X - \dot q) + DX\,\dot q\| \le U_{\max}` with ``cell``'s field of
    ``kind``).  The domains nest, so rank ``r`` means every domain up to :data:`DOMAINS` ``[r]``
    holds.  ``tol`` is the slack of every inequality (roundoff).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1)
    >>> X = cell.field([[0.5, 0.5]], kind="unit")[0]
    >>> q = [[0.5, 0.5]] * 4
    >>> v = [X, 0.2 * X, [0.0, 3.0], [0.0, -5.0]]    # on the field; slow; too fast; leaves
    >>> handoff_domains(cell, q, v, U_max=10.0, V_max=1.0, K=20.0).tolist()
    [2, 1, 0, -1]
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    return _rank(_domain_scores(cell, q, qdot, U_max=U, V_max=V, K=K, kind=kind), tol)


def _rank(scores, tol):
    """Highest domain index whose score (and every lower one) is ``>= -tol``; ``-1`` for none."""
    return np.sum(np.cumprod(scores >= -tol, axis=-1), axis=-1) - 1


def _domain_results(scores, qs, qd, *, face, proven, confidence, tol):
    """Per domain: hits, misses, Clopper-Pearson bound, status and the worst missing state."""
    n = len(scores)
    out = {}
    for r, name in enumerate(DOMAINS):
        miss = scores[:, r] < -tol
        k = int(miss.sum())
        st = "falsified" if k else ("proven" if proven and name != "nominal" else "estimated")
        e = {"status": st, "hits": n - k, "misses": k,
             "miss_upper": clopper_pearson_upper(k, n, confidence=confidence),
             "worst_score": float(scores[:, r].min()) if n else math.inf}
        if k:
            j = int(np.argmin(scores[:, r]))
            e["state"] = {"q": qs[j].tolist(), "qdot": qd[j].tolist()}
            e["face"] = face
        out[name] = e
    return out


def _arc_min_cos(normal, lo, hi):
    r""":math:`\min_{\theta \in [lo, hi]} n^T(\cos\theta, \sin\theta)`.

    Unit normals ``n`` ``(L, 2)``, arc ends ``lo, hi`` ``(P, 1)``; returns ``(P, L)``.
    """
    phi = np.arctan2(normal[:, 1], normal[:, 0])[None, :]
    opposite = phi + np.pi
    k = np.ceil((lo - opposite) / (2 * np.pi))
    inside = opposite + 2 * np.pi * k <= hi
    ends = np.minimum(np.cos(lo - phi), np.cos(hi - phi))
    return np.where(inside, -1.0, ends)


def check_handoffs(deployment, *, U_max: float, V_max: float, K: float = 20.0, kind: str = "unit",
                   n_samples: int = 2000,
                   seed: int = 0, confidence: float = 0.99, angle_slack: float = 0.0,
                   n_probe: int = 512, directions: dict | None = None, speed_bound: str = "V_max",
                   n_pieces: int = 16, tol: float = 1e-9) -> list[CheckResult]:
    r"""Do states leaving each cell through its outlet lie in the target's braking savable set?

    For cell ``i`` with target ``j``: the states are ``q`` on the outlet segment
    :math:`[a, b]` and :math:`\dot q = s\,w`, :math:`0 \le s \le V_{\max}`, with direction
    ``w`` that of the nominal field :math:`\hat X_i(q)`.  The test is the MATH §5 set of
    ``j`` (:func:`potnav.save.braking_savable`): the hand-off condition "the savable set or a
    higher domain", the higher domains being subsets of it.  Each exit state is also classified
    by the highest domain of ``j`` it lands in (:func:`handoff_domains`: ``save`` = braking
    set only, ``intermediate``, ``nominal`` with ``j``'s field and gain ``K``): counts per
    domain in ``evidence["landing"]``, and per domain in ``evidence["domains"]`` the misses,
    their Clopper-Pearson bound, a status and a missing state with the face.

    *Proof* (``proven``).  Split the outlet into ``n_pieces`` equal sub-segments; on each, let
    ``W`` be the arc of directions :math:`[\theta_{lo}, \theta_{hi}]` spanned by
    :math:`\hat X_i` on its share of the ``n_probe`` points (ends included), widened by
    ``angle_slack`` (or given, for the whole outlet, in ``directions[i]``).  On the product set
    :math:`[a, b] \times W \times [0, V_{\max}]` of a piece the condition for inlet line ``k`` of ``j``,
    :math:`d_k(q) + \frac{s^2}{2U_{\max}} n_k^T w \ge 0`, separates: :math:`d_k` is affine, so
    its minimum on the segment is at an endpoint, and
    :math:`\min_{s, w} s^2 n_k^T w = V_{\max}^2 \min(0, \min_W n_k^T w)`, the minimum of a
    cosine over an arc (at an end, or :math:`-1` if the arc holds :math:`-n_k`).  The sum of
    the two minima is the exact worst case over the product set.  The proof covers that
    explicit set; that ``W`` holds every exit direction is itself sampled (``n_probe``).  On
    the product set :math:`\|\dot q\| \le V_{\max}`, so the same proof covers the
    ``intermediate`` domain; the ``nominal`` domain is only sampled.

    *Sampling* (``estimated``/``falsified``).  ``n_samples`` states with ``q`` uniform on the
    segment, ``s`` uniform in :math:`[0, \bar s(q)]` and :math:`w = \hat X_i(q)`; a miss names
    the face and a state; zero misses give a Clopper-Pearson bound on the miss rate.

    With ``speed_bound="V_max"``, :math:`\bar s = V_{\max}`.  Near an exit vertex where an
    inlet line of ``j`` meets the outlet at an angle the field direction crosses, any
    positive speed there is unsavable (:math:`d_k \to 0`), so that hand-off fails for every
    ``U_max``: the paper's "biggest challenge".  ``speed_bound="field"`` uses the nominal
    domain's own speed, :math:`\bar s = \min(V_{\max}, \|X_i(q)\|)` (a field of kind
    ``"speed"`` that slows down at the exit vertices passes); only sampling applies then.

    Parameters
    ----------
    deployment : Deployment
    U_max, V_max : float, keyword-only
    K : float, keyword-only
        Gain of the target's nominal policy (its domain).
    kind : str, keyword-only
        Field kind of the nominal policy.
    n_samples, seed, confidence : keyword-only
    angle_slack : float, keyword-only
        Radians added on both sides of the sampled arc (velocity error of the nominal domain).
    n_probe : int, keyword-only
        Outlet points used to find the arcs.
    n_pieces : int, keyword-only
        Sub-segments of the proof (each with its own arc).
    directions : dict, optional, keyword-only
        ``{cell index: (theta_lo, theta_hi)}`` overriding the sampled arc.
    speed_bound : {"V_max", "field"}, keyword-only
        Largest exit speed (see above).
    tol : float, keyword-only
        Length slack of the proof (roundoff): ``proven`` means every state of the product
        set satisfies the braking inequalities within ``-tol``.

    Returns
    -------
    list of CheckResult
        One ``savable.handoff`` result per outlet; its status is that of the ``save`` domain
        (the hand-off condition).

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> import shapely
    >>> a = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    >>> fs = FreeSpace(shapely.box(0, 0, 2, 1), cells=(a, a + [1, 0]))
    >>> r = check_handoffs(deploy(fs, (1.5, 0.5)), U_max=10.0, V_max=1.0)[0]
    >>> r.status, {k: d["status"] for k, d in r.evidence["domains"].items()}
    ('proven', {'save': 'proven', 'intermediate': 'proven', 'nominal': 'falsified'})
    >>> tri = deploy(FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]]), (3.5, 0.5),
    ...              method="triangles")   # diagonal outlet: the vertex (0, 0) fails
    >>> r = check_handoffs(tri, U_max=10.0, V_max=1.0)[0]
    >>> r.status, r.evidence["face"], r.evidence["target_line"]
    ('falsified', 2, 0)
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    if speed_bound not in ("V_max", "field"):
        raise InputError(f"speed_bound must be 'V_max' or 'field', got {speed_bound!r}")
    rng = np.random.default_rng(seed)
    out = []
    for i, cell in enumerate(deployment.cells):
        j = deployment.successor[i]
        if j is None:
            continue
        target = deployment.cells[j]
        ab = deployment.outlet_segment(i)
        face = int(cell.outlet)
        # per piece: the arc of exit directions, the endpoint distances
        m = max(2, n_probe // n_pieces)
        edges = np.linspace(0.0, 1.0, n_pieces + 1)
        t = edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * np.linspace(0.0, 1.0, m)[None, :]
        probe = ab[0] + t[..., None] * (ab[1] - ab[0])  # (P, m, 2)
        Xp = cell.field(probe, kind=kind)
        nz = np.hypot(Xp[..., 0], Xp[..., 1]) > 0
        ang = np.full(nz.shape, np.nan)
        if nz.any():
            ang[nz] = np.unwrap(np.arctan2(Xp[nz][:, 1], Xp[nz][:, 0]))
        moving = nz.any(axis=1)  # pieces where the field is not zero everywhere probed
        with np.errstate(invalid="ignore"):
            lo = np.where(moving, np.nanmin(np.where(nz, ang, np.inf), axis=1), 0.0) - angle_slack
            hi = np.where(moving, np.nanmax(np.where(nz, ang, -np.inf), axis=1), 0.0) + angle_slack
        if directions is not None and i in directions:
            lo = np.full(n_pieces, float(directions[i][0]))
            hi = np.full(n_pieces, float(directions[i][1]))
            moving = np.ones(n_pieces, dtype=bool)
        mask = inlet_lines(target)
        nt = np.asarray(target.normals)[mask]
        dpiece = target.distances(probe[:, [0, -1]])[..., mask]  # (P, 2, L)
        dmin = dpiece.min(axis=1)
        arc = _arc_min_cos(nt, lo[:, None], hi[:, None])
        worst_dir = np.where(moving[:, None], np.minimum(0.0, arc), 0.0)
        worst = dmin + V * V / (2 * U) * worst_dir  # (P, L)
        proven = speed_bound == "V_max" and bool(np.all(worst >= -tol))
        lo, hi = float(lo.min()), float(hi.max())
        # sampling
        s = rng.random(n_samples)
        qs = ab[0] + s[:, None] * (ab[1] - ab[0])
        w = cell.field(qs, kind=kind)
        wn = np.hypot(*w.T)
        w = w / np.where(wn > 0, wn, 1.0)[:, None]
        sbar = V if speed_bound == "V_max" else np.minimum(V, wn)
        qd = (sbar * rng.random(n_samples))[:, None] * w
        scores = _domain_scores(target, qs, qd, U_max=U, V_max=V, K=K, kind=kind)
        marg = scores[:, 0]
        miss = marg < -tol
        proven = proven and not miss.any()
        rank = _rank(scores, tol)
        landing = {name: int(np.sum(rank == r)) for r, name in zip(range(-1, 3), ("none",) + DOMAINS)}
        domains = _domain_results(scores, qs, qd, face=face, proven=proven, confidence=confidence, tol=tol)
        counts = ", ".join(f"{k} {v}" for k, v in landing.items())
        ev = {"target": j, "face": face, "arc": [lo, hi], "angle_slack": angle_slack,
              "worst_margin_product_set": float(worst.min()) if worst.size else math.inf,
              "worst_piece": int(np.unravel_index(np.argmin(worst), worst.shape)[0]) if worst.size else -1,
              "n_pieces": n_pieces,
              "n_samples": n_samples, "misses": int(miss.sum()),
              "min_sampled_margin": float(marg.min()) if n_samples else math.inf,
              "miss_upper": clopper_pearson_upper(int(miss.sum()), n_samples, confidence=confidence),
              "confidence": confidence, "U_max": U, "V_max": V, "K": float(K), "kind": kind,
              "speed_bound": speed_bound, "tol": tol, "landing": landing, "domains": domains}
        if miss.any():
            k = int(np.argmin(marg))
            line = int(np.flatnonzero(mask)[np.argmin(target.distances(
                qs[k] + np.hypot(*qd[k]) / (2 * U) * qd[k])[mask])])
            ev.update({"state": {"q": qs[k].tolist(), "qdot": qd[k].tolist()}, "target_line": line})
            out.append(CheckResult(
                "savable.handoff", "falsified", "sampling",
                f"cell {i} face {face} -> cell {j}: state q={np.round(qs[k], 6).tolist()}, "
                f"qdot={np.round(qd[k], 6).tolist()} is not braking-savable in cell {j} (line {line}); "
                f"exit states land in: {counts}",
                ev, cells=(i, j)))
        elif proven:
            out.append(CheckResult(
                "savable.handoff", "proven", "closed-form worst case over segment x arc x speed",
                f"cell {i} face {face} -> cell {j}: every exit state with direction in "
                f"[{lo:.4f}, {hi:.4f}] rad and speed <= {V:g} is braking-savable (and in the intermediate "
                f"domain); sampled exit states land in: {counts}", ev, cells=(i, j)))
        else:
            out.append(CheckResult(
                "savable.handoff", "estimated", "sampling",
                f"cell {i} face {face} -> cell {j}: no miss in {n_samples} samples, miss rate <= "
                f"{ev['miss_upper']:.3g} at {confidence:.0%} (product-set worst case "
                f"{ev['worst_margin_product_set']:.3g} < 0); exit states land in: {counts}", ev,
                cells=(i, j)))
    return out


# ------------------------------------------------------------------- goal-cell closed form
def goal_safe_error(cell, q, *, K: float, delta: float) -> np.ndarray:
    r"""Closed-form radius of velocity errors that keep the goal policy in the goal cell, ``(...,)``.

    Under eq. 3 the velocity error obeys :math:`\dot e = -Ke`, so :math:`W(e) = \|e\|^2`
    decreases, every sublevel set :math:`\{\|e\| \le r\}` is invariant and
    :math:`\|e(t)\| = \|e_0\|e^{-Kt}`; the position then drifts from the field's flow by at most
    :math:`\int_0^\infty\|e\| = \|e_0\|/K` in total.  If the field does not point outward in
    a strip of width :math:`\delta` along every face (:math:`n_i^T X(q) \ge 0` where
    :math:`d_i(q) \le \delta`), then :math:`d_i` can only decrease inside the strip through
    :math:`n_i^T e`, by less than :math:`\|e_0\|/K` in total; hence every state with

    .. math:: \|e_0\| < K \min\bigl(\delta, \min_i d_i(q_0)\bigr)

    stays in the cell forever (the sublevel set of the Lyapunov-like function
    :math:`\|e\|/K - \min(\delta, \min_i d_i(q))` below ``0`` is safe).  The strip width
    :math:`\delta` is a property of the field that the caller supplies (it is estimated by
    sampling in the tests).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [2, 0], [2, 2], [0, 2]], goal=[1.0, 1.0])
    >>> goal_safe_error(cell, [[1.0, 0.1], [1.0, 1.0]], K=10.0, delta=0.5).round(6).tolist()
    [1.0, 5.0]
    """
    K = as_real(K, name="K", positive=True)
    delta = as_real(delta, name="delta", positive=True)
    d = np.min(cell.distances(q), axis=-1)
    return K * np.minimum(delta, np.maximum(d, 0.0))
