r"""The integrator of the lemma checks: one RK4 step, runs in one cell with located exits.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.cell import Cell
from potnav.errors import InputError
from verify.lemmas.construction import Construction
from verify.lemmas.fuzz import (
    cell_length,
)

__all__ = ['exit_vertex_distance', 'inlet_distance', 'integrate', 'nearest_face', 'rk4_step', 'Trajectory', 'turn_angle']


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


def rk4_step(f, y: np.ndarray, h: float, k1: np.ndarray) -> np.ndarray:
    """One classical RK4 step of ``y' = f(y)`` from ``y`` over ``h``, given ``k1 = f(y)``.

    The one integrator step of the lemma checks (:func:`integrate` and the finite difference
    of the certified Lemma 3.3).

    Parameters
    ----------
    f : callable ``(y (d,)) -> (d,)``
        Right-hand side.
    y : numpy.ndarray, shape (d,)
        State at the start of the step.
    h : float
        Step, seconds (may be negative).
    k1 : numpy.ndarray, shape (d,)
        ``f(y)``, reused.

    Examples
    --------
    >>> y = rk4_step(lambda y: -y, np.array([1.0]), 0.1, np.array([-1.0]))
    >>> bool(abs(y[0] - np.exp(-0.1)) < 1e-6)
    True
    """
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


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
    >>> from verify.lemmas.construction import PAPER
    >>> cell = PAPER.cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2)
    >>> tr = integrate(PAPER, cell, [0.5, 0.3], t_max=10.0)
    >>> tr.status, tr.outlet_exit, bool(abs(tr.q[-1, 1] - 1) < 1e-9)
    ('exited', True, True)
    """
    dyn = e0 is not None
    verts = cell.vertices
    s = _Setup(
        f=_rhs(construction, cell, K=K, dyn=dyn), cell=cell, L=cell_length(verts),
        width=float(np.min(cell.distances(cell.diskmap.center))),  # slivers: thinner than L
        ends=verts[[cell.outlet, (cell.outlet + 1) % len(verts)]],
        inlet_lines=np.flatnonzero(np.arange(len(cell.normals)) != cell.face_line[cell.outlet]),
        dyn=dyn, K=K, step_frac=step_frac, gain_step=gain_step, settled=settled, exit_tol=exit_tol,
        vertex_tol=vertex_tol, max_turn=max_turn, min_fac=min_fac,
    )
    y = np.concatenate([np.asarray(q0, float), np.asarray(e0, float)]) if dyn else np.asarray(q0, float).copy()
    if not np.all(np.isfinite(y)):
        raise InputError("initial state must be finite")
    d = cell.distances(y[:2])
    with np.errstate(all="ignore"):
        k1, X = s.f(y)
        run = _Run(y=y, t=0.0, k1=k1, X=X, d=d, ts=[0.0], ys=[y.copy()], Xs=[X])
        status, line = _steps(s, run, t_max=t_max, max_steps=max_steps)
    Y = np.array(run.ys)
    return Trajectory(
        t=np.array(run.ts),
        q=Y[:, :2],
        e=Y[:, 2:] if dyn else None,
        X=np.array(run.Xs),
        status=status,
        exit_face=line,
        outlet_exit=status == "exited" and line == cell.outlet,
    )


@dataclass(frozen=True, eq=False)
class _Setup:
    """Per-run constants of :func:`integrate` (private): the cell's geometry, the options."""

    f: object
    cell: Cell
    L: float
    width: float
    ends: np.ndarray
    inlet_lines: np.ndarray
    dyn: bool
    K: float | None
    step_frac: float
    gain_step: float
    settled: float
    exit_tol: float
    vertex_tol: float
    max_turn: float
    min_fac: float


@dataclass(eq=False)
class _Run:
    """The mutable state of one :func:`integrate` run (private) and what it recorded."""

    y: np.ndarray
    t: float
    k1: np.ndarray
    X: np.ndarray
    d: np.ndarray
    ts: list
    ys: list
    Xs: list
    fac: float = 1.0
    accepted: int = 0

    def record(self, y: np.ndarray, t: float, X: np.ndarray) -> None:
        """Move to state ``y`` ``(d,)`` at time ``t`` with field ``X`` ``(2,)`` and record it."""
        self.y, self.t, self.X = y, t, X
        self.ts.append(t)
        self.ys.append(y.copy())
        self.Xs.append(X)


def _rhs(construction: Construction, cell: Cell, *, K: float | None, dyn: bool):
    """Return ``f(y) -> (ydot, X)`` of the kinematic (``dyn`` false) or dynamic system."""
    def f(y):
        if construction.feedforward:  # eq. 3's error rate needs no Jacobian
            X, DX = construction.field(cell, y[:2]), None
        else:
            X, DX = construction.field_and_jacobian(cell, y[:2])
        if not dyn:
            return X, X
        e = y[2:]
        return np.concatenate([X + e, construction.error_rate(X, DX, e, K=K)]), X
    return f


def _step_length(s: _Setup, run: _Run, t_max: float) -> float:
    """Return the next step's length: the bounds of :func:`integrate`'s ``step_frac``, ``gain_step``."""
    sp = float(np.hypot(*run.k1[:2]))
    h = t_max - run.t
    y = run.y
    if sp > 0:
        r_v = float(np.min(np.hypot(*(s.cell.vertices - y[:2]).T)))
        d_in = float(np.min(run.d[s.inlet_lines])) if len(s.inlet_lines) else s.width
        scale = min(s.width, max(r_v, 1e-9 * s.L), max(d_in, 1e-9 * s.width))
        h = min(h, run.fac * s.step_frac * scale / sp)
    if s.dyn:
        big = float(np.hypot(*y[2:])) > s.settled * float(np.hypot(*run.X))
        h = min(h, (s.gain_step if big else 2.0) / s.K)
    return h


def _retry(s: _Setup, run: _Run, X_new: np.ndarray) -> bool:
    """Whether to retry the step with a quarter of it (``X`` turned too far); shrinks ``run.fac``."""
    if turn_angle(run.X, X_new) > s.max_turn and run.fac > s.min_fac:
        run.fac *= 0.25
        return True
    return False


def _advance(s: _Setup, run: _Run, h: float) -> str | None:
    """Try one step of length ``h``: return ``"exited"``, ``"retry"`` or None (accepted, inside)."""
    y_new = rk4_step(lambda z: s.f(z)[0], run.y, h, run.k1)
    d_new = s.cell.distances(y_new[:2])
    out = d_new < -s.exit_tol * s.L
    if np.any(out):
        lam = np.where(out, run.d / (run.d - d_new), np.inf)
        lt = float(np.clip(lam.min(), 0.0, 1.0))
        y_c = run.y + lt * (y_new - run.y)
        _, X_c = s.f(y_c)
        if _retry(s, run, X_c):
            return "retry"
        run.record(y_c, run.t + lt * h, X_c)
        return "exited"
    k_new, X_new = s.f(y_new)
    if _retry(s, run, X_new):
        return "retry"
    run.d, run.k1 = d_new, k_new
    run.record(y_new, run.t + h, X_new)
    run.accepted += 1
    run.fac = min(1.0, 2.0 * run.fac)
    return None


def _steps(s: _Setup, run: _Run, *, t_max: float, max_steps: int) -> tuple[str, int]:
    """Step ``run`` until it exits, times out or turns non-finite; return ``(status, exit_face)``."""
    cell = s.cell
    for _ in range(4 * max_steps):
        if run.accepted >= max_steps or run.t >= t_max:
            break
        if not np.all(np.isfinite(run.k1)):
            return "nonfinite", -1
        h = _step_length(s, run, t_max)
        if h <= 0:
            break
        outcome = _advance(s, run, h)
        if outcome == "exited":
            return "exited", nearest_face(cell.vertices, run.y[:2], prefer=cell.outlet, tol=s.vertex_tol * s.L)
        if outcome is None and float(np.min(np.hypot(*(s.ends - run.y[:2]).T))) <= s.vertex_tol * s.L:
            return "exited", int(cell.outlet)  # reached an exit vertex: in the exit zone
    return "timed_out", -1


def turn_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Return the turning angle between vectors ``a`` and ``b`` ``(2,)``, or ``|log(|b|/|a|)|`` if larger.

    Parameters
    ----------
    a, b : numpy.ndarray, shape (2,)
        The vectors (the field before and after a step).
    """
    na, nb = float(np.hypot(*a)), float(np.hypot(*b))
    if na == 0 or nb == 0:
        return 0.0 if na == nb else math.inf
    ang = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))
    return max(ang, abs(math.log(nb / na)))


def nearest_face(vertices: np.ndarray, q: np.ndarray, *, prefer: int, tol: float) -> int:
    """Return the face (segment) of ``vertices`` ``(n, 2)`` nearest to ``q`` ``(2,)``; ``prefer`` if within ``tol``.

    Parameters
    ----------
    vertices : numpy.ndarray, shape (n, 2)
        The cell's vertices; face ``f`` runs from vertex ``f`` to ``f + 1``.
    q : numpy.ndarray, shape (2,)
        Position, map units.
    prefer : int, keyword-only
        Face returned whenever ``q`` is within ``tol`` of it (the outlet).
    tol : float, keyword-only
        Distance, map units.
    """
    a = vertices
    e = np.roll(vertices, -1, axis=0) - a
    s = np.clip(np.einsum("fk,fk->f", q - a, e) / np.einsum("fk,fk->f", e, e), 0.0, 1.0)
    dist = np.hypot(*(a + s[:, None] * e - q).T)
    return int(prefer) if dist[prefer] <= tol else int(np.argmin(dist))


def inlet_distance(cell: Cell, q: np.ndarray) -> float:
    """Distance from ``q`` ``(2,)`` to the nearest inlet line.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell (its inlet lines).
    q : numpy.ndarray, shape (2,)
        Position, map units.
    """
    d = cell.distances(q)
    inlet = np.arange(len(cell.normals)) != cell.face_line[cell.outlet]
    return float(np.min(d[inlet])) if np.any(inlet) else math.inf


def exit_vertex_distance(cell: Cell, q: np.ndarray) -> float:
    """Distance from ``q`` ``(2,)`` to the nearer outlet end vertex.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell (its outlet face's end vertices).
    q : numpy.ndarray, shape (2,)
        Position, map units.
    """
    n = len(cell.vertices)
    ends = cell.vertices[[cell.outlet, (cell.outlet + 1) % n]]
    return float(np.min(np.hypot(*(ends - q).T)))
