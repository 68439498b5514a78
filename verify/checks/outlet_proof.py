r"""The interval proof of a hand-off (MATH §5): exit states of an outlet inside the target's braking savable set.

:func:`prove_outlet` encloses the field over sub-segments of the outlet in outward-rounded
interval arithmetic (:mod:`verify.interval`), bounds the exit directions by arcs and proves,
piece by piece, that the braking margin of every exit state is positive in the target cell;
pieces next to the exit vertices that cannot be proven are excluded and reported
(:class:`OutletProof`).  :mod:`verify.checks.handoff` samples the rest.  Notation as there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_real
from potnav.save import inlet_lines
from verify.interval.arithmetic import Interval
from verify.interval.gradient import GradInterval, mean_value
from verify.interval.field import field_pipeline_seeded

__all__ = ["ANGLE_ROUND", "COS_ROUND", "OutletProof", "field_parameters", "prove_outlet"]

#: Radians added on both sides of every enclosed arc: covers the rounding of ``atan2`` and of the
#: angle differences (a few ulps of pi, far below this).
ANGLE_ROUND = 1e-12
#: Subtracted from every float cosine minimum (libm ``cos`` is within an ulp of 1).
COS_ROUND = 1e-15


def _arc_min_cos(normal, lo, hi):
    r""":math:`\min_{\theta \in [lo, hi]} n^T(\cos\theta, \sin\theta)`.

    Unit normals ``n`` ``(L, 2)``, arc ends ``lo, hi`` ``(P, 1)``; returns ``(P, L)``.
    """
    phi = np.arctan2(normal[:, 1], normal[:, 0])[None, :]
    opposite = phi + np.pi
    k = np.ceil((lo - opposite) / (2 * np.pi))
    inside = opposite + 2 * np.pi * k <= hi
    ends = np.minimum(np.cos(lo - phi), np.cos(hi - phi))
    return np.where(inside, -1.0, ends)




def field_parameters(cell) -> dict:
    r"""Return the floats a cell's gradient field is evaluated from, for :mod:`verify.recheck`.

    The same the interval pipeline (:mod:`verify.interval.field`) and the float field use: ``center``
    :math:`q_x`, ``rotation`` ``[r00, r01, r10, r11]``, ``m`` (per supporting line :math:`n_i/d_i(q_x)`),
    ``g`` (:math:`\beta(q_x)^{1/N}`), ``epsilon``, ``E`` (:math:`(\cos\alpha_k, \sin\alpha_k)`) and
    ``k`` (:math:`V_b/\pi`); for the goal cell, instead of ``E`` and ``k``: ``c`` (:math:`\varphi(q_{goal})`,
    the Moebius potential's minimum), ``goal`` and ``goal_a`` (the shaping :math:`S`).

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell or the goal cell.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> F = field_parameters(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2))
    >>> F["center"], F["g"], F["m"][1]
    ([0.5, 0.5], 0.5, [-2.0, 0.0])
    """
    dm, pot = cell.diskmap, cell.disk_potential
    dc = np.asarray(dm.center_distances, dtype=float)
    out = {"center": np.asarray(dm.center, dtype=float).tolist(),
           "rotation": np.asarray(dm.rotation, dtype=float).ravel().tolist(),
           "m": (np.asarray(dm.normals) / dc[:, None]).tolist(), "g": math.exp(float(np.mean(np.log(dc)))),
           "epsilon": float(dm.epsilon)}
    if cell.is_goal:  # the goal cell: the Moebius potential's centre c = phi(goal) and the shaping
        return {**out, "c": np.asarray(pot.c, dtype=float).tolist(), "goal": np.asarray(cell.goal, dtype=float).tolist(),
                "goal_a": float(cell.goal_a)}
    return {**out, "E": [[math.cos(a), math.sin(a)] for a in (pot.alpha0, pot.alpha1)], "k": pot.V_b / math.pi}


def _segment_points(a, b, t: Interval) -> tuple[Interval, Interval]:
    r"""Enclosures of the real points :math:`a + t(b - a)` for every ``t`` of ``t`` ``(k,)``."""
    return tuple(t * (Interval.point(float(b[k])) - float(a[k])) + float(a[k]) for k in range(2))


def _piece_field(cell, a, b, t_lo, t_hi) -> tuple[Interval, Interval]:
    r"""Enclosures ``(X_0, X_1)`` ``(k,)`` of the gradient field over the outlet pieces :math:`P([t_{lo}, t_{hi}])`.

    The pieces are boxes in the coordinate ``t`` (:func:`verify.interval.field_pipeline_seeded`
    with :math:`x = a_0 + t(b_0 - a_0)`, :math:`y = a_1 + t(b_1 - a_1)`), in mean-value form
    about the piece's midpoint: the enclosure holds the exact-real field at every point of the
    real segment piece.
    """
    T = Interval(np.asarray(t_lo, dtype=float), np.asarray(t_hi, dtype=float))
    tm = np.clip(T.mid, T.lo, T.hi)
    zero = np.zeros_like(tm)
    W = Interval(zero, zero.copy())
    tv = GradInterval.variable(T, 0)
    xs, ys = (tv * (Interval.point(float(b[k])) - float(a[k])) + float(a[k]) for k in range(2))
    xm, ym = _segment_points(a, b, Interval.point(tm))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        (X, _), (Xm, _) = field_pipeline_seeded(cell, xs, ys, xm, ym, (T, W, tm, zero), kind="gradient")
        return tuple(mean_value(Xm[k], X[k], T, W, tm, zero) for k in range(2))


def _direction_arcs(X0: Interval, X1: Interval, *, slack: float) -> np.ndarray:
    r"""Arcs ``(k, 2)`` holding the direction of every vector of the rectangles :math:`[X_0]\times[X_1]`.

    A rectangle that does not meet 0 spans a cone of aperture below :math:`\pi` whose edges pass
    through corners, so the arc is spanned by the corner angles relative to the centre's
    direction; a rectangle that meets 0 (or is not finite) gets the whole circle.  Widened by
    :data:`ANGLE_ROUND` and ``slack``.
    """
    lo0, hi0, lo1, hi1 = X0.lo, X0.hi, X1.lo, X1.hi
    ok = np.isfinite(lo0) & np.isfinite(hi0) & np.isfinite(lo1) & np.isfinite(hi1)
    ok &= ~((lo0 <= 0) & (hi0 >= 0) & (lo1 <= 0) & (hi1 >= 0))
    with np.errstate(invalid="ignore"):
        phi = np.arctan2(0.5 * lo1 + 0.5 * hi1, 0.5 * lo0 + 0.5 * hi0)
        corner = np.arctan2(np.stack([lo1, lo1, hi1, hi1], -1), np.stack([lo0, hi0, lo0, hi0], -1))
        rel = np.mod(corner - phi[:, None] + np.pi, 2.0 * np.pi) - np.pi
    lo = np.where(ok, phi + np.min(rel, axis=-1) - ANGLE_ROUND, -2.0 * np.pi) - slack
    hi = np.where(ok, phi + np.max(rel, axis=-1) + ANGLE_ROUND, 2.0 * np.pi) + slack
    return np.stack([lo, hi], axis=-1)


def _line_distances_lo(target, a, b, t) -> np.ndarray:
    r"""Lower bounds ``(k, L)`` of :math:`d_l(P(t))` over the target's inlet lines (interval arithmetic)."""
    mask = inlet_lines(target)
    x, y = _segment_points(a, b, Interval.point(np.asarray(t, dtype=float)))
    rows = [(x * float(n[0]) + y * float(n[1]) - float(c)).lo
            for n, c in zip(np.asarray(target.normals)[mask].tolist(), np.asarray(target.offsets)[mask].tolist())]
    return np.stack(rows, axis=-1) if rows else np.zeros((np.size(t), 0))


def _piece_margins(target, a, b, t_lo, t_hi, arcs, *, U: float, V: float) -> np.ndarray:
    r"""Lower bounds ``(k,)`` of the braking margin in ``target`` over :math:`P([t_{lo}, t_{hi}])\times W\times[0, V]`.

    :math:`\min_l \big[\min(d_l(P(t_{lo})), d_l(P(t_{hi}))) + \frac{V^2}{2U}\min(0, \min_W n_l^Tw)\big]`
    (:func:`check_handoffs`, *Proof*), outward-rounded; ``+inf`` without inlet lines.
    """
    d = np.minimum(_line_distances_lo(target, a, b, t_lo), _line_distances_lo(target, a, b, t_hi))
    if d.shape[-1] == 0:
        return np.full(np.shape(t_lo), np.inf)
    normals = np.asarray(target.normals)[inlet_lines(target)]
    cos = np.minimum(0.0, _arc_min_cos(normals, arcs[:, :1], arcs[:, 1:]) - COS_ROUND)
    reach = Interval.point(V).square() / (2.0 * U)
    return np.min((Interval.point(d) + Interval.point(cos) * reach).lo, axis=-1)


@dataclass(frozen=True, eq=False)
class OutletProof:
    r"""The interval proof of one hand-off (:func:`prove_outlet`).

    The outlet is cut into pieces :math:`P([t_k, t_{k+1}])`; on each piece the field is
    enclosed, giving an arc ``W_k`` of directions, and the braking margin is bounded below
    over the piece :math:`\times W_k \times [0, V_{\max}]`.  The proof holds on the outlet minus
    the points within ``radius[0]`` of ``a`` and ``radius[1]`` of ``b`` (the ``excluded``
    neighbourhoods: the failed pieces at the ends, at most ``exclude_max`` of the outlet each).

    Attributes
    ----------
    edges : numpy.ndarray, shape (P + 1,)
        ``t`` of the ends of the pieces between the excluded neighbourhoods (contiguous).
    X : numpy.ndarray, shape (P, 4)
        Enclosure of the gradient field over each piece: ``X0 lo, X0 hi, X1 lo, X1 hi``.
    arcs : numpy.ndarray, shape (P, 2)
        The arc ``W_k`` (radians) holding the direction of every vector of that rectangle.
    margin : numpy.ndarray, shape (P,)
        Lower bound of the braking margin over piece, arc and speed (map units).
    t_excluded : tuple of float
        ``(t_a, t_b)``: the pieces in ``[0, t_a]`` and ``[t_b, 1]`` are excluded.
    radius : tuple of float
        ``(rho_a, rho_b)``: the excluded outlet points are those within these distances (map
        units, rounded up) of ``a`` and ``b``.
    proven : bool
        Every piece between the excluded neighbourhoods has ``margin >= -tol``.
    worst : float
        Smallest margin bound between the excluded neighbourhoods (``inf`` if there is no piece).
    n_pieces : int
        Pieces evaluated in all (the refinement included).
    """

    edges: np.ndarray
    X: np.ndarray
    arcs: np.ndarray
    margin: np.ndarray
    t_excluded: tuple
    radius: tuple
    proven: bool
    worst: float
    n_pieces: int

    def as_dict(self, a, b, *, U_max: float, V_max: float, tol: float, angle_slack: float) -> dict:
        """Plain data for a certificate: the set proven and what a re-checker needs to redo it.

        ``outlet`` (``a``, ``b``), ``excluded`` (per end: ``vertex``, ``radius``, ``t``), the claim's
        parameters (``U_max``, ``V_max``, ``tol``, ``angle_slack``), the pieces (``edges``), their field
        enclosures ``X`` (``X0 lo, X0 hi, X1 lo, X1 hi``) and margin bounds.  The arcs and the target's
        lines are not recorded: :mod:`verify.recheck` re-derives both (from ``X`` and the target's vertices).

        Parameters
        ----------
        a, b : array_like, shape (2,)
            End points of the outlet face, map units.
        U_max : float, keyword-only
            Acceleration limit of the claim, map units/s^2.
        V_max : float, keyword-only
            Speed limit of the claim, map units/s.
        tol : float, keyword-only
            Roundoff slack of the claim's inequalities, as given to the proof.
        angle_slack : float, keyword-only
            Angular slack of the claim, radians, as given to the proof.
        """
        ends = [np.asarray(a, dtype=float).tolist(), np.asarray(b, dtype=float).tolist()]
        t_ends = (self.t_excluded[0], 1.0 - self.t_excluded[1])
        return {"proven": self.proven, "outlet": ends,
                "excluded": [{"vertex": v, "radius": r, "t": t} for v, r, t in zip(ends, self.radius, t_ends)],
                "U_max": float(U_max), "V_max": float(V_max), "tol": float(tol), "angle_slack": float(angle_slack),
                "edges": self.edges.tolist(), "X": self.X.tolist(), "margin": self.margin.tolist(),
                "worst": self.worst, "pieces_evaluated": self.n_pieces}


def _bounds(cell, target, a, b, tl, th, *, U, V, slack, arc):
    """Field rectangles ``(X0, X1)``, arcs ``(k, 2)`` and margin bounds ``(k,)`` of the pieces ``[tl, th]``."""
    X0, X1 = _piece_field(cell, a, b, tl, th)
    arcs = _direction_arcs(X0, X1, slack=slack)
    if arc is not None:
        arcs = np.stack([np.minimum(arcs[:, 0], arc[0]), np.maximum(arcs[:, 1], arc[1])], axis=-1)
    return X0, X1, arcs, _piece_margins(target, a, b, tl, th, arcs, U=U, V=V)


def _excluded_ends(rows, limit) -> tuple[float, float]:
    """``(t_a, t_b)``: the farthest failed piece ends within ``limit`` of each end (``0``, ``1`` if none)."""
    bad = rows[:, -1] == 0
    ta = rows[bad & (rows[:, 1] <= limit), 1]
    tb = rows[bad & (1.0 - rows[:, 0] <= limit), 0]
    return (float(ta.max()) if ta.size else 0.0), (float(tb.min()) if tb.size else 1.0)


def _refine(cell, target, a, b, *, U, V, slack, arc, n_pieces, max_pieces, min_ratio, exclude_max, tol):
    """Adaptive bisection of the outlet: every piece ``(t_lo, t_hi, X(4), arc(2), margin, ok)`` sorted by ``t``.

    Pieces nearer an end than a failed piece within ``exclude_max`` of it are excluded anyway: they
    are dropped unevaluated (``margin`` nan, ``ok`` 0).
    """
    g = 2.0 ** -np.arange(math.ceil(math.log2(n_pieces)) + 1, 21)  # graded toward both ends (octaves)
    e = np.unique(np.concatenate([np.linspace(0.0, 1.0, n_pieces + 1), g, 1.0 - g]))
    tl, th = e[:-1], e[1:]
    out, evaluated, opts = [], 0, dict(U=U, V=V, slack=slack, arc=arc)
    while tl.size:
        evaluated += tl.size
        X0, X1, arcs, m = _bounds(cell, target, a, b, tl, th, **opts)
        ok = m >= -tol
        tm = 0.5 * tl + 0.5 * th
        near = np.minimum(tl, 1.0 - th)  # a piece at an end is bisected (toward the vertex), others not below min_ratio
        split = ~ok & (th - tl > 1e-12) & ((near == 0.0) | (th - tl > min_ratio * near))
        if evaluated + 2 * int(split.sum()) > max_pieces:
            split[:] = False
        out.append(np.column_stack([tl, th, X0.lo, X0.hi, X1.lo, X1.hi, arcs, m, ok])[~split])
        tl, th = np.concatenate([tl[split], tm[split]]), np.concatenate([tm[split], th[split]])
        ta, tb = _excluded_ends(np.concatenate(out), exclude_max)
        drop = (th <= ta) | (tl >= tb)
        if drop.any():
            nan = np.full(int(drop.sum()), np.nan)
            out.append(np.column_stack([tl[drop], th[drop]] + [nan] * 7 + [np.zeros_like(nan)]))
            tl, th = tl[~drop], th[~drop]
    rows = np.concatenate(out)
    return rows[np.argsort(rows[:, 0], kind="stable")], evaluated


def prove_outlet(cell, target, ab, *, U_max: float, V_max: float, angle_slack: float = 0.0, arc=None,
                 n_pieces: int = 16, max_pieces: int = 6000, min_ratio: float = 1.0 / 64,
                 exclude_max: float = 0.01, tol: float = 1e-9) -> OutletProof:
    r"""Prove the hand-off from ``cell`` into ``target`` over the outlet ``ab`` by interval enclosures.

    Start from ``n_pieces`` equal pieces, the end ones cut into octaves toward the vertices; a
    piece whose margin bound is below ``-tol`` is bisected while it is longer than ``min_ratio`` times its
    distance to the nearer end of the outlet (pieces at an end are bisected down to ``1e-12`` of
    the outlet: the excluded neighbourhoods shrink geometrically) and at most ``max_pieces``
    pieces are evaluated in all.  The failed
    pieces at each end, up to ``exclude_max`` of the outlet, are excluded; any other failed piece
    means the proof fails.

    Parameters
    ----------
    cell, target : potnav.cell.Cell
    ab : array_like, shape (2, 2)
        The outlet segment ``a, b``.
    U_max, V_max : float, keyword-only
    angle_slack : float, keyword-only
        Radians added on both sides of every enclosed arc.
    arc : tuple of float or None, keyword-only
        An arc ``(lo, hi)`` every piece's arc is widened to hold.
    n_pieces, max_pieces, min_ratio, exclude_max, tol : keyword-only
        See above; ``tol`` is the length slack of the margin.

    Returns
    -------
    OutletProof

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> src = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1)
    >>> dst = Cell.build([[1, 0], [2, 0], [2, 1], [1, 1]], goal=[1.5, 0.5])
    >>> p = prove_outlet(src, dst, [[1, 0], [1, 1]], U_max=10.0, V_max=1.0)
    >>> p.proven, all(0 < r < 0.01 for r in p.radius), bool(p.margin.min() >= -1e-9)
    (True, True, True)
    """
    a, b = (np.asarray(p, dtype=float) for p in np.asarray(ab, dtype=float))
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    rows, evaluated = _refine(cell, target, a, b, U=U, V=V, slack=float(angle_slack), arc=arc,
                              n_pieces=int(n_pieces), max_pieces=int(max_pieces), min_ratio=float(min_ratio),
                              exclude_max=float(exclude_max), tol=tol)
    t_a, t_b = _excluded_ends(rows, exclude_max)
    mid = rows[(rows[:, 0] >= t_a) & (rows[:, 1] <= t_b)]
    length = float(np.hypot(*(b - a)))
    radius = tuple(float(np.nextafter(np.nextafter(t * length, np.inf), np.inf)) for t in (t_a, 1.0 - t_b))
    proven = bool(len(mid)) and bool(mid[:, -1].all())
    edges = np.append(mid[:, 0], mid[-1, 1]) if len(mid) else np.zeros(0)
    return OutletProof(edges=edges, X=mid[:, 2:6], arcs=mid[:, 6:8], margin=mid[:, 8], t_excluded=(t_a, t_b),
                       radius=radius, proven=proven, worst=float(mid[:, 8].min()) if len(mid) else math.inf,
                       n_pieces=evaluated)
