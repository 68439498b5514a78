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
with every ``M`` at the end its coefficient's sign selects (:func:`value_bound`).  Every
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
import time
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from verify.gain.domain import (
    check_domain,
    domain_dict,
    domain_sectors,
    empty_domain_error,
    no_interval_reason,
    omega_contains,
)
from verify.gain import ratio
from verify.gain.ratio import (
    pq_coefficients,
    quad_argmax,
    ratio_at,
    reduced_frame,
    slope_bound,
    value_bound,
    velocity_at,
)
from verify.interval.arithmetic import GradInterval, Interval, mean_value, round_up, sin_cos, sin_cos_any
from verify.interval.field import field_pipeline_seeded
from verify.result import Status, plain

__all__ = ['gain_bound', 'GainBound', 'DEFAULT_MAX_BOXES']

#: Default work budget of :func:`gain_bound` (boxes evaluated).  On ``arena-merged.mesh``
#: (``--gain``'s default domain, unit field) the median cell needs 42,894 boxes, the next
#: worst 688,296 and the worst, cell 46, 2,089,538 (150 s CPU; ``K_min = 326``), so the budget
#: is about 5 times the worst; being counted in boxes, not seconds, no machine's speed or load
#: changes a status.
DEFAULT_MAX_BOXES = 10_000_000

logger = logging.getLogger(__name__)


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
        Recorded only (the search budget is ``max_boxes``, never time).
    worst_state : numpy.ndarray, shape (2, 2)
        ``[q, q_dot]`` of ``K_found``.
    rtol : float
        Requested relative gap.
    message : str
    cell : int or None
        Cell index, when known.
    extra : mapping
        Search statistics.
    max_boxes : int or None
        The work budget of the search (boxes), when known.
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
    max_boxes: int | None = None

    def __post_init__(self):
        """Validate and normalise the fields."""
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

    @classmethod
    def from_dict(cls, doc: dict) -> "GainBound":
        """Return the bound of :meth:`to_dict`'s plain data (non-finite numbers written as strings).

        Examples
        --------
        >>> g = GainBound(2.0, 1.9, "gradient", {"delta": 0.1}, "bb", "proven", 3, 0.5,
        ...               [[0.1, 0.2], [1.0, 0.0]], 0.05)
        >>> GainBound.from_dict(g.to_dict()).to_dict() == g.to_dict()
        True
        """
        w = doc["worst_state"]
        return cls(K_min=float(doc["K_min"]), K_found=float(doc["K_found"]), field=doc["field"],
                   domain=dict(doc["domain"]), method=doc["method"], status=doc["status"], boxes=int(doc["boxes"]),
                   seconds=float(doc["seconds"]), worst_state=np.array([w["q"], w["q_dot"]], dtype=float),
                   rtol=float(doc["rtol"]), message=doc.get("message", ""), cell=doc.get("cell"),
                   extra=doc.get("extra", {}), max_boxes=doc.get("max_boxes"))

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
                "max_boxes": self.max_boxes,
                "seconds": self.seconds,
                "worst_state": {"q": self.worst_state[0], "q_dot": self.worst_state[1]},
                "rtol": self.rtol,
                "message": self.message,
                "cell": self.cell,
                "extra": dict(self.extra),
            }
        )


def _iwhere(mask, a: Interval, b: Interval) -> Interval:
    return Interval(np.where(mask, a.lo, b.lo), np.where(mask, a.hi, b.hi))


class _Search:
    r"""Vectorized box bounds and midpoint samples for one cell.

    A box is ``(a_lo, a_hi, b_lo, b_hi, theta_lo, theta_hi, owner)``: Cartesian
    ``[x] x [y]`` for ``owner = -1``, else polar ``[r] x [phi]`` around sector ``owner``
    (:func:`domain_sectors`), so that no box reaches into an excluded ball.  Per box the field
    pipeline runs once (mean-value enclosures of the four frame entries ``M`` in the box's
    own coordinates); the box's orientation range is cut into ``n_sub`` geometric slices,
    each bounded in interval arithmetic, and the quadratic in ``s`` is maximized per slice.
    """

    def __init__(self, cell, kind, s_lo, s_hi, delta, n_sub, goal_delta=None, polar_factor=3.0, *, quad_max=None):
        self.cell, self.kind, self.s_lo, self.s_hi, self.delta = cell, kind, s_lo, s_hi, delta
        self.quad_max = ratio.quad_max if quad_max is None else quad_max
        self.goal_delta = goal_delta
        self.n_sub = int(n_sub)
        self.sectors = domain_sectors(cell, delta, goal_delta, polar_factor) if polar_factor > 1 else np.zeros((0, 6))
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
        """Return the initial cover: a Cartesian grid and a polar grid per sector, times the theta pieces ``gt``."""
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
            Mb = reduced_frame(*Xb, *Db[0], *Db[1], mb)
            Mm = reduced_frame(*Xm, *Dm[0], *Dm[1], mm)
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
        hw = np.maximum(round_up(tb - tm), round_up(tm - ta))  # >= max |theta - theta_m| on the slice
        hw = round_up(hw + round_up(np.abs(tm) * 2.0**-52))
        T = Interval(ta, tb)
        M_ee, M_ep, M_pe, M_pp = (Interval(m.lo[:, None], m.hi[:, None]) for m in M)
        ub = np.full(xl.shape, -np.inf)
        tscore = np.zeros(xl.shape)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            snm, cm = sin_cos(Interval.point(tm))
            sn, c = sin_cos(T)
            inv_sn2 = sn.square().recip()
            for sigma in (1.0, -1.0):
                F = value_bound((M_ee, M_ep, M_pe, M_pp), cm, snm, sigma, self.s_lo, self.s_hi,
                                quad_max=self.quad_max)
                D = slope_bound((M_ee, M_ep, M_pe, M_pp), c, sn, inv_sn2, sigma, self.s_lo, self.s_hi)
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
            M = reduced_frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1])
        M = [np.broadcast_to(np.asarray(m, dtype=float), owner.shape)[:, None] for m in M]
        theta = self._slices(tl[owner], th[owner])[:, :: max(1, self.n_sub // 4)]
        c, sn = np.cos(theta), np.sin(theta)
        n = theta.shape[1]
        vbest = np.full(owner.shape, -np.inf)
        vstate = np.zeros((owner.size, 3))
        rr = np.arange(owner.size)
        for sigma in (1.0, -1.0):
            P, Q = pq_coefficients(M, c, sn, c / sn, sigma)
            P, Q = np.broadcast_arrays(P, Q)
            val, sv = quad_argmax(P.ravel(), Q.ravel(), self.s_lo, self.s_hi)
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
    max_boxes: int = DEFAULT_MAX_BOXES,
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
    quad_max=None,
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
        Work budget: boxes evaluated (the search stops at the first iteration that starts
        with at least this many, status ``unknown``).  Counted in work, never in seconds, so
        the same inputs give the same status and bytes on any machine; the time is only
        recorded (``seconds``).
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
    quad_max : callable or None, keyword-only
        ``quad_max(P, Q, s_lo, s_hi)``, the upper bound of :math:`Ps + Qs^2` on ``[s_lo, s_hi]``
        in the box bound (default :func:`verify.gain.ratio.quad_max`).  An injection point for
        tests: with a wrong one the falsifier finds ``K_found > K_min`` and the status is ``failed``.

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
    delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta = check_domain(cell, delta, theta_lo, theta_hi, speed_ratio,
                                                                      kind, goal_delta)
    rtol = as_real(rtol, name="rtol", positive=True)
    atol = as_real(atol, name="atol")
    no_interval = no_interval_reason(cell, kind)
    if no_interval:  # no sound bound: say so, and still run the falsifier
        max_boxes = 0
    search = _Search(cell, kind, s_lo, s_hi, delta, theta_slices, goal_delta, polar_factor, quad_max=quad_max)
    lo_v = cell.vertices.min(axis=0)
    hi_v = cell.vertices.max(axis=0)
    if theta_hi > theta_lo:
        gt = np.geomspace(theta_lo, theta_hi, theta_grid + 1)
        gt[0], gt[-1] = theta_lo, theta_hi
    else:
        gt = np.array([theta_lo, theta_hi])
    boxes = search.initial(grid, gt)
    if boxes.shape[0] == 0:
        raise empty_domain_error(delta, goal_delta)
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
        if n_eval >= max_boxes:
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
        raise empty_domain_error(delta, goal_delta)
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
    worst = np.stack([q_w, velocity_at(X_w, th_w, s_w, sg_w)])
    msg = f"K_min={K_min:.6g} (sound bound), K_found={K_found:.6g}"
    if K_found > K_min + consistency_rtol * abs(K_min) + atol:
        status = "failed"
        msg = f"falsifier value {K_found:.17g} exceeds the certified bound {K_min:.17g}: certificate wrong"
    elif status == "proven":
        msg += f", gap closed to rtol={rtol}"
    elif no_interval:
        msg = f"no sound bound (K_min = inf): {no_interval}; falsifier K_found={K_found:.6g}"
    else:
        msg += f", budget of {max_boxes} boxes exhausted ({n_eval} evaluated): K_min is the best bound so far"
    seconds = time.perf_counter() - t0
    logger.info("cell %s %s: %s", cell_index, kind, msg)
    return GainBound(
        K_min=float(K_min),
        K_found=float(K_found),
        field=kind,
        domain=domain_dict(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta),
        method="branch and bound on (q, theta) boxes, mean-value interval enclosures with outward "
        "rounding, exact maximization over speed ratio and sign; falsifier L-BFGS-B on symbolic A/B",
        status=status,
        boxes=int(n_eval),
        seconds=float(seconds),
        worst_state=worst,
        rtol=rtol,
        message=msg,
        cell=cell_index,
        max_boxes=int(max_boxes),
        extra={"iterations": iters, "splits_x_y_theta": split_counts.tolist(), "bb_seconds": bb_seconds, "best_sample": best_val,
               "worst_theta": th_w, "worst_s": s_w, "worst_sigma": sg_w},
    )


