r"""A controller for someone else's loop: the deployment's policies, one sample at a time.

:class:`Controller` turns a measured state into a command, keeping the automaton's discrete
state between calls: the cell each robot is in and, under limits, its mode in the cell's chain
(``save`` < ``intermediate`` < ``nominal``/``goal``, :mod:`potnav.hybrid`).  ``velocity(q)`` is
the kinematic command :math:`X(q)` (a holonomic base's velocity set-point); ``step(q, qdot)``
is the dynamic robot's acceleration :math:`u`.  Both take one robot ``(2,)`` or a batch
``(..., 2)``, the batch shape fixed by the first call after :meth:`Controller.reset`.

Notation
--------
=============  ==============================================================
``q, qdot``    measured position and velocity ``(..., 2)``
``X, DX``      the current cell's field and its Jacobian
``K``          gain of the nominal and goal laws (paper eq. 3)
``U_max``      acceleration limit, ``V_max`` speed limit (both or neither)
``rank``       mode in the cell's chain, ``0 .. 2`` (:data:`potnav.hybrid.RANKS`)
``m_r``        scaled margin of domain ``D_r`` (:func:`potnav.hybrid.domain_margins`)
=============  ==============================================================

Per sample, for each robot (the automaton's rules, :mod:`potnav.hybrid`, evaluated at the
sample instead of at a located event):

1. **Cell.**  The cached cell if it holds ``q`` (within ``locate_tol`` of its face lines);
   else its successor (a hand-off through the outlet); else the cell the spatial index
   (:class:`potnav.cellindex.CellIndex`) finds (``relocated``: the robot jumped, e.g. by noise,
   across an inlet face); else, outside every cell, the cached cell is kept (``outside``; at the
   first sample, the cell the point is nearest to entering).
2. **Mode** (with limits).  On entering a cell, its highest mode whose domain holds the state
   (:func:`potnav.hybrid.highest_mode`; ``blocked`` if none).  In the same cell, a switch up to
   :func:`potnav.hybrid.settled_rank` when that exceeds the mode; the mode is kept while its own
   domain holds (margin ``>= -domain_tol``).  Where the automaton has no transition (its
   domain left, a blocked entry) the controller **falls back** to the highest mode whose
   domain holds, or to ``save``, and reports it in :attr:`Controller.event`: a continuous-time
   run would have ended there (``left_domain``, ``blocked_handoff``), and the certificates
   say nothing about what follows.
3. **Command.**  The mode's law (:func:`potnav.hybrid.mode_control`); without limits always the
   nominal law (the goal law in the goal cell).  A non-finite command is replaced by full
   braking (``nonfinite``).

One robot (a batch of size 1) runs in plain Python floats: the cell's field and Jacobian by
:class:`potnav.pointfield.PointField` (the same operations as the array path, built per cell
on first use), the cell cache and :meth:`potnav.cellindex.CellIndex.locate_point`, the margins
and the mode rules above per robot; the commands, cells and modes are those of the array path
(tested against it), in about a tenth of the time (``potnav bench --suite controller``).

Events (:data:`EVENTS`, the last sample's per robot in :attr:`Controller.event`, totals in
:attr:`Controller.counts`): ``""`` (none), ``start``, ``handoff``, ``switch_up``,
``left_domain``, ``blocked``, ``relocated``, ``outside``, ``nonfinite``; one per sample, a
location event (``outside``, ``relocated``) reported over a mode event of the same sample.
"""

from __future__ import annotations

import numpy as np

import math

from potnav.arrays import as_real
from potnav.cellindex import CellIndex
from potnav.errors import InputError
from potnav.hybrid import (
    domain_margins,
    hybrid_policies,
    mode_control,
    mode_policy,
    settled_rank,
)
from potnav.pointfield import PointField
from potnav.policies import FIELD_KINDS, velocity_reference
from potnav.save import SavePolicy, inlet_lines
from potnav.simulation import groups

__all__ = ["EVENTS", "Controller"]

EVENTS = ("", "start", "handoff", "switch_up", "left_domain", "blocked", "relocated", "outside", "nonfinite")
_NONE, _START, _HANDOFF, _UP, _LEFT, _BLOCKED, _RELOC, _OUTSIDE, _NONFINITE = range(len(EVENTS))


def _nmin(a: float, b: float) -> float:
    """``np.minimum`` of two floats (NaN propagates)."""
    return a if (a <= b or a != a) else b


class _OneCell:
    """A cell's constants for the one-robot path: its :class:`PointField` and the braking-set lines."""

    def __init__(self, cell) -> None:
        self.cell = cell
        self.field = PointField(cell)
        mask = inlet_lines(cell)
        n = np.asarray(cell.normals)[mask]
        self.inlet = list(zip(n[:, 0].tolist(), n[:, 1].tolist(), cell.diskmap.center_distances[mask].tolist()))
        self.center = tuple(cell.diskmap.center.tolist())
        self.extent = float(np.ptp(np.asarray(cell.vertices), axis=0).max())

    def margins(self, x, y, vx, vy, u0, u1, *, U: float, V: float) -> tuple:
        """:func:`potnav.hybrid.domain_margins` of one state, ``u = (u0, u1)`` the nominal law there."""
        if self.inlet:  # potnav.save.braking_margin: the stopping point's inlet-line distances
            k = math.hypot(vx, vy) / (2.0 * U)
            sx = x + k * vx - self.center[0]
            sy = y + k * vy - self.center[1]
            m0 = min(sx * nx + sy * ny + c for nx, ny, c in self.inlet) / self.extent
        else:
            m0 = math.inf
        m1 = _nmin(m0, (V * V - (vx * vx + vy * vy)) / (V * V))
        return m0, m1, _nmin(m1, (U * U - (u0 * u0 + u1 * u1)) / (U * U))


class Controller:
    r"""The deployment's control law for a robot loop, with the automaton's mode logic as state.

    Parameters
    ----------
    deployment : Deployment
    K : float, keyword-only
        Gain of the nominal and goal laws.
    V_max, U_max : float, optional, keyword-only
        Speed and acceleration limits, both or neither; with them the mode chain of
        :mod:`potnav.hybrid` (Save, intermediate, nominal) is run.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant.
    save : {"braking", "steering"}, keyword-only
        Law of the Save mode (:func:`potnav.hybrid.simulate_hybrid`).
    e_small : float, optional, keyword-only
        Linear zone of the intermediate law (default ``1e-3 V_max``).
    domain_tol : float, keyword-only
        A mode's domain counts as left below this scaled margin (as in ``simulate_hybrid``).
    locate_tol : float, optional, keyword-only
        Slack on the face lines when deciding the cell (default ``1e-9`` times the map's extent).

    Examples
    --------
    >>> from potnav import FreeSpace, deploy
    >>> dep = deploy(FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]]), (0.5, 2.5))
    >>> ctrl = Controller(dep, K=4.0, U_max=3.0, V_max=1.5)
    >>> q, v, dt = np.array([2.5, 0.5]), np.zeros(2), 0.01
    >>> for _ in range(1500):  # zero-order hold at 100 Hz, 15 s
    ...     u = ctrl.step(q, v)
    ...     q, v = q + dt * v + 0.5 * dt**2 * u, v + dt * u
    >>> bool(np.hypot(*(q - dep.goal)) <= dep.goal_radius), ctrl.mode
    (True, 'c0.goal')
    >>> ctrl.reset()  # a new run: here a batch of two kinematic robots
    >>> ctrl.velocity([[2.5, 0.5], [0.5, 1.5]]).round(3).tolist()
    [[-0.992, -0.13], [-0.192, 0.956]]
    """

    def __init__(self, deployment, *, K: float, V_max: float | None = None, U_max: float | None = None,
                 kind: str = "unit", save: str = "braking", e_small: float | None = None,
                 domain_tol: float = 1e-9, locate_tol: float | None = None) -> None:
        if kind not in FIELD_KINDS:
            raise InputError(f"kind must be one of {FIELD_KINDS}, got {kind!r}")
        if (V_max is None) != (U_max is None):
            raise InputError("give both V_max and U_max (the mode chain needs both), or neither")
        self.deployment = deployment
        self.cells = deployment.cells
        self.K = as_real(K, name="K", positive=True)
        self.kind = kind
        self.limited = U_max is not None
        self.U_max = None if U_max is None else as_real(U_max, name="U_max", positive=True)
        self.V_max = None if V_max is None else as_real(V_max, name="V_max", positive=True)
        if self.limited:
            self.policies = hybrid_policies(K=self.K, U_max=self.U_max, V_max=self.V_max, kind=kind, save=save,
                                            e_small=e_small)
            self._lim = dict(K=self.K, kind=kind, U_max=self.U_max, V_max=self.V_max)
        self._brake = SavePolicy(U_max=self.U_max if self.limited else 1.0)
        self.domain_tol = float(domain_tol)
        x0, y0, x1, y1 = deployment.free_space.geometry.bounds
        self.locate_tol = 1e-9 * max(x1 - x0, y1 - y0) if locate_tol is None else float(locate_tol)
        self.index = CellIndex(self.cells)
        self._succ = np.array([-1 if s is None else int(s) for s in deployment.successor], dtype=np.int64)
        self._succ_list = self._succ.tolist()
        self._points: dict = {}  # cell -> _OneCell, built on first use (the one-robot path)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the cells, modes, events and the batch shape (a new run)."""
        self._shape = None
        self._one = False
        self._cell = self._rank = self._event = self.counts = None

    def _batch(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.ndim == 0 or q.shape[-1] != 2:
            raise InputError(f"positions must have shape (2,) or (..., 2), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("positions must be finite (no NaN or infinity)")
        if self._shape is None:
            self._shape = q.shape[:-1]
            M = int(np.prod(self._shape))
            self._cell = np.full(M, -1, dtype=np.int64)
            self._rank = np.full(M, -1, dtype=np.int64)
            self._event = np.zeros(M, dtype=np.int64)
            self.counts = np.zeros((M, len(EVENTS)), dtype=np.int64)
            self._one = M == 1
        elif q.shape[:-1] != self._shape:
            raise InputError(f"this controller runs a batch of shape {self._shape}, got positions {q.shape}; "
                             "call reset() to start another")
        return q.reshape(-1, 2)

    def _reshape(self, a):
        return a.reshape(self._shape + a.shape[1:])

    @property
    def cell(self) -> np.ndarray | int:
        """Current cell of each robot (``-1`` before the first call)."""
        return self._view(self._cell)

    @property
    def rank(self) -> np.ndarray | int:
        """Current mode rank of each robot (``2``, nominal/goal, without limits)."""
        return self._view(self._rank)

    @property
    def event(self) -> np.ndarray | str:
        """The last sample's event of each robot (:data:`EVENTS`)."""
        return None if self._event is None else self._view(np.array(EVENTS, dtype=object)[self._event])

    @property
    def mode(self) -> np.ndarray | str:
        """Automaton id ``"c<cell>.<policy>"`` of each robot's current mode."""
        if self._cell is None:
            return None
        ids = np.array([f"c{c}.{mode_policy(self.cells[c], r)}" if c >= 0 and r >= 0 else ""
                        for c, r in zip(self._cell.tolist(), self._rank.tolist())], dtype=object)
        return self._view(ids)

    def _view(self, a):
        if a is None:
            return None
        a = self._reshape(a)
        return a.item() if a.ndim == 0 else a.copy()

    # ------------------------------------------------------------------ location
    def _track(self, q: np.ndarray) -> np.ndarray:
        """Update the cells for positions ``q`` ``(M, 2)``; returns the changed rows' event ``(M,)``."""
        tol = self.locate_tol
        cur = self._cell
        ev = np.zeros(len(q), dtype=np.int64)
        stay = cur >= 0
        stay[stay] = self.index.margin(q[stay], cur[stay]) >= -tol
        rest = np.flatnonzero(~stay)
        if len(rest) == 0:
            return ev
        nxt = self._succ[np.maximum(cur[rest], 0)]
        nxt[cur[rest] < 0] = -1
        ok = nxt >= 0
        ok[ok] = self.index.margin(q[rest[ok]], nxt[ok]) >= -tol
        cur[rest[ok]] = nxt[ok]
        ev[rest[ok]] = _HANDOFF
        rest = rest[~ok]
        if len(rest) == 0:
            return ev
        found = self.index.locate(q[rest], tol=tol)
        first = cur[rest] < 0
        ev[rest] = np.where(found >= 0, np.where(first, _START, _RELOC), _OUTSIDE)
        lost = (found < 0) & first
        if lost.any():
            found[lost] = self.index.deepest(q[rest[lost]])
        keep = found < 0
        cur[rest] = np.where(keep, cur[rest], found)
        return ev

    # ------------------------------------------------------------------ commands
    def velocity(self, q) -> np.ndarray:
        """Kinematic command :math:`X(q)` in each robot's cell, ``(2,)`` or ``(..., 2)``.

        Updates the cells (and the events) as :meth:`step` does; the modes are not used.

        Parameters
        ----------
        q : array_like, shape (2,) or (..., 2)
            The robots' positions.

        Returns
        -------
        numpy.ndarray, shape (2,) or (..., 2)
            The field in each robot's cell (NaN where a robot is in no cell).
        """
        one = self._one_point(q)
        if one is not None:
            ev = self._track_one(*one)
            X0, X1, *_ = self._one_cell(int(self._cell[0])).field.field_and_jacobian(*one, self.kind)
            self._note_one(ev)
            return np.array([X0, X1]).reshape(self._shape + (2,))
        flat = self._batch(q)
        ev = self._track(flat)
        self._note(ev)
        out = np.empty_like(flat)
        for ci, sel in groups(self._cell):
            with np.errstate(all="ignore"):
                out[sel] = self.cells[ci].field(flat[sel], kind=self.kind)
        return self._reshape(out)

    def step(self, q, qdot) -> np.ndarray:
        """Acceleration command ``u`` for measured states, ``(2,)`` or ``(..., 2)`` like ``q``.

        Parameters
        ----------
        q, qdot : array_like (2,) or (..., 2)
            Measured position and velocity, finite, of one shape.
        """
        one = self._one_point(q, qdot)
        if one is not None:  # one robot: plain floats (the latency path), the same numbers
            return np.array(self._step_one(*one)).reshape(self._shape + (2,))
        flat = self._batch(q)
        v = np.asarray(qdot, dtype=float)
        if v.shape != np.shape(q) or not np.all(np.isfinite(v)):
            raise InputError(f"velocities must be finite with the positions' shape {np.shape(q)}, got {v.shape}")
        v = v.reshape(-1, 2)
        ev = self._track(flat)
        u = np.empty_like(flat)
        for ci, sel in groups(self._cell):
            u[sel] = self._cell_step(int(ci), flat[sel], v[sel], sel, ev)
        bad = ~np.all(np.isfinite(u), axis=1)
        if bad.any():
            u[bad] = self._brake.control(None, flat[bad], v[bad])
            ev[bad] = _NONFINITE
        self._note(ev)
        return self._reshape(u)

    def _cell_step(self, ci: int, q, v, sel, ev) -> np.ndarray:
        """Modes and commands of the rows ``sel`` (global), all in cell ``ci``; ``ev`` updated in place."""
        cell = self.cells[ci]
        with np.errstate(all="ignore"):
            X, DX = cell.field_and_jacobian(q, kind=self.kind)
        if not self.limited:
            self._rank[sel] = 2
            return velocity_reference(X, DX, v, K=self.K)
        with np.errstate(all="ignore"):
            m = domain_margins(cell, q, v, field=(X, DX), **self._lim)
        e = ev[sel]
        entered = (e == _HANDOFF) | (e == _START) | (e == _RELOC)
        r = self._rank[sel]
        top = settled_rank(m, tol=self.domain_tol)
        fresh = np.sum(m >= 0, axis=-1) - 1  # highest_mode: the hand-off rule
        holds = m[np.arange(len(r)), np.maximum(r, 0)] >= -self.domain_tol
        new = np.where(entered, fresh, np.where(top > r, top, np.where(holds, r, top)))
        free = e == _NONE  # a location event (outside, relocated) is the one reported
        e = np.where(free & (top > r), _UP, e)
        e = np.where(free & (top <= r) & ~holds, _LEFT, e)
        e = np.where(entered & (new < 0), _BLOCKED, e)
        ev[sel] = e
        new = np.maximum(new, 0)
        self._rank[sel] = new
        if np.all(new == 2):
            return velocity_reference(X, DX, v, K=self.K)
        u = np.empty_like(q)
        for r_, rows in groups(new):
            if r_ == 2:
                u[rows] = velocity_reference(X[rows], DX[rows], v[rows], K=self.K)
            else:
                u[rows] = mode_control(self.policies, cell, int(r_), q[rows], v[rows])
        return u

    # ------------------------------------------------------------------ one robot
    def _one_point(self, q, qdot=None):
        """``(x, y)`` or ``(x, y, vx, vy)`` as floats when this controller runs one robot and the input is valid.

        ``None`` sends the call to the batch path (which also reports bad input).
        """
        if not self._one:
            if self._shape is not None:
                return None
            self._batch(q)  # the first call fixes the batch shape
            if not self._one:
                return None
        a = np.asarray(q, dtype=float)
        if a.shape != self._shape + (2,):
            return None
        x, y = a.reshape(2).tolist()
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        if qdot is None:
            return x, y
        b = np.asarray(qdot, dtype=float)
        if b.shape != a.shape:
            return None
        vx, vy = b.reshape(2).tolist()
        return (x, y, vx, vy) if math.isfinite(vx) and math.isfinite(vy) else None

    def _one_cell(self, ci: int) -> _OneCell:
        one = self._points.get(ci)
        if one is None:
            one = self._points[ci] = _OneCell(self.cells[ci])
        return one

    def _track_one(self, x: float, y: float) -> int:
        """:meth:`_track` of the one robot at ``(x, y)``: the spatial index behind the last-cell cache."""
        tol, idx = self.locate_tol, self.index
        cur = int(self._cell[0])
        if cur >= 0:
            if idx.margin_point(x, y, cur) >= -tol:
                return _NONE
            nxt = self._succ_list[cur]
            if nxt >= 0 and idx.margin_point(x, y, nxt) >= -tol:
                self._cell[0] = nxt
                return _HANDOFF
        found = idx.locate_point(x, y, tol=tol)
        if found >= 0:
            self._cell[0] = found
            return _START if cur < 0 else _RELOC
        if cur < 0:
            self._cell[0] = int(idx.deepest(np.array([[x, y]]))[0])
        return _OUTSIDE

    def _step_one(self, x: float, y: float, vx: float, vy: float) -> tuple[float, float]:
        """:meth:`step` of the one robot in floats (the rules of :meth:`_cell_step`)."""
        ev = self._track_one(x, y)
        one = self._one_cell(int(self._cell[0]))
        X0, X1, d00, d01, d10, d11 = one.field.field_and_jacobian(x, y, self.kind)
        K = self.K
        u0 = K * (X0 - vx) + (d00 * vx + d01 * vy)  # velocity_reference
        u1 = K * (X1 - vy) + (d10 * vx + d11 * vy)
        if not self.limited:
            self._rank[0] = 2
        else:
            new, ev = self._mode_one(ev, one.margins(x, y, vx, vy, u0, u1, U=self.U_max, V=self.V_max))
            if new != 2:
                u0, u1 = mode_control(self.policies, one.cell, new, np.array([[x, y]]), np.array([[vx, vy]]))[0].tolist()
        if not (math.isfinite(u0) and math.isfinite(u1)):
            u0, u1 = self._brake.control(None, np.array([[x, y]]), np.array([[vx, vy]]))[0].tolist()
            ev = _NONFINITE
        self._note_one(ev)
        return u0, u1

    def _mode_one(self, ev: int, m: tuple) -> tuple[int, int]:
        """Return the new rank and event of the one robot from its margins ``m`` (the rules of :meth:`_cell_step`)."""
        tol = self.domain_tol
        r = int(self._rank[0])
        top = sum(mi >= -0.5 * tol for mi in m) - 1
        if ev in (_HANDOFF, _START, _RELOC):
            new = sum(mi >= 0 for mi in m) - 1
            if new < 0:
                ev = _BLOCKED
        else:
            holds = m[max(r, 0)] >= -tol
            new = top if top > r else (r if holds else top)
            if ev == _NONE and top > r:
                ev = _UP
            elif ev == _NONE and not holds:
                ev = _LEFT
        new = max(new, 0)
        self._rank[0] = new
        return new, ev

    def _note_one(self, ev: int) -> None:
        self._event[0] = ev
        self.counts[0, ev] += 1

    def _note(self, ev) -> None:
        self._event = ev
        self.counts[np.arange(len(ev)), ev] += 1  # one event per row: no repeated index

    def __repr__(self) -> str:
        """Return a one-line summary."""
        lim = f", U_max={self.U_max:g}, V_max={self.V_max:g}" if self.limited else ""
        return f"Controller(cells={len(self.cells)}, K={self.K:g}{lim}, kind={self.kind!r})"
