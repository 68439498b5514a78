r"""The paper's lemmas (3.1 to 3.4) as predicates on one case: runs of the kinematic and dynamic systems.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.  The
construction's own properties (phi, the field, gamma_d) are in :mod:`verify.lemmas.field_claims`.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from potnav.cell import Cell
from potnav.errors import InputError, PotnavError
from potnav.polygon import shortest_face
from verify.lemmas.cases import Case, ClaimResult, evaluable, invalid
from verify.lemmas.construction import PAPER, Construction
from verify.lemmas.fuzz import (
    cell_length,
    place_point,
)
from verify.lemmas.integrator import (
    exit_vertex_distance,
    inlet_distance,
    integrate,
    rk4_step,
)
from verify.lemmas.starts import orientation_error, rotate, start_point, trace_path

__all__ = [
    "CERTIFIED_BUDGET",
    "CERTIFIED_DOMAIN",
    "CERTIFIED_STATES",
    "EXIT_VERTEX_TOL",
    "certified_gain",
    "eta_fd",
    "check_lemma_3_1",
    "check_lemma_3_2",
    "check_lemma_3_3",
    "check_lemma_3_3_K",
    "check_lemma_3_3_certified",
    "check_lemma_3_4",
    "check_lemma_3_4_K",
]


# ----------------------------------------------------------------------------- predicates
@evaluable
def check_lemma_3_1(case: Case, *, construction: Construction = PAPER, t_factor: float = 50.0,
                    max_steps: int = 1500) -> ClaimResult:
    r"""Lemma 3.1: the integral curve of ``X`` from an interior or inlet point exits through the outlet.

    A start on the outlet face itself is outside the hypothesis.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    t_factor : float, keyword-only
        Time limit of the run, in crossing times ``T = L / |X(centroid)|``.
    max_steps : int, keyword-only
        Step limit of the run (:func:`verify.lemmas.integrator.integrate`).
    """
    try:
        cell, L, T, q0, X0 = start_point(case, construction, interior=False)
    except PotnavError as exc:
        return invalid(str(exc))
    if case.point[0] == "face" and int(case.point[1]) % len(cell.vertices) == cell.outlet:
        return invalid("start on the outlet")
    tr = integrate(construction, cell, q0, t_max=t_factor * T, max_steps=max_steps)
    if tr.status != "exited":
        return invalid(f"{tr.status} (inconclusive)")
    dmin = np.min(cell.distances(tr.q[:-1]), axis=-1) if len(tr.q) > 1 else np.zeros(1)
    nums = {"status": tr.status, "exit_face": tr.exit_face, "outlet": int(cell.outlet),
            "exit_vertex_distance_over_L": exit_vertex_distance(cell, tr.q[-1]) / L,
            "exit_point": tr.q[-1].tolist(), "t_exit": float(tr.t[-1]), "T": T,
            "min_distance_before_exit_over_L": float(dmin.min() / L), "start": q0.tolist()}
    holds = bool(tr.outlet_exit)
    return ClaimResult(holds=holds, numbers=nums,
                       trace=trace_path(tr, "min face distance / L", np.min(cell.distances(tr.q), axis=-1) / L))


#: Distance (over L) from an exit vertex below which X is not resolvable in double precision
#: (see :func:`integrate`, ``vertex_tol``); dynamic starts that close are inconclusive.
EXIT_VERTEX_TOL = 1e-5


def _dynamic_start(case, construction):
    cell, L, T, q0, X0 = start_point(case, construction, interior=True)
    if exit_vertex_distance(cell, q0) <= EXIT_VERTEX_TOL * L:
        raise InputError(f"start within {EXIT_VERTEX_TOL:g} L of an exit vertex: X not resolvable (inconclusive)")
    s, psi = case.velocity
    v0 = s * rotate(X0, psi)
    return cell, L, T, q0, X0, v0


@evaluable
def check_lemma_3_2(case: Case, *, construction: Construction = PAPER, rel_tol: float = 1e-3,
                    abs_tol: float = 1e-9, t_factor: float = 20.0, max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.2: under eq. 3 the velocity error decays, exactly as :math:`|e_0|e^{-Kt}`.

    Checks :math:`\big||e(t)| - |e_0|e^{-Kt}\big| \le` ``rel_tol`` :math:`|e_0|e^{-Kt}` ``+``
    ``abs_tol`` :math:`|X(q(t))|` along the run (the cell boundary only ends the run).

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    rel_tol : float, keyword-only
        Tolerance relative to the predicted ``|e_0| exp(-K t)``.
    abs_tol : float, keyword-only
        Absolute tolerance, in units of ``|X(q(t))|``.
    t_factor : float, keyword-only
        Time limit of the run, in crossing times ``T = L / |X(centroid)|``.
    max_steps : int, keyword-only
        Step limit of the run (:func:`verify.lemmas.integrator.integrate`).
    """
    try:
        cell, L, T, q0, X0, v0 = _dynamic_start(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    K = case.k / T
    e0 = v0 - X0
    tr = integrate(construction, cell, q0, e0, K=K, t_max=t_factor * T, max_steps=max_steps)
    if tr.status == "nonfinite":
        return invalid("non-finite field along the run")
    m = len(tr.t) - 1 if tr.status == "exited" and len(tr.t) > 1 else len(tr.t)  # crossing: interpolated
    ne = np.hypot(*tr.e[:m].T)
    ref = float(np.hypot(*e0)) * np.exp(-K * tr.t[:m])
    nX = np.hypot(*tr.X[:m].T)
    excess = np.abs(ne - ref) - (rel_tol * ref + abs_tol * nX)
    i = int(np.argmax(excess))
    tr = dataclasses.replace(tr, t=tr.t[:m], q=tr.q[:m], e=tr.e[:m], X=tr.X[:m])
    nums = {"K": K, "k": case.k, "T": T, "e0": float(np.hypot(*e0)), "worst_t": float(tr.t[i]),
            "worst_error": float(ne[i]), "expected_error": float(ref[i]),
            "final_ratio": float(ne[-1] / max(ref[-1], 1e-300)), "status": tr.status}
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ref > 0, ne / ref, 1.0)
    return ClaimResult(holds=bool(excess[i] <= 0), numbers=nums,
                       trace=trace_path(tr, "|e(t)| / (|e0| exp(-Kt))", ratio))


def _theta_run(case, construction, k, *, theta_tol, t_factor, max_steps):
    try:
        cell, L, T, q0, X0, v0 = _dynamic_start(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    K = k / T
    tr = integrate(construction, cell, q0, v0 - X0, K=K, t_max=t_factor * T, max_steps=max_steps,
                   gain_step=0.5)
    if tr.status == "nonfinite":
        return invalid("non-finite field along the run")
    th = orientation_error(tr.X + tr.e, tr.X)
    run_min = np.minimum.accumulate(th)
    rise = np.r_[0.0, th[1:] - run_min[:-1]]
    i = int(np.argmax(rise))
    nums = {"K": K, "k": k, "T": T, "theta0": float(th[0]), "max_increase": float(rise[i]),
            "t_increase": float(tr.t[i]), "theta_max": float(th.max()), "status": tr.status,
            "q0": q0.tolist(), "qdot0": v0.tolist(), "qdotT_X": float(v0 @ X0)}
    return ClaimResult(holds=bool(rise[i] <= theta_tol), numbers=nums, trace=trace_path(tr, "theta(t) [rad]", th))


@evaluable
def check_lemma_3_3(case: Case, *, construction: Construction = PAPER, k_big: float = 200.0,
                    theta_tol: float = 1e-6, t_factor: float = 20.0, max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.3 at the very large gain ``K = k_big / T``: theta non-increasing until exit.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    k_big : float, keyword-only
        Dimensionless large gain: ``K = k_big / T``.
    theta_tol : float, keyword-only
        Allowed rise of the orientation error theta above its running minimum, radians.
    t_factor : float, keyword-only
        Time limit of the run, in crossing times ``T = L / |X(centroid)|``.
    max_steps : int, keyword-only
        Step limit of the run (:func:`verify.lemmas.integrator.integrate`).
    """
    return _theta_run(case, construction, k_big, theta_tol=theta_tol, t_factor=t_factor, max_steps=max_steps)


@evaluable
def check_lemma_3_3_K(case: Case, *, construction: Construction = PAPER, theta_tol: float = 1e-6,
                      t_factor: float = 20.0, max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.3 for the case's own gain ``K = k / T`` (expected to fail for small ``k``).

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    theta_tol : float, keyword-only
        Allowed rise of the orientation error theta above its running minimum, radians.
    t_factor : float, keyword-only
        Time limit of the run, in crossing times ``T = L / |X(centroid)|``.
    max_steps : int, keyword-only
        Step limit of the run (:func:`verify.lemmas.integrator.integrate`).
    """
    return _theta_run(case, construction, case.k, theta_tol=theta_tol, t_factor=t_factor, max_steps=max_steps)


def _exit_run(case, construction, k, *, t_factor, max_steps):
    try:
        cell, L, T, q0, X0, v0 = _dynamic_start(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    K = k / T
    tr = integrate(construction, cell, q0, v0 - X0, K=K, t_max=t_factor * T, max_steps=max_steps, gain_step=0.5)
    if tr.status != "exited":
        return invalid(f"{tr.status} (inconclusive)")
    nums = {"K": K, "k": k, "T": T, "exit_face": tr.exit_face, "outlet": int(cell.outlet),
            "exit_vertex_distance_over_L": exit_vertex_distance(cell, tr.q[-1]) / L,
            "exit_point": tr.q[-1].tolist(), "t_exit": float(tr.t[-1]), "K_t_exit": float(K * tr.t[-1]),
            "q0": q0.tolist(), "qdot0": v0.tolist(), "qdotT_X": float(v0 @ X0),
            "start_exit_vertex_distance_over_L": exit_vertex_distance(cell, q0) / L,
            "start_inlet_distance_over_L": inlet_distance(cell, q0) / L,
            "X0_times_T_over_L": float(np.hypot(*X0)) * T / L,
            "overshoot_e0_over_KL": float(np.hypot(*(v0 - X0))) / (K * L)}
    return ClaimResult(holds=bool(tr.outlet_exit), numbers=nums,
                       trace=trace_path(tr, "min face distance / L", np.min(cell.distances(tr.q), axis=-1) / L))


@evaluable
def check_lemma_3_4(case: Case, *, construction: Construction = PAPER, k_big: float = 200.0,
                    t_factor: float = 20.0, max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.4 at ``K = k_big / T``: from :math:`\dot q^TX > 0` the run leaves only via the outlet.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    k_big : float, keyword-only
        Dimensionless large gain: ``K = k_big / T``.
    t_factor : float, keyword-only
        Time limit of the run, in crossing times ``T = L / |X(centroid)|``.
    max_steps : int, keyword-only
        Step limit of the run (:func:`verify.lemmas.integrator.integrate`).
    """
    return _exit_run(case, construction, k_big, t_factor=t_factor, max_steps=max_steps)


@evaluable
def check_lemma_3_4_K(case: Case, *, construction: Construction = PAPER, t_factor: float = 20.0,
                      max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.4 for the case's own gain ``K = k / T``.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    t_factor : float, keyword-only
        Time limit of the run, in crossing times ``T = L / |X(centroid)|``.
    max_steps : int, keyword-only
        Step limit of the run (:func:`verify.lemmas.integrator.integrate`).
    """
    return _exit_run(case, construction, case.k, t_factor=t_factor, max_steps=max_steps)


#: Domain Omega of the certified variant of Lemma 3.3 (``verify.gain.bound``): delta as a fraction of
#: the cell's shortest face, the orientation range (radians), the speed ratio |q_dot|/|X|.
CERTIFIED_DOMAIN = {"delta_frac": 0.25, "theta_lo": 0.2, "theta_hi": 1.4, "speed_ratio": (0.8, 1.25)}


#: Budget of the branch and bound per cell: counted in boxes (deterministic); the time limit
#: is only a guard (a run that hits it says so in its numbers).
CERTIFIED_BUDGET = {"rtol": 0.3, "max_boxes": 10_000, "falsifier_starts": 2}


#: States of Omega checked per cell (one branch and bound serves them all).
CERTIFIED_STATES = 8


@functools.lru_cache(maxsize=256)
def certified_gain(vertices: tuple, outlet: int, kind: str):
    """Cell, delta and :func:`verify.gain.bound.gain_bound` of a cell; cached per (vertices, outlet, kind)."""
    from verify.gain.bound import gain_bound

    cell = Cell.build(np.array(vertices, dtype=float), outlet=outlet)
    v = cell.vertices
    delta = CERTIFIED_DOMAIN["delta_frac"] * shortest_face(v)
    b = gain_bound(cell, delta=delta, theta_lo=CERTIFIED_DOMAIN["theta_lo"], theta_hi=CERTIFIED_DOMAIN["theta_hi"],
                   speed_ratio=CERTIFIED_DOMAIN["speed_ratio"], kind=kind, **CERTIFIED_BUDGET)
    return cell, delta, b


def eta_fd(cell, q, qd, *, K: float, h: float, kind: str) -> float:
    """Central difference of sin^2(theta) along the exact closed loop (RK4 steps of -h and +h).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell.
    q : numpy.ndarray, shape (2,)
        Position, map units.
    qd : numpy.ndarray, shape (2,)
        Velocity, map units/s.
    K : float, keyword-only
        Gain of the closed loop, 1/s.
    h : float, keyword-only
        Time step of the central difference, seconds.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant of the loop.
    """
    def f(y):
        X, DX = cell.field_and_jacobian(y[:2], kind=kind)
        u = K * (X - y[2:]) + DX @ y[2:]
        return np.r_[y[2:], u]

    def step(y, dt):
        return rk4_step(f, y, dt, f(y))

    def eta(y):
        X = cell.field(y[:2], kind=kind)
        c = (y[2:] @ X) ** 2 / ((y[2:] @ y[2:]) * (X @ X))
        return 1.0 - c

    y0 = np.r_[q, qd]
    return (eta(step(y0, h)) - eta(step(y0, -h))) / (2 * h)


@evaluable
def check_lemma_3_3_certified(case: Case, *, construction: Construction = PAPER, margin: float = 1.01,
                              kind: str = "gradient", gain=None) -> ClaimResult:
    r"""Check the corrected Lemma 3.3 on the case's states.

    Corrected Lemma 3.3 (certified by :mod:`verify.gain.bound`): for :math:`K > K_{min}(\Omega)`,
    :math:`\dot\eta_u < 0` at every state of :math:`\Omega`.

    ``case.extra`` holds the states, each ``(point, theta_frac, s_frac, sigma)`` with
    ``point`` a :func:`verify.lemmas.fuzz.position_params` tuple; states outside :math:`\Omega`
    are skipped.  :math:`\dot\eta_u` is a central finite difference of
    :math:`\sin^2\vartheta` along RK4 steps of the exact closed loop at
    ``K = margin * K_min`` (independent of the symbolic formula).  ``K_min`` is the sound
    bound of :func:`verify.gain.bound.gain_bound` with the box budget :data:`CERTIFIED_BUDGET`:
    ``proven`` (gap closed) or ``unknown`` (budget spent; still a sound upper bound, only
    looser).  A ``failed`` certificate (a state of Omega above ``K_min``) falsifies the
    claim; an infinite ``K_min`` is inconclusive.  ``gain`` (keyword-only, default
    :func:`certified_gain`) maps ``(vertices, outlet, kind)`` to ``(cell, delta, bound)``: an
    injection point for tests, which pass a failed bound.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        Must be the paper's (a mutant is an invalid case).
    margin : float, keyword-only
        The gain checked is ``K = margin * K_min``, ``margin > 1``.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant whose ``K_min`` is certified.
    gain : callable, optional, keyword-only
        ``(vertices, outlet, kind) -> (cell, delta, bound)``; default :func:`certified_gain` (an
        injection point for tests).
    """
    if construction is not PAPER:
        return invalid("the certified variant is checked on the paper's construction")
    try:
        cell, delta, b = (gain or certified_gain)(tuple(map(tuple, case.vertices)), int(case.outlet), kind)
    except PotnavError as exc:
        return invalid(str(exc))
    base = {"K_min": float(b.K_min), "K_found": float(b.K_found), "bound_status": b.status, "boxes": int(b.boxes),
            "delta": delta}
    if b.status == "failed":
        return ClaimResult(holds=False, numbers=dict(base, reason=b.message,
                                                     worst_state=np.asarray(b.worst_state).tolist()))
    if not np.isfinite(b.K_min):
        return invalid(f"no finite gain bound within the budget ({b.status})")
    from verify.gain.domain import omega_contains

    D = CERTIFIED_DOMAIN
    K = margin * float(b.K_min)
    worst = None
    n_in = 0
    for point, tf, sf, sigma in case.extra:
        q = place_point(cell.vertices, point)
        if point[0] == "face" or not bool(omega_contains(cell, q, delta=delta)) or not np.all(cell.distances(q) > 0):
            continue
        n_in += 1
        theta = D["theta_lo"] + tf * (D["theta_hi"] - D["theta_lo"])
        s = D["speed_ratio"][0] + sf * (D["speed_ratio"][1] - D["speed_ratio"][0])
        X = cell.field(q, kind=kind)
        qd = s * rotate(X, sigma * theta)
        eta_dot = eta_fd(cell, q, qd, K=K, h=1e-4 / K, kind=kind)
        if worst is None or eta_dot > worst[0]:
            worst = (eta_dot, theta, s, sigma, q, qd, float(np.hypot(*X)))
    if worst is None:
        return invalid("no state in Omega")
    eta_dot, theta, s, sigma, q, qd, nX = worst
    B = 2.0 / s * math.cos(theta) * math.sin(theta) ** 2
    nums = dict(base, K=K, states_in_omega=n_in, theta=theta, s=s, sigma=sigma, eta_dot_fd=eta_dot,
                bound_margin=-(margin - 1) * float(b.K_min) * B, q=q.tolist(), qdot=qd.tolist(),
                T=cell_length(cell.vertices) / nX)
    return ClaimResult(holds=bool(eta_dot < 0), numbers=nums)
