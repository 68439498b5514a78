r"""Hybrid simulation under the limits: the automaton of MATH §5, batched.

Every trajectory carries a mode ``(cell, rank)``.  Within a cell the policies form a chain,
lowest first (the same chain as :mod:`verify.model.automaton`):

====  ================  ==============================================================
rank  policy            law (:mod:`potnav.save`, :mod:`potnav.policies`)
====  ================  ==============================================================
0     ``save``          full braking :math:`-U_{\max}\dot q/\|\dot q\|`, or the steering Save
1     ``intermediate``  :math:`U_{\max}(X - \dot q)/\|X - \dot q\|`
2     ``nominal``       paper eq. 3 (``goal`` in the goal cell, same law on the goal field)
====  ================  ==============================================================

with nested domains (:func:`domain_margins`)

.. math::

    D_0 = S = \{d_l(q) + \tfrac{\|\dot q\|}{2U_{\max}} n_l^T\dot q \ge 0\ \forall\,\text{inlet } l\},
    \quad D_1 = D_0 \cap \{\|\dot q\|^2 \le V_{\max}^2\},
    \quad D_2 = D_1 \cap \{\|u_{nom}\|^2 \le U_{\max}^2\}.

Semantics (those of the automaton): a trajectory starts in the highest mode of its start cell
whose domain holds the state (``blocked_start`` if none); flows :math:`\dot q = v`,
:math:`\dot v = u_{mode}`; it switches *up* as soon as the state enters the next higher
domain (to the highest one holding it), the instant located on the step's interpolant like a
face crossing; crossing the outlet face hands off to the target cell's highest mode whose
domain holds the state (``blocked_handoff`` if none).  Leaving the current mode's domain is
*not* patched (no switch down exists): the trajectory ends ``left_domain``, naming the mode,
the violated condition and the state.  Crossing another face ends it, ``crossed_inlet`` (a
face shared with another cell) or ``left_free_space`` (a boundary face).

Notation
--------
=============  ===========================================================
``M``          number of trajectories
``y``          state ``(q, qdot)``, ``(M, 4)``
``rank``       mode rank in the cell's chain, ``0 .. 2``
``U_max``      acceleration limit, ``V_max`` speed limit, ``K`` gain
``ell``        the cell's extent (scale of the braking margin)
``margin_r``   scaled margin of domain ``r``; the state is in ``D_r`` iff ``margin_r >= 0``
=============  ===========================================================

Statuses (:data:`HYBRID_STATUSES`): ``reached_goal``, ``left_domain``, ``blocked_handoff``,
``crossed_inlet``, ``left_free_space``, ``timed_out``, ``blocked_start``, ``unreachable``,
``stalled`` (the step size underflowed: a non-finite or too stiff field, e.g. at a vertex).
Every domain lies in ``S``, and a state crossing an inlet line outward has its stopping point
outside that line, so a run leaves ``S`` (``left_domain``) no later than it would cross an
inlet face; ``crossed_inlet`` and ``left_free_space`` remain for crossings through a vertex
and rounding.

Observed behaviour (measured with this module, default tolerances): with the unit field
(:math:`\|X\| = 1`) a ``V_max`` below 1 is self-defeating, the intermediate law drives
:math:`\|\dot q\|` towards :math:`\|X\| > V_{\max}` and leaves its domain at once; on the maze
(``K = 5``, ``V_max = 1.5``, 40 random starts from rest) 39 reach the goal with ``U_max = 20``
and 8 with ``U_max = 10``; the others leave the nominal domain near the exit vertices,
where :math:`\|DX\,X\|` reaches about 28 (the largest applied :math:`\|u\|` is 18.3 with
``U_max = 20``).  The one failure at ``U_max = 20`` leaves ``S`` while turning round an exit
vertex towards the outlet: its stopping point crosses the wall's line *extended past the
outlet*, where ``S`` is only an inner estimate (:mod:`potnav.save`), so ``S`` is not
invariant under the nominal policy there.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_points, as_real, readonly
from potnav.errors import InputError
from potnav.policies import FIELD_KINDS, GoalPolicy, NominalPolicy, velocity_reference
from potnav.reprs import brief
from potnav.save import IntermediatePolicy, SavePolicy, SteeringSavePolicy, braking_margin
from potnav.simulation import (
    Recorder,
    best_other_cell,
    cell_sizes,
    check_starts,
    crossed_face,
    default_t_max,
    event_tolerance,
    face_frames,
    face_margin,
    groups,
    integrate_batch,
)

__all__ = [
    "HYBRID_STATUSES",
    "RANKS",
    "HybridResult",
    "mode_policy",
    "domain_margins",
    "highest_mode",
    "hybrid_policies",
    "mode_control",
    "settled_rank",
    "simulate_hybrid",
]

log = logging.getLogger(__name__)

HYBRID_STATUSES = ("reached_goal", "left_domain", "blocked_handoff", "crossed_inlet", "left_free_space",
                   "timed_out", "blocked_start", "unreachable", "stalled")
#: Policy of each rank outside the goal cell (the goal cell's rank 2 is ``goal``).
RANKS = ("save", "intermediate", "nominal")
_RUNNING = -1
_GOAL, _LEFT_DOM, _BLOCKED, _INLET, _LEFT_FS, _TIMEOUT, _BLOCKED_START, _UNREACH, _STALLED = range(9)
_CONDITIONS = ("braking set S", "|v| <= V_max", "|u_nom| <= U_max")


def mode_policy(cell, rank: int) -> str:
    """Policy name of a rank in a cell (``"goal"`` for rank 2 of the goal cell).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell of the mode (the goal cell names rank 2 ``"goal"``).
    rank : int
        The mode's rank, 0, 1 or 2.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> mode_policy(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2), 2)
    'nominal'
    """
    return "goal" if rank == 2 and cell.is_goal else RANKS[rank]


def _extent(cell) -> float:
    return float(np.ptp(np.asarray(cell.vertices), axis=0).max())


def domain_margins(cell, q, qdot, *, K: float, kind: str = "unit", U_max: float, V_max: float,
                   upto: int = 2, field=None) -> np.ndarray:
    r"""Scaled margins of the nested domains ``D_0 .. D_upto``, ``(..., upto + 1)``.

    .. math::

        m_0 = \min_l d_l(s)/\ell, \quad
        m_1 = \min\bigl(m_0,\ (V_{\max}^2 - \|\dot q\|^2)/V_{\max}^2\bigr), \quad
        m_2 = \min\bigl(m_1,\ (U_{\max}^2 - \|u_{nom}\|^2)/U_{\max}^2\bigr),

    with the braking stopping point ``s`` over the inlet lines (:func:`potnav.save.braking_margin`)
    and :math:`u_{nom} = K(X - \dot q) + DX\,\dot q`.  The state is in ``D_r`` iff
    ``m_r >= 0`` (the scaling is positive, so the signs are those of the automaton's
    expressions); ``m_0 >= m_1 >= m_2`` by construction.  The cell invariant (``q`` in the
    closed cell) is not part of the margins.

    Parameters
    ----------
    cell : Cell
    q, qdot : array_like (..., 2)
    K, U_max, V_max : float, keyword-only
    kind : str, keyword-only
        Field variant of ``X``.
    upto : {0, 1, 2}, keyword-only
        Highest rank to evaluate (``2`` needs the field and its Jacobian).
    field : tuple of ndarray, optional, keyword-only
        ``(X, DX)`` at ``q`` when the caller has them already (``cell.field_and_jacobian(q,
        kind=kind)``), else they are computed.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> m = domain_margins(cell, [[0.5, 0.5]] * 2, [[0.0, 0.0], [0.0, -2.0]], K=1.0, U_max=2.0,
    ...                    V_max=1.0)
    >>> (m >= 0).tolist()
    [[True, True, True], [False, False, False]]
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    m0 = braking_margin(cell, q, qdot, U_max=U) / _extent(cell)
    out = [m0]
    if upto >= 1:
        out.append(np.minimum(m0, (V * V - (qdot[..., 0] ** 2 + qdot[..., 1] ** 2)) / (V * V)))
    if upto >= 2:
        X, DX = cell.field_and_jacobian(q, kind=kind) if field is None else field
        u = velocity_reference(X, DX, qdot, K=as_real(K, name="K", positive=True))
        out.append(np.minimum(out[1], (U * U - (u[..., 0] ** 2 + u[..., 1] ** 2)) / (U * U)))
    return np.stack(out, axis=-1)


def highest_mode(cell, q, qdot, *, K: float, kind: str = "unit", U_max: float, V_max: float) -> np.ndarray:
    """Highest rank whose domain holds each state, ``-1`` if none; ``(...,)`` int.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell whose field is used.
    q : array_like, shape (..., 2)
        Positions in the cell, map units.
    qdot : array_like, shape (..., 2)
        Velocities, map units/s (broadcast against ``q``).
    K : float, keyword-only
        Velocity-regulation gain of the nominal law, 1/s.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant of the nominal modes.
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.
    V_max : float, keyword-only
        Speed limit, map units/s.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> highest_mode(cell, [[0.5, 0.5]] * 3, [[0, 0], [0, 1.2], [0, -3.0]], K=1.0, U_max=2.0,
    ...              V_max=1.0).tolist()
    [2, 0, -1]
    """
    m = domain_margins(cell, q, qdot, K=K, kind=kind, U_max=U_max, V_max=V_max)
    return np.sum(m >= 0, axis=-1) - 1


def settled_rank(m, *, tol: float) -> np.ndarray:
    """Highest rank whose domain holds within ``tol / 2``, ``-1`` if none; ``(...,)`` int.

    The decision at a located event (a switch up when it exceeds the current rank, else the
    domain was left), shared with :class:`potnav.controller.Controller`'s per-sample decision.
    Half the tolerance either way: the event's located state is past the threshold by rounding
    only, and a re-evaluation must not flip its sign.

    Parameters
    ----------
    m : array_like (..., 3)
        Margins from :func:`domain_margins`.
    tol : float, keyword-only
        The domain tolerance (``domain_tol``).

    Examples
    --------
    >>> settled_rank([[0.1, 0.0, -1e-12], [0.2, -0.1, -0.2]], tol=1e-9).tolist()
    [2, 0]
    """
    return np.sum(np.asarray(m) >= -0.5 * tol, axis=-1) - 1


def hybrid_policies(*, K: float, U_max: float, V_max: float, kind: str = "unit", save="braking",
                    e_small: float | None = None) -> tuple:
    """Return the laws of the chain, ``(save, intermediate, nominal, goal)`` (see the module table).

    Parameters are those of :func:`simulate_hybrid` (``e_small`` default ``1e-3 V_max``).

    Parameters
    ----------
    K : float, keyword-only
        Velocity-regulation gain of the nominal law, 1/s.
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.
    V_max : float, keyword-only
        Speed limit, map units/s.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant of the nominal modes.
    save : {"braking", "steering"} or SavePolicy or SteeringSavePolicy, keyword-only
        Law of the Save mode.
    e_small : float or None, keyword-only
        Linear zone of the intermediate law, map units/s; default ``1e-3 V_max``.

    Examples
    --------
    >>> [type(p).__name__ for p in hybrid_policies(K=5.0, U_max=20.0, V_max=1.5)]
    ['SavePolicy', 'IntermediatePolicy', 'NominalPolicy', 'GoalPolicy']
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    return (
        _save_policy(save, U),
        IntermediatePolicy(U_max=U, kind=kind, e_small=1e-3 * V if e_small is None else e_small),
        NominalPolicy(K=K, kind=kind),
        GoalPolicy(K=K, kind=kind),
    )


def mode_control(policies, cell, rank: int, q, qdot) -> np.ndarray:
    """Return the applied acceleration ``(m, 2)`` of mode ``rank`` of ``cell`` at states ``q, qdot`` ``(m, 2)``.

    ``policies`` from :func:`hybrid_policies`; rank 2 of the goal cell is the goal law.
    Non-finite values are passed through (no warnings), for the caller to judge.

    Parameters
    ----------
    policies : tuple
        ``(save, intermediate, nominal, goal)`` from :func:`hybrid_policies`.
    cell : potnav.cell.Cell
        The cell of the mode.
    rank : int
        The mode's rank in the cell: 0 save, 1 intermediate, 2 nominal (goal law in the goal cell).
    q : numpy.ndarray, shape (m, 2)
        Positions, map units.
    qdot : numpy.ndarray, shape (m, 2)
        Velocities, map units/s.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> pol = hybrid_policies(K=1.0, U_max=2.0, V_max=1.0)
    >>> mode_control(pol, cell, 0, [[0.5, 0.5]], [[0.0, 1.0]]).tolist()
    [[-0.0, -2.0]]
    """
    pol = policies[3] if (rank == 2 and cell.is_goal) else policies[rank]
    with np.errstate(all="ignore"):
        return pol.control(cell, q, qdot)


@dataclass(frozen=True, eq=False)
class HybridResult:
    r"""Outcome of :func:`simulate_hybrid`.

    Attributes
    ----------
    status : ndarray (M,) of str
        One of :data:`HYBRID_STATUSES`.
    time : ndarray (M,)
        End times.
    final : ndarray (M, 4)
        Final states ``(q, qdot)``.
    switches : tuple of tuple of (int, str, float)
        Per trajectory the modes ``(cell, policy, time)`` in order, the start mode first.
    end_mode : ndarray (M,) of str
        Automaton id ``"c<cell>.<policy>"`` of the last mode (``""`` if none).
    end_face : ndarray (M,) int
        Face crossed at the end (``blocked_handoff``, ``crossed_inlet``, ``left_free_space``),
        else ``-1``.
    detail : tuple of str
        Why each trajectory ended (mode, condition or face, state).
    u_max, v_max : ndarray (M,)
        Largest applied :math:`\|u\|` and speed :math:`\|\dot q\|` over the accepted states
        (both sides of every switch).
    limits_ok : ndarray (M,) bool
        ``u_max <= U_max (1 + limit_rtol)``.
    n_steps : ndarray (M,) int
    t, states, u, cells, ranks : tuple of ndarray or None
        With ``record=True``: per trajectory the recorded times ``(k,)``, states ``(k, 4)``,
        applied accelerations ``(k, 2)``, cells and ranks ``(k,)``; a switch is recorded
        twice, with the old and the new mode.
    K, U_max, V_max : float
    kind, save : str
    """

    status: np.ndarray
    time: np.ndarray
    final: np.ndarray
    switches: tuple
    end_mode: np.ndarray
    end_face: np.ndarray
    detail: tuple
    u_max: np.ndarray
    v_max: np.ndarray
    limits_ok: np.ndarray
    n_steps: np.ndarray
    t: tuple | None
    states: tuple | None
    u: tuple | None
    cells: tuple | None
    ranks: tuple | None
    K: float
    U_max: float
    V_max: float
    kind: str
    save: str

    def counts(self) -> dict[str, int]:
        """Return the number of trajectories per status."""
        return {s: int(np.sum(self.status == s)) for s in HYBRID_STATUSES}

    def __repr__(self) -> str:
        """Return a one-line summary."""
        counts = ", ".join(f"{k}={v}" for k, v in self.counts().items() if v)
        limits = ", ".join(f"{k}={brief(getattr(self, k))}" for k in ("K", "U_max", "V_max", "kind", "save"))
        return f"HybridResult(trajectories={len(self.status)}, {counts or 'none'}, {limits})"

    def __len__(self) -> int:
        """Return the number of entries, ``len(self.status)``."""
        return len(self.status)


def _save_policy(save, U: float):
    if isinstance(save, str):
        if save == "braking":
            return SavePolicy(U_max=U)
        if save == "steering":
            return SteeringSavePolicy(U_max=U)
        raise InputError(f"save must be 'braking', 'steering' or a Save policy, got {save!r}")
    if not isinstance(save, (SavePolicy, SteeringSavePolicy)):
        raise InputError(f"save must be 'braking', 'steering' or a Save policy, got {type(save).__name__}")
    if save.U_max != U:
        raise InputError(f"the Save policy's U_max={save.U_max} differs from U_max={U}")
    return save


def _fmt(y) -> str:
    return "(" + ", ".join(f"{float(c):.9g}" for c in y) + ")"


def simulate_hybrid(
    deployment,
    q0,
    qdot0=None,
    *,
    K: float,
    U_max: float,
    V_max: float,
    kind: str = "unit",
    save="braking",
    e_small: float | None = None,
    t_max: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    max_steps: int = 100_000,
    record: bool = True,
    domain_tol: float = 1e-9,
    limit_rtol: float = 1e-9,
    event_tol: float | None = None,
    event_grid: int = 8,
    progress=None,
) -> HybridResult:
    r"""Simulate the hybrid automaton of a deployment under :math:`\|u\| \le U_{\max}`, :math:`\|\dot q\| \le V_{\max}`.

    Parameters
    ----------
    deployment : Deployment
    q0 : array_like (M, 2)
        Start positions, in the free space.
    qdot0 : array_like (M, 2), optional
        Start velocities (default: at rest).
    K : float, keyword-only
        Gain of the nominal and goal policies.
    U_max, V_max : float, keyword-only
        Limits.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant (the automaton's ``field_kind``).
    save : {"braking", "steering"} or SavePolicy or SteeringSavePolicy, keyword-only
        Law of the Save mode.  Its domain is the braking set ``S`` either way (the
        automaton's); the steering law may leave ``S``, which ends the run ``left_domain``.
    e_small : float, optional, keyword-only
        Linear zone of the intermediate law (:class:`potnav.save.IntermediatePolicy`), default
        ``1e-3 V_max``; it departs from the automaton's flow only where
        :math:`\|\dot q - X\| < e_{small}`, where the nominal mode is usually entered already.
    t_max : float, optional, keyword-only
        Time limit (default :func:`potnav.simulation.default_t_max`).
    rtol, atol : float, keyword-only
        Local error tolerances.
    max_steps : int, keyword-only
    record : bool, keyword-only
        Keep the recorded path, applied ``u``, cells and ranks.
    domain_tol : float, keyword-only
        A mode's domain counts as left once its scaled margin (:func:`domain_margins`) is
        below ``-domain_tol`` (rounding slack; switches up use the exact ``>= 0``).
    limit_rtol : float, keyword-only
        Relative slack of ``limits_ok``.
    event_tol : float, optional, keyword-only
        How far past a face a crossing is placed (:func:`potnav.simulation.simulate`).
    event_grid : int, keyword-only
        Event search points per step: a domain excursion (or a dip into the next domain) that
        begins and ends between two of them is not seen, as with face crossings in
        :func:`potnav.simulation.simulate`; the step-size control keeps steps short where the
        state changes fast.
    progress : callable, optional, keyword-only
        ``progress(done, total)`` after every batched step.

    Returns
    -------
    HybridResult

    Examples
    --------
    >>> from potnav import FreeSpace, deploy
    >>> dep = deploy(FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]]), (0.5, 2.5))
    >>> res = simulate_hybrid(dep, [[2.5, 0.5], [2.5, 0.5]], [[0.0, 0.0], [-3.0, 0.0]], K=4.0, U_max=3.0,
    ...                       V_max=1.5)
    >>> res.status.tolist(), res.limits_ok.tolist()
    (['reached_goal', 'reached_goal'], [True, True])
    >>> [" ".join(f"c{c}.{p}" for c, p, _ in s) for s in res.switches]
    ['c1.intermediate c1.nominal c0.intermediate c0.goal', 'c1.save c1.intermediate c1.nominal c0.goal']
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    K = as_real(K, name="K", positive=True)
    if kind not in FIELD_KINDS:
        raise InputError(f"kind must be one of {FIELD_KINDS}, got {kind!r}")
    q0 = as_points(q0, name="q0")
    if q0.ndim == 1:
        q0 = q0[None]
    check_starts(deployment, q0)
    qdot0 = np.zeros_like(q0) if qdot0 is None else as_points(qdot0, name="qdot0")
    if qdot0.ndim == 1:
        qdot0 = qdot0[None]
    if qdot0.shape != q0.shape or not np.all(np.isfinite(qdot0)):
        raise InputError(f"qdot0 must be finite with shape {q0.shape}")
    policies = hybrid_policies(K=K, U_max=U, V_max=V, kind=kind, save=save, e_small=e_small)
    run = _Run(deployment, policies, dict(K=K, kind=kind, U_max=U, V_max=V), domain_tol=float(domain_tol),
               etol=event_tolerance(deployment, event_tol), record=record)
    run.start(q0, qdot0)
    t, nsteps = integrate_batch(
        run.rhs, run.event, run.resolve, run.y, run.status, t_max=default_t_max(deployment, kind=kind)
        if t_max is None else t_max, size=cell_sizes(deployment, run.cell), rtol=rtol, atol=atol,
        max_steps=max_steps, timeout=_TIMEOUT, stalled=_STALLED, progress=progress, n_grid=event_grid,
        describe=run.mode_id,
        observe=lambda idx, tt, yy, ff: run.observe(idx, tt[idx], yy[idx], ff[idx, 2:]),
    )
    return run.result(t, nsteps, limit_rtol=limit_rtol, save=save if isinstance(save, str) else type(save).__name__)


class _Run:
    """Per-trajectory modes and the callbacks of :func:`potnav.simulation.integrate_batch`."""

    def __init__(self, deployment, policies, lim: dict, *, domain_tol: float, etol: float, record: bool):
        self.dep = deployment
        self.cells = deployment.cells
        self.policies = policies
        self.lim = lim
        self.domain_tol = domain_tol
        self.etol = etol
        self.record = record
        self.faces = face_frames(deployment)
        self.goal = np.asarray(deployment.goal)

    def mode_id(self, k: int) -> str:
        """Automaton id of trajectory ``k``'s current mode (``""`` if none)."""
        ci, r = int(self.cell[k]), int(self.rank[k])
        return f"c{ci}.{mode_policy(self.cells[ci], r)}" if r >= 0 else ""

    def start(self, q0, qdot0) -> None:
        """Start modes: the highest of the start cell whose domain holds the state."""
        M = len(q0)
        self.y = np.concatenate([q0, qdot0], axis=1)
        self.cell = self.dep.locate(q0)
        self.rank = np.full(M, -1, dtype=np.int64)
        self.status = np.full(M, _RUNNING)
        self.status[self.cell < 0] = _UNREACH
        for ci, sel in groups(self.cell):
            if ci >= 0:
                self.rank[sel] = highest_mode(self.cells[ci], q0[sel], qdot0[sel], **self.lim)
        self.status[(self.cell >= 0) & (self.rank < 0)] = _BLOCKED_START
        at_goal = (self.cell == self.dep.goal_cell) & (np.hypot(*(q0 - self.goal).T) <= self.dep.goal_radius)
        self.status[at_goal & (self.status == _RUNNING)] = _GOAL
        self.switches = [[] for _ in range(M)]
        self.end_face = np.full(M, -1, dtype=np.int64)
        self.detail = [""] * M
        for k in np.flatnonzero(self.status == _BLOCKED_START):
            self.detail[k] = f"start state {_fmt(self.y[k])} lies in no domain of cell {int(self.cell[k])}"
        for k in np.flatnonzero(self.status == _UNREACH):
            self.detail[k] = "start lies in a part of the free space not connected to the goal"
        self.u_max = np.zeros(M)
        self.v_max = np.hypot(*qdot0.T)
        self.rec = Recorder(M, 5) if self.record else None
        on = np.flatnonzero(self.rank >= 0)
        for k in on.tolist():
            self.switches[k].append((int(self.cell[k]), mode_policy(self.cells[self.cell[k]], int(self.rank[k])), 0.0))
        self.observe(on, np.zeros(len(on)), self.y[on], self.control(self.y[on], self.cell[on], self.rank[on]))

    def control(self, yy, cc, rr) -> np.ndarray:
        """Return the applied acceleration ``(m, 2)`` of the modes ``(cc, rr)`` at states ``yy``."""
        out = np.empty((len(yy), 2))
        for key, sel in groups(cc * 3 + rr):
            ci, r = divmod(int(key), 3)
            out[sel] = mode_control(self.policies, self.cells[ci], r, yy[sel, :2], yy[sel, 2:])
        return out

    def rhs(self, yy, idx) -> np.ndarray:
        r"""Flow ``(m, 4)``: :math:`(\dot q, u_{mode})`."""
        return np.concatenate([yy[:, 2:], self.control(yy, self.cell[idx], self.rank[idx])], axis=1)

    def event(self, yy, idx) -> np.ndarray:
        """Faces and goal ball, own domain left (below ``-domain_tol``), next domain entered."""
        cc, rr = self.cell[idx], self.rank[idx]
        g = face_margin(self.dep, self.faces, yy[:, :2], cc, etol=self.etol)
        for key, sel in groups(cc * 3 + rr):
            ci, r = divmod(int(key), 3)
            with np.errstate(all="ignore"):
                m = domain_margins(self.cells[ci], yy[sel, :2], yy[sel, 2:], upto=min(r + 1, 2), **self.lim)
            gm = m[:, r] + self.domain_tol
            if r < 2:
                gm = np.minimum(gm, -m[:, r + 1])
            g[sel] = np.minimum(g[sel], np.where(np.isnan(gm), -1.0, gm))
        return g

    def observe(self, idx, tt, yy, uu) -> None:
        """Record the running maxima (and records) at rows ``idx``: times, states ``(m, 4)``, applied ``u`` ``(m, 2)``."""
        un = np.hypot(*uu.T)
        self.u_max[idx] = np.maximum(self.u_max[idx], np.where(np.isnan(un), np.inf, un))
        self.v_max[idx] = np.maximum(self.v_max[idx], np.hypot(*yy[:, 2:].T))
        if self.rec is not None:
            self.rec.add(idx, (tt, yy, uu, self.cell[idx], self.rank[idx]))

    def _switch(self, k: int, ci: int, r: int, tt) -> None:
        self.cell[k], self.rank[k] = ci, r
        self.switches[k].append((ci, mode_policy(self.cells[ci], r), float(tt[k])))
        one = np.array([k])
        self.observe(one, tt[one], self.y[one], self.control(self.y[one], self.cell[one], self.rank[one]))

    def resolve(self, idx, yy, tt) -> None:
        """Classify each located event as the goal, a face, a switch up, or the domain left."""
        tol = self.domain_tol
        for k in idx.tolist():
            ci, r = int(self.cell[k]), int(self.rank[k])
            q = yy[k, :2]
            if ci == self.dep.goal_cell and np.hypot(*(q - self.goal)) <= self.dep.goal_radius:
                self.status[k] = _GOAL
                continue
            f = crossed_face(self.faces, ci, q)
            if f is not None:
                self._cross(k, ci, f, tt)
                continue
            m = domain_margins(self.cells[ci], q, yy[k, 2:], **self.lim)
            new = int(settled_rank(m, tol=tol))
            if new > r:
                self._switch(k, ci, new, tt)
                continue
            self.status[k] = _LEFT_DOM
            bad = np.flatnonzero(~(m[: r + 1] >= -0.5 * tol))
            why = _CONDITIONS[int(bad[0])] + " fails" if len(bad) else "margins not decided"
            self.detail[k] = f"left the domain of {self.mode_id(k)} ({why}) at t={tt[k]:.9g}, state {_fmt(yy[k])}"

    def _cross(self, k: int, ci: int, f: int, tt) -> None:
        q, qdot = self.y[k, :2], self.y[k, 2:]
        mode = self.mode_id(k)
        self.end_face[k] = f
        if f == self.cells[ci].outlet:
            j = int(self.dep.successor[ci])
            nj, oj, *_ = self.faces[j]
            if np.min(nj @ q - oj) >= -10 * self.etol:
                rj = int(highest_mode(self.cells[j], q, qdot, **self.lim))
                if rj >= 0:
                    self.end_face[k] = -1
                    self._switch(k, j, rj, tt)
                    return
                self.status[k] = _BLOCKED
                self.detail[k] = (f"blocked hand-off from {mode} through outlet face {f} into cell {j} at "
                                  f"t={tt[k]:.9g}: state {_fmt(self.y[k])} lies in no domain of cell {j}")
                return
            other = best_other_cell(self.dep, self.faces, q, ci, 10 * self.etol)  # through a vertex
        else:
            other = int(self.dep.neighbor[ci][f])
        self.status[k] = _INLET if other >= 0 else _LEFT_FS
        what = f"inlet face {f} into cell {other}" if other >= 0 else f"boundary face {f}"
        self.detail[k] = f"{mode} crossed {what} at t={tt[k]:.9g}, state {_fmt(self.y[k])}"

    def result(self, t, nsteps, *, limit_rtol: float, save: str) -> HybridResult:
        """Return the frozen result."""
        M = len(t)
        for k in range(M):
            if not self.detail[k]:
                what = {_GOAL: "reached the goal", _STALLED: "stalled (step size underflow)"}.get(
                    int(self.status[k]), "timed out")
                self.detail[k] = f"{what} in {self.mode_id(k)} at t={t[k]:.9g}"
        cols = self.rec.split() if self.rec is not None else (None,) * 5
        U = self.lim["U_max"]
        return HybridResult(
            status=readonly(np.array(HYBRID_STATUSES)[self.status]),
            time=readonly(t),
            final=readonly(self.y),
            switches=tuple(tuple(s) for s in self.switches),
            end_mode=readonly(np.array([self.mode_id(k) for k in range(M)], dtype=str)),
            end_face=readonly(self.end_face),
            detail=tuple(self.detail),
            u_max=readonly(self.u_max),
            v_max=readonly(self.v_max),
            limits_ok=readonly(self.u_max <= U * (1 + limit_rtol)),
            n_steps=readonly(nsteps),
            t=cols[0],
            states=cols[1],
            u=cols[2],
            cells=cols[3],
            ranks=cols[4],
            K=self.lim["K"],
            U_max=U,
            V_max=self.lim["V_max"],
            kind=self.lim["kind"],
            save=save,
        )
