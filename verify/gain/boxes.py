r"""The boxes of the gain search: the initial cover of ``Omega``, sound bounds of A/B on boxes, samples.

Notation and the soundness statement as in :mod:`verify.gain.bound`, whose docstring holds the
table and the notes.  A box is a row ``(a_lo, a_hi, b_lo, b_hi, theta_lo, theta_hi, owner)``
(:class:`BoxSearch`).
"""

from __future__ import annotations

import numpy as np

from potnav.errors import InputError
from verify.gain import ratio
from verify.gain.domain import domain_sectors, omega_contains
from verify.gain.ratio import pq_coefficients, quad_argmax, reduced_frame, slope_bound, value_bound
from verify.interval.arithmetic import Interval, round_up, sin_cos, sin_cos_any
from verify.interval.gradient import GradInterval, mean_value
from verify.interval.bnb import SPLIT, decode_tree, tree_from_dict
from verify.interval.field import field_pipeline_seeded

#: Tree code of a box dropped as provably outside ``Omega`` (:meth:`BoxSearch.meets_omega`); a
#: split along x, y, theta is ``SPLIT + 0, 1, 2`` (:mod:`verify.interval.bnb`).
OUTSIDE = 1

__all__ = ["BoxSearch", "OUTSIDE", "halve", "decode_boxes"]


def _iwhere(mask, a: Interval, b: Interval) -> Interval:
    return Interval(np.where(mask, a.lo, b.lo), np.where(mask, a.hi, b.hi))


class BoxSearch:
    r"""Vectorized box bounds and midpoint samples for one cell.

    A box is ``(a_lo, a_hi, b_lo, b_hi, theta_lo, theta_hi, owner)``: Cartesian
    ``[x] x [y]`` for ``owner = -1``, else polar ``[r] x [phi]`` around sector ``owner``
    (:func:`domain_sectors`), so that no box reaches into an excluded ball.  Per box the field
    pipeline runs once (mean-value enclosures of the four frame entries ``M`` in the box's
    own coordinates); the box's orientation range is cut into ``n_sub`` geometric slices,
    each bounded in interval arithmetic, and the quadratic in ``s`` is maximized per slice.

    Parameters
    ----------
    cell : potnav.cell.Cell
    kind : {"gradient", "unit", "speed"}
    s_lo, s_hi : float
        Speed-ratio range.
    delta : float
        Radius of the excluded vertex balls.
    n_sub : int
        Orientation slices per box.
    goal_delta : float or None
        Goal cell: radius of the excluded goal ball.
    polar_factor : float
        Polar boxes within ``polar_factor`` radii of each excluded ball (``<= 1``: none).
    quad_max : callable or None, keyword-only
        Upper bound of :math:`Ps + Qs^2` (default :func:`verify.gain.ratio.quad_max`).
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
        """Return the initial cover: a Cartesian grid and a polar grid per sector, times the theta pieces ``gt``.

        Parameters
        ----------
        grid : int
            Cartesian ``grid x grid`` cover of the bounding box.
        gt : numpy.ndarray, shape (t + 1,)
            Edges of the orientation pieces.
        """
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
        """Conservative: False only for boxes provably outside ``Omega`` or covered by a sector.

        Parameters
        ----------
        boxes : numpy.ndarray, shape (k, 7)
        """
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
        """Mean-value enclosures of ``(M_ee, M_ep, M_pe, M_pp)`` and ``sum |dM/du_a|``, ``(k, 2)``.

        Parameters
        ----------
        boxes : numpy.ndarray, shape (k, 7)
        """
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

        Parameters
        ----------
        xl, xh, yl, yh, tl, th : numpy.ndarray, shape (k,)
            The box columns (``a`` and ``b`` ranges, orientation range).
        owner : numpy.ndarray or None, shape (k,)
            ``-1`` (Cartesian) or the sector of a polar box; default all Cartesian.
        """
        owner = np.full(xl.shape, -1.0) if owner is None else np.asarray(owner, dtype=float)
        boxes = np.stack([xl, xh, yl, yh, tl, th, owner], axis=-1)
        M, dsum = self.frame_enclosure(boxes)
        # one row of slices when every box has the same orientation range (the usual case): it broadcasts
        one = tl.size > 0 and bool(np.all(tl == tl[0]) and np.all(th == th[0]))
        edges = self._slices(tl[:1], th[:1]) if one else self._slices(tl, th)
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

        Parameters
        ----------
        xl, xh, yl, yh, tl, th : numpy.ndarray, shape (k,)
            The box columns (``a`` and ``b`` ranges, orientation range).
        owner : numpy.ndarray or None, shape (k,)
            ``-1`` (Cartesian) or the sector of a polar box; default all Cartesian.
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


def halve(parent: np.ndarray, dim: np.ndarray) -> np.ndarray:
    r"""Return both halves of each box, child-major: along ``a`` or ``b`` at the midpoint, along theta geometrically.

    Parameters
    ----------
    parent : numpy.ndarray, shape (m, 7)
        Boxes (:class:`BoxSearch`).
    dim : numpy.ndarray of int, shape (m,)
        0, 1, 2: split along ``a``, ``b`` or theta (at :math:`\sqrt{\vartheta_{lo}\vartheta_{hi}}`,
        as :math:`A/B \sim 1/\vartheta`).

    Returns
    -------
    numpy.ndarray, shape (2m, 7)
        The lower halves, then the upper ones.
    """
    idx = np.arange(parent.shape[0])
    mids = np.stack([0.5 * (parent[:, 0] + parent[:, 1]), 0.5 * (parent[:, 2] + parent[:, 3]),
                     np.sqrt(parent[:, 4] * parent[:, 5])], axis=1)[idx, dim]
    a, b = parent.copy(), parent.copy()
    a[idx, 2 * dim + 1] = mids
    b[idx, 2 * dim] = mids
    return np.concatenate([a, b])


def decode_boxes(tree: dict) -> dict:
    """Decode the bisection tree recorded in a gain bound's evidence (``GainBound.to_dict()["tree"]``).

    Every node of the tree is a box the search evaluated; the roots are its initial cover.
    The leaves cover every point of ``Omega`` that no ``outside`` box drops, so ``K_min`` is
    at least every leaf's bound: re-evaluate them with :meth:`BoxSearch.bound` (and check
    ``outside`` with :meth:`BoxSearch.meets_omega`) to confirm the certificate.

    Parameters
    ----------
    tree : dict
        :func:`verify.interval.bnb.tree_to_dict` plain data.

    Returns
    -------
    dict
        ``leaves`` ``(n, 7)`` (bounded, never split), ``outside`` ``(m, 7)`` (dropped as
        outside ``Omega``) and ``nodes`` (every box, breadth-first) with their ``codes``.

    Raises
    ------
    ValueError
        A malformed tree.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> from verify.gain.bound import gain_bound
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> g = gain_bound(cell, delta=0.3, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.2), rtol=0.2,
    ...                falsifier_starts=2)
    >>> d = decode_boxes(g.to_dict()["tree"])
    >>> search = BoxSearch(cell, "gradient", 0.8, 1.2, 0.3, 16)
    >>> ub, _ = search.bound(*d["leaves"].T)
    >>> bool(ub.max() == g.K_min), bool(np.all(~search.meets_omega(d["outside"])))
    (True, True)
    """
    t = tree_from_dict(tree)
    if t.roots.ndim != 2 or t.roots.shape[1] != 7 or t.fanout not in (0, 2):
        raise ValueError(f"not a gain tree: roots {t.roots.shape}, fanout {t.fanout}")
    bad = (t.codes > OUTSIDE) & ((t.codes < SPLIT) | (t.codes > SPLIT + 2))
    if np.any(bad):
        raise ValueError(f"unknown node codes {sorted(set(t.codes[bad].tolist()))}")
    nodes, codes = decode_tree(t, lambda boxes, c: halve(boxes, c.astype(np.int64) - SPLIT))
    return {"leaves": nodes[codes == 0], "outside": nodes[codes == OUTSIDE], "nodes": nodes, "codes": codes}
