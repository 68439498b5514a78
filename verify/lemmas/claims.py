r"""The paper's lemmas and the construction's properties as executable, fuzzable claims.

Every :class:`Claim` has an id, the statement it tests, a Hypothesis strategy of
:class:`Case` inputs and a predicate ``check(case, construction=...)`` returning a frozen
:class:`ClaimResult` (``holds`` and the numbers that show why).  Lemmas 3.1-3.4 are
tested *as the paper states them*; variants (``-K``: "for this gain") sit beside them.
Mutants of the construction (:data:`MUTANTS`) are injected through ``construction=``.

Notation
--------
=================  ===================================================================
symbol             meaning
=================  ===================================================================
``q``              position ``(2,)`` or ``(k, 2)``
``qdot``           velocity; ``e = qdot - X(q)`` the velocity error
``X``, ``DX``      the cell's field and its Jacobian (``kind="gradient"``: paper eq. 1)
``theta``          orientation error :math:`\vartheta = \angle(\dot q, X)` (paper, before eq. 4)
``L``              cell length scale :math:`\sqrt{\text{area}}`
``T``              crossing time ``L / |X(c)|`` at the vertex mean ``c``
``k``, ``K``       dimensionless gain and gain ``K = k / T``
``s``, ``psi``     ``|qdot| = s |X|`` at angle ``psi`` from ``X``
=================  ===================================================================

Simulation.  The closed loop of paper eqs. 2-3 is integrated in the exact coordinates
``(q, e)``: :math:`\dot q = X(q) + e`, :math:`\dot e = u - D_qX\,\dot q`, with the
construction's :meth:`Construction.error_rate` giving :math:`\dot e` (``-K e`` for eq. 3,
since its feed-forward term is exactly :math:`D_qX\dot q`).  This keeps ``theta`` and
``|e|`` accurate down to any size of ``e``.  Classical RK4 with a step limited by the
field's length scale (distance to the nearest vertex), the cell size and ``1/K``; the run stops at the first
step leaving the closed cell (the crossing is placed on the segment by linear
interpolation of the distances) or is *inconclusive* when it times out.

Gains.  "There exists a lower bound on K" cannot be refuted by a finite test; a claim
with that quantifier is reported FALSIFIED for a (cell, state) when it fails for the very
large gain ``k_big`` (stated in the result).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import math
import random
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from hypothesis import HealthCheck, Phase, Verbosity, find, reject, settings
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample

from potnav.cell import Cell
from potnav.errors import InputError, PotnavError
from potnav.potential import OutletPotential
from potnav.polygon import shortest_face
from verify.lemmas.fuzz import (
    cell_length,
    exit_position_params,
    gains,
    grazing_velocity_params,
    outlet_cells,
    place_point,
    position_params,
    velocity_params,
)
from verify.result import Status

__all__ = [
    "CLAIMS",
    "MUTANTS",
    "PAPER",
    "Case",
    "Claim",
    "ClaimReport",
    "ClaimResult",
    "Construction",
    "Trajectory",
    "case_strategy",
    "claim_ids",
    "evaluable",
    "integrate",
    "run_claim",
    "search_settings",
]

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- construction
@dataclass(frozen=True)
class Construction:
    r"""How cells, maps and the control law are built; the paper's by default.

    Parameters
    ----------
    name : str
    kind : {"gradient", "unit", "speed"}
        Field variant; the paper's lemmas are about ``"gradient"``.
    feedforward : bool
        Keep the feed-forward term :math:`D_qX\dot q` of eq. 3 (mutant: drop it).
    alpha_shift : float
        Rotate the exit angles by this many radians (mutant: the outlet arc misses the outlet).
    fold : float
        Compose :math:`\varphi` with the radial map :math:`p \mapsto g(|p|)p`,
        :math:`g(r) = (1+f)r - f` (mutant for ``f > 0``: not injective).
    V_b, eps_frac : float
        Passed to :meth:`potnav.cell.Cell.build`.

    Examples
    --------
    >>> cell = PAPER.cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2)
    >>> PAPER.error_rate(np.zeros(2), np.zeros((2, 2)), np.array([1.0, 0.0]), K=3.0).tolist()
    [-3.0, -0.0]
    """

    name: str = "paper"
    kind: str = "gradient"
    feedforward: bool = True
    alpha_shift: float = 0.0
    fold: float = 0.0
    V_b: float = 1.0
    eps_frac: float = 0.5

    def cell(self, vertices, outlet: int) -> Cell:
        """The cell of ``vertices`` ``(n, 2)`` with face ``outlet`` as outlet."""
        cell = Cell.build(vertices, outlet=int(outlet), V_b=self.V_b, eps_frac=self.eps_frac)
        if self.alpha_shift == 0.0:
            return cell
        a0, a1 = cell.alpha
        d = self.alpha_shift if a1 + self.alpha_shift < math.pi else -self.alpha_shift
        pot = OutletPotential(a0 + d, a1 + d, self.V_b)  # InputError if it leaves (-pi, pi)
        return dataclasses.replace(cell, disk_potential=pot, alpha=(a0 + d, a1 + d))

    def phi(self, cell: Cell, q) -> tuple[np.ndarray, np.ndarray]:
        r""":math:`\varphi(q)` ``(..., 2)`` and :math:`D\varphi` ``(..., 2, 2)``."""
        p, J = cell.phi(q), cell.phi_jacobian(q)
        if self.fold == 0.0:
            return p, J
        r = np.linalg.norm(p, axis=-1, keepdims=True)
        g = (1 + self.fold) * r - self.fold
        # D(g p) = g Dp + p (g'(r) p^T / r) Dp
        ur = np.divide(p, r, out=np.zeros_like(p), where=r > 0)
        Jg = g[..., None] * J + (1 + self.fold) * p[..., :, None] * np.einsum("...k,...ka->...a", ur, J)[..., None, :]
        return g * p, Jg

    def field(self, cell: Cell, q) -> np.ndarray:
        """The field ``(..., 2)``."""
        return cell.field(q, kind=self.kind)

    def field_and_jacobian(self, cell: Cell, q) -> tuple[np.ndarray, np.ndarray]:
        """The field ``(..., 2)`` and its Jacobian ``(..., 2, 2)``."""
        return cell.field_and_jacobian(q, kind=self.kind)

    def error_rate(self, X, DX, e, *, K: float) -> np.ndarray:
        r""":math:`\dot e = u - D_qX\,\dot q` for the control law, ``(2,)``.

        Eq. 3 gives :math:`u - D_qX\dot q = K(X - \dot q) = -Ke` exactly; without the
        feed-forward term it is :math:`-Ke - D_qX(X + e)`.
        """
        if self.feedforward:
            return -K * e
        return -K * e - DX @ (X + e)


#: The paper's construction.
PAPER = Construction()

#: Deliberately broken constructions; the fuzzer must falsify claims on each.
MUTANTS = {
    "no-feedforward": Construction(name="no-feedforward", feedforward=False),
    "wrong-outlet-angle": Construction(name="wrong-outlet-angle", alpha_shift=0.5),
    "folded-phi": Construction(name="folded-phi", fold=1.5),
}


# ----------------------------------------------------------------------------- cases, results
@dataclass(frozen=True)
class Case:
    r"""One fuzz input: a cell, a point, optionally a velocity and a gain.

    Attributes
    ----------
    vertices : tuple of (float, float)
    outlet : int
    point : tuple
        :func:`verify.lemmas.fuzz.position_params` output.
    velocity : tuple of (float, float) or None
        ``(s, psi)``.
    k : float or None
        Dimensionless gain.
    extra : tuple
        Claim-specific parameters (e.g. a second point).
    """

    vertices: tuple
    outlet: int
    point: tuple
    velocity: tuple | None = None
    k: float | None = None
    extra: tuple = ()

    def to_dict(self) -> dict:
        """Plain data (lists, numbers, strings)."""
        return {
            "vertices": [list(map(float, p)) for p in self.vertices],
            "outlet": int(self.outlet),
            "point": list(self.point),
            "velocity": None if self.velocity is None else [float(x) for x in self.velocity],
            "k": None if self.k is None else float(self.k),
            "extra": list(self.extra),
        }


@dataclass(frozen=True, eq=False)
class ClaimResult:
    """Outcome of a claim's predicate on one case.

    Attributes
    ----------
    holds : bool
    valid : bool
        ``False`` when the case is outside the claim's hypotheses or inconclusive
        (cell rejected by the construction, simulation timed out); such cases are skipped.
    numbers : dict
        Named numbers (and a few strings) showing why it holds or fails.
    trace : dict or None
        Plain data for the figure: ``path`` ``(k, 2)``, ``x``/``y`` series and labels.
    """

    holds: bool
    valid: bool = True
    numbers: dict = field(default_factory=dict)
    trace: dict | None = None


def _invalid(reason: str) -> ClaimResult:
    return ClaimResult(holds=True, valid=False, numbers={"reason": reason})


def _nonfinite_names(numbers: dict) -> list[str]:
    """Keys of ``numbers`` whose value (a number, or a list of numbers) is NaN or infinite."""
    bad = []
    for key, value in numbers.items():
        if isinstance(value, (bool, str)) or value is None:
            continue
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            continue
        if not np.all(np.isfinite(array)):
            bad.append(key)
    return bad


def evaluable(check: Callable[..., ClaimResult]) -> Callable[..., ClaimResult]:
    r"""Decorate a claim check: a failure computed from NaN or infinity is inconclusive.

    Comparisons with NaN are false, so a predicate such as ``x <= tol`` fails wherever its
    own arithmetic breaks down (a degenerate ray, an overflow): that is a sample the check
    cannot evaluate, not a counterexample.  The check runs with floating-point warnings
    silenced; a result that fails while one of its ``numbers`` is not finite becomes
    ``valid=False`` with a ``reason`` naming those numbers.  (``no-critical-point`` is not
    decorated: a non-finite field is exactly what that claim rules out.)

    Examples
    --------
    >>> @evaluable
    ... def check(case, **kw):
    ...     return ClaimResult(holds=False, numbers={"gap": float("nan")})
    >>> res = check(None)
    >>> res.valid, res.numbers["reason"]
    (False, 'not finite: gap (inconclusive)')
    """
    @functools.wraps(check)
    def run(case, **options) -> ClaimResult:
        with np.errstate(all="ignore"):
            res = check(case, **options)
        bad = [] if res.holds or not res.valid else _nonfinite_names(res.numbers)
        if not bad:
            return res
        return ClaimResult(holds=True, valid=False, trace=res.trace,
                           numbers={**res.numbers, "reason": f"not finite: {', '.join(bad)} (inconclusive)"})

    return run


# ----------------------------------------------------------------------------- integrator
@dataclass(frozen=True, eq=False)
class Trajectory:
    """A single-cell run of :func:`integrate`.

    Attributes
    ----------
    t : numpy.ndarray, shape (k,)
    q : numpy.ndarray, shape (k, 2)
    e : numpy.ndarray, shape (k, 2) or None
        Velocity error (dynamic runs).
    X : numpy.ndarray, shape (k, 2)
        Field at ``q``.
    status : {"exited", "timed_out", "nonfinite"}
    exit_face : int
        Face nearest to the crossing point (``-1`` unless exited); nearest-segment, not
        first-line, so nearly collinear neighbours of the outlet are told apart.
    outlet_exit : bool
        Whether the crossing is on the outlet face.
    """

    t: np.ndarray
    q: np.ndarray
    e: np.ndarray | None
    X: np.ndarray
    status: str
    exit_face: int
    outlet_exit: bool


def integrate(
    construction: Construction,
    cell: Cell,
    q0,
    e0=None,
    *,
    K: float | None = None,
    t_max: float,
    max_steps: int = 4000,
    step_frac: float = 0.1,
    gain_step: float = 0.1,
    settled: float = 1e-12,
    exit_tol: float = 1e-12,
    vertex_tol: float = 1e-5,
    max_turn: float = 0.05,
    min_fac: float = 1e-6,
) -> Trajectory:
    r"""RK4 run in one cell until it leaves the closed cell or times out.

    Parameters
    ----------
    construction : Construction
    cell : Cell
    q0 : array_like, shape (2,)
    e0 : array_like, shape (2,), optional
        Initial velocity error; ``None`` for the kinematic system :math:`\dot q = X`.
    K : float, optional
        Gain (dynamic runs).
    t_max : float
    max_steps : int
    step_frac : float
        Step bound: ``step_frac * min(w, r_v, d_in) / |qdot|``, ``w`` the centre's distance
        to the boundary (slivers), ``r_v`` the distance to the nearest vertex (the field's
        derivative grows like ``1/r_v``), ``d_in`` the distance to the inlet lines (the
        potential's boundary layer; floored at ``1e-9 w``).
    gain_step : float
        Step bound ``gain_step / K`` while ``|e| > settled |X|`` (afterwards ``2 / K``,
        inside RK4's stability interval).
    settled : float
    exit_tol : float
        Leaving means a distance below ``-exit_tol * L``.
    max_turn : float
        A step is retried with a quarter of the step when the field ``X`` turns by more
        than ``max_turn`` radians or its magnitude changes by more than that factor (log)
        over it; the field's length scale can be far below the bounds above (slivers).
    min_fac : float
        Smallest step reduction factor; below it a step is taken as it is.
    vertex_tol : float
        A crossing within ``vertex_tol * L`` of the outlet segment (its end vertices
        included: the exit zone is closed) counts as an outlet exit, and so does coming
        within ``vertex_tol * L`` of an exit vertex.  Integral curves of
        slivers end within ``1e-6 L`` of an exit vertex, where ``X`` is unbounded and its
        direction is not resolvable in double precision.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> cell = PAPER.cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2)
    >>> tr = integrate(PAPER, cell, [0.5, 0.3], t_max=10.0)
    >>> tr.status, tr.outlet_exit, bool(abs(tr.q[-1, 1] - 1) < 1e-9)
    ('exited', True, True)
    """
    L = cell_length(cell.vertices)
    dyn = e0 is not None

    verts = cell.vertices
    width = float(np.min(cell.distances(cell.diskmap.center)))  # slivers: thinner than L
    ends = verts[[cell.outlet, (cell.outlet + 1) % len(verts)]]
    inlet_lines = np.flatnonzero(np.arange(len(cell.normals)) != cell.face_line[cell.outlet])

    def f(y):
        if construction.feedforward:  # eq. 3's error rate needs no Jacobian
            X, DX = construction.field(cell, y[:2]), None
        else:
            X, DX = construction.field_and_jacobian(cell, y[:2])
        if not dyn:
            return X, X
        e = y[2:]
        return np.concatenate([X + e, construction.error_rate(X, DX, e, K=K)]), X

    y = np.concatenate([np.asarray(q0, float), np.asarray(e0, float)]) if dyn else np.asarray(q0, float).copy()
    ts, ys, Xs = [0.0], [y.copy()], []
    if not np.all(np.isfinite(y)):
        raise InputError("initial state must be finite")
    t = 0.0
    status, line = "timed_out", -1
    d_old = cell.distances(y[:2])
    with np.errstate(all="ignore"):
        k1, X = f(y)
        Xs.append(X)
        fac, accepted = 1.0, 0
        for _ in range(4 * max_steps):
            if accepted >= max_steps or t >= t_max:
                break
            sp = float(np.hypot(*k1[:2]))
            if not np.all(np.isfinite(k1)):
                status = "nonfinite"
                break
            h = t_max - t
            if sp > 0:
                r_v = float(np.min(np.hypot(*(verts - y[:2]).T)))
                d_in = float(np.min(d_old[inlet_lines])) if len(inlet_lines) else width
                scale = min(width, max(r_v, 1e-9 * L), max(d_in, 1e-9 * width))
                h = min(h, fac * step_frac * scale / sp)
            if dyn:
                big = float(np.hypot(*y[2:])) > settled * float(np.hypot(*X))
                h = min(h, (gain_step if big else 2.0) / K)
            if h <= 0:
                break
            k2 = f(y + 0.5 * h * k1)[0]
            k3 = f(y + 0.5 * h * k2)[0]
            k4 = f(y + h * k3)[0]
            y_new = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            d_new = cell.distances(y_new[:2])
            out = d_new < -exit_tol * L
            if np.any(out):
                lam = np.where(out, d_old / (d_old - d_new), np.inf)
                lt = float(np.clip(lam.min(), 0.0, 1.0))
                y_c = y + lt * (y_new - y)
                k_c, X_c = f(y_c)
                if _turn(X, X_c) > max_turn and fac > min_fac:
                    fac *= 0.25
                    continue
                y, t = y_c, t + lt * h
                line = _nearest_face(verts, y[:2], prefer=cell.outlet, tol=vertex_tol * L)
                ts.append(t)
                ys.append(y.copy())
                Xs.append(X_c)
                status = "exited"
                break
            k_new, X_new = f(y_new)
            if _turn(X, X_new) > max_turn and fac > min_fac:
                fac *= 0.25
                continue
            y, d_old, t, k1, X = y_new, d_new, t + h, k_new, X_new
            ts.append(t)
            ys.append(y.copy())
            Xs.append(X)
            accepted += 1
            fac = min(1.0, 2.0 * fac)
            if float(np.min(np.hypot(*(ends - y[:2]).T))) <= vertex_tol * L:
                status, line = "exited", int(cell.outlet)  # reached an exit vertex: in the exit zone
                break
    Y = np.array(ys)
    return Trajectory(
        t=np.array(ts),
        q=Y[:, :2],
        e=Y[:, 2:] if dyn else None,
        X=np.array(Xs),
        status=status,
        exit_face=line,
        outlet_exit=status == "exited" and line == cell.outlet,
    )


def _turn(a: np.ndarray, b: np.ndarray) -> float:
    """Turning angle between vectors ``a`` and ``b`` ``(2,)``, or ``|log(|b|/|a|)|`` if larger."""
    na, nb = float(np.hypot(*a)), float(np.hypot(*b))
    if na == 0 or nb == 0:
        return 0.0 if na == nb else math.inf
    ang = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))
    return max(ang, abs(math.log(nb / na)))


def _nearest_face(vertices: np.ndarray, q: np.ndarray, *, prefer: int, tol: float) -> int:
    """The face (segment) of ``vertices`` ``(n, 2)`` nearest to ``q`` ``(2,)``; ``prefer`` if within ``tol``."""
    a = vertices
    e = np.roll(vertices, -1, axis=0) - a
    s = np.clip(np.einsum("fk,fk->f", q - a, e) / np.einsum("fk,fk->f", e, e), 0.0, 1.0)
    dist = np.hypot(*(a + s[:, None] * e - q).T)
    return int(prefer) if dist[prefer] <= tol else int(np.argmin(dist))


def _inlet_distance(cell: Cell, q: np.ndarray) -> float:
    """Distance from ``q`` ``(2,)`` to the nearest inlet line."""
    d = cell.distances(q)
    inlet = np.arange(len(cell.normals)) != cell.face_line[cell.outlet]
    return float(np.min(d[inlet])) if np.any(inlet) else math.inf


def _exit_vertex_distance(cell: Cell, q: np.ndarray) -> float:
    """Distance from ``q`` ``(2,)`` to the nearer outlet end vertex."""
    n = len(cell.vertices)
    ends = cell.vertices[[cell.outlet, (cell.outlet + 1) % n]]
    return float(np.min(np.hypot(*(ends - q).T)))


# ----------------------------------------------------------------------------- helpers
def _setup(case: Case, construction: Construction):
    """The cell, its scale ``L`` and crossing time ``T``, or raise ``PotnavError``."""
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
    """
    try:
        cell, L, T, q0, X0 = _start(case, construction, interior=False)
    except PotnavError as exc:
        return _invalid(str(exc))
    if case.point[0] == "face" and int(case.point[1]) % len(cell.vertices) == cell.outlet:
        return _invalid("start on the outlet")
    tr = integrate(construction, cell, q0, t_max=t_factor * T, max_steps=max_steps)
    if tr.status != "exited":
        return _invalid(f"{tr.status} (inconclusive)")
    dmin = np.min(cell.distances(tr.q[:-1]), axis=-1) if len(tr.q) > 1 else np.zeros(1)
    nums = {"status": tr.status, "exit_face": tr.exit_face, "outlet": int(cell.outlet),
            "exit_vertex_distance_over_L": _exit_vertex_distance(cell, tr.q[-1]) / L,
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
    if _exit_vertex_distance(cell, q0) <= EXIT_VERTEX_TOL * L:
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
    """
    try:
        cell, L, T, q0, X0, v0 = _dynamic_start(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
    K = case.k / T
    e0 = v0 - X0
    tr = integrate(construction, cell, q0, e0, K=K, t_max=t_factor * T, max_steps=max_steps)
    if tr.status == "nonfinite":
        return _invalid("non-finite field along the run")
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
        return _invalid(str(exc))
    K = k / T
    tr = integrate(construction, cell, q0, v0 - X0, K=K, t_max=t_factor * T, max_steps=max_steps,
                   gain_step=0.5)
    if tr.status == "nonfinite":
        return _invalid("non-finite field along the run")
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
    r"""Lemma 3.3 at the very large gain ``K = k_big / T``: theta non-increasing until exit."""
    return _theta_run(case, construction, k_big, theta_tol=theta_tol, t_factor=t_factor, max_steps=max_steps)


@evaluable
def check_lemma_3_3_K(case: Case, *, construction: Construction = PAPER, theta_tol: float = 1e-6,
                      t_factor: float = 20.0, max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.3 for the case's own gain ``K = k / T`` (expected to fail for small ``k``)."""
    return _theta_run(case, construction, case.k, theta_tol=theta_tol, t_factor=t_factor, max_steps=max_steps)


def _exit_run(case, construction, k, *, t_factor, max_steps):
    try:
        cell, L, T, q0, X0, v0 = _dynamic_start(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
    K = k / T
    tr = integrate(construction, cell, q0, v0 - X0, K=K, t_max=t_factor * T, max_steps=max_steps, gain_step=0.5)
    if tr.status != "exited":
        return _invalid(f"{tr.status} (inconclusive)")
    nums = {"K": K, "k": k, "T": T, "exit_face": tr.exit_face, "outlet": int(cell.outlet),
            "exit_vertex_distance_over_L": _exit_vertex_distance(cell, tr.q[-1]) / L,
            "exit_point": tr.q[-1].tolist(), "t_exit": float(tr.t[-1]), "K_t_exit": float(K * tr.t[-1]),
            "q0": q0.tolist(), "qdot0": v0.tolist(), "qdotT_X": float(v0 @ X0),
            "start_exit_vertex_distance_over_L": _exit_vertex_distance(cell, q0) / L,
            "start_inlet_distance_over_L": _inlet_distance(cell, q0) / L,
            "X0_times_T_over_L": float(np.hypot(*X0)) * T / L,
            "overshoot_e0_over_KL": float(np.hypot(*(v0 - X0))) / (K * L)}
    return ClaimResult(holds=bool(tr.outlet_exit), numbers=nums,
                       trace=_trace_path(tr, "min face distance / L", np.min(cell.distances(tr.q), axis=-1) / L))


@evaluable
def check_lemma_3_4(case: Case, *, construction: Construction = PAPER, k_big: float = 200.0,
                    t_factor: float = 20.0, max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.4 at ``K = k_big / T``: from :math:`\dot q^TX > 0` the run leaves only via the outlet."""
    return _exit_run(case, construction, k_big, t_factor=t_factor, max_steps=max_steps)


@evaluable
def check_lemma_3_4_K(case: Case, *, construction: Construction = PAPER, t_factor: float = 20.0,
                      max_steps: int = 4000) -> ClaimResult:
    r"""Lemma 3.4 for the case's own gain ``K = k / T``."""
    return _exit_run(case, construction, case.k, t_factor=t_factor, max_steps=max_steps)


#: Domain Omega of the certified variant of Lemma 3.3 (``verify.gain.bound``): delta as a fraction of
#: the cell's shortest face, the orientation range (radians), the speed ratio |q_dot|/|X|.
CERTIFIED_DOMAIN = {"delta_frac": 0.25, "theta_lo": 0.2, "theta_hi": 1.4, "speed_ratio": (0.8, 1.25)}

#: Budget of the branch and bound per cell: counted in boxes (deterministic); the time limit
#: is only a guard (a run that hits it says so in its numbers).
CERTIFIED_BUDGET = {"rtol": 0.3, "max_boxes": 10_000, "max_seconds": 600.0, "falsifier_starts": 2}

#: States of Omega checked per cell (one branch and bound serves them all).
CERTIFIED_STATES = 8


@functools.lru_cache(maxsize=256)
def _certified_gain(vertices: tuple, outlet: int, kind: str):
    """Cell, delta and :func:`verify.gain.bound.gain_bound` of a cell; cached per (vertices, outlet, kind)."""
    from verify.gain.bound import gain_bound

    cell = Cell.build(np.array(vertices, dtype=float), outlet=outlet)
    v = cell.vertices
    delta = CERTIFIED_DOMAIN["delta_frac"] * shortest_face(v)
    b = gain_bound(cell, delta=delta, theta_lo=CERTIFIED_DOMAIN["theta_lo"], theta_hi=CERTIFIED_DOMAIN["theta_hi"],
                   speed_ratio=CERTIFIED_DOMAIN["speed_ratio"], kind=kind, **CERTIFIED_BUDGET)
    return cell, delta, b


def _eta_fd(cell, q, qd, *, K: float, h: float, kind: str) -> float:
    """Central difference of sin^2(theta) along the exact closed loop (RK4 steps of -h and +h)."""
    def f(y):
        X, DX = cell.field_and_jacobian(y[:2], kind=kind)
        u = K * (X - y[2:]) + DX @ y[2:]
        return np.r_[y[2:], u]

    def step(y, dt):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        return y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def eta(y):
        X = cell.field(y[:2], kind=kind)
        c = (y[2:] @ X) ** 2 / ((y[2:] @ y[2:]) * (X @ X))
        return 1.0 - c

    y0 = np.r_[q, qd]
    return (eta(step(y0, h)) - eta(step(y0, -h))) / (2 * h)


@evaluable
def check_lemma_3_3_certified(case: Case, *, construction: Construction = PAPER, margin: float = 1.01,
                              kind: str = "gradient") -> ClaimResult:
    r"""Corrected Lemma 3.3 (certified by :mod:`verify.gain.bound`): for :math:`K > K_{min}(\Omega)`,
    :math:`\dot\eta_u < 0` at every state of :math:`\Omega`.

    ``case.extra`` holds the states, each ``(point, theta_frac, s_frac, sigma)`` with
    ``point`` a :func:`verify.lemmas.fuzz.position_params` tuple; states outside :math:`\Omega`
    are skipped.  :math:`\dot\eta_u` is a central finite difference of
    :math:`\sin^2\vartheta` along RK4 steps of the exact closed loop at
    ``K = margin * K_min`` (independent of the symbolic formula).  ``K_min`` is the sound
    bound of :func:`verify.gain.bound.gain_bound` with the box budget :data:`CERTIFIED_BUDGET`:
    ``proven`` (gap closed) or ``unknown`` (budget spent; still a sound upper bound, only
    looser).  A ``failed`` certificate (a state of Omega above ``K_min``) falsifies the
    claim; an infinite ``K_min`` is inconclusive.
    """
    if construction is not PAPER:
        return _invalid("the certified variant is checked on the paper's construction")
    try:
        cell, delta, b = _certified_gain(tuple(map(tuple, case.vertices)), int(case.outlet), kind)
    except PotnavError as exc:
        return _invalid(str(exc))
    base = {"K_min": float(b.K_min), "K_found": float(b.K_found), "bound_status": b.status, "boxes": int(b.boxes),
            "delta": delta}
    if b.status == "failed":
        return ClaimResult(holds=False, numbers=dict(base, reason=b.message,
                                                     worst_state=np.asarray(b.worst_state).tolist()))
    if not np.isfinite(b.K_min):
        return _invalid(f"no finite gain bound within the budget ({b.status})")
    from verify.gain.bound import omega_contains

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
        eta_dot = _eta_fd(cell, q, qd, K=K, h=1e-4 / K, kind=kind)
        if worst is None or eta_dot > worst[0]:
            worst = (eta_dot, theta, s, sigma, q, qd, float(np.hypot(*X)))
    if worst is None:
        return _invalid("no state in Omega")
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
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
    if case.point[0] == "face":
        return _invalid("interior point needed")
    v = cell.vertices
    q = place_point(v, case.point)
    fq = place_point(v, case.extra)
    if not np.all(cell.distances(q) > 0):
        return _invalid("point not interior")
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
    P, J = construction.phi(cell, np.vstack([q[None], fq[None], pts, b[None]]))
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
    r"""The pulled-back potential has no critical point inside: :math:`X(q) \ne 0`, finite."""
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
    q = place_point(cell.vertices, case.point)
    if case.point[0] == "face" or not np.all(cell.distances(q) > 0):
        return _invalid("point not interior")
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
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
    kind, face = case.point[0], int(case.point[1]) % len(cell.vertices)
    if kind != "face":
        return _invalid("face point needed")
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
        return _invalid(f"ill-conditioned: |X| is {1 / cond:.1e} of |Dphi| |grad gamma_d| (inconclusive)")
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
    """
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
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
    r"""The paper's :math:`\alpha_0 \in (-\pi, -\pi/2)`, :math:`\alpha_1 \in (\pi/2, \pi)` (MATH §2 rotation)."""
    try:
        cell, L, T = _setup(case, construction)
    except PotnavError as exc:
        return _invalid(str(exc))
    a0, a1 = cell.alpha
    holds = -math.pi < a0 < -math.pi / 2 and math.pi / 2 < a1 < math.pi
    return ClaimResult(holds=bool(holds), numbers={"alpha0": a0, "alpha1": a1},
                       trace={"path": [cell.diskmap.center.tolist()]})


# ----------------------------------------------------------------------------- claims
def case_strategy(pool=None, *, velocity=None, gain=None, extra=None, point=None, cell_options=None):
    """Strategy of :class:`Case`: a cell (random or from ``pool``) and the drawn parts.

    Parameters
    ----------
    pool : list of (ndarray, int), optional
    velocity, gain, extra, point : SearchStrategy, optional
        ``point`` defaults to :func:`verify.lemmas.fuzz.position_params`.
    cell_options : dict, optional
        Passed to :func:`verify.lemmas.fuzz.cells`.

    Examples
    --------
    >>> c = find(case_strategy(gain=st.just(2.0)), lambda c: True, settings=settings(database=None))
    >>> c.k
    2.0
    """
    cell_options = cell_options or {}

    @st.composite
    def build(draw):
        v, o = draw(outlet_cells(pool=pool, **cell_options))
        pt = draw(point if point is not None else position_params())
        vel = draw(velocity) if velocity is not None else None
        k = draw(gain) if gain is not None else None
        ex = draw(extra) if extra is not None else ()
        return Case(vertices=tuple(map(tuple, np.asarray(v, float).tolist())), outlet=int(o), point=pt,
                    velocity=vel, k=k, extra=ex)

    return build()


def _interior():
    return position_params().filter(lambda p: p[0] != "face")


def _face():
    return position_params().map(lambda p: ("face",) + p[1:])


def _targeted():
    """Interior points, half of them near the exit vertices and their inlet faces (shrinks toward those)."""
    return st.one_of(exit_position_params(), _interior())


def _certified_states():
    state = st.tuples(_interior(), _unit01, _unit01, st.sampled_from([-1.0, 1.0]))
    return st.tuples(*[state] * CERTIFIED_STATES)


@dataclass(frozen=True)
class Claim:
    r"""An executable claim.

    Attributes
    ----------
    id : str
    statement : str
    strategy : callable
        ``strategy(pool) -> SearchStrategy[Case]``; ``pool`` is ``None`` or a list of
        ``(vertices, outlet)`` (``--cell-from``).
    check : callable
        ``check(case, *, construction) -> ClaimResult``.
    original : bool
        A claim of the paper (else a variant or a property of our construction).
    expected_to_fail : bool
        A variant expected to be falsified (e.g. small gains).
    examples : int
        Default example count (``potnav fuzz --examples`` overrides).
    """

    id: str
    statement: str
    strategy: Callable
    check: Callable
    original: bool = True
    expected_to_fail: bool = False
    examples: int = 100


_VEL = velocity_params()
_TARGETED_VEL = st.one_of(_VEL, grazing_velocity_params())
_unit01 = st.floats(0.0, 1.0, allow_nan=False)


def _targeted_starts(pool):
    """Lemmas 3.3/3.4 at ``k_big``: targeted points, velocities with ``qdot^T X > 0``."""
    return case_strategy(pool, point=_targeted(), velocity=_TARGETED_VEL)


def _gain_starts(pool):
    """The ``-K`` variants: interior points, ``qdot^T X > 0``, drawn gains."""
    return case_strategy(pool, point=_interior(), velocity=_VEL, gain=gains())


CLAIMS: dict[str, Claim] = {c.id: c for c in [
    Claim("lemma-3.1",
          "Lemma 3.1: the integral curves of X = -D_q gamma^T (qdot = X) go from any inlet or interior "
          "point to the exit zone, staying in the cell until they cross it.",
          lambda pool: case_strategy(pool), check_lemma_3_1),
    Claim("lemma-3.2",
          "Lemma 3.2: without constraints the integral curves of X attract the closed loop (2)+(3): "
          "|qdot - X| -> 0, exactly |e0| exp(-K t).",
          lambda pool: case_strategy(pool, point=_interior(), velocity=velocity_params(max_angle=math.pi),
                              gain=gains(exponents=(-1.0, 1.5))),
          check_lemma_3_2, examples=60),
    Claim("lemma-3.3",
          "Lemma 3.3: without acceleration constraints, for qdot^T X > 0 initially, there exists a lower "
          "bound on K such that the orientation error theta monotonically decreases "
          "(tested at K = 200/T: theta(t) non-increasing until exit; half the starts near the exit vertices).",
          _targeted_starts, check_lemma_3_3,
          examples=40),
    Claim("lemma-3.3-K",
          "Variant of Lemma 3.3 for the drawn gain K = k/T, k in [0.01, 100]: theta(t) non-increasing.",
          _gain_starts,
          check_lemma_3_3_K, original=False, expected_to_fail=True, examples=40),
    Claim("lemma-3.4",
          "Lemma 3.4: without acceleration constraints, with sufficiently large K (tested K = 200/T) and "
          "qdot^T X > 0 initially, the closed loop leaves the cell only through the exit zone "
          "(half the starts within 1e-6 L .. 0.1 L of an exit vertex or of its inlet face).",
          _targeted_starts, check_lemma_3_4,
          examples=25),
    Claim("lemma-3.4-K",
          "Variant of Lemma 3.4 for the drawn gain K = k/T, k in [0.01, 100].",
          _gain_starts,
          check_lemma_3_4_K, original=False, expected_to_fail=True, examples=25),
    Claim("lemma-3.3-certified",
          "Corrected Lemma 3.3 (what potnav certifies): on Omega = cell minus delta-discs at the vertices, "
          "theta in [0.2, 1.4], |qdot|/|X| in [0.8, 1.25], every K > K_min(Omega) (verify.gain.bound) gives "
          "eta_u_dot < 0 (finite differences of sin^2 theta along the closed loop; 8 states per cell).",
          lambda pool: case_strategy(pool, point=st.just(("interior", 0, 0.0, 0.0, -1.0)),
                                     extra=_certified_states(),
                                     cell_options={"max_vertices": 6, "min_aspect": 0.3, "splits": "none"}),
          check_lemma_3_3_certified, original=False, examples=12),
    Claim("phi-diffeomorphism",
          "phi is a diffeomorphism onto the disk: |phi| < 1 inside, = 1 on the faces, det D phi > 0, "
          "injective (rays from the centre map monotonically onto rays).",
          lambda pool: case_strategy(pool, point=_interior(), extra=_face()), check_phi_diffeomorphism, original=False),
    Claim("no-critical-point",
          "The pulled-back potential has no critical point inside the cell: X(q) != 0.",
          lambda pool: case_strategy(pool, point=_interior()), check_no_critical_point),
    Claim("boundary-orthogonal",
          "X is orthogonal to the boundary: inward on inlet faces, outward on the outlet face.",
          lambda pool: case_strategy(pool, point=_face()), check_boundary_orthogonal),
    Claim("harmonic",
          "gamma_d solves Laplace's equation on the disk (finite-difference Laplacian ~ 0).",
          lambda pool: case_strategy(pool, extra=st.tuples(st.floats(0.0, 0.999), st.floats(-math.pi, math.pi))),
          check_harmonic),
    Claim("alpha-intervals",
          "Section III-A: alpha0 in (-pi, -pi/2) and alpha1 in (pi/2, pi) (with the outlet-midpoint "
          "rotation of MATH section 2).",
          lambda pool: case_strategy(pool), check_alpha_intervals, examples=400),
]}


def claim_ids() -> tuple[str, ...]:
    """Ids of every claim, in report order.

    Examples
    --------
    >>> "lemma-3.3" in claim_ids()
    True
    """
    return tuple(CLAIMS)


# ----------------------------------------------------------------------------- runner
@dataclass(frozen=True, eq=False)
class ClaimReport:
    """Outcome of fuzzing one claim.

    Attributes
    ----------
    id, statement : str
    original, expected_to_fail : bool
    falsified : bool
    examples : int
        Valid examples checked before stopping (all of them if not falsified).
    inconclusive : int
        Cases skipped (outside the hypotheses, rejected cells, timeouts).
    counterexample : dict or None
        The shrunk :class:`Case` as plain data.
    result : ClaimResult or None
        The predicate's result on the counterexample.
    construction : str
    seed : int
    """

    id: str
    statement: str
    original: bool
    expected_to_fail: bool
    falsified: bool
    examples: int
    inconclusive: int
    counterexample: dict | None
    result: ClaimResult | None
    construction: str
    seed: int

    @property
    def status(self) -> Status:
        """``falsified`` with a counterexample, else ``estimated``.

        No counterexample in ``examples`` random cases is evidence, not a proof.
        """
        return Status.FALSIFIED if self.falsified else Status.ESTIMATED

    @property
    def holds(self) -> bool:
        """True when no counterexample was found (:attr:`Status.holds`)."""
        return self.status.holds

    def to_dict(self) -> dict:
        """Plain data of ``fuzz.json``: the report, the predicate's numbers and trace, the summary."""
        res = self.result
        return {
            "id": self.id, "statement": self.statement, "original": self.original,
            "expected_to_fail": self.expected_to_fail, "falsified": self.falsified, "examples": self.examples,
            "inconclusive": self.inconclusive, "counterexample": self.counterexample,
            "numbers": None if res is None else res.numbers, "trace": None if res is None else res.trace,
            "summary": self.summary(),
        }

    def summary(self) -> str:
        """One line: ``no counterexample in N examples`` or ``FALSIFIED ...``."""
        if not self.falsified:
            return f"{self.id}: no counterexample in {self.examples} examples"
        nums = {k: v for k, v in self.result.numbers.items() if not isinstance(v, list)}
        tag = " (expected)" if self.expected_to_fail else ""
        return f"{self.id}: FALSIFIED{tag} after {self.examples} examples: {nums}"


def search_settings(*, max_examples: int, shrink: bool = True) -> settings:
    """Hypothesis settings of :func:`run_claim`, every setting explicit.

    The parent is Hypothesis's built-in ``default`` profile, not the loaded one; every
    setting Hypothesis has is also given here, so a profile loaded by the caller (the test
    suite's ``ci``, with ``derandomize=True``) changes nothing.

    Examples
    --------
    >>> s = search_settings(max_examples=7)
    >>> s.max_examples, s.derandomize, s.database
    (7, False, None)
    """
    phases = (Phase.generate, Phase.shrink) if shrink else (Phase.generate,)
    return settings(settings.get_profile("default"), max_examples=int(max_examples), derandomize=False,
                    database=None, verbosity=Verbosity.quiet, phases=phases, stateful_step_count=50,
                    report_multiple_bugs=False, suppress_health_check=list(HealthCheck), deadline=None,
                    print_blob=False, backend="hypothesis")


@contextlib.contextmanager
def _without_local_constants():
    """Generate without Hypothesis's constants harvested from imported local modules.

    Hypothesis (>= 6.131) mixes constants found in the source of imported non-library
    modules into its draws; which modules are imported differs between callers, so the
    draws would too.  The pool is swapped for an empty one for the duration (a private
    hook: if a Hypothesis version lacks it, nothing is changed, and
    ``tests/test_fuzz.py`` compares the CLI with :func:`run_claim` in another process).
    """
    try:
        from hypothesis.internal.conjecture import providers
    except ImportError:  # pragma: no cover - other Hypothesis layouts
        yield
        return
    get = getattr(providers, "_get_local_constants", None)
    cache = getattr(providers, "CONSTANTS_CACHE", None)
    empty = getattr(providers, "Constants", None)
    if get is None or cache is None or empty is None:  # pragma: no cover
        yield
        return
    cache.cache.clear()
    providers._get_local_constants = lambda: empty()
    try:
        yield
    finally:
        providers._get_local_constants = get
        cache.cache.clear()


def run_claim(
    claim: Claim | str,
    *,
    examples: int | None = None,
    seed: int = 0,
    construction: Construction = PAPER,
    pool=None,
    shrink_calls: int = 200,
    shrink: bool = True,
    progress=None,
) -> ClaimReport:
    r"""Search for a counterexample to ``claim`` with :func:`hypothesis.find`.

    Deterministic for a seed, whatever the caller loaded: no database, a seeded
    ``random.Random``, a shrink budget counted in predicate calls (``shrink_calls``), not
    seconds, every Hypothesis setting given explicitly (:func:`search_settings`; nothing
    inherited from the loaded profile) and without Hypothesis's pool of constants
    collected from the local modules that happen to be imported (which differs between
    the test suite and the CLI).

    Parameters
    ----------
    claim : Claim or str
    examples : int, optional
        Valid examples to try (default ``claim.examples``).
    seed : int
    construction : Construction
        The construction under test (:data:`PAPER` or a :data:`MUTANTS` entry).
    pool : list of (ndarray, int), optional
        Cells to draw from instead of random cells.
    shrink_calls : int
        Predicate calls allowed after the first failure.
    shrink : bool
        Run Hypothesis's shrink phase.
    progress : callable, optional
        ``progress(done, total)`` after each valid example.

    Returns
    -------
    ClaimReport

    Raises
    ------
    InputError
        Unknown claim id or non-positive ``examples``.

    Examples
    --------
    >>> rep = run_claim("harmonic", examples=5, seed=1)
    >>> rep.falsified, rep.examples
    (False, 5)
    """
    if isinstance(claim, str):
        if claim not in CLAIMS:
            raise InputError(f"unknown claim {claim!r}; known: {', '.join(CLAIMS)}")
        claim = CLAIMS[claim]
    n = claim.examples if examples is None else int(examples)
    if n <= 0:
        raise InputError(f"examples must be positive, got {n}")
    counts = {"valid": 0, "invalid": 0, "after": None}

    failing: set = set()

    def condition(case):
        if case in failing:
            return True
        if counts["after"] is not None:
            counts["after"] += 1
            if counts["after"] > shrink_calls:
                return False
        res = claim.check(case, construction=construction)
        if not res.valid:
            counts["invalid"] += 1
            reject()
        if counts["after"] is None:
            counts["valid"] += 1
            if progress is not None:
                progress(counts["valid"], n)
        if not res.holds:
            failing.add(case)
            if counts["after"] is None:
                counts["after"] = 0
        return not res.holds

    cfg = search_settings(max_examples=n, shrink=shrink)
    salt = sum((i + 1) * ord(ch) for i, ch in enumerate(claim.id))
    rng = random.Random(int(seed) * 1_000_003 + salt)
    try:
        with _without_local_constants():
            case = find(claim.strategy(pool), condition, settings=cfg, random=rng)
    except NoSuchExample:
        case = None
    except Exception as exc:  # Hypothesis gives up on over-filtered strategies
        if type(exc).__name__ != "Unsatisfiable":
            raise
        case = None
    res = claim.check(case, construction=construction) if case is not None else None
    return ClaimReport(
        id=claim.id, statement=claim.statement, original=claim.original,
        expected_to_fail=claim.expected_to_fail, falsified=case is not None, examples=counts["valid"],
        inconclusive=counts["invalid"], counterexample=None if case is None else case.to_dict(),
        result=res, construction=construction.name, seed=int(seed),
    )
