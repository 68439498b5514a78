r"""Batched simulation of a deployment, switching cells at located face crossings.

Many initial states are integrated at once with an embedded Dormand-Prince
5(4) scheme, each trajectory with its own step size. After every accepted
step the cubic Hermite interpolant of the step is searched for the first time
the position leaves the current cell (or enters the goal ball); the step is cut
there, so a switch happens at the crossing itself, not wherever the step
happened to land.

Notation
--------
==========  ======================================================
``M``       number of trajectories
``y``       state: ``q`` ``(M, 2)`` (kinematic) or ``(q, qdot)`` ``(M, 4)``
``h``       per-trajectory step size ``(M,)``
``theta``   fraction of a step, in ``[0, 1]``
``d_f``     signed distance of ``q`` to face ``f`` (positive inside)
==========  ======================================================

Each trajectory ends with one status: ``reached_goal`` (entered the ball of
radius ``goal_radius`` about the goal), ``left_free_space`` (crossed a face on
the free-space boundary), ``timed_out`` (``t_max`` or ``max_steps`` reached),
``unreachable`` (it starts in a part of the free space not connected to
the goal) or ``stalled`` (its step size underflowed: the field is not finite or
too stiff there, e.g. a dynamic robot driven into a vertex; logged as a warning,
the other trajectories go on).

The integrator and its event machinery are reusable pieces
(:func:`integrate_batch`, :func:`dormand_prince_step`, :func:`first_event`,
:class:`Recorder`, ...), shared with the hybrid simulator :mod:`potnav.hybrid`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_points, readonly
from potnav.errors import InputError, NumericalError
from potnav.policies import GoalPolicy, KinematicPolicy, NominalPolicy
from potnav.polygon import face_frame, polygon_area

__all__ = [
    "TRAJECTORY_STATUSES",
    "SimulationResult",
    "simulate",
    "default_t_max",
    "integrate_batch",
    "dormand_prince_step",
    "hermite",
    "first_event",
    "Recorder",
    "groups",
    "face_frames",
    "face_margin",
    "crossed_face",
    "best_other_cell",
    "check_starts",
    "cell_sizes",
    "event_tolerance",
]

log = logging.getLogger(__name__)

TRAJECTORY_STATUSES = ("reached_goal", "left_free_space", "timed_out", "unreachable", "stalled")
_RUNNING = -1
_GOAL, _LEFT, _TIMEOUT, _UNREACH, _STALLED = range(5)

# Dormand-Prince 5(4) tableau.
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
_B = np.array(_A[6] + [0.0])
_BSTAR = np.array([5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])
_E = _B - _BSTAR


@dataclass(frozen=True, eq=False)
class SimulationResult:
    r"""Outcome of :func:`simulate`.

    Attributes
    ----------
    status : ndarray (M,) of str
        One of :data:`TRAJECTORY_STATUSES` per trajectory.
    time : ndarray (M,)
        Time at which each trajectory ended.
    final : ndarray (M, d)
        Final states.
    cells : tuple of tuple of int
        Cell sequence of each trajectory (deployment cell indices).
    n_steps : ndarray (M,) int
        Accepted steps per trajectory.
    t : tuple of ndarray (k_m,) or None
        Recorded times (with ``record=True``), switch instants included.
    states : tuple of ndarray (k_m, d) or None
        Recorded states.
    """

    status: np.ndarray
    time: np.ndarray
    final: np.ndarray
    cells: tuple
    n_steps: np.ndarray
    t: tuple | None
    states: tuple | None

    def counts(self) -> dict[str, int]:
        """Return the number of trajectories per status."""
        return {s: int(np.sum(self.status == s)) for s in TRAJECTORY_STATUSES}

    def __len__(self) -> int:
        """Return the number of entries, ``len(self.status)``."""
        return len(self.status)

    def __repr__(self) -> str:
        """Return a one-line summary."""
        counts = ", ".join(f"{k}={v}" for k, v in self.counts().items() if v)
        return f"SimulationResult(trajectories={len(self)}, {counts or 'none'}, recorded={self.t is not None})"


def default_t_max(deployment, *, kind: str = "unit", factor: float = 20.0) -> float:
    r"""Return a generous time limit: ``factor`` times the time to cross every cell once.

    The crossing time of a cell is its diameter divided by the field's speed
    at its centroid.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant whose centroid speeds set the crossing times.
    factor : float, keyword-only
        Multiple of the time to cross every cell once.
    """
    total = 0.0
    for cell in deployment.cells:
        v = cell.vertices
        diam = float(np.max(np.hypot(*(v[:, None, :] - v[None, :, :]).transpose(2, 0, 1))))
        c = v.mean(axis=0)
        probe = np.vstack([c, c + 0.5 * (v - c)])
        speeds = np.hypot(*cell.field(probe, kind=kind).T)
        speeds = speeds[np.isfinite(speeds) & (speeds > 0)]
        speed = float(np.median(speeds)) if len(speeds) else 0.0
        total += diam / max(speed, 1e-6 * diam)
    return factor * total


def _faces(cell):
    n, o, e, L = face_frame(cell.vertices)
    return n, o, cell.vertices, e, L


def _initial_state(starts: np.ndarray, velocities, order: int) -> np.ndarray:
    """Return the initial states: ``(M, 4)`` with velocities (default at rest) if ``order == 2``, else ``(M, 2)``."""
    if order != 2:
        if velocities is not None:
            raise InputError("velocities are only meaningful for the dynamic system")
        return starts.copy()
    if velocities is None:
        velocities = np.zeros_like(starts)
    velocities = as_points(velocities, name="velocities")
    if velocities.shape != starts.shape or not np.all(np.isfinite(velocities)):
        raise InputError(f"velocities must be finite with shape {starts.shape}")
    return np.concatenate([starts, velocities], axis=1)


def simulate(
    deployment,
    starts,
    *,
    velocities=None,
    dynamic: bool = False,
    K: float = 20.0,
    kind: str = "unit",
    policy=None,
    t_max: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    max_steps: int = 100_000,
    record: bool = True,
    event_tol: float | None = None,
    progress=None,
) -> SimulationResult:
    r"""Integrate many trajectories of a deployment at once.

    Parameters
    ----------
    deployment : Deployment
    starts : array_like (M, 2)
        Initial positions, in the free space.
    velocities : array_like (M, 2), optional, keyword-only
        Initial velocities for the dynamic system (default: at rest).
    dynamic : bool, keyword-only
        Double integrator under the nominal policy (eq. 3) and goal policy,
        instead of the kinematic system :math:`\dot q = X(q)`.
    K : float, keyword-only
        Velocity-regulation gain (dynamic only).
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant.
    policy : optional, keyword-only
        A policy object with ``order`` and ``rhs(cell, y)``; overrides
        ``dynamic``/``K``/``kind`` (the same policy in every cell).
    t_max : float, optional, keyword-only
        Time limit (default :func:`default_t_max`).
    rtol, atol : float, keyword-only
        Local error tolerances of the embedded pair.
    max_steps : int, keyword-only
        Accepted steps per trajectory before it is declared timed out.
    record : bool, keyword-only
        Keep every accepted state (``SimulationResult.t``/``.states``).
    event_tol : float, optional, keyword-only
        How far past a face a crossing is placed (default ``1e-10`` times the
        free space's extent); the new cell then holds the state strictly.
    progress : callable, optional, keyword-only
        Called as ``progress(done, total)`` after every batched step.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]])
    >>> dep = deploy(fs, (3.5, 0.5), method="triangles")
    >>> res = simulate(dep, [[0.3, 0.5], [1.0, 0.2]])
    >>> res.status.tolist()
    ['reached_goal', 'reached_goal']
    """
    starts = as_points(starts, name="starts")
    if starts.ndim == 1:
        starts = starts[None]
    check_starts(deployment, starts)
    M = len(starts)
    if policy is None:
        policy = NominalPolicy(K=K, kind=kind) if dynamic else KinematicPolicy(kind=kind)
    order = policy.order
    goal_policy = GoalPolicy(K=policy.K, kind=policy.kind) if isinstance(policy, NominalPolicy) else policy
    y = _initial_state(starts, velocities, order)
    cells = deployment.cells
    etol = event_tolerance(deployment, event_tol)
    if t_max is None:
        t_max = default_t_max(deployment, kind=getattr(policy, "kind", "unit"))
    faces = [_faces(c) for c in cells]
    goal = np.asarray(deployment.goal)
    r_goal = deployment.goal_radius

    cell = deployment.locate(starts)
    status = np.full(M, _RUNNING)
    status[cell < 0] = _UNREACH
    seqs: list[list[int]] = [[int(c)] if c >= 0 else [] for c in cell]
    at_goal = (cell == deployment.goal_cell) & (np.hypot(*(starts - goal).T) <= r_goal)
    status[at_goal] = _GOAL

    def rhs(yy, idx):
        out = np.empty_like(yy)
        for ci, sel in groups(cell[idx]):
            pol = goal_policy if ci == deployment.goal_cell else policy
            with np.errstate(all="ignore"):
                out[sel] = pol.rhs(cells[ci], yy[sel])
        return out

    def event(yy, idx):
        """Return the min over faces of d_f, and the distance to the goal ball (inside: >= 0)."""
        return face_margin(deployment, faces, yy[:, :2], cell[idx], etol=etol)

    def resolve(idx, yy, tt):
        _resolve_events(deployment, faces, idx, yy, cell, status, seqs, etol, goal, r_goal)

    rec = Recorder(M, 2) if record else None
    if rec is not None:
        rec.add(np.arange(M), (np.zeros(M), y))
    t, nsteps = integrate_batch(
        rhs, event, resolve, y, status, t_max=t_max, size=cell_sizes(deployment, cell), rtol=rtol, atol=atol,
        max_steps=max_steps, timeout=_TIMEOUT, stalled=_STALLED, progress=progress,
        observe=None if rec is None else (lambda idx, tt, yy, ff: rec.add(idx, (tt[idx], yy[idx]))),
        describe=lambda k: f"in cell {int(cell[k])}",
    )
    names = np.array(TRAJECTORY_STATUSES)[status]
    ts, ys = rec.split() if rec is not None else (None, None)
    return SimulationResult(
        status=readonly(names),
        time=readonly(t),
        final=readonly(y),
        cells=tuple(tuple(s) for s in seqs),
        n_steps=readonly(nsteps),
        t=ts,
        states=ys,
    )


# ------------------------------------------------------------------ reusable pieces
def check_starts(deployment, starts: np.ndarray) -> None:
    """Raise unless ``starts`` is a finite ``(M, 2)`` array of points in the free space.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    starts : numpy.ndarray, shape (M, 2)
        Start positions, map units.
    """
    if starts.ndim != 2 or starts.shape[1] != 2:
        raise InputError(f"starts must have shape (M, 2), got {starts.shape}")
    if not np.all(np.isfinite(starts)):
        raise InputError("starts must be finite (no NaN or infinity)")
    for k in range(len(starts)):
        deployment.free_space.require_inside(starts[k], name=f"start {k}")


def event_tolerance(deployment, event_tol: float | None) -> float:
    """How far past a face a crossing is placed: ``event_tol``, default ``1e-10`` times the extent.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    event_tol : float or None
        Explicit tolerance, map units; ``None`` for ``1e-10`` times the free space's extent.
    """
    x0, y0, x1, y1 = deployment.free_space.geometry.bounds
    return 1e-10 * max(x1 - x0, y1 - y0) if event_tol is None else float(event_tol)


def groups(keys):
    """Pairs ``(key, rows)`` of the rows of ``keys`` ``(m,)`` sharing one value, sorted by key.

    Parameters
    ----------
    keys : numpy.ndarray of int, shape (m,)
        One key per row (e.g. each trajectory's cell).

    Examples
    --------
    >>> [(int(k), r.tolist()) for k, r in groups(np.array([2, 0, 2]))]
    [(0, [1]), (2, [0, 2])]
    """
    keys = np.asarray(keys)
    if len(keys) == 0:
        return []
    order_ = np.argsort(keys, kind="stable")
    ks = keys[order_]
    bounds = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1], True])
    return [(ks[b0], order_[b0:b1]) for b0, b1 in zip(bounds[:-1], bounds[1:])]


def face_frames(deployment) -> list:
    """Per cell ``(normals, offsets, vertices, edges, lengths)`` of its faces (:func:`face_frame`).

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    """
    return [_faces(c) for c in deployment.cells]


def face_margin(deployment, faces, q, cc, *, etol: float) -> np.ndarray:
    r"""Event function of the cell boundary and the goal ball, ``(m,)``.

    :math:`\min_f d_f(q) + \mathrm{etol}` over the faces of each row's cell ``cc``, and in the
    goal cell also :math:`\|q - q_{goal}\| - r_{goal}`; negative once the position has left
    the cell (by more than ``etol``) or entered the goal ball.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    faces : list of tuple
        Per cell ``(normals (f, 2), offsets (f,), vertices (f, 2), edges (f, 2), lengths (f,))``,
        as :func:`face_frames` returns.
    q : numpy.ndarray, shape (m, 2)
        Positions, map units.
    cc : numpy.ndarray of int, shape (m,)
        Each row's current cell.
    etol : float, keyword-only
        Event tolerance, map units (:func:`event_tolerance`): how far past a face the event fires.
    """
    gmin = np.full(len(q), np.inf)
    goal = np.asarray(deployment.goal)
    for ci, sel in groups(cc):
        n, o, *_ = faces[ci]
        gm = (q[sel] @ n.T - o).min(axis=1) + etol
        if ci == deployment.goal_cell:
            gm = np.minimum(gm, np.hypot(*(q[sel] - goal).T) - deployment.goal_radius)
        gmin[sel] = gm
    return gmin


class Recorder:
    """Collects per-step rows of many trajectories and splits them per trajectory.

    Parameters
    ----------
    M : int
        Number of trajectories (indices ``0 .. M-1``).
    n_columns : int
        Number of columns of every row (e.g. time and state).

    Examples
    --------
    >>> r = Recorder(2, 1)
    >>> r.add(np.array([0, 1]), (np.array([0.0, 0.0]),))
    >>> r.add(np.array([1]), (np.array([0.5]),))
    >>> [a.tolist() for a in r.split()[0]]
    [[0.0], [0.0, 0.5]]
    """

    def __init__(self, M: int, n_columns: int) -> None:
        self.M = M
        self.rows: list[np.ndarray] = [np.zeros(0, dtype=np.int64)]
        self.cols: list[tuple] = []
        self.n_columns = n_columns

    def add(self, idx, columns) -> None:
        """Append one row per trajectory in ``idx``, the ``n_columns`` columns copied.

        Parameters
        ----------
        idx : array_like of int, shape (m,)
            Trajectory indices of the rows, in ``[0, M)``.
        columns : sequence of array_like, each of shape (m, ...)
            ``n_columns`` arrays, row ``j`` of each belonging to trajectory ``idx[j]``.
        """
        if len(columns) != self.n_columns:
            raise InputError(f"expected {self.n_columns} columns, got {len(columns)}")
        self.rows.append(np.asarray(idx, dtype=np.int64).copy())
        self.cols.append(tuple(np.array(c, copy=True) for c in columns))

    def split(self) -> tuple:
        """Per column, a tuple of ``M`` read-only arrays (one per trajectory, in insertion order)."""
        ii = np.concatenate(self.rows)
        o = np.argsort(ii, kind="stable")
        splits = np.cumsum(np.bincount(ii, minlength=self.M))[:-1]
        out = []
        for k in range(self.n_columns):
            col = np.concatenate([c[k] for c in self.cols])[o] if self.cols else np.zeros(0)
            out.append(tuple(readonly(a) for a in np.split(col, splits)))
        return tuple(out)


def cell_sizes(deployment, cell) -> np.ndarray:
    """Square root of the area of each trajectory's cell (``nan`` outside), ``(M,)``.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    cell : numpy.ndarray of int, shape (M,)
        Each trajectory's cell index (``-1``: in no cell).
    """
    areas = np.array([np.sqrt(polygon_area(c.vertices)) for c in deployment.cells])
    return np.where(cell >= 0, areas[np.maximum(cell, 0)], np.nan)


def _first_steps(rhs, y: np.ndarray, active: np.ndarray, size, t_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the first step sizes ``(M,)`` and slopes ``(M, dim)`` of the ``active`` rows (zero elsewhere)."""
    h = np.zeros(len(y))
    k1 = np.zeros_like(y)
    if len(active):
        k1[active] = rhs(y[active], active)
        speed = np.hypot(*k1[active, :2].T)
        sz = np.asarray(size, dtype=float)[active]
        with np.errstate(divide="ignore"):
            h0 = np.where(speed > 0, 0.01 * sz / speed, np.inf)
            if y.shape[1] == 4:
                acc = np.hypot(*k1[active, 2:].T)
                h0 = np.minimum(h0, np.where(acc > 0, 0.1 * np.sqrt(sz / acc), np.inf))
        h[active] = np.minimum(np.where(np.isfinite(h0), h0, 1e-3 * t_max), 0.01 * t_max)
    return h, k1


def integrate_batch(rhs, event, resolve, y, status, *, t_max: float, size, rtol: float, atol: float,
                    max_steps: int, timeout: int, stalled: int | None = None, observe=None, progress=None,
                    describe=None, n_grid: int = 8) -> tuple[np.ndarray, np.ndarray]:
    r"""Dormand-Prince 5(4) with per-trajectory steps and events located on the step.

    The running trajectories are those with ``status == -1``; the callbacks get the global
    indices ``idx`` of the rows they are given, so that they can look up their own
    per-trajectory context (cell, mode, ...), which ``resolve`` may change.

    Parameters
    ----------
    rhs : callable ``(y (m, d), idx (m,)) -> (m, d)``
    event : callable ``(y (m, d), idx (m,)) -> (m,)``
        An event happens where it turns negative; it must be nonnegative at the state each
        step starts from.  The first such instant on the step's cubic Hermite interpolant is
        located by a grid of ``n_grid`` points and bisection; the step is cut there.
    resolve : callable ``(idx (k,), y (M, d), t (M,)) -> None``
        Called with the trajectories whose accepted step ended on an event; it sets
        ``status`` (ends them) or changes their context (then their first stage is recomputed).
    y : ndarray (M, d)
        Initial states; updated in place to the final states.
    status : ndarray (M,) int
        ``-1`` for running; updated in place; ``timeout`` is written at ``t_max`` or
        ``max_steps``.
    t_max : float
    size : ndarray (M,)
        Length scale of each trajectory's start region (initial step: 1% of it at the start
        speed, or from rest at the start acceleration).
    rtol, atol : float
    max_steps : int
    timeout : int
    stalled : int, optional
        Status written for a trajectory whose step size underflows (below ``1e-12`` times
        its initial step: a non-finite or too stiff field, e.g. running into a vertex);
        the others go on.  Without it the underflow raises.
    observe : callable ``(idx, t, y, f) -> None``, optional
        Called after every accepted step, before ``resolve``, with the right-hand side ``f``
        (``(M, d)``; rows ``idx`` valid) at the new states (the start is the caller's to record).
    progress : callable ``(done, total)``, optional
    describe : callable ``(k) -> str``, optional
        Context of trajectory ``k`` for the step-underflow error.
    n_grid : int
        Event grid points per step.

    Returns
    -------
    t : ndarray (M,)
        End times.
    n_steps : ndarray (M,) int
        Accepted steps.

    Raises
    ------
    NumericalError
        A step size below ``1e-12`` times the initial one, when ``stalled`` is not given.
    """
    if not (np.isfinite(t_max) and t_max > 0):
        raise InputError(f"t_max must be positive and finite, got {t_max}")
    M, _ = y.shape
    t = np.zeros(M)
    nsteps = np.zeros(M, dtype=np.int64)
    active = np.flatnonzero(status == _RUNNING)
    h, k1 = _first_steps(rhs, y, active, size, t_max)
    hmin = 1e-12 * h
    batch = _Batch(y=y, t=t, h=h, k1=k1, nsteps=nsteps, status=status)
    while len(active):
        ya, ha = y[active], np.minimum(h[active], t_max - t[active])
        y1, f1, err = dormand_prince_step(rhs, ya, k1[active], ha, active, rtol=rtol, atol=atol)
        ok = err <= 1.0
        h_new = ha * np.clip(0.9 * np.power(np.clip(err, 1e-10, 1e10), -0.2), 0.2, 5.0)
        rej = active[~ok]  # rejected steps: shrink and retry
        h[rej] = h_new[~ok]
        _stall(rej[h[rej] < hmin[rej]], t, status, stalled=stalled, describe=describe)
        acc_idx = active[ok]
        if len(acc_idx):
            _accept(batch, acc_idx, ya[ok], y1[ok], f1[ok], ha[ok], h_new[ok],
                    rhs=rhs, event=event, resolve=resolve, observe=observe, n_grid=n_grid)
            run = acc_idx[status[acc_idx] == _RUNNING]
            status[run[(t[run] >= t_max * (1 - 1e-12)) | (nsteps[run] >= max_steps)]] = timeout
        active = np.flatnonzero(status == _RUNNING)
        if progress is not None:
            progress(M - len(active), M)
    return t, nsteps


@dataclass(frozen=True, eq=False)
class _Batch:
    """The per-trajectory arrays of :func:`integrate_batch` (private), updated in place."""

    y: np.ndarray
    t: np.ndarray
    h: np.ndarray
    k1: np.ndarray
    nsteps: np.ndarray
    status: np.ndarray


def _stall(under: np.ndarray, t: np.ndarray, status: np.ndarray, *, stalled, describe) -> None:
    """End the trajectories ``under`` whose step underflowed as ``stalled``; raise without it."""
    for k in under.tolist():
        where = f" {describe(k)}" if describe is not None else ""
        msg = f"step size underflow for trajectory {k} at t={t[k]:.6g}{where}: the field is not finite or too stiff there"
        if stalled is None:
            raise NumericalError(msg)
        log.warning("%s; the trajectory ends as stalled", msg)
        status[k] = stalled


def _accept(b: _Batch, acc_idx, ya, y1, f1, hh, h_next, *, rhs, event, resolve, observe, n_grid: int) -> None:
    """Take the accepted steps of rows ``acc_idx``, cut at their first event, and resolve the events."""
    theta, y_ev, hit = first_event(ya, y1, b.k1[acc_idx], f1, hh, acc_idx, event, n_grid=n_grid)
    b.t[acc_idx] += theta * hh
    b.y[acc_idx] = np.where(hit[:, None], y_ev, y1)
    b.nsteps[acc_idx] += 1
    b.h[acc_idx] = h_next
    b.k1[acc_idx] = f1
    ev = acc_idx[hit]
    if len(ev):
        b.k1[ev] = rhs(b.y[ev], ev)
    if observe is not None:
        observe(acc_idx, b.t, b.y, b.k1)
    if len(ev):
        resolve(ev, b.y, b.t)
        sw = ev[b.status[ev] == _RUNNING]
        if len(sw):
            b.k1[sw] = rhs(b.y[sw], sw)


def dormand_prince_step(rhs, y0, f0, h, idx, *, rtol: float, atol: float):
    r"""One Dormand-Prince 5(4) step of every row, ``y0`` ``(m, d)``, steps ``h`` ``(m,)``.

    Parameters
    ----------
    rhs : callable ``(y (m, d), idx (m,)) -> (m, d)``
        Right-hand side of ``y' = rhs(y)``.
    y0 : numpy.ndarray, shape (m, d)
        States at the start of the step.
    f0 : numpy.ndarray, shape (m, d)
        ``rhs`` at ``y0`` (the first stage, reused).
    h : numpy.ndarray, shape (m,)
        Step sizes, seconds.
    idx : numpy.ndarray of int, shape (m,)
        Global trajectory indices of the rows, passed to ``rhs``.
    rtol, atol : float, keyword-only
        Relative and absolute error tolerances of the error norm.

    Returns
    -------
    y1 : ndarray (m, d)
        Fifth-order solution.
    f1 : ndarray (m, d)
        ``rhs`` at ``y1`` (first stage of the next step).
    err : ndarray (m,)
        RMS of the embedded error over ``atol + rtol max(|y0|, |y1|)``; ``inf`` where
        anything is not finite.

    Examples
    --------
    >>> f = lambda y, idx: -y
    >>> y1, f1, err = dormand_prince_step(f, np.ones((1, 1)), -np.ones((1, 1)), np.array([0.1]), None,
    ...                                   rtol=1e-9, atol=1e-12)
    >>> bool(abs(y1[0, 0] - np.exp(-0.1)) < 1e-8)
    True
    """
    ks = [f0]
    for s in range(1, 7):
        acc = y0 + h[:, None] * sum(_A[s][j] * ks[j] for j in range(s) if _A[s][j] != 0.0)
        ks.append(_rhs_finite(rhs, acc, idx))
    y1 = y0 + h[:, None] * sum(_B[j] * ks[j] for j in range(6) if _B[j] != 0.0)
    err_v = h[:, None] * sum(_E[j] * ks[j] for j in range(7) if _E[j] != 0.0)
    sc = atol + rtol * np.maximum(np.abs(y0), np.abs(y1))
    err = np.sqrt(np.mean((err_v / sc) ** 2, axis=1))
    finite = np.all(np.isfinite(y1), axis=1) & np.isfinite(err) & np.all(np.isfinite(ks[6]), axis=1)
    return y1, ks[6], np.where(finite, err, np.inf)


def _rhs_finite(rhs, y, idx):
    """Evaluate ``rhs(y, idx)`` on the finite rows of ``y`` only.

    ``rhs(y, idx)`` on the finite rows of ``y``, NaN on the others (a stage after a non-finite
    one: the fields refuse non-finite points, the step is rejected by its error instead).
    """
    ok = np.all(np.isfinite(y), axis=1)
    if ok.all():
        return rhs(y, idx)
    out = np.full(y.shape, np.nan)
    if ok.any():
        out[ok] = rhs(y[ok], None if idx is None else np.asarray(idx)[ok])
    return out


def hermite(y0, y1, f0, f1, h, theta):
    r"""Cubic Hermite interpolant of a step at fractions ``theta`` ``(m,)``; ``(m, d)``.

    Parameters
    ----------
    y0, y1 : numpy.ndarray, shape (m, d)
        States at the start and the end of each step.
    f0, f1 : numpy.ndarray, shape (m, d)
        Right-hand side at ``y0`` and ``y1``.
    h : numpy.ndarray, shape (m,)
        Step sizes, seconds.
    theta : numpy.ndarray, shape (m,)
        Fractions of each step, in ``[0, 1]``.

    Examples
    --------
    >>> y = hermite(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)),
    ...             np.ones(1), np.array([0.5]))
    >>> y.tolist()
    [[0.5]]
    """
    th = theta[:, None]
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    return h00 * y0 + h10 * h[:, None] * f0 + h01 * y1 + h11 * h[:, None] * f1


def first_event(y0, y1, f0, f1, h, idx, event, *, n_grid: int = 8, n_split: int = 15, width: float = 1e-15):
    """First ``theta`` in ``(0, 1]`` where ``event(y, idx)`` of the interpolated state turns negative.

    The event function is evaluated on a grid of ``n_grid`` points of every step at once, then
    the first bracket is narrowed by ``n_split`` interior points per round (again one call per
    round) until it is narrower than ``width``.

    Returns ``theta`` ``(m,)``, the interpolated state there ``(m, d)`` (``y1`` without an
    event) and the event mask ``(m,)``; at the located state the event function is negative.

    Parameters
    ----------
    y0, y1 : numpy.ndarray, shape (m, d)
        States at the start and the end of each step.
    f0, f1 : numpy.ndarray, shape (m, d)
        Right-hand side at ``y0`` and ``y1``.
    h : numpy.ndarray, shape (m,)
        Step sizes, seconds.
    idx : numpy.ndarray of int, shape (m,)
        Global trajectory indices, passed to ``event``.
    event : callable ``(y (k, d), idx (k,)) -> (k,)``
        Event function, nonnegative at ``y0``; the event is where it turns negative.
    n_grid : int, keyword-only
        Grid points per step of the first search.
    n_split : int, keyword-only
        Interior points per bracket in each refinement round.
    width : float, keyword-only
        Bracket width, as a fraction of the step, at which the search stops.

    Examples
    --------
    >>> y0, y1 = np.zeros((2, 1)), np.ones((2, 1))  # y = theta on a unit step
    >>> ev = lambda y, idx: np.where(idx == 0, 0.3, 2.0) - y[:, 0]
    >>> th, y_ev, hit = first_event(y0, y1, y1, y1, np.ones(2), np.arange(2), ev)
    >>> hit.tolist(), bool(abs(th[0] - 0.3) < 1e-14)
    ([True, False], True)
    """
    m = len(y0)
    theta = np.ones(m)
    y_ev = y1.copy()
    grid = np.linspace(0.0, 1.0, n_grid + 1)
    neg = _negative_at(y0, y1, f0, f1, h, idx, event, np.broadcast_to(grid[1:], (m, n_grid)))
    hit = neg.any(axis=1)
    if not hit.any():
        return theta, y_ev, hit
    k = np.flatnonzero(hit)
    first = np.argmax(neg[k], axis=1)
    a, b = grid[first], grid[first + 1]
    args = (y0[k], y1[k], f0[k], f1[k], h[k], idx[k])
    frac = np.arange(1, n_split + 1) / (n_split + 1)
    while np.any(b - a >= width):
        pts = a[:, None] + (b - a)[:, None] * frac
        neg = _negative_at(*args, event, pts)
        any_ = neg.any(axis=1)
        j = np.argmax(neg, axis=1)
        new_b = np.where(any_, pts[np.arange(len(a)), j], b)
        new_a = np.where(any_, np.where(j > 0, pts[np.arange(len(a)), np.maximum(j - 1, 0)], a), pts[:, -1])
        if np.array_equal(new_a, a) and np.array_equal(new_b, b):
            break  # no representable point left in the bracket
        a, b = new_a, new_b
    theta[k] = b
    y_ev[k] = hermite(*args[:5], b)
    return theta, y_ev, hit


def _negative_at(y0, y1, f0, f1, h, idx, event, theta):
    """Whether ``event`` is negative at the fractions ``theta`` ``(m, p)`` of each step; ``(m, p)``."""
    m, p = theta.shape
    rep = np.repeat(np.arange(m), p)
    ys = hermite(y0[rep], y1[rep], f0[rep], f1[rep], h[rep], theta.reshape(-1))
    return (event(ys, idx[rep]) < 0).reshape(m, p)


def crossed_face(faces, ci: int, q) -> int | None:
    """Return the face of cell ``ci`` that ``q`` (just outside it) has crossed, or ``None`` if inside.

    Parameters
    ----------
    faces : list of tuple
        Per cell ``(normals (f, 2), offsets (f,), vertices (f, 2), edges (f, 2), lengths (f,))``,
        as :func:`face_frames` returns.
    ci : int
        The cell the position has left.
    q : numpy.ndarray, shape (2,)
        The position just past the crossing, map units.
    """
    n, o, v, e, L = faces[ci]
    d = n @ q - o
    s = np.einsum("fk,fk->f", q - v, e) / L**2
    cand = np.flatnonzero(d < 0)
    if len(cand) == 0:
        return None
    within = cand[(s[cand] >= -1e-9) & (s[cand] <= 1 + 1e-9)]
    pick = within if len(within) else cand
    return int(pick[np.argmin(d[pick])])


def _resolve_events(deployment, faces, idx, y, cell, status, seqs, etol, goal, r_goal):
    """Decide what each located event is: goal reached, cell switch, or leaving free space."""
    for k in idx.tolist():
        ci = int(cell[k])
        q = y[k, :2]
        if ci == deployment.goal_cell and np.hypot(*(q - goal)) <= r_goal:
            status[k] = _GOAL
            continue
        f = crossed_face(faces, ci, q)
        if f is None:  # numerical corner case: the event fired on the goal ball edge
            continue
        j = int(deployment.neighbor[ci][f])
        if j >= 0:
            nj, oj, *_ = faces[j]
            if np.min(nj @ q - oj) < -10 * etol:
                j = -1
        if j < 0:
            # crossing at a vertex, or onto the boundary: ask the deployment
            j = best_other_cell(deployment, faces, q, ci, 10 * etol)
        if j < 0:
            status[k] = _LEFT
            continue
        cell[k] = j
        seqs[k].append(j)


def best_other_cell(deployment, faces, q, ci, tol):
    """Return the cell other than ``ci`` holding ``q`` most deeply (within ``tol``), or -1.

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
        The deployment whose cells are simulated.
    faces : list of tuple
        Per cell ``(normals (f, 2), offsets (f,), vertices (f, 2), edges (f, 2), lengths (f,))``,
        as :func:`face_frames` returns.
    q : numpy.ndarray, shape (2,)
        The position, map units.
    ci : int
        The cell to skip (the one ``q`` is leaving).
    tol : float
        Slack, map units: a cell counts when ``q`` is at most ``tol`` outside it.
    """
    best, depth = -1, -np.inf
    for j in deployment.candidates(q, tol=tol).tolist():
        if j == ci:
            continue
        n, o, *_ = faces[j]
        dj = float(np.min(n @ q - o))
        if dj >= -tol and dj > depth:
            best, depth = j, dj
    return best
