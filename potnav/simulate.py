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
or ``unreachable`` (it starts in a part of the free space not connected to
the goal).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from potnav.arrays import readonly
from potnav.errors import InputError, NumericalError
from potnav.policies import GoalPolicy, KinematicPolicy, NominalPolicy
from potnav.polygon import face_frame, polygon_area

__all__ = ["STATUSES", "SimulationResult", "simulate", "default_t_max"]

log = logging.getLogger(__name__)

STATUSES = ("reached_goal", "left_free_space", "timed_out", "unreachable")
_RUNNING = -1
_GOAL, _LEFT, _TIMEOUT, _UNREACH = range(4)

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
        One of :data:`STATUSES` per trajectory.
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
        """Number of trajectories per status."""
        return {s: int(np.sum(self.status == s)) for s in STATUSES}

    def __len__(self) -> int:
        return len(self.status)


def default_t_max(deployment, *, kind: str = "unit", factor: float = 20.0) -> float:
    r"""A generous time limit: ``factor`` times the time to cross every cell once.

    The crossing time of a cell is its diameter divided by the field's speed
    at its centroid.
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
    starts = np.asarray(starts, dtype=float)
    if starts.ndim == 1:
        starts = starts[None]
    if starts.ndim != 2 or starts.shape[1] != 2:
        raise InputError(f"starts must have shape (M, 2), got {starts.shape}")
    if not np.all(np.isfinite(starts)):
        raise InputError("starts must be finite (no NaN or infinity)")
    M = len(starts)
    for k in range(M):
        deployment.free_space.require_inside(starts[k], name=f"start {k}")
    if policy is None:
        policy = NominalPolicy(K=K, kind=kind) if dynamic else KinematicPolicy(kind=kind)
    order = policy.order
    goal_policy = GoalPolicy(K=policy.K, kind=policy.kind) if isinstance(policy, NominalPolicy) else policy
    if order == 2:
        if velocities is None:
            velocities = np.zeros_like(starts)
        velocities = np.asarray(velocities, dtype=float)
        if velocities.shape != starts.shape or not np.all(np.isfinite(velocities)):
            raise InputError(f"velocities must be finite with shape {starts.shape}")
        y = np.concatenate([starts, velocities], axis=1)
    else:
        if velocities is not None:
            raise InputError("velocities are only meaningful for the dynamic system")
        y = starts.copy()
    dim = y.shape[1]
    cells = deployment.cells
    x0, y0_, x1, y1_ = deployment.free_space.geometry.bounds
    extent = max(x1 - x0, y1_ - y0_)
    etol = 1e-10 * extent if event_tol is None else float(event_tol)
    if t_max is None:
        t_max = default_t_max(deployment, kind=getattr(policy, "kind", "unit"))
    if not (np.isfinite(t_max) and t_max > 0):
        raise InputError(f"t_max must be positive and finite, got {t_max}")
    faces = [_faces(c) for c in cells]
    goal = np.asarray(deployment.goal)
    r_goal = deployment.goal_radius

    cell = deployment.locate(starts)
    status = np.full(M, _RUNNING)
    status[cell < 0] = _UNREACH
    t = np.zeros(M)
    nsteps = np.zeros(M, dtype=np.int64)
    seqs: list[list[int]] = [[int(c)] if c >= 0 else [] for c in cell]
    at_goal = (cell == deployment.goal_cell) & (np.hypot(*(starts - goal).T) <= r_goal)
    status[at_goal] = _GOAL

    def rhs(yy, cc):
        out = np.empty_like(yy)
        order_ = np.argsort(cc, kind="stable")
        cs = cc[order_]
        bounds = np.flatnonzero(np.r_[True, cs[1:] != cs[:-1], True])
        for b0, b1 in zip(bounds[:-1], bounds[1:]):
            sel = order_[b0:b1]
            ci = int(cs[b0])
            pol = goal_policy if ci == deployment.goal_cell else policy
            with np.errstate(all="ignore"):
                out[sel] = pol.rhs(cells[ci], yy[sel])
        return out

    def gfun(q, cc):
        """min over faces of d_f, and distance to the goal ball (inside: >= 0)."""
        gmin = np.full(len(q), np.inf)
        for ci in np.unique(cc):
            sel = cc == ci
            n, o, *_ = faces[ci]
            d = q[sel] @ n.T - o
            gm = d.min(axis=1) + etol
            if ci == deployment.goal_cell:
                gm = np.minimum(gm, np.hypot(*(q[sel] - goal).T) - r_goal)
            gmin[sel] = gm
        return gmin

    active = np.flatnonzero(status == _RUNNING)
    # initial step sizes: 1% of the start cell's size at the start speed (or from rest, at the
    # start acceleration); the controller adapts from there
    h = np.zeros(M)
    k1 = np.zeros_like(y)
    if len(active):
        k1[active] = rhs(y[active], cell[active])
        size = np.array([np.sqrt(polygon_area(cells[c].vertices)) for c in cell[active]])
        speed = np.hypot(*k1[active, :2].T)
        with np.errstate(divide="ignore"):
            h0 = np.where(speed > 0, 0.01 * size / speed, np.inf)
            if dim == 4:
                acc = np.hypot(*k1[active, 2:].T)
                h0 = np.minimum(h0, np.where(acc > 0, 0.1 * np.sqrt(size / acc), np.inf))
        h[active] = np.minimum(np.where(np.isfinite(h0), h0, 1e-3 * t_max), 0.01 * t_max)
    hmin = 1e-12 * h
    rec_i: list[np.ndarray] = [np.arange(M)]
    rec_t: list[np.ndarray] = [t.copy()]
    rec_y: list[np.ndarray] = [y.copy()]
    while len(active):
        ya, ca, ha, ta = y[active], cell[active], np.minimum(h[active], t_max - t[active]), t[active]
        ks = [k1[active]]
        for s in range(1, 7):
            acc = ya + ha[:, None] * sum(_A[s][j] * ks[j] for j in range(s) if _A[s][j] != 0.0)
            ks.append(rhs(acc, ca))
        y1 = ya + ha[:, None] * sum(_B[j] * ks[j] for j in range(6) if _B[j] != 0.0)
        err_v = ha[:, None] * sum(_E[j] * ks[j] for j in range(7) if _E[j] != 0.0)
        sc = atol + rtol * np.maximum(np.abs(ya), np.abs(y1))
        err = np.sqrt(np.mean((err_v / sc) ** 2, axis=1))
        finite = np.all(np.isfinite(y1), axis=1) & np.isfinite(err) & np.all(np.isfinite(ks[6]), axis=1)
        err = np.where(finite, err, np.inf)
        ok = err <= 1.0
        fac = 0.9 * np.power(np.clip(err, 1e-10, 1e10), -0.2)
        h_new = ha * np.clip(fac, 0.2, 5.0)
        # rejected steps: shrink and retry
        rej = active[~ok]
        h[rej] = h_new[~ok]
        if np.any(h[rej] < hmin[rej]):
            bad = rej[h[rej] < hmin[rej]]
            raise NumericalError(
                f"step size underflow for trajectory {int(bad[0])} at t={t[bad[0]]:.6g} in cell "
                f"{int(cell[bad[0]])}: the field is not finite or too stiff there"
            )
        acc_idx = active[ok]
        if len(acc_idx):
            ya_o, y1_o, f0, f1 = ya[ok], y1[ok], ks[0][ok], ks[6][ok]
            hh, c_o, t_o = ha[ok], ca[ok], ta[ok]
            # event search on the Hermite interpolant of the step
            theta, y_ev, hit = _first_event(ya_o, y1_o, f0, f1, hh, c_o, gfun)
            t_new = t_o + theta * hh
            y_new = np.where(hit[:, None], y_ev, y1_o)
            y[acc_idx] = y_new
            t[acc_idx] = t_new
            nsteps[acc_idx] += 1
            h[acc_idx] = h_new[ok]
            k1[acc_idx] = f1
            if np.any(hit):
                _resolve_events(deployment, faces, acc_idx[hit], y, cell, status, seqs, k1, etol,
                                goal, r_goal)
                sw = acc_idx[hit][status[acc_idx[hit]] == _RUNNING]
                if len(sw):
                    k1[sw] = rhs(y[sw], cell[sw])
            timeout = acc_idx[(status[acc_idx] == _RUNNING) & ((t[acc_idx] >= t_max * (1 - 1e-12))
                                                               | (nsteps[acc_idx] >= max_steps))]
            status[timeout] = _TIMEOUT
            if record:
                rec_i.append(acc_idx.copy())
                rec_t.append(t[acc_idx].copy())
                rec_y.append(y[acc_idx].copy())
        active = np.flatnonzero(status == _RUNNING)
        if progress is not None:
            progress(M - len(active), M)

    names = np.array(STATUSES)[status]
    if record:
        ii = np.concatenate(rec_i)
        tt = np.concatenate(rec_t)
        yy = np.concatenate(rec_y)
        o = np.argsort(ii, kind="stable")
        splits = np.cumsum(np.bincount(ii, minlength=M))[:-1]
        ts = tuple(readonly(a) for a in np.split(tt[o], splits))
        ys = tuple(readonly(a) for a in np.split(yy[o], splits))
    else:
        ts = ys = None
    return SimulationResult(
        status=readonly(names),
        time=readonly(t),
        final=readonly(y),
        cells=tuple(tuple(s) for s in seqs),
        n_steps=readonly(nsteps),
        t=ts,
        states=ys,
    )


def _hermite(y0, y1, f0, f1, h, theta):
    th = theta[:, None]
    h00 = (1 + 2 * th) * (1 - th) ** 2
    h10 = th * (1 - th) ** 2
    h01 = th**2 * (3 - 2 * th)
    h11 = th**2 * (th - 1)
    return h00 * y0 + h10 * h[:, None] * f0 + h01 * y1 + h11 * h[:, None] * f1


def _first_event(y0, y1, f0, f1, h, cc, gfun, *, n_grid: int = 8, n_bisect: int = 60):
    """First theta in (0, 1] where ``gfun`` of the interpolated position turns negative."""
    m = len(y0)
    grid = np.linspace(0.0, 1.0, n_grid + 1)[1:]
    lo = np.zeros(m)
    hi = np.ones(m)
    hit = np.zeros(m, dtype=bool)
    prev = np.zeros(m)
    for g in grid:
        thv = np.full(m, g)
        val = gfun(_hermite(y0, y1, f0, f1, h, thv)[:, :2], cc)
        new = (~hit) & (val < 0)
        lo[new] = prev[new]
        hi[new] = g
        hit |= new
        prev[:] = g
    theta = np.ones(m)
    y_ev = y1.copy()
    if np.any(hit):
        idx = np.flatnonzero(hit)
        a, b = lo[idx], hi[idx]
        args = (y0[idx], y1[idx], f0[idx], f1[idx], h[idx])
        for _ in range(n_bisect):
            mid = 0.5 * (a + b)
            val = gfun(_hermite(*args, mid)[:, :2], cc[idx])
            neg = val < 0
            b = np.where(neg, mid, b)
            a = np.where(neg, a, mid)
            if np.all(b - a < 1e-15):
                break
        theta[idx] = b
        y_ev[idx] = _hermite(*args, b)
    return theta, y_ev, hit


def _resolve_events(deployment, faces, idx, y, cell, status, seqs, k1, etol, goal, r_goal):
    """Decide what each located event is: goal reached, cell switch, or leaving free space."""
    for k in idx.tolist():
        ci = int(cell[k])
        q = y[k, :2]
        if ci == deployment.goal_cell and np.hypot(*(q - goal)) <= r_goal:
            status[k] = _GOAL
            continue
        n, o, v, e, L = faces[ci]
        d = n @ q - o
        s = np.einsum("fk,fk->f", q - v, e) / L**2
        cand = np.flatnonzero(d < 0)
        if len(cand) == 0:  # numerical corner case: the event fired on the goal ball edge
            continue
        within = cand[(s[cand] >= -1e-9) & (s[cand] <= 1 + 1e-9)]
        pick = within if len(within) else cand
        f = int(pick[np.argmin(d[pick])])
        j = int(deployment.neighbor[ci][f])
        if j >= 0:
            nj, oj, *_ = faces[j]
            if np.min(nj @ q - oj) < -10 * etol:
                j = -1
        if j < 0:
            # crossing at a vertex, or onto the boundary: ask the deployment
            j = _best_other_cell(deployment, faces, q, ci, 10 * etol)
        if j < 0:
            status[k] = _LEFT
            continue
        cell[k] = j
        seqs[k].append(j)


def _best_other_cell(deployment, faces, q, ci, tol):
    """The cell other than ``ci`` holding ``q`` most deeply (within ``tol``), or -1."""
    best, depth = -1, -np.inf
    for j in deployment.candidates(q, tol=tol).tolist():
        if j == ci:
            continue
        n, o, *_ = faces[j]
        dj = float(np.min(n @ q - o))
        if dj >= -tol and dj > depth:
            best, depth = j, dj
    return best
