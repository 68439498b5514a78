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

The search is the shared best-first driver :func:`verify.interval.bnb.best_first` (hooks, cover,
samples and falsifier: :mod:`verify.edecay.search`); its bisection tree is recorded
(``tree``, format in :mod:`verify.model.certificate_schema`) so that a checker can rebuild every
box (:func:`verify.edecay.search.decode_boxes`), re-evaluate it and recompute ``m_lo``.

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
from types import MappingProxyType

import numpy as np

from potnav.arrays import as_points, as_real, readonly
from verify.edecay import geometry
from verify.edecay.geometry import UP_FACTOR, in_domain
from verify.edecay.search import (
    LevelSamples, LevelSearch, check_options, cover, falsify_levels, m_lo_from_leaves, verdict,
)
from verify.interval.bnb import best_first, tree_to_dict
from verify.result import Status, plain

__all__ = ['edecay_certificate', 'EDecayCertificate']

logger = logging.getLogger(__name__)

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
        Total and branch-and-bound time (recorded only; the budget is ``max_boxes``).
    message : str
    cell_index : int or None
    extra : mapping
        Search statistics.
    max_boxes : int or None
        The work budget of the search (boxes), when known.
    tree : mapping or None
        Every box the search evaluated, as a bisection tree
        (:func:`verify.interval.bnb.tree_to_dict`; decoded by :func:`verify.edecay.search.decode_boxes`):
        ``m_lo`` is the running minimum of its leaves' bounds (:func:`verify.edecay.search.m_lo_from_leaves`).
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
    max_boxes: int | None = None
    tree: MappingProxyType | None = None

    def __post_init__(self):
        """Validate and normalise the fields."""
        object.__setattr__(self, "status", Status.parse(self.status))
        for n in ("levels", "m_lo", "m_found", "found_q"):
            object.__setattr__(self, n, readonly(getattr(self, n), dtype=float))
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))
        if self.tree is not None:
            object.__setattr__(self, "tree", MappingProxyType(dict(self.tree)))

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
            inside = in_domain(self.cell, q, self.delta_e)
            X = self.cell.field(q, kind="gradient")
            e = np.hypot(*np.moveaxis(qdot - X, -1, 0)) * UP_FACTOR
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
            cs = (g + e * e / (8.0 * K) * UP_FACTOR) * UP_FACTOR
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
        enters an exit ball.  No gain is needed: the claim holds for every ``K >= 0``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Initial positions :math:`q_0`; states outside ``D_e`` are never certified.
        qdot : array_like, shape (..., 2)
            Initial velocities :math:`\dot q_0`, broadcast against ``q``.

        Returns
        -------
        numpy.ndarray of bool, shape (...,)
            True where the gradient closed loop is proven aligned (sound: :math:`|e_0|`
            rounded up, :math:`\gamma(q_0)` widened by ``gamma_rtol * V_b``).
        """
        return self._claims(q, qdot, None)[2]

    def certified_aligned_unit(self, q, qdot) -> np.ndarray:
        r"""Return the unit-field variant of (b): :math:`|\dot q_0 - \hat X(q_0)| < 1`, for the ``unit`` closed loop.

        With :math:`e = \dot q - \hat X` (loop :math:`\ddot q = K(\hat X - \dot q) + D\hat X\,\dot q`,
        any ``K >= 0``): :math:`|e| \le |e_0| < 1`, so :math:`\dot q^T\hat X \ge 1 - |e_0| > 0`
        and :math:`\dot\gamma = -|X|\,\hat X^T\dot q < 0` wherever :math:`X \ne 0`; the
        trajectory stays in :math:`\{\gamma \le \gamma(q_0)\}`, where ``m_lo > 0`` proves
        :math:`X \ne 0` on ``D_e``.  So :math:`\dot q^T\hat X > 0` until it leaves through the
        outlet or enters an exit ball.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Initial positions, in ``D_e`` to be certified.
        qdot : array_like, shape (..., 2)
            Initial velocities of the ``unit`` closed loop, broadcast with ``q``.

        Returns
        -------
        numpy.ndarray of bool, shape (...,)
            True where :math:`|\dot q_0 - \hat X(q_0)|` (rounded up) is below 1 with a
            small margin and ``m_lo`` is positive at the widened :math:`\gamma(q_0)`.
        """
        ok, _, g = self._state(q, qdot)
        q, qdot = np.broadcast_arrays(as_points(q, name="q"), as_points(qdot, name="qdot"))
        with np.errstate(all="ignore"):
            e = np.hypot(*np.moveaxis(qdot - self.cell.field(q, kind="unit"), -1, 0)) * UP_FACTOR
        return ok & (g < self.V_b) & (self.m_lo_at(g) > 0) & (e < 1.0 - 2.0**-40)

    def alignment_time(self, q, qdot, *, K: float) -> np.ndarray:
        r""":math:`t^*`: after it, :math:`\dot q^TX > 0` whenever ``q`` is in ``D_e``.

        ``0`` for the states of :meth:`certified_aligned`; otherwise
        :math:`\max(0, \ln(|e_0|/m_{lo}(c^*))/K)` where :math:`c^* < V_b`, and ``inf``
        where neither applies.

        Parameters
        ----------
        q, qdot : array_like, shape (..., 2)
            Initial position and velocity of the gradient closed loop (broadcast together).
        K : float, keyword-only
            Positive velocity-regulation gain (1/time).

        Returns
        -------
        numpy.ndarray, shape (...,)
            Upper bound of :math:`t^*`, in the time units of ``1/K``, rounded up; ``inf``
            where no bound is proven.
        """
        e, _, aligned, cs = self._claims(q, qdot, K)
        m = self.m_lo_at(cs)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.maximum(0.0, np.log(e / m) / K) * UP_FACTOR
        t = np.where((cs < self.V_b) & (m > 0), t, np.inf)
        return np.where(aligned, 0.0, t)

    def exit_time_bound(self, q, qdot, *, K: float) -> np.ndarray:
        r""":math:`T_{exit}`, by which the outlet face is reached or an exit ball entered (``inf``: no bound).

        :math:`T = t_2 + c/m^2 + \min(|e_0|, 2m)/(mK)` with
        :math:`t_2 = \max(0, \ln(|e_0|/(2m))/K)`, ``c`` = :math:`\gamma(q_0)` under (b),
        else :math:`c^*` (which must be below ``V_b``), and :math:`m = m_{lo}(c) > 0`.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Initial positions (outside ``D_e``: no bound).
        qdot : array_like, shape (..., 2)
            Initial velocities, broadcast with ``q``.
        K : float, keyword-only
            The gain of :math:`\ddot q = K(X - \dot q) + DX\,\dot q`, positive.

        Returns
        -------
        numpy.ndarray, shape (...,)
            Sound upper bound of the exit time :math:`T_{exit}` (every term rounded up),
            ``inf`` where neither (a) nor (b) holds or :math:`m_{lo}(c) = 0`.
        """
        e, g, b, cs = self._claims(q, qdot, K)
        c = np.where(b, g, cs)
        m = self.m_lo_at(c)
        good = (b | (cs < self.V_b)) & (m > 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t2 = np.maximum(0.0, np.log(e / (2.0 * m)) / K) * UP_FACTOR
            T = (t2 + c / (m * m) * UP_FACTOR + np.minimum(e, 2.0 * m) / (m * K) * UP_FACTOR) * UP_FACTOR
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
                                "verify.edecay.unit_exit_certified, and the alignment claim |e0| < 1)",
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
                "max_boxes": self.max_boxes,
                "seconds": self.seconds,
                "bb_seconds": self.bb_seconds,
                "message": self.message,
                "cell": self.cell_index,
                "extra": dict(self.extra),
                "tree": None if self.tree is None else dict(self.tree),
            }
        )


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
    falsifier_starts: int = 1,
    falsifier_maxiter: int = 30,
    consistency_rtol: float = 1e-9,
    cell_index: int | None = None,
    box_bounds=None,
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
    max_boxes : int, keyword-only
        Work budget of the branch and bound (boxes evaluated; never seconds, so the result
        does not depend on the machine's speed; the time is only recorded).
    falsifier_starts, falsifier_maxiter : int, keyword-only
        Local searches per level, started from the best sampled points of that level and
        of the levels below it (distinct points), and their iterations.
    consistency_rtol : float, keyword-only
        ``m_found < m_lo * (1 - consistency_rtol)`` marks ``failed``.
    cell_index : int or None, keyword-only
    box_bounds : callable or None, keyword-only
        ``box_bounds(cell, boxes, gamma_tol=...)``, the enclosures on boxes (default
        :func:`verify.edecay.geometry.box_bounds`).  An injection point for tests: with a
        wrong one the falsifier finds ``m_found < m_lo`` and the status is ``failed``.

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
    >>> X = cell.field([[0.5, 0.5]], kind="gradient")
    >>> cert.certified_aligned([[0.5, 0.5]], X).tolist(), cert.certified_aligned([[0.5, 0.5]], -X).tolist()
    ([True], [False])
    """
    t0 = time.perf_counter()
    bounds = geometry.box_bounds if box_bounds is None else box_bounds
    delta_e, rtol, gamma_rtol, c = check_options(cell, delta_e, delta_e_frac, levels, rtol, gamma_rtol)
    tol = gamma_rtol * float(cell.V_b)
    v = cell.vertices
    scale = float(np.max(v.max(axis=0) - v.min(axis=0)))
    samples = LevelSamples(c, tol)
    hooks = LevelSearch(cell, bounds, samples, delta_e=delta_e, tol=tol, rtol=rtol,
                        min_width=1e-9 * scale)  # smaller boxes are kept with their bound, never split
    res = best_first(hooks.problem(), cover(cell, int(grid)), max_boxes=max_boxes, batch=batch)
    m_lo = m_lo_from_leaves(c, res.values)
    bb_seconds = time.perf_counter() - t0
    falsify_levels(cell, samples, delta_e=delta_e, tol=tol, starts=falsifier_starts, maxiter=falsifier_maxiter)
    m_found, found_q = samples.running()
    status, msg = verdict(c, m_lo, m_found, consistency_rtol=consistency_rtol, converged=res.converged,
                           max_boxes=max_boxes, n_eval=res.evaluated)
    seconds = time.perf_counter() - t0
    logger.info("cell %s edecay: %s (%.2f s)", cell_index, msg, seconds)
    return EDecayCertificate(
        cell=cell, levels=c, m_lo=m_lo, m_found=m_found, found_q=found_q, delta_e=delta_e, gamma_rtol=gamma_rtol,
        rtol=rtol, status=status, converged=res.converged, boxes=int(res.evaluated), seconds=seconds,
        bb_seconds=bb_seconds, message=msg, cell_index=cell_index,
        extra={"iterations": res.iterations, "final_boxes": int(res.values.shape[0])}, max_boxes=int(max_boxes),
        tree=tree_to_dict(res.tree),
    )
