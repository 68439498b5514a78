r"""A sound minimum gain K for a cell: :math:`K_{\min}(\Omega) = \sup_\Omega A/B` (MATH.md section 6).

Along the closed loop :math:`\ddot q = K(X - \dot q) + DX\,\dot q` the orientation error
obeys :math:`\dot\eta_u = A - KB` (:mod:`verify.gain.symbolic`, which also shows that the
paper's eq. (5) agrees with the derivation).  On ``Omega`` (below) ``B > 0``, so every
:math:`K > K_{\min}` makes :math:`\dot\eta_u < 0` on ``Omega``.

Notation
--------
==============  ===========================================================================
symbol          meaning
==============  ===========================================================================
``eta_u``       :math:`\sin^2\vartheta` (paper eq. 4)
``theta``       orientation error :math:`\vartheta`, the angle between :math:`\dot q` and X
``A, B``        :math:`\dot\eta_u = A - KB`
``K_min``       certified upper bound of :math:`\sup_\Omega A/B` (branch and bound)
``K_found``     largest :math:`A/B` found at explicit states of ``Omega`` (falsifier)
``Omega``       :math:`\{(q,\dot q)\}`: ``q`` in the closed cell with
                :math:`|q - v_j| \ge \delta` for every vertex (and, in the goal cell,
                :math:`|q - q_{goal}| \ge \delta_g`), :math:`\vartheta \in
                [\vartheta_{lo}, \vartheta_{hi}]`, :math:`|\dot q|/|X| \in [s_{lo}, s_{hi}]`
``delta``       radius of the excluded vertex neighbourhoods (a length)
``goal_delta``  :math:`\delta_g`, radius of the excluded ball around the goal (goal cell)
``m``           multiplier of the ``unit``/``speed`` fields :math:`Y = m\hat X` (1, ``v``,
                ``S`` or ``v S``; ``S`` the goal shaping, ``v`` the speed profile)
``s, sigma``    speed ratio and turn sign, :math:`\dot q = s|X|R(\sigma\vartheta)X/|X|`
``M_ab``        :math:`a^TDX\,b`, ``a, b`` in ``{e = X/|X|, p = e_perp}``
==============  ===========================================================================

The reduction used (derived and checked by :func:`verify.gain.symbolic.derived_facts`):

.. math::

    A/B = s\,P_\sigma + s^2 Q_\sigma,\quad
    P_\sigma = c(M_{pp}-M_{ee}) + \sigma(c^2M_{pe}-\varsigma^2M_{ep})/\varsigma,\quad
    Q_\sigma = -\sigma cM_{pe}/\varsigma - M_{pp}

(:math:`c = \cos\vartheta`, :math:`\varsigma = \sin\vartheta`), independent of
:math:`|X|`.  The derivation takes ``X`` and all four entries of ``DX`` as independent
symbols, so it holds for any C1 field: the goal cell's, and :math:`Y = m\hat X`, whose
frame is that of ``X`` (for ``m > 0``) with
:math:`M_{ee} = \nabla m\cdot e`, :math:`M_{ep} = \nabla m\cdot p`,
:math:`M_{pe} = m\hat M_{pe}`, :math:`M_{pp} = m\hat M_{pp}` (``M-hat`` of
:math:`\hat X`, i.e. of ``DX`` divided by ``|X|``), from
:math:`DY = e\nabla m^T + m(I - ee^T)DX/|X|`.  Hence: the supremum over the speed ratio is the maximum of a quadratic in
``s`` (computed exactly per box; it is *not* at the top of the range in general), and as
:math:`\vartheta_{lo}\to 0` the supremum grows like
:math:`\max s|1-s|\,|M_{pe}|/\vartheta_{lo}` unless the speed range is ``{1}`` or the flow
lines are straight.  At :math:`\vartheta = 0` both ``A`` and ``B`` vanish, and the set
:math:`\vartheta = 0` is invariant only where :math:`s = 1` or :math:`M_{pe} = 0`.

Soundness statement (:func:`gain_bound`): the boxes are Cartesian ``[x] x [y]`` away from
the excluded balls and polar ``[r] x [phi]`` (``r >= delta``) within ``polar_factor`` radii
of each vertex (in the cell's interior wedge there) and of the goal, so that no box reaches
into an excluded ball.  Every box is bounded as follows,
with outward rounding on every floating-point operation (:mod:`verify.interval.arithmetic`): the
frame entries ``M`` by a mean-value enclosure in the box's coordinates (value at the box
midpoint plus an interval Jacobian of the whole closed-form pipeline over the box, every
intermediate quantity itself re-enclosed in mean-value form,
:func:`verify.interval.arithmetic.field_pipeline_seeded`: outlet potential or goal Moebius potential,
goal shaping ``S``, speed profiles ``ConstantSpeed`` and ``CornerSlowdown``); in :math:`\vartheta`,
per slice, by the value at the slice midpoint plus half-width times an enclosure of
:math:`|\partial_\vartheta(A/B)|` (derivatives checked by sympy); the quadratic in ``s``
is maximized exactly with rounded interval operations, on each side of ``s = cos(theta)``
with every ``M`` at the end its coefficient's sign selects (:func:`_value_bound`).  Every
box of the initial cover is either dropped as provably outside ``Omega`` (conservative test:
outside a face line, inside one excluded ball: a vertex ball or, in the goal cell, the goal
ball; or, for a Cartesian box, inside the disk of a polar sector, which covers ``Omega``
there because the cell is convex), or bounded, split,
or discarded with its bound recorded; ``K_min`` is the largest bound of all leaves, so it
bounds the supremum of the exact closed-form field with the cell's stored float
parameters, whatever the falsifier finds.  The reduction to :math:`sP + s^2Q` and the
statement ``B > 0`` on ``Omega`` are symbolic facts (:func:`verify.gain.symbolic.derived_facts`).  Not covered: the difference
between that exact field and its floating-point evaluation in :class:`potnav.cell.Cell`
(rounding, measured at most 2e-14 relative, near the vertices too: ``python -m verify.gain.mpfield``), libm's ``cos``/``sin`` for the exit-angle constants (taken
as parameters), the points of ``Omega`` where the ``speed`` field vanishes (a zero of the
profile: no state has a speed ratio there; the bound covers every other point), and speed
profiles other than ``ConstantSpeed`` and ``CornerSlowdown`` (no interval version: the
result is ``unknown`` with ``K_min = inf`` and says so).  In the goal cell the ball
:math:`|q - q_{goal}| < \delta_g` is excluded (``X`` vanishes at the goal, so the frame is
undefined there); it is part of the stated domain (``domain["goal_delta"]``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from verify.interval.arithmetic import (
    GradInterval,
    Interval,
    _dn,
    _up,
    field_pipeline_seeded,
    mean_value,
    sin_cos,
    sin_cos_any,
    speed_pipeline,
)
from verify.result import Status, plain

__all__ = [
    "GainBound",
    "GainCurve",
    "GainMap",
    "gain_bound",
    "gain_curve_delta",
    "gain_curve_theta",
    "ratio_at",
    "required_gain_map",
    "omega_contains",
]

logger = logging.getLogger(__name__)


# ---------------------------------------------------------------- the reduced ratio
def _frame(X0, X1, D00, D01, D10, D11, mult=None):
    r"""``(M_ee, M_ep, M_pe, M_pp)`` of the gradient field, or of :math:`Y = m\hat X` given ``mult``.

    With :math:`e = \hat X`, :math:`p = e_\perp` and :math:`DY = e\nabla m^T + m(I - ee^T)DX/|X|`:
    :math:`M_{ee} = \nabla m\cdot e`, :math:`M_{ep} = \nabla m\cdot p`,
    :math:`M_{pe} = m\,p^TDX e/|X|`, :math:`M_{pp} = m\,p^TDX p/|X|` (for ``m > 0`` the
    frame of ``Y`` is the frame of ``X``).  ``mult = (m, m_x, m_y)`` as
    :func:`verify.interval.arithmetic.multiplier_pipeline` (``m_x = None``: constant ``m``, and then
    :math:`M_{ee} = M_{ep} = 0` exactly).  Works on numpy arrays and on the interval types.
    """
    n2 = X0 * X0 + X1 * X1
    inv_n = n2.sqrt().recip() if hasattr(n2, "sqrt") else 1.0 / np.sqrt(n2)
    e0 = X0 * inv_n
    e1 = X1 * inv_n
    De0 = D00 * e0 + D01 * e1  # DX e
    De1 = D10 * e0 + D11 * e1
    Dp0 = D01 * e0 - D00 * e1  # DX p, p = (-e1, e0)
    Dp1 = D11 * e0 - D10 * e1
    M_pe = De1 * e0 - De0 * e1
    M_pp = Dp1 * e0 - Dp0 * e1
    if mult is None:
        return e0 * De0 + e1 * De1, e0 * Dp0 + e1 * Dp1, M_pe, M_pp
    m, mx, my = mult
    f = inv_n * m
    if mx is None:
        return 0.0, 0.0, M_pe * f, M_pp * f
    return mx * e0 + my * e1, my * e0 - mx * e1, M_pe * f, M_pp * f


def _up_f(x):
    """Upward-rounded copy of a float array (one ulp or more)."""
    x = np.asarray(x, dtype=float)
    return x + (np.abs(x) * 2.0**-52 + 2.0**-1074)


def _PQ(M, c, sn, cot, sigma):
    r"""``P_sigma, Q_sigma`` from the frame entries and :math:`c, \varsigma, \cot\vartheta`."""
    M_ee, M_ep, M_pe, M_pp = M
    P = (M_pp - M_ee) * c + (M_pe * (c * cot) - M_ep * sn) * float(sigma)
    Q = M_pe * (cot * (-float(sigma))) - M_pp
    return P, Q


def _quad_max(P, Q, s_lo: float, s_hi: float) -> np.ndarray:
    r"""Upper bound of :math:`\max_{s\in[s_{lo},s_{hi}]} sP + s^2Q` given upper bounds ``P``, ``Q``.

    Since ``s > 0`` the quadratic is increasing in ``P`` and ``Q``; candidates are both
    ends and the vertex :math:`-P^2/(4Q)` when ``Q < 0`` and :math:`-P/(2Q)` is in range.
    Every candidate is rounded upward: each IEEE result (at most half an ulp off) is moved
    up by at least one ulp (:func:`verify.interval.arithmetic._up`), ``s**2`` is taken at the end of
    its enclosure that the sign of ``Q`` selects, and ``4|Q|`` is exact.
    """
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    neg = Q < 0
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        ends = []
        for s in (s_lo, s_hi):
            s2 = s * s
            s2 = np.where(neg, _dn(s2), _up(s2))
            ends.append(_up(_up(P * s) + _up(Q * s2)))
        ub = np.maximum(ends[0], ends[1])
        sv = np.where(neg, -P / np.where(neg, 2.0 * Q, -1.0), -1.0)
        inside = neg & (sv >= s_lo * (1 - 1e-9)) & (sv <= s_hi * (1 + 1e-9))
        if np.any(inside):
            vert = _up(_up(P * P) / (-4.0 * Q))  # Q < 0 there
            ub = np.where(inside, np.maximum(ub, vert), ub)
    ub = np.where(np.isnan(ub), np.inf, ub)
    return ub


def _value_bound(M, c, sn, sigma: float, s_lo: float, s_hi: float) -> np.ndarray:
    r"""Upper bound of :math:`\max sP_\sigma + s^2Q_\sigma` over ``s`` in ``[s_lo, s_hi]`` and ``M`` in its intervals.

    In :math:`sP + s^2Q` the coefficient of :math:`M_{ee}` is :math:`-sc \le 0`, of
    :math:`M_{ep}` :math:`-\sigma\varsigma s`, of :math:`M_{pe}` :math:`\sigma s c(c - s)/\varsigma`
    and of :math:`M_{pp}` :math:`s(c - s)`: their signs are fixed on ``s <= c`` and on
    ``s >= c``.  On each side every ``M`` is put at the end its coefficient's sign selects
    (exact for the linear dependence), then the quadratic in ``s`` is maximized; the sliver
    ``s`` in ``[c.lo, c.hi]`` (``c`` is a tight enclosure) takes the interval bound.  This
    keeps the correlation between ``P`` and ``Q`` that bounding them separately loses.
    """
    M_ee, M_ep, M_pe, M_pp = M
    cot = c / sn
    P, Q = _PQ(M, c, sn, cot, sigma)
    a, b = np.maximum(c.lo, s_lo), np.minimum(c.hi, s_hi)
    with np.errstate(invalid="ignore"):
        out = np.where(a <= b, _quad_max(P.hi, Q.hi, a, b), -np.inf)
    for below in (True, False):
        pe = M_pe.hi if (sigma > 0) == below else M_pe.lo
        pp = M_pp.hi if below else M_pp.lo
        sel = tuple(Interval.point(v) for v in (M_ee.lo, M_ep.lo if sigma > 0 else M_ep.hi, pe, pp))
        P, Q = _PQ(sel, c, sn, cot, sigma)
        a, b = (np.full(c.lo.shape, s_lo), np.minimum(c.lo, s_hi)) if below else (np.maximum(c.hi, s_lo),
                                                                                   np.full(c.lo.shape, s_hi))
        with np.errstate(invalid="ignore"):
            out = np.maximum(out, np.where(a <= b, _quad_max(P.hi, Q.hi, a, b), -np.inf))
    return out


def _dPQ(M, c, sn, inv_sn2, sigma):
    r""":math:`\partial_\vartheta P_\sigma`, :math:`\partial_\vartheta Q_\sigma` (checked by :func:`verify.gain.symbolic.derived_facts`)."""
    M_ee, M_ep, M_pe, M_pp = M
    Pd = -(sn * (M_pp - M_ee)) - (c * ((1.0 + sn.square()) * inv_sn2 * M_pe + M_ep)) * sigma
    return Pd, M_pe * inv_sn2 * sigma


def _slope_bound(M, c, sn, inv_sn2, sigma: float, s_lo: float, s_hi: float) -> np.ndarray:
    r"""Upper bound (``>= 0``) of :math:`|\partial_\vartheta(sP_\sigma + s^2Q_\sigma)|` over ``s``, ``M`` and the slice.

    Interval bounds of :math:`P'`, :math:`Q'`, each end maximized over ``s`` (splitting at
    the sign changes as :func:`_value_bound` does was measured slower: this term is
    multiplied by the slice half-width).
    """
    Pd, Qd = _dPQ(M, c, sn, inv_sn2, sigma)
    D = np.maximum(_quad_max(Pd.hi, Qd.hi, s_lo, s_hi), _quad_max(-Pd.lo, -Qd.lo, s_lo, s_hi))
    return np.maximum(D, 0.0)


def _quad_argmax(P, Q, s_lo: float, s_hi: float):
    """Float ``(max, argmax)`` of :math:`sP + s^2Q` over ``[s_lo, s_hi]`` (for samples)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        sv = np.clip(np.where(Q < 0, -P / np.where(Q < 0, 2.0 * Q, -1.0), s_lo), s_lo, s_hi)
    v_lo = s_lo * P + s_lo * s_lo * Q
    v_hi = s_hi * P + s_hi * s_hi * Q
    v_v = sv * P + sv * sv * Q
    s = np.where(v_hi > v_lo, s_hi, s_lo)
    v = np.maximum(v_lo, v_hi)
    s = np.where(v_v > v, sv, s)
    v = np.maximum(v, v_v)
    return np.where(np.isnan(v), -np.inf, v), s


def ratio_at(cell, q, theta, s, sigma, *, kind: str = "gradient") -> np.ndarray:
    r""":math:`A/B` at explicit states, from the float field and the *symbolic* ``A``, ``B``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    q : array_like, shape (..., 2)
    theta, s, sigma : array_like, shape (...,)
        Orientation error, speed ratio, turn sign (states
        :math:`\dot q = s|X|R(\sigma\vartheta)X/|X|`).
    kind : {"gradient", "unit", "speed"}

    Returns
    -------
    numpy.ndarray, shape (...,)
        ``nan`` where ``B <= 0``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> r = ratio_at(cell, [[0.3, 0.4]], [0.5], [1.0], [1.0])
    >>> r.shape
    (1,)
    """
    from verify.gain.symbolic import ratio_numeric

    q = np.asarray(q, dtype=float)
    with np.errstate(all="ignore"):  # the falsifier may probe a vertex: non-finite, rejected
        X, DX = cell.field_and_jacobian(q, kind=kind)
        qd = _velocity(X, theta, s, sigma)
        return ratio_numeric(X, DX, qd)


def _velocity(X, theta, s, sigma):
    ang = np.asarray(sigma, dtype=float) * np.asarray(theta, dtype=float)
    ca, sa = np.cos(ang), np.sin(ang)
    s = np.asarray(s, dtype=float)
    return np.stack([s * (ca * X[..., 0] - sa * X[..., 1]), s * (sa * X[..., 0] + ca * X[..., 1])], axis=-1)


# ------------------------------------------------------------------- the domain
def omega_contains(cell, q, *, delta: float, goal_delta: float | None = None) -> np.ndarray:
    r"""Whether ``q`` lies in the closed cell, at least ``delta`` from every vertex and, in the
    goal cell, at least ``goal_delta`` from the goal.

    Parameters
    ----------
    cell : potnav.cell.Cell
    q : array_like, shape (..., 2)
    delta : float
    goal_delta : float or None
        Radius of the excluded ball around the goal (goal cell only; ``None``: ``delta``).

    Returns
    -------
    numpy.ndarray of bool, shape (...,)

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> omega_contains(cell, [[0.5, 0.5], [0.01, 0.01], [0.5, 1.0]], delta=0.1).tolist()
    [True, False, True]
    >>> goal = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], goal=[0.5, 0.5])
    >>> omega_contains(goal, [[0.5, 0.55], [0.5, 0.7]], delta=0.1, goal_delta=0.1).tolist()
    [False, True]
    """
    q = np.asarray(q, dtype=float)
    inside = cell.contains(q)
    d2 = np.sum((q[..., None, :] - cell.vertices) ** 2, axis=-1)
    ok = inside & np.all(d2 >= delta * delta, axis=-1)
    if cell.is_goal:
        r = delta if goal_delta is None else goal_delta
        ok &= np.sum((q - cell.goal) ** 2, axis=-1) >= r * r
    return ok


# ------------------------------------------------------------------- the result
@dataclass(frozen=True)
class GainBound:
    r"""A certified minimum gain for one cell and field variant.

    Attributes
    ----------
    K_min : float
        Sound upper bound of :math:`\sup_\Omega A/B` (``inf`` if none was obtained).
    K_found : float
        Largest :math:`A/B` the falsifier found at a state of ``Omega``.
    field : str
        ``"gradient"``, ``"unit"`` or ``"speed"``.
    domain : mapping
        ``delta``, ``theta_lo``, ``theta_hi`` (radians), ``speed_ratio`` ``[lo, hi]``, and
        ``goal_delta`` for the goal cell.
    method : str
    status : Status
        ``proven`` (closed to tolerance), ``unknown`` (budget ran out; ``K_min`` is the
        best sound bound so far; or no interval version of the field: ``K_min = inf``) or ``failed`` (``K_found > K_min``: the certificate is
        wrong).
    boxes : int
        Boxes evaluated.
    seconds : float
    worst_state : numpy.ndarray, shape (2, 2)
        ``[q, q_dot]`` of ``K_found``.
    rtol : float
        Requested relative gap.
    message : str
    cell : int or None
        Cell index, when known.
    """

    K_min: float
    K_found: float
    field: str
    domain: MappingProxyType
    method: str
    status: Status
    boxes: int
    seconds: float
    worst_state: np.ndarray
    rtol: float
    message: str = ""
    cell: int | None = None
    extra: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self):
        object.__setattr__(self, "status", Status.parse(self.status))
        object.__setattr__(self, "domain", MappingProxyType(dict(self.domain)))
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))
        w = np.array(self.worst_state, dtype=float)
        w.setflags(write=False)
        object.__setattr__(self, "worst_state", w)

    @property
    def gap(self) -> float:
        """Relative gap ``(K_min - K_found) / |K_found|``."""
        return (self.K_min - self.K_found) / max(abs(self.K_found), 1e-300)

    @property
    def holds(self) -> bool:
        """True when the bound is proven (:attr:`Status.holds`)."""
        return self.status.holds

    def to_dict(self) -> dict:
        """Plain data: ``K_min, K_found, field, domain{delta, theta_lo, theta_hi, speed_ratio}, ...``."""
        return plain(
            {
                "K_min": self.K_min,
                "K_found": self.K_found,
                "gap": self.gap,
                "field": self.field,
                "domain": dict(self.domain),
                "method": self.method,
                "status": self.status,
                "boxes": self.boxes,
                "seconds": self.seconds,
                "worst_state": {"q": self.worst_state[0], "q_dot": self.worst_state[1]},
                "rtol": self.rtol,
                "message": self.message,
                "cell": self.cell,
                "extra": dict(self.extra),
            }
        )


def _check_domain(cell, delta, theta_lo, theta_hi, speed_ratio, kind, goal_delta=None):
    """Validated ``(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta)``; ``goal_delta`` is ``None``
    for outlet cells and defaults to ``delta`` in the goal cell."""
    if kind not in ("gradient", "unit", "speed"):
        raise InputError(f"kind must be 'gradient', 'unit' or 'speed', got {kind!r}")
    delta = as_real(delta, name="delta", positive=True)
    if cell.is_goal:
        goal_delta = delta if goal_delta is None else as_real(goal_delta, name="goal_delta", positive=True)
    elif goal_delta is not None:
        raise InputError("goal_delta applies to the goal cell only")
    theta_lo = as_real(theta_lo, name="theta_lo", positive=True)
    theta_hi = as_real(theta_hi, name="theta_hi")
    if not theta_lo <= theta_hi <= np.pi / 2:
        raise InputError(f"need 0 < theta_lo <= theta_hi <= pi/2, got [{theta_lo}, {theta_hi}]")
    try:
        s_lo, s_hi = (float(v) for v in speed_ratio)
    except (TypeError, ValueError) as exc:
        raise InputError("speed_ratio must be a pair (lo, hi)") from exc
    if not (0 < s_lo <= s_hi < np.inf):
        raise InputError(f"need 0 < speed_ratio lo <= hi < inf, got {speed_ratio!r}")
    return delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta


def _empty_domain(delta, goal_delta) -> InputError:
    """The error for a domain ``Omega`` that is empty: the excluded discs cover the cell."""
    goal = "" if goal_delta is None else f" and goal_delta={goal_delta:g} around the goal"
    return InputError(f"the domain Omega is empty: the discs of radius delta={delta:g} around the vertices{goal} "
                      "cover the whole cell; use a smaller delta")


def _no_interval_reason(cell, kind) -> str:
    """Why the field of ``kind`` has no interval version ('' if it has one)."""
    if kind != "speed" or getattr(cell, "interval_pipeline", None) is not None:
        return ""
    try:
        speed_pipeline(cell.speed_profile, Interval.point([0.0]), Interval.point([0.0]))
    except InputError as exc:
        return str(exc)
    return ""


def _domain_dict(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta) -> dict:
    d = {"delta": delta, "theta_lo": theta_lo, "theta_hi": theta_hi, "speed_ratio": [s_lo, s_hi]}
    if goal_delta is not None:
        d["goal_delta"] = goal_delta
    return d


def _sectors(cell, delta, goal_delta, polar_factor):
    r"""Polar sectors ``(k, 6)``: centre ``(cx, cy)``, radii ``[r_in, R]``, angles ``[phi0, phi1]``.

    One per vertex (the cell's interior wedge there, widened by 1e-9 rad; ``r_in = delta``)
    and, in the goal cell, one around the goal (all angles; ``r_in = goal_delta``), with
    ``R = polar_factor * r_in``.  The cell is convex, so its part within ``R`` of a vertex
    lies in the wedge: the sectors cover ``Omega`` within ``R`` of every centre, and
    Cartesian boxes within ``R`` of a centre are dropped.
    """
    v = cell.vertices
    n = len(v)
    rows = []
    for j in range(n):
        a = v[(j + 1) % n] - v[j]
        b = v[j - 1] - v[j]
        phi0 = math.atan2(a[1], a[0])
        psi = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
        if psi <= 0:  # a collinear vertex whose cross product rounded below 0
            psi += 2.0 * math.pi
        rows.append((v[j, 0], v[j, 1], delta, polar_factor * delta, phi0 - 1e-9, phi0 + psi + 1e-9))
    if cell.is_goal:
        rows.append((cell.goal[0], cell.goal[1], goal_delta, polar_factor * goal_delta, -math.pi, math.pi))
    return np.array(rows, dtype=float).reshape(-1, 6)


def _iwhere(mask, a: Interval, b: Interval) -> Interval:
    return Interval(np.where(mask, a.lo, b.lo), np.where(mask, a.hi, b.hi))


class _Search:
    r"""Vectorized box bounds and midpoint samples for one cell.

    A box is ``(a_lo, a_hi, b_lo, b_hi, theta_lo, theta_hi, owner)``: Cartesian
    ``[x] x [y]`` for ``owner = -1``, else polar ``[r] x [phi]`` around sector ``owner``
    (:func:`_sectors`), so that no box reaches into an excluded ball.  Per box the field
    pipeline runs once (mean-value enclosures of the four frame entries ``M`` in the box's
    own coordinates); the box's orientation range is cut into ``n_sub`` geometric slices,
    each bounded in interval arithmetic, and the quadratic in ``s`` is maximized per slice.
    """

    def __init__(self, cell, kind, s_lo, s_hi, delta, n_sub, goal_delta=None, polar_factor=3.0):
        self.cell, self.kind, self.s_lo, self.s_hi, self.delta = cell, kind, s_lo, s_hi, delta
        self.goal_delta = goal_delta
        self.n_sub = int(n_sub)
        self.sectors = _sectors(cell, delta, goal_delta, polar_factor) if polar_factor > 1 else np.zeros((0, 6))
        custom = getattr(cell, "interval_pipeline", None)
        if custom is not None:
            if kind == "speed":
                raise InputError("cells with a custom interval_pipeline support kinds 'gradient' and 'unit' only")
            mult = None if kind == "gradient" else (1.0, None, None)

            def pair(xs, ys, xm, ym, coords):
                return (*custom(xs, ys), mult), (*custom(xm, ym), mult)

            self.pipeline = pair
        else:

            def pair(xs, ys, xm, ym, coords):
                return field_pipeline_seeded(cell, xs, ys, xm, ym, coords, kind=kind, factored=True)

            self.pipeline = pair

    def initial(self, grid: int, gt) -> np.ndarray:
        """The initial cover: a Cartesian grid and a polar grid per sector, times the theta pieces ``gt``."""
        lo_v, hi_v = self.cell.vertices.min(axis=0), self.cell.vertices.max(axis=0)
        gx = np.linspace(lo_v[0], hi_v[0], grid + 1)
        gy = np.linspace(lo_v[1], hi_v[1], grid + 1)
        I, J = (a.ravel() for a in np.meshgrid(np.arange(grid), np.arange(grid), indexing="ij"))
        planar = [np.stack([gx[I], gx[I + 1], gy[J], gy[J + 1], np.full(I.size, -1.0)], axis=-1)]
        for k, (_, _, r0, r1, p0, p1) in enumerate(self.sectors.tolist()):
            gr = np.geomspace(r0, r1, 5)
            gr[0], gr[-1] = r0, r1
            gp = np.linspace(p0, p1, 9)
            gp[0], gp[-1] = p0, p1
            I, J = (a.ravel() for a in np.meshgrid(np.arange(4), np.arange(8), indexing="ij"))
            planar.append(np.stack([gr[I], gr[I + 1], gp[J], gp[J + 1], np.full(I.size, float(k))], axis=-1))
        planar = np.concatenate(planar)
        T = np.arange(len(gt) - 1)
        P, T = (a.ravel() for a in np.meshgrid(np.arange(planar.shape[0]), T, indexing="ij"))
        boxes = np.concatenate([planar[P, :4], np.stack([gt[T], gt[T + 1]], -1), planar[P, 4:]], axis=1)
        return boxes[self.meets_omega(boxes)]

    def _xy(self, boxes):
        """Cartesian interval hulls ``(x, y)`` of the boxes and the polar mask."""
        U, W = Interval(boxes[:, 0], boxes[:, 1]), Interval(boxes[:, 2], boxes[:, 3])
        owner = boxes[:, 6].astype(np.int64)
        pol = owner >= 0
        if not np.any(pol):
            return U, W, pol, None
        C = self.sectors[np.maximum(owner, 0)]
        S, Co = sin_cos_any(_iwhere(pol, W, Interval.point(np.zeros_like(boxes[:, 2]))))
        x = _iwhere(pol, U * Co + np.where(pol, C[:, 0], 0.0), U)
        y = _iwhere(pol, U * S + np.where(pol, C[:, 1], 0.0), W)
        return x, y, pol, (C, S, Co)

    def meets_omega(self, boxes) -> np.ndarray:
        """Conservative: False only for boxes provably outside ``Omega`` or covered by a sector."""
        x, y, pol, _ = self._xy(boxes)
        keep = np.ones(boxes.shape[0], dtype=bool)
        for (nx, ny), off in zip(self.cell.normals.tolist(), self.cell.offsets.tolist()):
            d = x * nx + y * ny - off
            keep &= d.hi >= 0
        balls = [(vx, vy, self.delta) for vx, vy in self.cell.vertices.tolist()]
        if self.cell.is_goal:
            balls.append((float(self.cell.goal[0]), float(self.cell.goal[1]), self.goal_delta))
        for k, (vx, vy, r) in enumerate(balls):
            far = ((x - vx).square() + (y - vy).square()).hi
            keep &= far >= np.nextafter(r * r, -np.inf)
            if k < self.sectors.shape[0]:  # Cartesian boxes inside the sector's disk are covered by it
                R = self.sectors[k, 3]
                keep &= pol | (far > np.nextafter(R * R, np.inf))
        return keep

    def _slices(self, tl, th):
        k = np.arange(self.n_sub + 1) / self.n_sub
        edges = tl[:, None] * (th / tl)[:, None] ** k[None, :]
        edges[:, 0], edges[:, -1] = tl, th
        return edges

    def frame_enclosure(self, boxes):
        """Mean-value enclosures of ``(M_ee, M_ep, M_pe, M_pp)`` and ``sum |dM/du_a|``, ``(k, 2)``."""
        al, ah, bl, bh = boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]
        U, W = Interval(al, ah), Interval(bl, bh)
        um = np.clip(0.5 * (al + ah), al, ah)
        wm = np.clip(0.5 * (bl + bh), bl, bh)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            x, y, pol, extra = self._xy(boxes)
            one, zero = Interval.point(np.ones_like(al)), Interval.point(np.zeros_like(al))
            if extra is None:
                xs, ys = GradInterval(U, (one, zero)), GradInterval(W, (zero, one))
                xm, ym = Interval.point(um), Interval.point(wm)
            else:
                C, S, Co = extra
                xs = GradInterval(x, (_iwhere(pol, Co, one), _iwhere(pol, -(U * S), zero)))
                ys = GradInterval(y, (_iwhere(pol, S, zero), _iwhere(pol, U * Co, one)))
                Sm, Cm = sin_cos_any(Interval.point(np.where(pol, wm, 0.0)))
                xm = _iwhere(pol, Interval.point(um) * Cm + np.where(pol, C[:, 0], 0.0), Interval.point(um))
                ym = _iwhere(pol, Interval.point(um) * Sm + np.where(pol, C[:, 1], 0.0), Interval.point(wm))
            (Xb, Db, mb), (Xm, Dm, mm) = self.pipeline(xs, ys, xm, ym, (U, W, um, wm))
            Mb = _frame(*Xb, *Db[0], *Db[1], mb)
            Mm = _frame(*Xm, *Dm[0], *Dm[1], mm)
            M, dsum = [], np.zeros(al.shape + (2,))
            for fb, fm in zip(Mb, Mm):
                if not isinstance(fb, GradInterval):  # exact zeros of the unit field
                    M.append(Interval.point(np.zeros_like(al)))
                    continue
                M.append(mean_value(fm, fb, U, W, um, wm))
                for a in range(2):
                    dsum[:, a] += np.maximum(np.abs(fb.d[a].lo), np.abs(fb.d[a].hi))
        return M, dsum

    def bound(self, xl, xh, yl, yh, tl, th, owner=None):
        r"""Upper bounds ``(k,)`` and split scores ``(k, 3)`` (estimated bound widths) of boxes.

        ``owner`` (default all ``-1``: Cartesian) as in the class notes.  Per orientation
        slice :math:`[\vartheta_a, \vartheta_b]` with midpoint :math:`\vartheta_m` and
        half-width ``h``, for every ``s``:
        :math:`f(\vartheta, s) \le f(\vartheta_m, s) + h \sup|\partial_\vartheta f|`, with
        :math:`\partial_\vartheta f = sP' + s^2Q'`,
        :math:`P' = -\varsigma(M_{pp}-M_{ee}) - \sigma c\,((1+\varsigma^2)M_{pe}/\varsigma^2 + M_{ep})`,
        :math:`Q' = \sigma M_{pe}/\varsigma^2`; both terms are maximized over ``s`` exactly.
        """
        owner = np.full(xl.shape, -1.0) if owner is None else np.asarray(owner, dtype=float)
        boxes = np.stack([xl, xh, yl, yh, tl, th, owner], axis=-1)
        M, dsum = self.frame_enclosure(boxes)
        edges = self._slices(tl, th)
        ta, tb = edges[:, :-1], edges[:, 1:]
        tm = np.clip(0.5 * (ta + tb), ta, tb)
        hw = np.maximum(_up_f(tb - tm), _up_f(tm - ta))  # >= max |theta - theta_m| on the slice
        hw = _up_f(hw + _up_f(np.abs(tm) * 2.0**-52))
        T = Interval(ta, tb)
        M_ee, M_ep, M_pe, M_pp = (Interval(m.lo[:, None], m.hi[:, None]) for m in M)
        ub = np.full(xl.shape, -np.inf)
        tscore = np.zeros(xl.shape)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            snm, cm = sin_cos(Interval.point(tm))
            sn, c = sin_cos(T)
            inv_sn2 = sn.square().recip()
            for sigma in (1.0, -1.0):
                F = _value_bound((M_ee, M_ep, M_pe, M_pp), cm, snm, sigma, self.s_lo, self.s_hi)
                D = _slope_bound((M_ee, M_ep, M_pe, M_pp), c, sn, inv_sn2, sigma, self.s_lo, self.s_hi)
                slice_ub = (Interval.point(F) + Interval.point(D) * Interval.point(hw)).hi
                slice_ub = np.where(np.isnan(slice_ub), np.inf, slice_ub)
                ub = np.maximum(ub, slice_ub.max(axis=1))
                tscore = np.maximum(tscore, (D * hw).max(axis=1))
        sens = (self.s_hi + self.s_hi**2) * np.maximum(1.0, 1.0 / np.tan(tl))
        with np.errstate(over="ignore", invalid="ignore"):
            score = np.stack([sens * dsum[:, 0] * (xh - xl), sens * dsum[:, 1] * (yh - yl), 0.5 * tscore], axis=-1)
        # where the bound is not finite, split the widest side (theta alone keeps bounds finite)
        fallback = np.stack([xh - xl, (yh - yl) * np.where(owner >= 0, xh, 1.0), np.zeros_like(xl)], axis=-1)
        bad = ~(np.all(np.isfinite(score), axis=1) & np.isfinite(ub))
        score[bad] = fallback[bad]
        return ub, score

    def sample(self, xl, xh, yl, yh, tl, th, owner=None):
        """Float ``A/B`` at states of ``Omega`` in each box (``-inf`` if none), the points and ``(theta, s, sigma)``.

        Candidates: the box midpoint, its corners (in the box's coordinates), and the
        midpoint pushed onto the ``delta``-circle of its nearest vertex (and onto the
        ``goal_delta``-circle); orientations at the slice edges.
        """
        k = xl.shape[0]
        xm, ym = 0.5 * (xl + xh), 0.5 * (yl + yh)
        cand = [np.stack([xm, ym], -1)] + [np.stack([a, b], -1) for a in (xl, xh) for b in (yl, yh)]
        if owner is not None and np.any(owner >= 0):
            pol = owner >= 0
            C = self.sectors[np.maximum(owner, 0).astype(np.int64)]
            for c in cand:  # polar (r, phi) -> Cartesian, r nudged outward off the excluded circle
                r = c[pol, 0] * (1 + 1e-12)
                c[pol] = C[pol, :2] + r[:, None] * np.stack([np.cos(c[pol, 1]), np.sin(c[pol, 1])], -1)
        mid = cand[0]
        dv = mid[:, None, :] - self.cell.vertices
        nv = np.argmin(np.sum(dv * dv, -1), axis=1)
        r = dv[np.arange(k), nv]
        rn = np.maximum(np.hypot(r[:, 0], r[:, 1]), 1e-300)
        cand.append(self.cell.vertices[nv] + r * (self.delta * (1 + 1e-9) / rn)[:, None])
        if self.cell.is_goal:  # the midpoint pushed onto the goal_delta-circle
            r = mid - self.cell.goal
            rn = np.maximum(np.hypot(r[:, 0], r[:, 1]), 1e-300)
            cand.append(self.cell.goal + r * (self.goal_delta * (1 + 1e-9) / rn)[:, None])
        q = np.concatenate(cand)  # (6k or 7k, 2)
        owner = np.tile(np.arange(k), len(cand))
        ok = omega_contains(self.cell, q, delta=self.delta, goal_delta=self.goal_delta)
        best = np.full(k, -np.inf)
        pts = mid.copy()
        state = np.zeros((k, 3))
        if not np.any(ok):
            return best, pts, state
        q, owner = q[ok], owner[ok]
        with np.errstate(all="ignore"):  # Y = 0 (a zero of the speed) gives nan: rejected
            X, DX = self.cell.field_and_jacobian(q, kind=self.kind)
            M = _frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1])
        M = [np.broadcast_to(np.asarray(m, dtype=float), owner.shape)[:, None] for m in M]
        theta = self._slices(tl[owner], th[owner])[:, :: max(1, self.n_sub // 4)]
        c, sn = np.cos(theta), np.sin(theta)
        n = theta.shape[1]
        vbest = np.full(owner.shape, -np.inf)
        vstate = np.zeros((owner.size, 3))
        rr = np.arange(owner.size)
        for sigma in (1.0, -1.0):
            P, Q = _PQ(M, c, sn, c / sn, sigma)
            P, Q = np.broadcast_arrays(P, Q)
            val, sv = _quad_argmax(P.ravel(), Q.ravel(), self.s_lo, self.s_hi)
            val, sv = val.reshape(-1, n), sv.reshape(-1, n)
            j = np.argmax(val, axis=1)
            v = val[rr, j]
            better = v > vbest
            vbest[better] = v[better]
            vstate[better] = np.stack([theta[rr, j], sv[rr, j], np.full(rr.size, sigma)], axis=-1)[better]
        order = np.lexsort((vbest, owner))  # per owner, the last is its best
        last = np.r_[owner[order][1:] != owner[order][:-1], True]
        sel = order[last]
        best[owner[sel]] = vbest[sel]
        pts[owner[sel]] = q[sel]
        state[owner[sel]] = vstate[sel]
        return best, pts, state


def _falsify(cell, kind, seeds, delta, theta_lo, theta_hi, s_lo, s_hi, *, maxiter: int, goal_delta=None):
    """Local maximization of the symbolic A/B (scipy L-BFGS-B) from seed states.

    Returns the best feasible value and its ``(q, theta, s, sigma)``.
    """
    from scipy.optimize import minimize

    xmin, ymin = cell.vertices.min(axis=0)
    xmax, ymax = cell.vertices.max(axis=0)
    L = float(max(xmax - xmin, ymax - ymin))
    best_val, best_state = -np.inf, None

    def violation(q):  # (m, 2) -> (m,)
        d = cell.distances(q)
        dv = np.sqrt(np.sum((q[:, None, :] - cell.vertices) ** 2, axis=-1))
        out = np.sum(np.maximum(-d, 0.0) ** 2, axis=-1) + np.sum(np.maximum(delta - dv, 0.0) ** 2, axis=-1)
        if cell.is_goal:
            out += np.maximum(goal_delta - np.hypot(*(q - cell.goal).T), 0.0) ** 2
        return out / L**2

    hi_b = np.array([xmax, ymax, theta_hi, s_hi])
    for x0, y0, t0, sv0, sg in seeds:
        scale = [1.0]

        def obj(z, sg=sg):
            """Objective and its forward-difference gradient from one vectorized evaluation of 5 states."""
            h = 1.5e-8 * np.maximum(1.0, np.abs(z))
            h = np.where(z + h > hi_b, -h, h)
            Z = np.vstack([z, z + np.diag(h)])
            r = ratio_at(cell, Z[:, :2], Z[:, 2], Z[:, 3], np.full(5, sg), kind=kind)
            f = np.where(np.isfinite(r), -r / scale[0] + 1e6 * violation(Z[:, :2]), 1e300)
            if not np.isfinite(r[0]):
                return 1e300, np.zeros(4)
            g = np.where(np.isfinite(r[1:]), (f[1:] - f[0]) / h, 0.0)
            return float(f[0]), g

        r0 = float(ratio_at(cell, np.array([[x0, y0]]), [t0], [sv0], [sg], kind=kind)[0])
        scale[0] = max(abs(r0), 1e-12) if np.isfinite(r0) else 1.0
        bounds = [(xmin, xmax), (ymin, ymax), (theta_lo, theta_hi), (s_lo, s_hi)]
        z0 = np.clip([x0, y0, t0, sv0], [b[0] for b in bounds], [b[1] for b in bounds])
        res = minimize(obj, z0, method="L-BFGS-B", jac=True, bounds=bounds, options={"maxiter": maxiter})
        for z in (res.x, z0):
            q = np.asarray(z[:2], dtype=float)
            if not omega_contains(cell, q, delta=delta, goal_delta=goal_delta):
                continue
            val = float(ratio_at(cell, q[None], [z[2]], [z[3]], [sg], kind=kind)[0])
            if np.isfinite(val) and val > best_val:
                best_val, best_state = val, (q.copy(), float(z[2]), float(z[3]), float(sg))
    return best_val, best_state


def gain_bound(
    cell,
    *,
    delta: float,
    theta_lo: float,
    theta_hi: float = np.pi / 2,
    speed_ratio=(0.5, 2.0),
    kind: str = "gradient",
    goal_delta: float | None = None,
    rtol: float = 0.05,
    atol: float = 1e-9,
    max_boxes: int = 2_000_000,
    max_seconds: float = 60.0,
    batch: int = 4096,
    grid: int = 8,
    theta_grid: int = 1,
    polar_factor: float = 3.0,
    theta_slices: int = 16,
    falsifier_starts: int = 12,
    falsifier_maxiter: int = 40,
    consistency_rtol: float = 1e-9,
    seed: int = 0,
    cell_index: int | None = None,
) -> GainBound:
    r"""Certify :math:`K_{\min} \ge \sup_\Omega A/B` by branch and bound, beside a falsifier.

    Boxes in :math:`(q_x, q_y, \vartheta)`; the speed ratio and the sign :math:`\sigma` are
    handled exactly per box (see the module notes).  Best-first: each iteration splits the
    ``batch`` boxes with the largest bounds (along the coordinate that contributes most to
    the bound's width) and evaluates all children at once.  A box is dropped when its
    bound is at most ``best + rtol*|best| + atol``; ``K_min`` is the largest bound of any
    dropped or remaining box, so it is sound whatever ``best`` is.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell or the goal cell.  Any object with ``vertices``, ``normals``, ``offsets``,
        ``is_goal``, ``contains``, ``distances``, ``field``, ``field_and_jacobian`` and an
        ``interval_pipeline(x, y) -> (X, DX)`` on the interval types (the gradient field)
        also works (tests use closed-form fields this way).
    delta : float, keyword-only
        Radius of the excluded vertex neighbourhoods.
    theta_lo, theta_hi : float, keyword-only
        Orientation range in radians, ``0 < theta_lo <= theta_hi <= pi/2``.
    speed_ratio : (float, float), keyword-only
        Range of :math:`|\dot q|/|X|`.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant (``"speed"`` uses ``cell.speed_profile``; a profile without interval
        version gives status ``unknown``, ``K_min = inf``).
    goal_delta : float or None, keyword-only
        Goal cell only: radius of the excluded ball around the goal (default ``delta``).
    rtol, atol : float, keyword-only
        Stop when ``K_min - best <= rtol * |best| + atol``.
    max_boxes : int, keyword-only
        Budget of evaluated boxes.
    max_seconds : float, keyword-only
        Time budget of the branch and bound.
    batch : int, keyword-only
        Boxes split per iteration.
    grid, theta_grid : int, keyword-only
        Initial subdivision of the bounding box and of the orientation range (geometric).
    polar_factor : float, keyword-only
        Within ``polar_factor * delta`` of each vertex (``polar_factor * goal_delta`` of the
        goal) boxes are polar, ``[r] x [phi]`` with ``r >= delta``, so that none reaches into
        an excluded ball; ``<= 1`` turns this off (Cartesian boxes only).
    theta_slices : int, keyword-only
        Geometric slices of each box's orientation range, bounded separately (the field
        enclosure is computed once per box).
    falsifier_starts, falsifier_maxiter : int, keyword-only
        Local optimizations (per sign, from the best samples and random states).
    consistency_rtol : float, keyword-only
        ``K_found > K_min * (1 + consistency_rtol)`` (float evaluation) marks ``failed``.
    seed : int, keyword-only
    cell_index : int or None, keyword-only
        Recorded in the result.

    Returns
    -------
    GainBound

    Raises
    ------
    InputError
        Bad domain or options (``goal_delta`` given for an outlet cell); a domain ``Omega``
        that is empty (``delta`` so large that the discs around the vertices cover the cell).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> g = gain_bound(cell, delta=0.3, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.2),
    ...                rtol=0.2, falsifier_starts=2)
    >>> g.status, bool(g.K_found <= g.K_min <= 1.2 * g.K_found + 1e-9)
    ('proven', True)
    >>> goal = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], goal=[0.5, 0.5])
    >>> g = gain_bound(goal, delta=0.3, goal_delta=0.2, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.2),
    ...                kind="unit", rtol=0.2, falsifier_starts=2)
    >>> g.status, g.domain["goal_delta"], bool(g.K_found <= g.K_min)
    ('proven', 0.2, True)
    """
    t0 = time.perf_counter()
    delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta = _check_domain(cell, delta, theta_lo, theta_hi, speed_ratio,
                                                                      kind, goal_delta)
    rtol = as_real(rtol, name="rtol", positive=True)
    atol = as_real(atol, name="atol")
    no_interval = _no_interval_reason(cell, kind)
    if no_interval:  # no sound bound: say so, and still run the falsifier
        max_boxes = 0
    search = _Search(cell, kind, s_lo, s_hi, delta, theta_slices, goal_delta, polar_factor)
    lo_v = cell.vertices.min(axis=0)
    hi_v = cell.vertices.max(axis=0)
    if theta_hi > theta_lo:
        gt = np.geomspace(theta_lo, theta_hi, theta_grid + 1)
        gt[0], gt[-1] = theta_lo, theta_hi
    else:
        gt = np.array([theta_lo, theta_hi])
    boxes = search.initial(grid, gt)
    if boxes.shape[0] == 0:
        raise _empty_domain(delta, goal_delta)
    if no_interval:
        ub, score = np.full(boxes.shape[0], np.inf), np.zeros((boxes.shape[0], 3))
    else:
        ub, score = search.bound(*boxes.T)
    n_eval = 0 if no_interval else boxes.shape[0]
    best, qs, st = search.sample(*boxes.T)
    k = int(np.argmax(best))
    best_val = float(best[k])
    best_state = (qs[k].copy(), *st[k].tolist())
    top = [(float(best[i]), qs[i].copy(), *st[i].tolist()) for i in np.argsort(best)[::-1][:falsifier_starts]]
    dropped_max = -np.inf
    split_counts = np.zeros(3, dtype=np.int64)
    iters = 0
    status = "unknown"
    while True:
        thr = best_val + rtol * abs(best_val) + atol if np.isfinite(best_val) else -np.inf
        drop = ub <= thr
        if np.any(drop):
            dropped_max = max(dropped_max, float(ub[drop].max()))
            boxes, ub, score = boxes[~drop], ub[~drop], score[~drop]
        if boxes.shape[0] == 0:
            status = "proven"
            break
        if n_eval >= max_boxes or time.perf_counter() - t0 > max_seconds:
            break
        iters += 1
        if logger.isEnabledFor(logging.DEBUG):
            fin = np.isfinite(ub)
            logger.debug("iter %d: %d active, %d unbounded, best %.6g, max finite bound %.6g", iters,
                         ub.size, int((~fin).sum()), best_val, float(ub[fin].max()) if fin.any() else np.nan)
        m = min(batch, boxes.shape[0])
        sel = np.argpartition(-ub, m - 1)[:m] if m < boxes.shape[0] else np.arange(boxes.shape[0])
        parent = boxes[sel]
        psc = score[sel]
        rest = np.ones(boxes.shape[0], dtype=bool)
        rest[sel] = False
        boxes, ub, score = boxes[rest], ub[rest], score[rest]
        dim = np.argmax(psc, axis=1)
        split_counts += np.bincount(dim, minlength=3)
        mid_x = 0.5 * (parent[:, 0] + parent[:, 1])
        mid_y = 0.5 * (parent[:, 2] + parent[:, 3])
        mid_t = np.sqrt(parent[:, 4] * parent[:, 5])  # geometric: A/B ~ 1/theta
        a, b = parent.copy(), parent.copy()
        idx = np.arange(m)
        mids = np.stack([mid_x, mid_y, mid_t], axis=1)[idx, dim]
        a[idx, 2 * dim + 1] = mids
        b[idx, 2 * dim] = mids
        kids = np.concatenate([a, b])
        kids = kids[search.meets_omega(kids)]
        if kids.shape[0]:
            kub, ksc = search.bound(*kids.T)
            n_eval += kids.shape[0]
            kb, kq, kst = search.sample(*kids.T)
            j = int(np.argmax(kb))
            if kb[j] > best_val:
                best_val = float(kb[j])
                best_state = (kq[j].copy(), *kst[j].tolist())
            boxes = np.concatenate([boxes, kids])
            ub = np.concatenate([ub, kub])
            score = np.concatenate([score, ksc])
    active_max = float(ub.max()) if ub.size else -np.inf
    K_min = max(dropped_max, active_max)
    if status == "proven" and K_min == -np.inf and best_val == -np.inf:  # every box proven outside Omega
        raise _empty_domain(delta, goal_delta)
    if not np.isfinite(best_val):
        K_min = max(K_min, -np.inf)
    bb_seconds = time.perf_counter() - t0
    # falsifier: local optimization from the best samples and random states of Omega
    rng = np.random.default_rng(seed)
    seeds = [(q[0], q[1], th, sv, sg) for _, q, th, sv, sg in top if np.isfinite(_)]
    seeds.append((best_state[0][0], best_state[0][1], *best_state[1:]))
    n_rand = max(falsifier_starts // 2, 1)
    pts = rng.uniform(lo_v, hi_v, size=(64 * n_rand, 2))
    pts = pts[omega_contains(cell, pts, delta=delta, goal_delta=goal_delta)][:n_rand]
    for p in pts:
        seeds.append((p[0], p[1], float(rng.uniform(theta_lo, theta_hi)), float(rng.uniform(s_lo, s_hi)),
                      float(rng.choice([-1.0, 1.0]))))
    f_val, f_state = _falsify(cell, kind, seeds, delta, theta_lo, theta_hi, s_lo, s_hi, maxiter=falsifier_maxiter,
                              goal_delta=goal_delta)
    # the B&B samples are float evaluations of the reduced form; re-evaluate symbolically
    q_b, th_b, s_b, sg_b = best_state
    b_val = float(ratio_at(cell, q_b[None], [th_b], [s_b], [sg_b], kind=kind)[0]) if np.isfinite(best_val) else -np.inf
    if b_val > f_val or f_state is None:
        f_val, f_state = b_val, (q_b, th_b, s_b, sg_b)
    K_found = f_val
    q_w, th_w, s_w, sg_w = f_state
    X_w = cell.field(q_w, kind=kind)
    worst = np.stack([q_w, _velocity(X_w, th_w, s_w, sg_w)])
    msg = f"K_min={K_min:.6g} (sound bound), K_found={K_found:.6g}"
    if K_found > K_min + consistency_rtol * abs(K_min) + atol:
        status = "failed"
        msg = f"falsifier value {K_found:.17g} exceeds the certified bound {K_min:.17g}: certificate wrong"
    elif status == "proven":
        msg += f", gap closed to rtol={rtol}"
    elif no_interval:
        msg = f"no sound bound (K_min = inf): {no_interval}; falsifier K_found={K_found:.6g}"
    else:
        msg += f", budget exhausted ({n_eval} boxes, {bb_seconds:.1f} s): K_min is the best bound so far"
    seconds = time.perf_counter() - t0
    logger.info("cell %s %s: %s", cell_index, kind, msg)
    return GainBound(
        K_min=float(K_min),
        K_found=float(K_found),
        field=kind,
        domain=_domain_dict(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta),
        method="branch and bound on (q, theta) boxes, mean-value interval enclosures with outward "
        "rounding, exact maximization over speed ratio and sign; falsifier L-BFGS-B on symbolic A/B",
        status=status,
        boxes=int(n_eval),
        seconds=float(seconds),
        worst_state=worst,
        rtol=rtol,
        message=msg,
        cell=cell_index,
        extra={"iterations": iters, "splits_x_y_theta": split_counts.tolist(), "bb_seconds": bb_seconds, "best_sample": best_val,
               "worst_theta": th_w, "worst_s": s_w, "worst_sigma": sg_w},
    )


# ------------------------------------------------------------------- curves
@dataclass(frozen=True)
class GainCurve:
    r"""``K_min`` as one domain limit shrinks.

    Attributes
    ----------
    limit : str
        ``"delta"`` or ``"theta_lo"``.
    values : numpy.ndarray, shape (m,)
        The limit's values (decreasing).
    K_min, K_found : numpy.ndarray, shape (m,)
    status : tuple of str
    rate : float
        Fitted :math:`-d\log K_{\min}/d\log(\text{limit})` over the smallest values
        (``K ~ limit**(-rate)``).
    unbounded : bool
        Whether the fit says the supremum grows without bound as the limit shrinks
        (``rate > rate_tol`` and ``K_found`` increasing).
    """

    limit: str
    values: np.ndarray
    K_min: np.ndarray
    K_found: np.ndarray
    status: tuple
    rate: float
    unbounded: bool

    def __post_init__(self):
        for n in ("values", "K_min", "K_found"):
            a = np.array(getattr(self, n), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, n, a)


def _curve(cell, limit, values, base, rate_tol, fit_points):
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 2 or np.any(values <= 0):
        raise InputError(f"{limit} values must be a 1-d array of >= 2 positive numbers")
    values = np.sort(values)[::-1]
    res = [gain_bound(cell, **{**base, limit: float(v)}) for v in values]
    Kmin = np.array([r.K_min for r in res])
    Kf = np.array([r.K_found for r in res])
    n = min(fit_points, values.size)
    sel = slice(values.size - n, values.size)
    good = np.isfinite(Kmin[sel]) & (Kmin[sel] > 0)
    if good.sum() >= 2:
        slope = np.polyfit(np.log(values[sel][good]), np.log(Kmin[sel][good]), 1)[0]
        rate = float(-slope)
    else:
        rate = math.inf if np.any(~np.isfinite(Kmin)) else math.nan
    unbounded = bool(rate > rate_tol and np.all(np.diff(Kf[sel]) > 0))
    return GainCurve(limit, values, Kmin, Kf, tuple(r.status for r in res), rate, unbounded)


def gain_curve_delta(cell, deltas, *, rate_tol: float = 0.25, fit_points: int = 3, **options) -> GainCurve:
    r"""``K_min(delta)`` for shrinking vertex neighbourhoods, with the growth rate.

    Parameters
    ----------
    cell : potnav.cell.Cell
    deltas : array_like, shape (m,)
        Positive radii, ``m >= 2``.
    rate_tol : float, keyword-only
        A fitted rate above this (with ``K_found`` increasing) reports unbounded growth.
    fit_points : int, keyword-only
        Number of smallest values used in the log-log fit.
    **options
        Passed to :func:`gain_bound` (``theta_lo`` required).

    Returns
    -------
    GainCurve

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> c = gain_curve_delta(cell, [0.35, 0.3], theta_lo=0.5, theta_hi=1.0, speed_ratio=(1.0, 1.0),
    ...                      rtol=0.3, falsifier_starts=1)
    >>> c.K_min.shape, bool(c.K_min[1] > c.K_min[0])
    ((2,), True)
    """
    return _curve(cell, "delta", deltas, options, rate_tol, fit_points)


def gain_curve_theta(cell, theta_los, *, rate_tol: float = 0.25, fit_points: int = 3, **options) -> GainCurve:
    r"""``K_min(theta_lo)`` for a shrinking orientation bound, with the growth rate.

    The reduction predicts rate 1 (:math:`K \sim 1/\vartheta_{lo}`) unless the speed range
    is ``{1}`` or the flow lines are straight.

    Parameters
    ----------
    cell : potnav.cell.Cell
    theta_los : array_like, shape (m,)
    rate_tol, fit_points : keyword-only
        As :func:`gain_curve_delta`.
    **options
        Passed to :func:`gain_bound` (``delta`` required).

    Returns
    -------
    GainCurve

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> c = gain_curve_theta(cell, [0.2, 0.1], delta=0.35, theta_hi=0.8, speed_ratio=(0.5, 2.0),
    ...                      rtol=0.3, falsifier_starts=1)
    >>> c.unbounded, bool(0.5 < c.rate < 1.5)
    (True, True)
    """
    return _curve(cell, "theta_lo", theta_los, options, rate_tol, fit_points)


# ------------------------------------------------------------------- heat map
@dataclass(frozen=True)
class GainMap:
    r"""Pointwise required gain :math:`\max_{\vartheta, s, \sigma} A/B` on a grid (an estimate).

    Attributes
    ----------
    x, y : numpy.ndarray, shape (nx,), (ny,)
    K : numpy.ndarray, shape (ny, nx)
        ``nan`` outside ``Omega``.
    label : str
        ``"estimate"``: sampled over ``theta``; exact over ``s`` and ``sigma``.
    """

    x: np.ndarray
    y: np.ndarray
    K: np.ndarray
    label: str = "estimate"

    def __post_init__(self):
        for n in ("x", "y", "K"):
            a = np.array(getattr(self, n), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, n, a)


def required_gain_map(
    cell,
    *,
    delta: float,
    theta_lo: float,
    theta_hi: float = np.pi / 2,
    speed_ratio=(0.5, 2.0),
    kind: str = "gradient",
    goal_delta: float | None = None,
    n: int = 64,
    n_theta: int = 48,
) -> GainMap:
    r"""Required gain at each grid point of the cell (sampled over theta; an estimate).

    Parameters
    ----------
    cell : potnav.cell.Cell
    delta, theta_lo, theta_hi, speed_ratio, kind, goal_delta : keyword-only
        The domain, as :func:`gain_bound`.
    n : int, keyword-only
        Grid points per axis.
    n_theta : int, keyword-only
        Geometric samples of the orientation range.

    Returns
    -------
    GainMap

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> m = required_gain_map(cell, delta=0.1, theta_lo=0.2, n=8, n_theta=4)
    >>> m.K.shape, m.label
    ((8, 8), 'estimate')
    """
    delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta = _check_domain(cell, delta, theta_lo, theta_hi, speed_ratio,
                                                                      kind, goal_delta)
    lo_v, hi_v = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    xs = np.linspace(lo_v[0], hi_v[0], n)
    ys = np.linspace(lo_v[1], hi_v[1], n)
    q = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1).reshape(-1, 2)
    ok = omega_contains(cell, q, delta=delta, goal_delta=goal_delta)
    K = np.full(q.shape[0], np.nan)
    if np.any(ok):
        with np.errstate(all="ignore"):
            X, DX = cell.field_and_jacobian(q[ok], kind=kind)
            M = _frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1])
        M = tuple(np.broadcast_to(np.asarray(m, dtype=float), (ok.sum(),))[:, None] for m in M)
        th = np.geomspace(theta_lo, theta_hi, n_theta)[None, :] if theta_hi > theta_lo else np.array([[theta_lo]])
        c, sn = np.cos(th), np.sin(th)
        best = np.full(ok.sum(), -np.inf)
        for sigma in (1.0, -1.0):
            P, Q = _PQ(M, c, sn, c / sn, sigma)
            P, Q = np.broadcast_arrays(P, Q)
            val, _ = _quad_argmax(P.ravel(), Q.ravel(), s_lo, s_hi)
            best = np.maximum(best, val.reshape(P.shape).max(axis=1))
        K[ok] = np.where(np.isfinite(best), best, np.nan)  # -inf: no state (a zero of the field)
    return GainMap(xs, ys, K.reshape(n, n))
