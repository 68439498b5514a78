r"""Brute-force check of the whole deployment under the limits: the hybrid automaton simulated from random starts.

The certificates of :mod:`verify.savable.estimate`, :mod:`verify.checks.handoff` and :mod:`verify.gain.bound` are
per cell.  This check runs the composed controller, :func:`potnav.hybrid.simulate_hybrid`
(the automaton's own semantics: Save, intermediate and nominal modes, switches only up a
cell's order, hand-offs into the target's highest mode), from ``n`` random starts and
counts how the runs end.  It is an estimate, with a Clopper-Pearson bound on the failure
rate, never a proof.

Notation
--------
==============  ===================================================================
symbol          meaning
==============  ===================================================================
``q0, qdot0``   start state; ``q0`` uniform over the deployment's cells (those
                connected to the goal; area-weighted), ``qdot0`` uniform in the speed disk (half the starts
                at rest)
``K``           gain of the nominal and goal modes
``U_max``       acceleration limit; ``V_max`` speed limit
==============  ===================================================================

Starts that lie in no domain of their cell (``blocked_start``: not savable by braking) are
counted apart: they are outside what the automaton claims to handle.  Every other run must
reach the goal; one that does not (``left_domain``, ``blocked_handoff``, ``timed_out``,
``stalled``...) falsifies the check and is reported with its start and the simulator's detail.
"""

from __future__ import annotations

import logging

import numpy as np

from potnav.polygon import polygon_area
from verify.result import CheckResult
from verify.savable.labels import clopper_pearson_upper, sample_states

__all__ = ["random_starts", "check_hybrid_runs"]

log = logging.getLogger(__name__)


def random_starts(deployment, n: int, *, V_max: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` start states over the deployment's cells: positions ``(n, 2)``, velocities ``(n, 2)``.

    Positions are uniform over the union of those cells (a cell per start, drawn with
    probability proportional to its area, then uniform in it); velocities uniform in the
    disk of radius ``V_max``, except the first half of the starts, at rest.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells connected to the goal are sampled.
    n : int
        Number of starts.
    V_max : float, keyword-only
        Speed limit, map units/s: the radius of the velocity disk.
    seed : int, keyword-only
        Seed of the generator.

    Examples
    --------
    >>> from potnav import FreeSpace, deploy
    >>> dep = deploy(FreeSpace.from_wkt("POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))"), (3.5, 0.5))
    >>> q, v = random_starts(dep, 6, V_max=1.0)
    >>> q.shape, bool(np.all(v[:3] == 0) and np.all(np.hypot(*v.T) <= 1.0))
    ((6, 2), True)
    """
    rng = np.random.default_rng(seed)
    cells = deployment.cells  # the cells connected to the goal (the others are ``deployment.unreachable``)
    areas = np.array([polygon_area(c.vertices) for c in cells])
    pick = rng.choice(len(cells), size=int(n), p=areas / areas.sum())
    q, v = np.zeros((int(n), 2)), np.zeros((int(n), 2))
    for j in np.unique(pick).tolist():
        rows = np.flatnonzero(pick == j)
        q[rows], v[rows] = sample_states(cells[j], len(rows), V_max=V_max, rng=rng)
    v[: int(n) // 2] = 0.0
    return q, v


def check_hybrid_runs(deployment, *, K: float, U_max: float, V_max: float, kind: str = "unit", n: int = 200,
                      seed: int = 0, confidence: float = 0.99, record: bool = True, save: str = "braking",
                      t_max: float | None = None, progress=None) -> tuple[CheckResult, dict | None]:
    r"""Simulate the hybrid automaton from ``n`` random starts: the ``hybrid.runs`` check and plot data.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose hybrid automaton is run (its cells connected to the goal).
    K : float, keyword-only
        Velocity-regulation gain of the nominal modes, 1/s.
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.
    V_max : float, keyword-only
        Speed limit, map units/s; the start speeds are drawn in ``[0, V_max]``.
    kind : str, keyword-only
        Field of the nominal modes (``"gradient"``, ``"unit"`` or ``"speed"``).
    n : int, keyword-only
        Number of random starts (:func:`random_starts`).
    seed : int, keyword-only
        Seed of the starts.
    confidence : float, keyword-only
        Confidence level, in (0, 1), of the Clopper-Pearson bound on the failure rate.
    record : bool, keyword-only
        Keep the paths for a figure (the check itself does not need them).
    save : {"braking", "steering"}, keyword-only
        Save policy of the runs (:func:`potnav.hybrid.simulate_hybrid`).
    t_max : float or None, keyword-only
        Time limit per run, seconds (default: :func:`potnav.hybrid.simulate_hybrid`'s).
    progress : callable, optional, keyword-only
        ``progress(runs ended, n)`` after every batched step (:func:`potnav.hybrid.simulate_hybrid`).

    Returns
    -------
    (CheckResult, dict or None)
        The check (``estimated`` when every run from a start inside some domain reaches the
        goal, else ``falsified`` with the first failing start); and, with ``record``, plain
        data for a figure: ``paths`` and ``ranks`` (lists of arrays), ``statuses``, ``starts``.
    """
    from potnav.hybrid import simulate_hybrid

    q0, v0 = random_starts(deployment, n, V_max=V_max, seed=seed)
    res = simulate_hybrid(deployment, q0, v0, K=K, U_max=U_max, V_max=V_max, kind=kind, record=record, save=save,
                          t_max=t_max, progress=progress)
    status = np.asarray(res.status)
    counts = {s: int(np.sum(status == s)) for s in sorted(set(status.tolist()))}
    inside = status != "blocked_start"
    fail = np.flatnonzero(inside & (status != "reached_goal"))
    m = int(inside.sum())
    ev = {"n": int(n), "seed": int(seed), "K": float(K), "U_max": float(U_max), "V_max": float(V_max),
          "kind": kind, "counts": counts, "in_some_domain": m, "failures": int(len(fail)),
          "max_u": float(np.max(res.u_max)) if len(res.u_max) else 0.0, "limits_ok": bool(np.all(res.limits_ok))}
    method = (f"hybrid automaton simulated from {n} random starts (half at rest; potnav.hybrid, "
              f"the automaton's semantics)")
    if len(fail):
        k = int(fail[0])
        ev["state"] = {"q": q0[k].tolist(), "q_dot": v0[k].tolist(), "status": str(status[k]),
                       "detail": str(res.detail[k])}
        msg = (f"{len(fail)} of {m} runs from starts inside a domain do not reach the goal; e.g. start "
               f"q=({q0[k, 0]:.4g}, {q0[k, 1]:.4g}) q_dot=({v0[k, 0]:.4g}, {v0[k, 1]:.4g}): {res.detail[k]}")
        check = CheckResult("hybrid.runs", "falsified", method, msg, ev)
    else:
        ub = clopper_pearson_upper(0, max(m, 1), confidence=confidence)
        ev.update(fail_upper=ub, confidence=confidence)
        check = CheckResult("hybrid.runs", "estimated", method,
                            f"all {m} runs from starts inside a domain reach the goal within the limits; failure "
                            f"rate <= {ub:.3g} at {confidence:.0%} ({n - m} starts outside every domain)", ev)
    log.info("hybrid runs: %s", counts)
    if not record:
        return check, None
    plot = {"paths": [s[:, :2] for s in res.states], "ranks": list(res.ranks),
            "statuses": [str(s) for s in status], "starts": q0}
    return check, plot
