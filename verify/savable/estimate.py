r"""Savable sets under speed and acceleration limits: labels and SOS inner estimates, the per-cell report.

The fit and its validation are in :mod:`verify.savable.fit`, hand-offs between cells in
:mod:`verify.checks.handoff`, figure slices in :mod:`verify.savable.slices`.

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
``Q``           Gram matrix of an SOS constraint (:mod:`verify.savable.sos`)
``m``           margin: :math:`p \le -m` at the unsavable samples
``e``           velocity error :math:`\dot q - X(q)` (goal policy)
``K``           gain of the goal policy (:func:`goal_safe_error`)
==============  ===========================================================================

Labels
------
*Savable* means: the braking path never crosses an inlet face before it stops; leaving
through the outlet face first counts as savable (the state is then in the next cell, and
the hand-off check covers it).  Labels come either from the closed form
(:func:`potnav.save.braking_outcome`: the path is a straight segment, the exact oracle) or
from a batched numerical simulation through :func:`potnav.simulation.simulate` with the Save
policy object (the general method, for policies without a closed form).

The SOS inner estimate (MATH §6) is described in :mod:`verify.savable.fit`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from potnav.arrays import as_real, readonly
from potnav.errors import InputError
from potnav.save import braking_margin
from verify.result import CheckResult
from verify.savable.fit import SOSEstimate, Validation, fit_savable_sos, validate_estimate
from verify.savable.labels import label_by_simulation, label_closed_form, sample_states

__all__ = ['estimate_savable', 'fit_savable_sos', 'goal_safe_error', 'SavableReport', 'SOSEstimate', 'validate_estimate', 'Validation']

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
        """Return the result as a :class:`verify.result.CheckResult` (``savable.sos``).

        Parameters
        ----------
        cell_index : int, keyword-only
            Index of the cell, recorded in the result.
        """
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
        r"""Return the per-cell ``savable`` entry of the certificate (plain data, named fields).

        Keys: ``status`` (of :meth:`check`); the sampling (``U_max``, ``V_max``,
        ``label_method``, ``label_margin``, ``n_train``, ``savable_fraction``,
        ``exact_fraction``, ``braking_fraction``, ``label_agreement``);
        the SOS step (``degree``, ``solver``, ``solver_status``, ``sos_status``, ``eig_tol``,
        ``res_tol``, ``margin``, ``level``, ``min_eigs`` and ``residuals`` per SOS constraint
        -- face lines then the speed disk --); the validation (``n_fresh``,
        ``n_inside``, ``coverage``, ``coverage_braking``, ``false_positives``, ``fp_upper``,
        ``confidence``, ``counterexample`` ``{q, qdot}``; ``None`` without a certified estimate).
        No timings (they are in :mod:`verify.bench.savable_bench`): the entry, like :meth:`check`'s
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
        if est.certified and est.grams:
            doc["gram"] = _gram_entry(est)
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


def _floats(a) -> str:
    """Numbers as one string of shortest round-trip reprs (exact, one JSON line)."""
    return " ".join(repr(float(x)) for x in np.ravel(a))


def _gram_entry(est: SOSEstimate) -> dict:
    r"""Return the Gram data of an estimate as exact strings.

    The data :mod:`verify.recheck` re-decides containment from: ``exponents`` (``"a,b,c,d;..."``),
    the frame (``center``, ``scale``, ``V_max``), ``p`` and ``targets`` over the exponents and the upper
    triangles (row-major) of the Gram matrices on the exponents of degree ``<= degree/2``, as strings.
    """
    iu = np.triu_indices(est.grams[0].shape[0])
    return {"exponents": ";".join(",".join(str(int(v)) for v in e) for e in est.exponents),
            "center": est.center.tolist(), "scale": est.scale, "V_max": est.V_max, "p": _floats(est.coefficients),
            "targets": [_floats(t) for t in est.targets], "grams": [_floats(Q[iu]) for Q in est.grams]}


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

    Parameters
    ----------
    cell : potnav.cell.Cell
        The goal cell.
    q : array_like, shape (..., 2)
        Positions, map units.
    K : float, keyword-only
        Gain of the goal law, 1/s.
    delta : float, keyword-only
        Width, map units, of the face strips on which the field points inward (the caller's).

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
