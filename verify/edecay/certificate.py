r"""Lemma 3.4 by the velocity-error route (MATH.md section 5): the trajectory leaves only through the outlet.

A second certificate beside :mod:`verify.gain.bound` (the orientation-error route of Lemma 3.3).
It is stated for the ``gradient`` field of an outlet cell, where :math:`\nabla\gamma = -X`.

Notation
--------
===============  ==========================================================================
symbol           meaning
===============  ==========================================================================
``q, qdot``      position and velocity, arrays ``(..., 2)``
``X, DX``        the cell's gradient field and its Jacobian; :math:`\nabla\gamma = -X`
``gamma``        the cell's potential :math:`\gamma = \gamma_d\circ\varphi`, ``V_b`` on the
                 inlet faces, 0 on the outlet face, values in :math:`[0, V_b]`
``e``            velocity error :math:`e = \dot q - X(q)`, ``e0`` at ``t = 0``
``K``            velocity-regulation gain, :math:`\ddot q = K(X - \dot q) + DX\,\dot q`
``c_star``       :math:`c^* = \gamma(q_0) + |e_0|^2/(8K)`, bound of :math:`\gamma(q(t))`
``m(c)``         :math:`\inf\{|X(q)| : q \in D_e,\ \gamma(q) \le c\}`
``m_lo``         certified lower bound of ``m`` on the level grid (branch and bound)
``m_found``      smallest :math:`|X|` found at explicit points (falsifier), ``>= m``
``D_e``          the closed cell minus the open ``delta_e``-balls about the 2 exit vertices
``delta_e``      radius of the excluded exit-vertex balls (a length)
``t_star``       time after which :math:`\dot q^TX > 0`
``T_exit``       time by which the outlet is reached (or an exit ball entered)
===============  ==========================================================================

Proof (every step is used by the code below)
--------------------------------------------
1. *Error decay.*  With :math:`e = \dot q - X(q)`,
   :math:`\dot e = \ddot q - DX\,\dot q = K(X - \dot q) = -Ke`, so
   :math:`|e(t)| = |e_0|e^{-Kt}` for any :math:`C^1` field, as long as the solution exists.
2. *Potential rate.*  :math:`\dot\gamma = \nabla\gamma^T\dot q = -X^T(X + e)
   = -|X|^2 - e^TX \le -|X|^2 + |e||X| \le |e|^2/4` (the maximum of
   :math:`-x^2 + |e|x` over ``x`` is at :math:`x = |e|/2`).
3. *(a) Containment* (``K > 0``).  Integrating 1-2,
   :math:`\gamma(q(t)) \le \gamma(q_0) + \int_0^t |e_0|^2e^{-2Ks}/4\,ds < \gamma(q_0)
   + |e_0|^2/(8K) = c^*` while ``q(t)`` is in the open cell.  ``gamma`` is continuous on
   the closed cell minus the two exit vertices and equals ``V_b`` on every inlet face; so
   if :math:`c^* < V_b`, no limit point of the trajectory lies on an inlet face away from
   the exit vertices: it can leave the cell only through the closed outlet face.
   This uses no bound on ``|X|`` and is ``K``-dependent.
4. *(b) Alignment* (any ``K >= 0``).  Let :math:`c_0 = \gamma(q_0)` and
   :math:`|e_0| < m(c_0)`.  While :math:`\gamma(q(t)) \le c_0` and ``q(t)`` is in ``D_e``,
   :math:`|X| \ge m(c_0) > |e_0| \ge |e(t)|`, so
   :math:`\dot q^TX \ge |X|(|X| - |e|) > 0` and :math:`\dot\gamma = -\dot q^TX < 0`.
   A first time after which :math:`\gamma > c_0` would need :math:`\dot\gamma \ge 0` there,
   which is impossible; so :math:`\gamma \le c_0` and :math:`\dot q^TX > 0` hold until the
   trajectory leaves the cell (through the outlet, as :math:`c_0 < V_b`) or enters an exit
   ball.  More generally, with (a): for :math:`t > t^* = \max(0, \ln(|e_0|/m(c^*))/K)`,
   :math:`|e(t)| < m(c^*) \le |X(q(t))|`, so :math:`\dot q^TX > 0` whenever ``q(t)`` is in
   ``D_e``.
5. *(c) Exit time.*  Let ``c`` be :math:`c_0` under (b), else :math:`c^*`, and
   :math:`0 < m \le m(c)`.  For :math:`t \ge t_2 = \max(0, \ln(|e_0|/(2m))/K)`,
   :math:`|e| \le 2m`; as :math:`x \mapsto -x^2 + x|e|` decreases for
   :math:`x \ge |e|/2` and :math:`|X| \ge m \ge |e|/2`,
   :math:`\dot\gamma \le -m^2 + m|e(t)|`.  Integrating from :math:`t_2` with
   :math:`\gamma(q(t_2)) \le c` and :math:`\int_{t_2}^\infty |e| \le |e(t_2)|/K`:
   :math:`\gamma(q(t)) \le c - m^2(t - t_2) + m|e(t_2)|/K`, which is :math:`\le 0` at
   :math:`T_{exit} = t_2 + c/m^2 + |e(t_2)|/(mK)`, :math:`|e(t_2)| = \min(|e_0|, 2m)`.
   Since :math:`\gamma \ge 0` in the cell and :math:`\gamma = 0` only on the outlet face,
   by :math:`T_{exit}` the trajectory has reached the outlet face, unless it entered an
   exit ball before (where no bound of ``|X|`` is proven).
6. *m(c) > 0 for c < V_b*: the sublevel set stays away from the inlet faces, hence from
   the non-exit vertices where ``X`` vanishes; ``X`` has no zero inside the cell; near the
   exit vertices ``|X|`` is unbounded, and those balls are excluded.  ``m`` is
   nonincreasing in ``c``.

Soundness of ``m_lo`` (:func:`edecay_certificate`): the bounding box of the cell is
covered by boxes; boxes provably outside the cell or inside an exit ball are dropped
(conservative interval tests).  Per box: an outward-rounded mean-value enclosure of
``X`` over the box (:func:`verify.interval.arithmetic.enclose`, the exact closed-form field with the
cell's stored float parameters); the lower bound of ``|X|`` from it (``0`` if an
enclosure meets 0 or is not finite); an enclosure of ``gamma`` over the box's part in the
cell by the mean-value form :math:`\gamma(a) - [X]\cdot(\text{box} - a)` about the point
``a`` of the closed cell nearest to the box centre, over the box grown to hold ``a`` (the
segment from ``a`` to any point of the box in the cell lies in the grown box and in the
closed cell, where the closed form is smooth away from the exit vertices and
:math:`\nabla\gamma = -X`; a grown box holding an exit vertex has no finite enclosure
and gets the trivial bounds).  :math:`\gamma(a)` is a *float* evaluation
(:meth:`potnav.cell.Cell.potential`), widened by :math:`\pm` ``gamma_rtol * V_b``; that
this covers its rounding error is assumed, not proven (outside the exit balls the
evaluation is well conditioned); :math:`\gamma \in [0, V_b]` clips the enclosure.  A box
with :math:`\gamma_{lo} > c_{top}` holds no point of any sublevel set of the grid and is
dropped; every other box is split until its ``|X|`` bound is within ``rtol`` of the best
sampled value of its lowest level, or the budget ends.  ``m_lo(c_j)`` is the smallest
``|X|`` bound of all kept boxes with :math:`\gamma_{lo} \le c_j` (running minimum over
the levels), so it bounds ``m(c_j)`` from below whatever the budget.  Between grid levels
the next level up is used (``m`` is nonincreasing).  The predicates evaluate
:math:`\gamma(q_0)` and :math:`X(q_0)` in floating point too (same ``gamma_rtol``
widening, ``|e_0|`` rounded up); they take :math:`q_0 \in D_e` for all claims, because
that is where the float value of ``gamma`` is trusted (claim (a) itself holds in the
whole cell).

For the ``unit`` field :math:`\hat X` (:math:`\nabla\gamma = -|X|\hat X`, ``e`` measured
from :math:`\hat X`) step 4 needs no bound of ``|X|`` beyond :math:`X \ne 0`:
:math:`\dot\gamma = -|X|(1 + \hat X^Te) < 0` whenever :math:`|e_0| < 1`
(:meth:`EDecayCertificate.certified_aligned_unit`); step 3 would need an upper bound of
``|X|``, so (a) and the exit time are given for the gradient field only.

Not covered: (a) and the exit time for the ``unit`` field, the ``speed`` field, the goal
cell, states in the exit balls, the float-vs-exact difference of ``Cell`` evaluations
(measured at most 2e-14 relative, within 1e-12 to 1e-3 of every vertex too, against a 60-digit
reference: ``python -m verify.gain.mpfield``; :mod:`potnav.exitframe`), and the paper's limits ``U_max``/``V_max`` (the nominal ``u`` may
exceed them).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from types import MappingProxyType, SimpleNamespace

import numpy as np

from potnav.arrays import as_points, as_real, readonly
from potnav.errors import InputError
from potnav.polygon import shortest_face
from verify.interval.arithmetic import Interval, enclose
from verify.result import Status, plain

__all__ = [
    "EDecayCertificate",
    "cell_edecay",
    "compare_routes",
    "edecay_certificate",
    "edecay_check",
    "sample_states",
    "unit_exit_certified",
]

logger = logging.getLogger(__name__)

_UP = 1.0 + 2.0**-50  # a few ulps: round a positive float result up


# ------------------------------------------------------------------ geometry
def _segment_feet(p, a, e) -> np.ndarray:
    """Nearest points to ``p`` ``(..., 2)`` on the segments ``a + t e``, ``t`` in ``[0, 1]`` (``(m, 2)`` each): ``(..., m, 2)``."""
    t = np.einsum("...mi,mi->...m", p[..., None, :] - a, e) / np.einsum("mi,mi->m", e, e)
    return a + np.clip(t, 0.0, 1.0)[..., None] * e


def _inlet_distance(cell, q) -> np.ndarray:
    """Distance from ``q`` ``(..., 2)`` to the union of the inlet faces (every face but the outlet), ``(...,)``."""
    v = np.asarray(cell.vertices, dtype=float)
    keep = np.arange(len(v)) != cell.outlet
    foot = _segment_feet(q, v[keep], (np.roll(v, -1, axis=0) - v)[keep])
    return np.min(np.linalg.norm(foot - q[..., None, :], axis=-1), axis=-1)


def unit_exit_certified(cell, q, qdot, *, K: float, rel_margin: float = 1e-9) -> np.ndarray:
    r"""Claim (a) for the ``unit`` field: the trajectory leaves the cell only through the outlet face.

    Closed loop :math:`\ddot q = K(\hat X - \dot q) + D\hat X\,\dot q`, so with
    :math:`e = \dot q - \hat X`, :math:`|e(t)| = |e_0|e^{-Kt}`, and
    :math:`\dot\gamma = 
abla\gamma^T\dot q = -|X|(1 + \hat X^Te)` (:math:`
abla\gamma = -X`).
    *Proof.*  Let :math:`t_1 = \max(0, \ln|e_0|/K)`.  For :math:`t > t_1`, :math:`|e| < 1`, so
    :math:`\dot\gamma < 0` wherever :math:`X 
e 0` (every point of the open cell).  On
    :math:`[0, t_1]`, :math:`|\dot q| \le 1 + |e_0|e^{-Kt}`, so the path stays within distance

    .. math::

        r = \int_0^{t_1} (1 + |e_0|e^{-Kt})\,dt = rac{\ln|e_0| + |e_0| - 1}{K}
        \quad (r = 0 	ext{ if } |e_0| \le 1)

    of :math:`q_0`.  If every inlet face is farther than ``r`` from :math:`q_0`, the path meets
    no inlet face on :math:`[0, t_1]` (it may leave through the outlet: allowed); at
    :math:`t_1` it is in the open cell, where :math:`\gamma < V_b` (strong maximum principle
    for :math:`\gamma_d` on the open disk), and :math:`\gamma` decreases afterwards, while it
    tends to :math:`V_b` at every inlet-face point other than the exit vertices (closed
    outlet face).  So the path cannot reach an inlet face.  No bound on :math:`|X|` is used.

    Certified: ``q`` in the open cell and :math:`d_{inlet}(q) > r(1 + 	ext{rel\_margin})` (the
    margin covers float rounding of :math:`\hat X`, ``r`` and the distance: :math:`\hat X` is
    accurate to ~1e-14 relative up to the exit vertices, :mod:`potnav.exitframe`).

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell.
    q, qdot : array_like (..., 2)
    K : float, keyword-only
        Positive gain.
    rel_margin : float, keyword-only

    Returns
    -------
    numpy.ndarray (...,) bool

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> unit_exit_certified(cell, [[0.5, 0.5]] * 2, [[0, 1], [0, -3]], K=10.0).tolist()  # r = 0, 0.44
    [True, True]
    >>> unit_exit_certified(cell, [[0.5, 0.2]], [[0, -3]], K=10.0).tolist()  # bottom face within r
    [False]
    """
    if cell.is_goal:
        raise InputError("the exit claim needs an outlet cell")
    K = as_real(K, name="K", positive=True)
    q, qdot = np.broadcast_arrays(as_points(q, name="q"), as_points(qdot, name="qdot"))
    with np.errstate(all="ignore"):
        e0 = np.hypot(*np.moveaxis(qdot - cell.field(q, kind="unit"), -1, 0)) * _UP
        r = np.where(e0 > 1.0, (np.log(np.maximum(e0, 1.0)) + e0 - 1.0) / K, 0.0) * _UP
    inside = cell.contains(q) & (np.min(cell.distances(q), axis=-1) > 0)
    return inside & np.isfinite(e0) & (_inlet_distance(cell, q) > r * (1.0 + rel_margin))


def _exit_vertices(cell) -> np.ndarray:
    """The two endpoints of the outlet face, ``(2, 2)``."""
    n = len(cell.vertices)
    return cell.vertices[[cell.outlet, (cell.outlet + 1) % n]]


def _in_domain(cell, q, delta_e: float) -> np.ndarray:
    """``q`` in the closed cell and at least ``delta_e`` from both exit vertices, ``(...,)``."""
    ex = _exit_vertices(cell)
    d2 = np.sum((q[..., None, :] - ex) ** 2, axis=-1)
    return cell.contains(q) & np.all(d2 >= delta_e * delta_e, axis=-1)


def _boxes_meet_domain(cell, boxes: np.ndarray, delta_e: float) -> np.ndarray:
    r"""False only for boxes ``(k, 4)`` without interior points of the cell, or inside an exit ball.

    A box whose enclosure of some :math:`d_i` has ``hi <= 0`` has no interior point; every
    point of the closed cell lies in a box of the cover that has interior points, so the
    kept boxes still cover :math:`D_e` (the tests round outward).
    """
    x, y = Interval(boxes[:, 0], boxes[:, 1]), Interval(boxes[:, 2], boxes[:, 3])
    keep = np.ones(boxes.shape[0], dtype=bool)
    for (nx, ny), off in zip(cell.normals.tolist(), cell.offsets.tolist()):
        keep &= (x * nx + y * ny - off).hi > 0
    r2 = np.nextafter(delta_e * delta_e, -np.inf)
    for vx, vy in _exit_vertices(cell).tolist():
        keep &= ((x - vx).square() + (y - vy).square()).hi >= r2
    return keep


def _closest_in_cell(cell, p: np.ndarray) -> np.ndarray:
    """The point of the closed cell nearest to each ``p`` ``(k, 2)`` (``p`` itself inside), ``(k, 2)``."""
    v = cell.vertices
    foot = _segment_feet(p, v, np.roll(v, -1, axis=0) - v)  # (k, n, 2)
    d2 = np.sum((foot - p[:, None, :]) ** 2, axis=-1)
    near = foot[np.arange(p.shape[0]), np.argmin(d2, axis=1)]
    inside = np.all(cell.distances(p) >= 0.0, axis=-1)
    return np.where(inside[:, None], p, near)


# ------------------------------------------------------------------ box bounds
def _box_bounds(cell, boxes: np.ndarray, *, gamma_tol: float):
    r"""Per box ``(k, 4)``: sound :math:`\gamma_{lo}`, sound :math:`|X|` lower bound, anchor data.

    The anchor ``a`` is the point of the closed cell nearest to the box centre; the
    enclosures are taken over the box grown to hold ``a`` (the centre itself for boxes
    around an interior centre), so the segment from ``a`` to any point of the box in the
    cell lies in the grown box and in the cell.  Returns ``(gamma_lo, X_lo, a, gamma_a,
    X_a)``; the last two are float values of :math:`\gamma` and :math:`|X|` at ``a``.
    """
    a = _closest_in_cell(cell, np.stack([0.5 * (boxes[:, 0] + boxes[:, 1]), 0.5 * (boxes[:, 2] + boxes[:, 3])], -1))
    x = Interval(np.minimum(boxes[:, 0], a[:, 0]), np.maximum(boxes[:, 1], a[:, 0]))
    y = Interval(np.minimum(boxes[:, 2], a[:, 1]), np.maximum(boxes[:, 3], a[:, 1]))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        X0, X1 = enclose(cell, x, y, kind="gradient", post=lambda X, DX: X)
        mig = [np.where(v.lo > 0, v.lo, np.where(v.hi < 0, -v.hi, 0.0)) for v in (X0, X1)]
        X_lo = (Interval.point(mig[0]).square() + Interval.point(mig[1]).square()).sqrt().lo
        X_lo = np.where(np.isfinite(X_lo), X_lo, 0.0)
        g_a = cell.potential(a)
        X_a = np.hypot(*cell.field(a, kind="gradient").T)
        ga = np.where(np.isfinite(g_a), g_a, 0.0)
        widen = Interval(np.full_like(ga, -gamma_tol), np.full_like(ga, gamma_tol))
        g = Interval.point(ga) + widen - X0 * (x - a[:, 0]) - X1 * (y - a[:, 1])
        g_lo = np.where(np.isfinite(g_a) & np.isfinite(g.lo), np.maximum(g.lo, 0.0), 0.0)
    return g_lo, X_lo, a, g_a, X_a


# ------------------------------------------------------------------ the result
@dataclass(frozen=True, eq=False)
class EDecayCertificate:
    r"""The velocity-error certificate of one outlet cell (gradient field).

    Attributes
    ----------
    cell : potnav.cell.Cell
        The certified cell (used by the predicates).
    levels : numpy.ndarray, shape (n,)
        Increasing levels :math:`0 < c_j < V_b`.
    m_lo : numpy.ndarray, shape (n,)
        Sound lower bounds of :math:`m(c_j)`, nonincreasing.
    m_found : numpy.ndarray, shape (n,)
        Smallest :math:`|X|` found at points of ``D_e`` with :math:`\gamma \le c_j` (float),
        nonincreasing; ``inf`` where none was found.
    found_q : numpy.ndarray, shape (n, 2)
        Those points (``nan`` where none).
    delta_e : float
    gamma_rtol : float
        :math:`\gamma(a)` float values are widened by ``gamma_rtol * V_b``.
    rtol : float
        Requested relative gap between ``m_lo`` and the sampled minimum.
    status : Status
        ``proven`` (``m_lo`` is a sound bound) or ``failed`` (``m_found < m_lo``: the
        certificate is wrong).
    converged : bool
        Whether every box met the ``rtol`` criterion (else the budget ran out; ``m_lo`` is
        still sound, only looser).
    boxes : int
        Boxes evaluated.
    seconds, bb_seconds : float
        Total and branch-and-bound time.
    message : str
    cell_index : int or None
    """

    cell: object = field(repr=False)
    levels: np.ndarray
    m_lo: np.ndarray
    m_found: np.ndarray
    found_q: np.ndarray
    delta_e: float
    gamma_rtol: float
    rtol: float
    status: Status
    converged: bool
    boxes: int
    seconds: float
    bb_seconds: float
    message: str = ""
    cell_index: int | None = None
    extra: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self):
        object.__setattr__(self, "status", Status.parse(self.status))
        for n in ("levels", "m_lo", "m_found", "found_q"):
            object.__setattr__(self, n, readonly(getattr(self, n), dtype=float))
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))

    @property
    def V_b(self) -> float:
        """Inlet value of the cell's potential."""
        return float(self.cell.V_b)

    @property
    def gap(self) -> float:
        r"""Largest relative gap :math:`1 - m_{lo}/m_{found}` over the levels."""
        ok = np.isfinite(self.m_found) & (self.m_found > 0)
        return float(np.max(1.0 - self.m_lo[ok] / self.m_found[ok])) if np.any(ok) else math.inf

    # ----------------------------------------------------------- predicates
    def m_lo_at(self, c) -> np.ndarray:
        r"""Sound lower bound of :math:`m(c)`: ``m_lo`` at the first grid level ``>= c`` (0 above the grid).

        Parameters
        ----------
        c : array_like, shape (...,)

        Returns
        -------
        numpy.ndarray, shape (...,)
        """
        c = np.asarray(c, dtype=float)
        j = np.searchsorted(self.levels, np.where(np.isnan(c), np.inf, c), side="left")
        ext = np.append(self.m_lo, 0.0)
        return ext[np.minimum(j, self.levels.size)]

    def _state(self, q, qdot):
        r"""``(ok, |e0|, gamma0)``: in ``D_e``, :math:`|e_0|` rounded up, :math:`\gamma(q_0)` + ``gamma_rtol V_b``."""
        q = as_points(q, name="q")
        qdot = as_points(qdot, name="qdot")
        q, qdot = np.broadcast_arrays(q, qdot)
        with np.errstate(all="ignore"):
            inside = _in_domain(self.cell, q, self.delta_e)
            X = self.cell.field(q, kind="gradient")
            e = np.hypot(*np.moveaxis(qdot - X, -1, 0)) * _UP
            g = self.cell.potential(q) + self.gamma_rtol * self.V_b
        ok = inside & np.isfinite(e) & np.isfinite(g)
        return ok, np.where(ok, e, np.inf), np.where(ok, g, np.inf)

    def _claims(self, q, qdot, K):
        """``|e0|``, ``gamma0``, (b), ``c_star`` (``K`` checked) on one field evaluation."""
        ok, e, g = self._state(q, qdot)
        aligned = ok & (g < self.V_b) & (e < self.m_lo_at(g))
        if K is None:
            return e, g, aligned, None
        K = as_real(K, name="K", positive=True)
        with np.errstate(over="ignore", invalid="ignore"):
            cs = (g + e * e / (8.0 * K) * _UP) * _UP
        return e, g, aligned, cs

    def c_star(self, q, qdot, *, K: float) -> np.ndarray:
        r"""Upper bound :math:`c^*` of :math:`\gamma` along the trajectory (``inf`` outside ``D_e``).

        Parameters
        ----------
        q, qdot : array_like, shape (..., 2)
        K : float, keyword-only
            Positive gain.

        Returns
        -------
        numpy.ndarray, shape (...,)
            :math:`\gamma(q_0) + |e_0|^2/(8K)`, rounded up.
        """
        return self._claims(q, qdot, K)[3]

    def certified_exit(self, q, qdot, *, K: float) -> np.ndarray:
        r"""Claim (a): :math:`c^* < V_b`, so the trajectory can leave only through the outlet.

        Parameters
        ----------
        q, qdot : array_like, shape (..., 2)
        K : float, keyword-only

        Returns
        -------
        numpy.ndarray of bool, shape (...,)
        """
        return self.c_star(q, qdot, K=K) < self.V_b

    def certified_aligned(self, q, qdot) -> np.ndarray:
        r"""Claim (b): :math:`|e_0| < m_{lo}(\gamma(q_0))`, so :math:`\dot q^TX > 0` up to the exit, any ``K >= 0``.

        "Up to the exit": until the trajectory leaves the cell (through the outlet) or
        enters an exit ball.  Arguments ``q, qdot`` are arrays ``(..., 2)``; the result is
        a boolean array ``(...,)``.
        """
        return self._claims(q, qdot, None)[2]

    def certified_aligned_unit(self, q, qdot) -> np.ndarray:
        r"""The unit-field variant of (b): :math:`|\dot q_0 - \hat X(q_0)| < 1`, for the ``unit`` closed loop.

        With :math:`e = \dot q - \hat X` (loop :math:`\ddot q = K(\hat X - \dot q) + D\hat X\,\dot q`,
        any ``K >= 0``): :math:`|e| \le |e_0| < 1`, so :math:`\dot q^T\hat X \ge 1 - |e_0| > 0`
        and :math:`\dot\gamma = -|X|\,\hat X^T\dot q < 0` wherever :math:`X \ne 0`; the
        trajectory stays in :math:`\{\gamma \le \gamma(q_0)\}`, where ``m_lo > 0`` proves
        :math:`X \ne 0` on ``D_e``.  So :math:`\dot q^T\hat X > 0` until it leaves through the
        outlet or enters an exit ball.  ``q, qdot``: arrays ``(..., 2)``; result ``(...,)``.
        """
        ok, _, g = self._state(q, qdot)
        q, qdot = np.broadcast_arrays(as_points(q, name="q"), as_points(qdot, name="qdot"))
        with np.errstate(all="ignore"):
            e = np.hypot(*np.moveaxis(qdot - self.cell.field(q, kind="unit"), -1, 0)) * _UP
        return ok & (g < self.V_b) & (self.m_lo_at(g) > 0) & (e < 1.0 - 2.0**-40)

    def alignment_time(self, q, qdot, *, K: float) -> np.ndarray:
        r""":math:`t^*`: after it, :math:`\dot q^TX > 0` whenever ``q`` is in ``D_e``.

        ``0`` for the states of :meth:`certified_aligned`; otherwise
        :math:`\max(0, \ln(|e_0|/m_{lo}(c^*))/K)` where :math:`c^* < V_b`, and ``inf``
        where neither applies.  ``q, qdot``: arrays ``(..., 2)``; result ``(...,)``.
        """
        e, _, aligned, cs = self._claims(q, qdot, K)
        m = self.m_lo_at(cs)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.maximum(0.0, np.log(e / m) / K) * _UP
        t = np.where((cs < self.V_b) & (m > 0), t, np.inf)
        return np.where(aligned, 0.0, t)

    def exit_time_bound(self, q, qdot, *, K: float) -> np.ndarray:
        r""":math:`T_{exit}`, by which the outlet face is reached or an exit ball entered (``inf``: no bound).

        :math:`T = t_2 + c/m^2 + \min(|e_0|, 2m)/(mK)` with
        :math:`t_2 = \max(0, \ln(|e_0|/(2m))/K)`, ``c`` = :math:`\gamma(q_0)` under (b),
        else :math:`c^*` (which must be below ``V_b``), and :math:`m = m_{lo}(c) > 0`.
        ``q, qdot``: arrays ``(..., 2)``; result ``(...,)``.
        """
        e, g, b, cs = self._claims(q, qdot, K)
        c = np.where(b, g, cs)
        m = self.m_lo_at(c)
        good = (b | (cs < self.V_b)) & (m > 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t2 = np.maximum(0.0, np.log(e / (2.0 * m)) / K) * _UP
            T = (t2 + c / (m * m) * _UP + np.minimum(e, 2.0 * m) / (m * K) * _UP) * _UP
        return np.where(good, T, np.inf)

    @property
    def holds(self) -> bool:
        """True when the certificate is proven (:attr:`Status.holds`)."""
        return self.status.holds

    def to_dict(self) -> dict:
        """Plain data for ``certificate.json``: status, method, domain, numbers."""
        return plain(
            {
                "property": "Lemma 3.4: the trajectory leaves the cell only through the outlet face "
                "(velocity-error route, MATH section 5)",
                "status": self.status,
                "field": "gradient",
                "method": "e = q_dot - X decays as exp(-Kt); gamma(q(t)) <= gamma(q0) + |e0|^2/(8K); "
                "m_lo(c) <= inf{|X| : gamma <= c} by branch and bound with outward-rounded mean-value "
                "enclosures of X and of gamma (float gamma at an anchor widened by gamma_rtol*V_b); "
                "falsifier: box samples and SLSQP",
                "domain": {"delta_e": self.delta_e, "excluded": "open delta_e-balls about the two exit vertices",
                           "V_b": self.V_b, "levels": self.levels},
                "claims": {
                    "exit": "K > 0 and gamma(q0) + |e0|^2/(8K) < V_b (q0 in D_e): the trajectory never "
                    "reaches an inlet face; it can leave only through the closed outlet face",
                    "aligned": "|e0| < m_lo(gamma(q0)) (q0 in D_e), any K >= 0: q_dot.X > 0 and gamma "
                    "decreasing until the trajectory leaves through the outlet or enters an exit ball",
                    "aligned_after": "q_dot.X > 0 for t > max(0, ln(|e0|/m_lo(c*))/K) while q is in D_e",
                    "exit_time": "outlet reached (or an exit ball entered) by t2 + c/m^2 + min(|e0|, 2m)/(mK)",
                },
                "not_covered": ["speed field (the unit field has its own exit claim, "
                                "verify.edecay.certificate.unit_exit_certified, and the alignment claim |e0| < 1)",
                                "goal cell", "states in the exit balls",
                                "float rounding of gamma(q0) beyond gamma_rtol*V_b (assumed)",
                                "U_max / V_max limits"],
                "m_lo": self.m_lo,
                "m_found": self.m_found,
                "found_q": self.found_q,
                "gap": self.gap,
                "gamma_rtol": self.gamma_rtol,
                "rtol": self.rtol,
                "converged": self.converged,
                "boxes": self.boxes,
                "seconds": self.seconds,
                "bb_seconds": self.bb_seconds,
                "message": self.message,
                "cell": self.cell_index,
                "extra": dict(self.extra),
            }
        )


# ------------------------------------------------------------------ search
def _cover(cell, grid: int) -> np.ndarray:
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    gx, gy = np.linspace(lo[0], hi[0], grid + 1), np.linspace(lo[1], hi[1], grid + 1)
    I, J = (a.ravel() for a in np.meshgrid(np.arange(grid), np.arange(grid), indexing="ij"))
    return np.stack([gx[I], gx[I + 1], gy[J], gy[J + 1]], axis=-1)


def _split4(boxes: np.ndarray) -> np.ndarray:
    xl, xh, yl, yh = boxes.T
    xm, ym = 0.5 * (xl + xh), 0.5 * (yl + yh)
    return np.concatenate([np.stack(b, axis=-1) for b in
                           ((xl, xm, yl, ym), (xm, xh, yl, ym), (xl, xm, ym, yh), (xm, xh, ym, yh))])


class _Samples:
    """Best float samples per level: smallest ``|X|`` at points of ``D_e`` with ``gamma + tol <= c_j``."""

    def __init__(self, levels, tol):
        self.levels, self.tol = levels, tol
        self.val = np.full(levels.size, np.inf)
        self.q = np.full((levels.size, 2), np.nan)

    def add(self, q, g, X):
        ok = np.isfinite(g) & np.isfinite(X)
        j = np.searchsorted(self.levels, g[ok] + self.tol, side="left")
        q, X = q[ok][j < self.levels.size], X[ok][j < self.levels.size]
        j = j[j < self.levels.size]
        if j.size == 0:
            return
        order = np.lexsort((X, j))  # per level the first is its smallest
        first = np.r_[True, j[order][1:] != j[order][:-1]]
        sel = order[first]
        better = X[sel] < self.val[j[sel]]
        self.val[j[sel][better]] = X[sel][better]
        self.q[j[sel][better]] = q[sel][better]

    def running(self):
        """Nonincreasing per-level minimum over all lower levels too, and its points."""
        idx = np.zeros(self.levels.size, dtype=int)
        best = 0
        for j in range(self.levels.size):  # n levels, not points
            if self.val[j] < self.val[best]:
                best = j
            idx[j] = best
        return self.val[idx], self.q[idx]


def _local_min(cell, q0, c: float, delta_e: float, tol: float, scale: float, maxiter: int):
    r"""SLSQP: minimize :math:`|X|^2` subject to :math:`\gamma \le c - tol` and ``q`` in ``D_e``.

    The result is pushed back onto :math:`\gamma \le c - 2\,tol` (:math:`\nabla\gamma = -X`);
    the caller checks feasibility again.
    """
    from scipy.optimize import minimize

    ex = _exit_vertices(cell)
    s2 = scale * scale

    def f(z):
        X, DX = cell.field_and_jacobian(z)
        return float(X @ X) / s2, 2.0 * (DX.T @ X) / s2

    cons = [
        {"type": "ineq", "fun": lambda z: np.atleast_1d(c - tol - cell.potential(z)),
         "jac": lambda z: cell.field(z)[None]},
        {"type": "ineq", "fun": lambda z: cell.distances(z), "jac": lambda z: cell.normals},
        {"type": "ineq", "fun": lambda z: np.sum((z - ex) ** 2, axis=-1) - delta_e**2,
         "jac": lambda z: 2.0 * (z - ex)},
    ]
    with np.errstate(all="ignore"):
        res = minimize(f, q0, jac=True, method="SLSQP", constraints=cons, options={"maxiter": maxiter})
        z = np.asarray(res.x, dtype=float)
        for _ in range(3):  # SLSQP ends slightly infeasible: Newton steps onto gamma = c - 2 tol, along X
            over = float(cell.potential(z)) - (c - 2.0 * tol)
            if over <= 0:
                break
            X = cell.field(z)
            z = z + (over / float(X @ X)) * X
    return z


def edecay_certificate(
    cell,
    *,
    delta_e: float | None = None,
    delta_e_frac: float = 0.05,
    levels: int = 32,
    rtol: float = 0.1,
    gamma_rtol: float = 1e-9,
    grid: int = 8,
    batch: int = 8192,
    max_boxes: int = 400_000,
    max_seconds: float = 30.0,
    falsifier_starts: int = 1,
    falsifier_maxiter: int = 30,
    consistency_rtol: float = 1e-9,
    cell_index: int | None = None,
) -> EDecayCertificate:
    r"""Certify :math:`m_{lo}(c_j) \le m(c_j)` on ``levels`` levels :math:`c_j = jV_b/(n+1)`, beside a falsifier.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell.
    delta_e : float or None, keyword-only
        Radius of the excluded exit-vertex balls; default ``delta_e_frac`` times the
        cell's shortest face.
    delta_e_frac : float, keyword-only
    levels : int, keyword-only
        Number of levels ``n``.
    rtol : float, keyword-only
        A box is final when its ``|X|`` bound is at least ``(1 - rtol)`` times the best
        sampled ``|X|`` of its lowest level.
    gamma_rtol : float, keyword-only
        Widening of float values of :math:`\gamma`, relative to ``V_b``.
    grid : int, keyword-only
        Initial ``grid x grid`` cover of the bounding box.
    batch : int, keyword-only
        Boxes split (in 4) per iteration, those with the smallest bound-to-sample ratio.
    max_boxes, max_seconds : keyword-only
        Budget of the branch and bound.
    falsifier_starts, falsifier_maxiter : int, keyword-only
        Local searches per level, started from the best sampled points of that level and
        of the levels below it (distinct points), and their iterations.
    consistency_rtol : float, keyword-only
        ``m_found < m_lo * (1 - consistency_rtol)`` marks ``failed``.
    cell_index : int or None, keyword-only

    Returns
    -------
    EDecayCertificate

    Raises
    ------
    InputError
        Goal cell or bad options.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> cert = edecay_certificate(cell, levels=4, rtol=0.3, falsifier_starts=0)
    >>> cert.status, bool(np.all(cert.m_lo > 0) and np.all(cert.m_lo <= cert.m_found))
    ('proven', True)
    >>> X = cell.field([[0.5, 0.5]])
    >>> cert.certified_aligned([[0.5, 0.5]], X).tolist(), cert.certified_aligned([[0.5, 0.5]], -X).tolist()
    ([True], [False])
    """
    t0 = time.perf_counter()
    if getattr(cell, "is_goal", True) or cell.outlet is None:
        raise InputError("the velocity-error certificate is implemented for outlet cells only")
    v = cell.vertices
    shortest = shortest_face(v)
    if delta_e is None:
        delta_e = as_real(delta_e_frac, name="delta_e_frac", positive=True) * shortest
    delta_e = as_real(delta_e, name="delta_e", positive=True)
    rtol = as_real(rtol, name="rtol", positive=True)
    gamma_rtol = as_real(gamma_rtol, name="gamma_rtol", positive=True)
    if int(levels) < 1 or not 0 < rtol < 1:
        raise InputError(f"need levels >= 1 and 0 < rtol < 1, got levels={levels}, rtol={rtol}")
    V_b = float(cell.V_b)
    c = V_b * np.arange(1, int(levels) + 1) / (int(levels) + 1)
    tol = gamma_rtol * V_b
    scale = float(np.max(v.max(axis=0) - v.min(axis=0)))
    min_width = 1e-9 * scale  # smaller boxes are kept with their bound, never split
    samples = _Samples(c, tol)

    boxes = _cover(cell, int(grid))
    done_g, done_X = [], []
    n_eval, iters = 0, 0
    act_g = act_X = np.zeros(0)
    act = np.zeros((0, 4))
    converged = False
    while True:
        boxes = boxes[_boxes_meet_domain(cell, boxes, delta_e)]
        if boxes.shape[0]:
            g_lo, X_lo, a, g_a, X_a = _box_bounds(cell, boxes, gamma_tol=tol)
            n_eval += boxes.shape[0]
            use = _in_domain(cell, a, delta_e)
            samples.add(a[use], g_a[use], X_a[use])
            keep = g_lo <= c[-1]
            act = np.concatenate([act, boxes[keep]])
            act_g = np.concatenate([act_g, g_lo[keep]])
            act_X = np.concatenate([act_X, X_lo[keep]])
        m_up, _ = samples.running()
        j = np.searchsorted(c, act_g, side="left")
        ratio = act_X / m_up[j]
        final = (ratio >= 1.0 - rtol) | (np.maximum(act[:, 1] - act[:, 0], act[:, 3] - act[:, 2]) < min_width)
        done_g.append(act_g[final])
        done_X.append(act_X[final])
        act, act_g, act_X, ratio = act[~final], act_g[~final], act_X[~final], ratio[~final]
        if act.shape[0] == 0:
            converged = True
            break
        if n_eval >= max_boxes or time.perf_counter() - t0 > max_seconds:
            break
        iters += 1
        m = min(batch, act.shape[0])
        sel = np.argpartition(ratio, m - 1)[:m] if m < act.shape[0] else np.arange(act.shape[0])
        rest = np.ones(act.shape[0], dtype=bool)
        rest[sel] = False
        boxes = _split4(act[sel])
        act, act_g, act_X = act[rest], act_g[rest], act_X[rest]
    all_g = np.concatenate(done_g + [act_g])
    all_X = np.concatenate(done_X + [act_X])
    j = np.searchsorted(c, all_g, side="left")
    per = np.full(c.size, np.inf)
    np.minimum.at(per, j, all_X)
    m_lo = np.minimum.accumulate(per)
    m_lo = np.where(np.isfinite(m_lo), m_lo, 0.0)  # no box at or below a level: nothing to bound, keep 0
    bb_seconds = time.perf_counter() - t0

    # falsifier: local searches from the best samples of each level
    m_s, q_s = samples.running()
    for jj in range(c.size):
        pts = q_s[jj::-1]  # the best points of this level and the lower ones (all feasible here)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if pts.shape[0] == 0:
            continue
        starts = pts[np.sort(np.unique(pts, axis=0, return_index=True)[1])]
        for q0 in starts[:falsifier_starts]:
            z = _local_min(cell, q0, float(c[jj]), delta_e, tol, max(m_s[jj], 1e-300), falsifier_maxiter)
            if _in_domain(cell, z, delta_e) and float(cell.potential(z)) + tol <= c[jj]:
                samples.add(z[None], np.atleast_1d(cell.potential(z)), np.atleast_1d(np.hypot(*cell.field(z))))
    m_found, found_q = samples.running()
    status = "proven"
    bad = m_found < m_lo * (1.0 - consistency_rtol)
    if np.any(bad):
        status = "failed"
        k = int(np.argmax(bad))
        msg = (f"falsifier |X| = {m_found[k]:.17g} at level {c[k]:.6g} is below the certified bound "
               f"{m_lo[k]:.17g}: certificate wrong")
    else:
        msg = (f"m_lo in [{m_lo[-1]:.6g}, {m_lo[0]:.6g}] over {c.size} levels (sound), "
               + ("every box within rtol" if converged else f"budget exhausted after {n_eval} boxes: m_lo looser"))
    seconds = time.perf_counter() - t0
    logger.info("cell %s edecay: %s (%.2f s)", cell_index, msg, seconds)
    return EDecayCertificate(
        cell=cell, levels=c, m_lo=m_lo, m_found=m_found, found_q=found_q, delta_e=delta_e, gamma_rtol=gamma_rtol,
        rtol=rtol, status=status, converged=converged, boxes=int(n_eval), seconds=seconds, bb_seconds=bb_seconds,
        message=msg, cell_index=cell_index, extra={"iterations": iters, "final_boxes": int(all_g.size)},
    )


# ------------------------------------------------------------------ comparison
def sample_states(cell, n: int, *, speed_ratio=(0.25, 4.0), seed: int = 0) -> tuple[np.ndarray, np.ndarray, dict]:
    r"""Random states: ``q`` uniform in the cell, :math:`\dot q = s|X|R(\sigma\vartheta)\hat X`.

    :math:`\vartheta` uniform in :math:`[0, \pi]`, :math:`\sigma = \pm1`, ``s`` log-uniform in
    ``speed_ratio``; ``X`` is the gradient field.

    Parameters
    ----------
    cell : potnav.cell.Cell
    n : int
    speed_ratio : (float, float), keyword-only
    seed : int, keyword-only

    Returns
    -------
    q, qdot : numpy.ndarray, shape (n, 2)
    params : dict
        ``theta`` (unsigned, radians) and ``s``, arrays ``(n,)``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q, qd, p = sample_states(cell, 5)
    >>> q.shape, qd.shape, bool(np.all(cell.contains(q)))
    ((5, 2), (5, 2), True)
    """
    s_lo, s_hi = (float(x) for x in speed_ratio)
    if not 0 < s_lo <= s_hi < np.inf:
        raise InputError(f"need 0 < speed_ratio lo <= hi < inf, got {speed_ratio!r}")
    rng = np.random.default_rng(seed)
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    q = np.zeros((0, 2))
    while q.shape[0] < n:
        p = rng.uniform(lo, hi, size=(2 * n + 16, 2))
        q = np.concatenate([q, p[np.all(cell.distances(p) > 0, axis=-1)]])
    q = q[:n]
    theta = rng.uniform(0.0, np.pi, n)
    ang = theta * rng.choice([-1.0, 1.0], n)
    s = np.exp(rng.uniform(np.log(s_lo), np.log(s_hi), n))
    with np.errstate(all="ignore"):
        X = cell.field(q, kind="gradient")
    ca, sa = np.cos(ang), np.sin(ang)
    qd = s[:, None] * np.stack([ca * X[:, 0] - sa * X[:, 1], sa * X[:, 0] + ca * X[:, 1]], axis=-1)
    return q, qd, {"theta": theta, "s": s}


def compare_routes(cert: EDecayCertificate, *, K_values, gain=None, n_states: int = 2000,
                   speed_ratio=(0.25, 4.0), seed: int = 0) -> dict:
    r"""Fractions of random states certified by (a), (b), (b) after :math:`t^*`, and the orientation route.

    The orientation route (:func:`verify.gain.bound.gain_bound`, Lemma 3.3) certifies a state
    when it lies in ``Omega`` (``delta`` from every vertex, orientation in
    ``[theta_lo, theta_hi]``, speed ratio in range) and ``K > K_min``: then
    :math:`\eta_u` decreases, hence :math:`\dot q^TX > 0`, *while the state stays in
    Omega*; invariance of ``Omega`` is not proven (a state whose orientation drops below
    ``theta_lo`` or whose speed ratio leaves the range leaves ``Omega``).  The fractions are
    estimates over ``n_states`` samples (standard error at most :math:`0.5/\sqrt n`).

    Parameters
    ----------
    cert : EDecayCertificate
    K_values : sequence of float
        Positive gains.
    gain : verify.gain.bound.GainBound or None, keyword-only
        The orientation-route certificate of the same cell (gradient field); ``None``
        leaves that column out.
    n_states : int, keyword-only
    speed_ratio : (float, float), keyword-only
        Sampled range of :math:`|\dot q|/|X|` (see :func:`sample_states`).
    seed : int, keyword-only

    Returns
    -------
    dict
        ``states`` (how they were sampled), ``rows`` (one per ``K``: ``K``, ``exit``,
        ``aligned``, ``aligned_after``, ``exit_time_median``, ``orientation``, ``K_min``,
        and with ``gain`` also ``exit_and_orientation``, ``in_omega``,
        ``exit_given_omega``, ``aligned_given_omega``), ``notes``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> cert = edecay_certificate(cell, levels=4, rtol=0.3, falsifier_starts=0)
    >>> out = compare_routes(cert, K_values=[1.0, 10.0], n_states=200)
    >>> [r["exit"] <= s["exit"] for r, s in zip(out["rows"], out["rows"][1:])]
    [True]
    """
    K_values = [as_real(k, name="K", positive=True) for k in K_values]
    cell = cert.cell
    q, qd, p = sample_states(cell, int(n_states), speed_ratio=speed_ratio, seed=seed)
    aligned = cert.certified_aligned(q, qd)
    in_omega = None
    if gain is not None:
        from verify.gain.bound import omega_contains

        dom = gain.domain
        s_lo, s_hi = dom["speed_ratio"]
        in_omega = (omega_contains(cell, q, delta=dom["delta"]) & (p["theta"] >= dom["theta_lo"])
                    & (p["theta"] <= dom["theta_hi"]) & (p["s"] >= s_lo) & (p["s"] <= s_hi))
    rows = []
    for K in K_values:
        ex = cert.certified_exit(q, qd, K=K)
        ts = cert.alignment_time(q, qd, K=K)
        T = cert.exit_time_bound(q, qd, K=K)
        row = {"K": K, "exit": float(ex.mean()), "aligned": float(aligned.mean()),
               "aligned_after": float(np.isfinite(ts).mean()),
               "exit_time_median": float(np.median(T[np.isfinite(T)])) if np.any(np.isfinite(T)) else math.inf,
               "orientation": None, "K_min": None}
        if in_omega is not None:
            row["K_min"] = gain.K_min
            row["orientation"] = float((in_omega & (K > gain.K_min)).mean())
            row["exit_and_orientation"] = float((in_omega & (K > gain.K_min) & ex).mean())
            n_om = max(int(in_omega.sum()), 1)  # the same states, restricted to Omega
            row["in_omega"] = float(in_omega.mean())
            row["exit_given_omega"] = float((in_omega & ex).sum() / n_om)
            row["aligned_given_omega"] = float((in_omega & aligned).sum() / n_om)
        rows.append(row)
    return plain({
        "states": {"n": int(n_states), "seed": seed, "q": "uniform in the cell", "theta": "uniform [0, pi], both signs",
                   "speed_ratio": list(speed_ratio), "speed": "log-uniform"},
        "rows": rows,
        "notes": ["fractions are sample estimates (standard error <= 0.5/sqrt(n))",
                  "aligned (b) holds for every K >= 0; exit (a) and aligned_after depend on K",
                  "orientation: state in Omega and K > K_min; proves eta_u decreasing only while the state "
                  "stays in Omega (invariance of Omega is not proven)"],
    })


def edecay_check(doc: dict, i: int):
    r"""The :class:`verify.result.CheckResult` ``gain.edecay`` of cell ``i`` from :func:`cell_edecay`'s dict.

    Examples
    --------
    >>> d = cell_edecay([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 2.0], {}, K=5.0, levels=4, rtol=0.3,
    ...                 falsifier_starts=0, compare=False)
    >>> r = edecay_check(d, 0)
    >>> r.name, r.status, r.cells
    ('gain.edecay', 'proven', (0,))
    """
    from verify.result import CheckResult

    m_lo = doc["m_lo"]
    msg = (f"m_lo from {m_lo[-1]:.6g} to {m_lo[0]:.6g} on {len(m_lo)} levels, gap {doc['gap']:.2%}; "
           f"exit-ball radius {doc['domain']['delta_e']:.3g}" if doc["status"] == "proven" else doc["message"])
    keys = ("m_lo", "m_found", "gap", "domain", "converged", "seconds")
    return CheckResult("gain.edecay", doc["status"], doc["method"], msg, {k: doc[k] for k in keys}, cells=(i,))


def cell_edecay(vertices, outlet, goal, params: dict, *, K: float, seed: int = 0, **options) -> dict | None:
    r"""The velocity-error certificate of one cell as plain data (run in a worker); ``None`` for the goal cell.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
    outlet : int or None
    goal : array_like, shape (2,)
    params : dict
        Deployment parameters (``V_b``, ``eps_frac``, ``goal_a``).
    K : float, keyword-only
        The deployment's gain; the comparison runs at ``K * K_factors`` and, when the
        orientation route gives a finite ``K_min``, at ``1.01 K_min`` and ``2 K_min``.
    seed : int, keyword-only
    **options
        ``K_factors`` (default ``(0.25, 0.5, 1, 2, 4)``), ``compare`` (default True),
        ``n_states`` (2000), ``speed_ratio`` ((0.25, 4)), ``gain`` (options over
        :data:`verify.certify.driver.GAIN_DEFAULTS` for the orientation route, gradient field;
        ``False`` to skip it), ``gain_entry`` (a gradient-field :meth:`verify.gain.bound.GainBound.to_dict`
        already computed for this cell, used instead of a new search); the rest go to
        :func:`edecay_certificate`.

    Returns
    -------
    dict or None
        :meth:`EDecayCertificate.to_dict` plus ``K`` and ``comparison``.

    Examples
    --------
    >>> d = cell_edecay([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 2.0], {"V_b": 1.0}, K=5.0,
    ...                 levels=4, rtol=0.3, falsifier_starts=0, compare=False)
    >>> d["status"], d["field"], d["K"]
    ('proven', 'gradient', 5.0)
    >>> cell_edecay([[0, 0], [1, 0], [1, 1], [0, 1]], None, [0.5, 0.5], {}, K=5.0) is None
    True
    """
    from verify.certify.driver import _build_cell, cell_gain

    if outlet is None:
        return None
    K = as_real(K, name="K", positive=True)
    factors = options.pop("K_factors", (0.25, 0.5, 1.0, 2.0, 4.0))
    compare = options.pop("compare", True)
    n_states = options.pop("n_states", 2000)
    speed_ratio = options.pop("speed_ratio", (0.25, 4.0))
    gain_opts = options.pop("gain", {})
    gain_entry = options.pop("gain_entry", None)
    cell = _build_cell(vertices, outlet, goal, params)
    cert = edecay_certificate(cell, **options)
    doc = cert.to_dict()
    doc["K"] = K
    if compare:
        g = None
        if gain_entry is None and gain_opts is not False:  # the orientation route, as certify runs it
            gain_entry = cell_gain(vertices, outlet, goal, params, kind="gradient", seed=seed, **gain_opts)
        if gain_entry is not None:
            if gain_entry.get("field") != "gradient":
                raise InputError(f"the comparison needs the gradient field's gain entry, got {gain_entry.get('field')!r}")
            g = SimpleNamespace(K_min=float(gain_entry["K_min"]), domain=dict(gain_entry["domain"]))
        Ks = [K * float(f) for f in factors]
        if g is not None and np.isfinite(g.K_min) and g.K_min > 0:
            Ks += [1.01 * g.K_min, 2.0 * g.K_min]  # where the orientation route starts to certify
        doc["comparison"] = compare_routes(cert, K_values=sorted(Ks), gain=g, n_states=n_states,
                                           speed_ratio=speed_ratio, seed=seed)
        if g is not None:
            doc["comparison"]["gain"] = {k: gain_entry[k] for k in ("K_min", "K_found", "status", "domain")}
    return doc
