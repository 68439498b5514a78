r"""The paper's lemmas and the construction's properties as predicates on one case.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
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
    Trajectory,
    exit_vertex_distance,
    inlet_distance,
    integrate,
    rk4_step,
)

__all__ = [
    "CERTIFIED_BUDGET",
    "CERTIFIED_DOMAIN",
    "CERTIFIED_STATES",
    "EXIT_VERTEX_TOL",
    "certified_gain",
    "eta_fd",
    "check_alpha_intervals",
    "check_boundary_orthogonal",
    "check_harmonic",
    "check_lemma_3_1",
    "check_lemma_3_2",
    "check_lemma_3_3",
    "check_lemma_3_3_K",
    "check_lemma_3_3_certified",
    "check_lemma_3_4",
    "check_lemma_3_4_K",
    "check_no_critical_point",
    "check_phi_diffeomorphism",
]


# ----------------------------------------------------------------------------- helpers
def _setup(case: Case, construction: Construction):
    """Return the cell, its scale ``L`` and crossing time ``T``, or raise ``PotnavError``."""
    cell = construction.cell(np.array(case.vertices, dtype=float), case.outlet)
    L = cell_length(cell.vertices)
    X = construction.field_and_jacobian(cell, cell.vertices.mean(axis=0))[0]
    nX = float(np.hypot(*X))
    if not (np.isfinite(nX) and nX > 0 and L > 0):
        raise InputError("no finite crossing time")
    return cell, L, L / nX


def _rot(v, psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _theta(v, X):
    r"""Orientation error ``(k,)`` between rows of ``v`` and ``X`` (0 where ``v = 0``)."""
    cross = np.abs(v[..., 0] * X[..., 1] - v[..., 1] * X[..., 0])
    dot = np.sum(v * X, axis=-1)
    return np.arctan2(cross, dot)


def _trace_path(tr: Trajectory, ylabel: str, y) -> dict:
    return {"path": tr.q.tolist(), "x": tr.t.tolist(), "y": np.asarray(y, float).tolist(),
            "xlabel": "t", "ylabel": ylabel}


def _start(case, construction, *, interior: bool):
    """Cell, L, T, start point, field there; raises ``PotnavError`` when out of hypothesis."""
    cell, L, T = _setup(case, construction)
    q0 = place_point(cell.vertices, case.point, outlet=cell.outlet)
    if interior and case.point[0] == "face":
        raise InputError("a face point is not interior")
    d = cell.distances(q0)
    if np.any(d < -1e-12 * L) or (interior and not np.all(d > 0)):
        raise InputError("start point not in the cell")
    X0 = construction.field(cell, q0)
    if not (np.all(np.isfinite(X0)) and np.hypot(*X0) > 0):
        raise InputError("field zero or not finite at the start")
    return cell, L, T, q0, X0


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
        cell, L, T, q0, X0 = _start(case, construction, interior=False)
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
                       trace=_trace_path(tr, "min face distance / L", np.min(cell.distances(tr.q), axis=-1) / L))


#: Distance (over L) from an exit vertex below which X is not resolvable in double precision
#: (see :func:`integrate`, ``vertex_tol``); dynamic starts that close are inconclusive.
EXIT_VERTEX_TOL = 1e-5


def _dynamic_start(case, construction):
    cell, L, T, q0, X0 = _start(case, construction, interior=True)
    if exit_vertex_distance(cell, q0) <= EXIT_VERTEX_TOL * L:
        raise InputError(f"start within {EXIT_VERTEX_TOL:g} L of an exit vertex: X not resolvable (inconclusive)")
    s, psi = case.velocity
    v0 = s * _rot(X0, psi)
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
                       trace=_trace_path(tr, "|e(t)| / (|e0| exp(-Kt))", ratio))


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
    th = _theta(tr.X + tr.e, tr.X)
    run_min = np.minimum.accumulate(th)
    rise = np.r_[0.0, th[1:] - run_min[:-1]]
    i = int(np.argmax(rise))
    nums = {"K": K, "k": k, "T": T, "theta0": float(th[0]), "max_increase": float(rise[i]),
            "t_increase": float(tr.t[i]), "theta_max": float(th.max()), "status": tr.status,
            "q0": q0.tolist(), "qdot0": v0.tolist(), "qdotT_X": float(v0 @ X0)}
    return ClaimResult(holds=bool(rise[i] <= theta_tol), numbers=nums, trace=_trace_path(tr, "theta(t) [rad]", th))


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
                       trace=_trace_path(tr, "min face distance / L", np.min(cell.distances(tr.q), axis=-1) / L))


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
        qd = s * _rot(X, sigma * theta)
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


@evaluable
def check_phi_diffeomorphism(case: Case, *, construction: Construction = PAPER, n_ray: int = 64,
                             unit_tol: float = 1e-9, ray_tol: float = 1e-9, det_tol: float = 1e-12) -> ClaimResult:
    r""":math:`\varphi` maps the cell diffeomorphically onto the disk.

    At the case's interior point: :math:`|\varphi| \le 1 +` ``unit_tol`` (``< 1`` up to
    rounding: near a vertex :math:`1 - |\varphi|` is below the resolution of a double),
    :math:`\det D\varphi > 0` (relative to :math:`\|D\varphi\|_F^2`, down to ``-det_tol``:
    at points where :math:`|\varphi|` rounds to 1 the determinant is at rounding level); at the face point ``extra``: :math:`||\varphi| - 1| \le`
    ``unit_tol``; along the ray from the centre through the interior point to the boundary,
    :math:`\varphi` stays on one ray of the disk (cross product ``<= ray_tol``) and moves
    outward (increments ``>= -ray_tol``): injective.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    n_ray : int, keyword-only
        Points on the ray from the centre through the case's point to the boundary.
    unit_tol : float, keyword-only
        Allowed excess of ``|phi|`` over 1 inside, and of ``||phi| - 1|`` on a face.
    ray_tol : float, keyword-only
        Allowed cross product (leaving the disk's ray) and decrease of ``|phi|`` along it.
    det_tol : float, keyword-only
        Allowed negative ``det Dphi``, relative to ``|Dphi|_F**2``.
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    if case.point[0] == "face":
        return invalid("interior point needed")
    v = cell.vertices
    q = place_point(v, case.point)
    fq = place_point(v, case.extra)
    if not np.all(cell.distances(q) > 0):
        return invalid("point not interior")
    c = cell.diskmap.center
    d = q - c
    nd = cell.normals @ d
    with np.errstate(divide="ignore"):
        tt = np.where(nd < 0, cell.distances(c) / -nd, np.inf)
    b = c + float(tt.min()) * d
    ts = np.linspace(0.0, 1.0, n_ray + 1)[1:]
    pts = c + ts[:, None] * (b - c)
    pts = np.vstack([pts[:-1], q[None]])
    order = np.argsort(np.r_[ts[:-1], 1.0 / float(tt.min())])
    pts = pts[order]
    every = np.vstack([q[None], fq[None], pts, b[None]])
    ok = np.all(np.isfinite(every), axis=1)  # at the centre the ray is undefined (NaN): inconclusive, below
    P, J = np.full(every.shape, np.nan), np.full(every.shape + (2,), np.nan)
    P[ok], J[ok] = construction.phi(cell, every[ok])
    pq, pf, pr, pb = P[0], P[1], P[2:-1], P[-1]
    det = float(np.linalg.det(J[0]))
    ub = pb / max(float(np.hypot(*pb)), 1e-300)
    proj = pr @ ub
    cross = np.abs(pr[:, 0] * ub[1] - pr[:, 1] * ub[0])
    inc = np.diff(np.r_[0.0, proj])
    nums = {"point": q.tolist(), "abs_phi": float(np.hypot(*pq)), "det_Dphi": det,
            "det_over_norm2": det / max(float(np.sum(J[0] ** 2)), 1e-300),
            "face_point": fq.tolist(), "abs_phi_face_minus_1": float(np.hypot(*pf) - 1),
            "min_ray_increment": float(inc.min()), "max_ray_cross": float(cross.max())}
    rel_det = det / max(float(np.sum(J[0] ** 2)), 1e-300)
    holds = (np.hypot(*pq) <= 1 + unit_tol and rel_det > -det_tol and abs(np.hypot(*pf) - 1) <= unit_tol
             and inc.min() >= -ray_tol and cross.max() <= ray_tol)
    s = np.linalg.norm(pts - c, axis=1) / float(np.linalg.norm(b - c))
    return ClaimResult(holds=bool(holds), numbers=nums,
                       trace={"path": pts.tolist(), "x": s.tolist(), "y": proj.tolist(),
                              "xlabel": "fraction of the ray", "ylabel": "phi along the ray"})


def check_no_critical_point(case: Case, *, construction: Construction = PAPER) -> ClaimResult:
    r"""Return the pulled-back potential has no critical point inside: :math:`X(q) \ne 0`, finite.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    q = place_point(cell.vertices, case.point)
    if case.point[0] == "face" or not np.all(cell.distances(q) > 0):
        return invalid("point not interior")
    X = construction.field_and_jacobian(cell, q)[0]
    nX = float(np.hypot(*X))
    return ClaimResult(holds=bool(np.isfinite(nX) and nX > 0),
                       numbers={"point": q.tolist(), "abs_X_times_T_over_L": nX * T / L},
                       trace={"path": [q.tolist()], "arrows": [[q.tolist(), X.tolist()]]})


@evaluable
def check_boundary_orthogonal(case: Case, *, construction: Construction = PAPER,
                              angle_tol: float = 1e-6, round_factor: float = 1e4,
                              max_allowed: float = 1e-2) -> ClaimResult:
    r"""``X`` is orthogonal to the boundary: inward on inlet faces, outward on the outlet.

    At a face point (away from the vertices), the angle between ``X`` and the face's
    inward normal must be at most ``allowed`` (inlet) or ``pi - allowed`` at least (outlet),
    ``allowed = angle_tol + round_factor * eps * c`` with the cancellation
    ``c = |Dphi| |grad gamma_d| / |X|`` (slivers and near-exit-vertex points cancel badly).
    Points where ``allowed > max_allowed`` are inconclusive: double precision cannot tell
    the direction of ``X`` there.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    angle_tol : float, keyword-only
        Base angle tolerance, radians.
    round_factor : float, keyword-only
        Multiple of ``eps * c`` (machine epsilon times the cancellation) added to it.
    max_allowed : float, keyword-only
        Largest tolerance, radians; a point needing more is inconclusive.
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    kind, face = case.point[0], int(case.point[1]) % len(cell.vertices)
    if kind != "face":
        return invalid("face point needed")
    q = place_point(cell.vertices, case.point)
    n = cell.normals[cell.face_line[face]]
    X = construction.field_and_jacobian(cell, q)[0]
    if not np.all(np.isfinite(X)) or np.hypot(*X) == 0:
        return ClaimResult(holds=False, numbers={"point": q.tolist(), "X": X.tolist(), "reason": "X zero/non-finite"})
    ang = float(_theta(X, n))
    outlet = face == cell.outlet
    want = math.pi if outlet else 0.0
    err = abs(ang - want)
    # rounding: X = -Dphi^T grad(gamma_d) may cancel to far below |Dphi| |grad gamma_d|
    P, J = construction.phi(cell, q)
    G = cell.disk_potential.gradient(P)
    cond = float(np.linalg.norm(J, 2) * np.hypot(*G) / np.hypot(*X))
    allowed = angle_tol + round_factor * np.finfo(float).eps * cond
    if allowed > max_allowed:
        return invalid(f"ill-conditioned: |X| is {1 / cond:.1e} of |Dphi| |grad gamma_d| (inconclusive)")
    return ClaimResult(holds=bool(err <= allowed),
                       numbers={"point": q.tolist(), "face": face, "outlet": bool(outlet),
                                "angle_to_inward_normal": ang, "error": err, "cancellation": cond,
                                "allowed": float(allowed)},
                       trace={"path": [q.tolist()], "arrows": [[q.tolist(), (X / np.hypot(*X) * 0.2 * L).tolist()]]})


@evaluable
def check_harmonic(case: Case, *, construction: Construction = PAPER, h_frac: float = 1e-2,
                   rel_tol: float = 1e-3, abs_tol: float = 1e-7) -> ClaimResult:
    r""":math:`\gamma_d` is harmonic: 5-point Laplacian ~ 0 at a disk point.

    The disk point is ``r (cos t, sin t)`` with ``(r, t) = extra``; second differences with
    ``h = h_frac (1 - r)`` and ``h/2`` combined by Richardson extrapolation (error ``O(h^4)``);
    holds if ``|lap| <= rel_tol * (|d_xx| + |d_yy|) + abs_tol * V_b / (1 - r)**2``.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    h_frac : float, keyword-only
        Difference step as a fraction of the distance ``1 - r`` to the circle.
    rel_tol : float, keyword-only
        Tolerance relative to ``|d_xx| + |d_yy|``.
    abs_tol : float, keyword-only
        Absolute tolerance, in units of ``V_b / (1 - r)**2``.
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    r, a = case.extra
    p = r * np.array([math.cos(a), math.sin(a)])
    g = cell.disk_potential.value

    def second(h):
        v = g(np.array([p, p + [h, 0], p - [h, 0], p + [0, h], p - [0, h]]))
        return (v[1] + v[2] - 2 * v[0]) / h**2, (v[3] + v[4] - 2 * v[0]) / h**2

    h = h_frac * (1 - r)
    (ax, ay), (bx, by) = second(h), second(h / 2)
    dxx, dyy = (4 * bx - ax) / 3, (4 * by - ay) / 3  # Richardson: O(h^4)
    lap = float(dxx + dyy)
    bound = rel_tol * (abs(dxx) + abs(dyy)) + abs_tol * construction.V_b / (1 - r) ** 2
    return ClaimResult(holds=bool(abs(lap) <= bound),
                       numbers={"disk_point": p.tolist(), "laplacian": lap, "bound": float(bound),
                                "alpha": list(cell.alpha)})


@evaluable
def check_alpha_intervals(case: Case, *, construction: Construction = PAPER) -> ClaimResult:
    r"""Return the paper's :math:`\alpha_0 \in (-\pi, -\pi/2)`, :math:`\alpha_1 \in (\pi/2, \pi)` (MATH §2 rotation).

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    a0, a1 = cell.alpha
    holds = -math.pi < a0 < -math.pi / 2 and math.pi / 2 < a1 < math.pi
    return ClaimResult(holds=bool(holds), numbers={"alpha0": a0, "alpha1": a1},
                       trace={"path": [cell.diskmap.center.tolist()]})
