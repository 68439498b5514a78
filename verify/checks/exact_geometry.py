r"""Exact geometric predicates on float input (orientation, convexity, partitions, shared segments).

Every float is an exact binary rational, so the geometry of the input is
decided *exactly*: points are scaled by a common power of two to Python
integers (:func:`exact_ints`), and signs, areas and collinearity are integer
arithmetic.  Hot paths run a float filter first and only the cases it cannot
decide go to integers (a classic robust-predicate filter):

* orientation ``sign((a - c) x (b - c))``: the float determinant decides when
  ``|det| > (3 + 16 eps) eps (|detleft| + |detright|)`` (Shewchuk 1997,
  ``ccwerrboundA``, ``eps = 2**-53``) and no product underflowed; a product
  with a factor exactly 0 is exact (a float difference is 0 only when its
  operands are equal);
* edges of two cells that are the same segment bit for bit cancel without
  arithmetic (identical floats are identical rationals).

Partition theorem (used by :func:`partition_residual`)
-----------------------------------------------------
Let every cell ``C_k`` be a convex polygon turning once counter-clockwise
(every turn ``>= 0``, collinear allowed, no spike, total turning ``2 pi``), so
its boundary chain ``dC_k`` has winding number 1 inside ``C_k`` and 0
outside.  Let ``dF`` be the boundary chain of the free space (outer rings
counter-clockwise, holes clockwise): winding 1 in ``F``, 0 outside.  Winding
numbers are linear in the chain, so if the 1-chains agree exactly,
``sum_k dC_k == dF`` (every piece of every cell edge is cancelled by an
opposite piece of another cell edge or by the same piece of the boundary),
then ``sum_k 1[x in C_k] == 1[x in F]`` for every ``x`` off the edges.
Hence the cells cover ``F`` (no point of ``F`` is in no cell), lie in ``F``,
and no two interiors meet (an open overlap would hold points off the edges
counted twice): an exact partition.  The exact area identity
``sum_k area(C_k) == area(F)`` follows and is checked too.

Notation
--------
==========  ====================================================
``X, Y``    integer coordinates: ``x * 2**k`` exactly
``chain``   directed segments ``p -> q`` with a cell or ring owner
``t``       integer position along a line (``-b X + a Y``)
==========  ====================================================
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = [
    "exact_ints",
    "orient_sign",
    "convexity_defects_exact",
    "twice_area_exact",
    "oriented_rings",
    "partition_residual",
    "Piece",
    "shared_lengths",
    "face_contacts",
    "point_location",
    "convex_overlap",
]

_EPS = 2.0 ** -53
_CCW_ERRBOUND = (3.0 + 16.0 * _EPS) * _EPS
_NORMAL_MIN = 2.0 ** -1022


def _den_exp(values: np.ndarray):
    """``(odd, e)`` with ``values == odd * 2**-e`` (``odd`` int64, odd or 0)."""
    m, ex = np.frexp(values)
    mant = np.ldexp(m, 53).astype(np.int64)  # exact: |m| < 1
    low = mant & -mant
    tz = np.where(mant == 0, 0, np.frexp(low.astype(np.float64))[1] - 1)
    odd = np.where(mant == 0, 0, mant >> tz)
    e = np.where(mant == 0, -(1 << 20), 53 - ex - tz)
    return odd, e


def _ints_and_scale(arrays) -> tuple[tuple[np.ndarray, ...], int]:
    """``exact_ints`` and its exponent ``k``."""
    arrs = [np.asarray(a, dtype=np.float64) for a in arrays]
    flat = np.concatenate([a.ravel() for a in arrs]) if arrs else np.zeros(0)
    if not np.all(np.isfinite(flat)):
        raise ValueError("exact_ints needs finite values")
    odd, e = _den_exp(flat + 0.0)
    k = max(0, int(e.max())) if len(flat) else 0
    ints = odd.astype(object) << np.where(odd == 0, 0, k - e).astype(object)
    out, start = [], 0
    for a in arrs:
        out.append(ints[start:start + a.size].reshape(a.shape))
        start += a.size
    return tuple(out), k


def exact_ints(arrays) -> tuple[np.ndarray, ...]:
    r"""Return the arrays scaled by one common power of two to exact Python integers.

    Parameters
    ----------
    arrays : sequence of array_like of float
        The arrays (a tuple or list; one array is ``(a,)``), finite values, any shapes.

    Returns
    -------
    tuple of ndarray (object dtype, same shapes)
        ``x * 2**k`` as Python ``int`` for the smallest ``k >= 0`` making all integral.

    Examples
    --------
    >>> a, b = exact_ints(([0.5, 3.0], [0.25]))
    >>> a.tolist(), b.tolist()
    ([2, 12], [1])
    """
    if isinstance(arrays, np.ndarray):
        raise ValueError("exact_ints takes a sequence of arrays: (a,) for one array")
    return _ints_and_scale(arrays)[0]


def _exact_orient(a, b, c) -> np.ndarray:
    A, B, C = exact_ints((a, b, c))
    det = (A[..., 0] - C[..., 0]) * (B[..., 1] - C[..., 1]) - (A[..., 1] - C[..., 1]) * (B[..., 0] - C[..., 0])
    return np.sign(det).astype(np.int8)


def orient_sign(a, b, c) -> np.ndarray:
    r"""Exact sign of the turn ``a -> b -> c``: +1 left, 0 collinear, -1 right.

    Parameters
    ----------
    a, b, c : array_like (..., 2)
        Float points (broadcast together).

    Returns
    -------
    ndarray (...,) int8

    Examples
    --------
    >>> orient_sign([0, 0], [1, 0], [[2, 0], [2, 1e-300], [0.1 + 0.2, 0.0]]).tolist()
    [0, 1, 0]
    >>> orient_sign([0.1, 0.3], [0.39, 1.17], [0.2, 0.6]).item()  # the float determinant is 0.0
    1
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (a, b, c)))
    shape = a.shape[:-1]
    a, b, c = (x.reshape(-1, 2) for x in (a, b, c))
    acx, acy = a[..., 0] - c[..., 0], a[..., 1] - c[..., 1]
    bcx, bcy = b[..., 0] - c[..., 0], b[..., 1] - c[..., 1]
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        dl, dr = acx * bcy, acy * bcx
        det = dl - dr
        dsum = np.abs(dl) + np.abs(dr)
    exact_l = (acx == 0) | (bcy == 0) | (np.abs(dl) >= _NORMAL_MIN)
    exact_r = (acy == 0) | (bcx == 0) | (np.abs(dr) >= _NORMAL_MIN)
    safe = exact_l & exact_r & np.isfinite(dsum) & np.isfinite(det)
    decided = safe & ((np.abs(det) > _CCW_ERRBOUND * dsum) | (dsum == 0))
    out = np.sign(np.where(decided, det, 0.0)).astype(np.int8)
    idx = np.flatnonzero(~decided)
    if len(idx):
        out[idx] = _exact_orient(a[idx], b[idx], c[idx])
    return out.reshape(shape)


def _ring_arrays(cells):
    """Concatenated vertices, their successors and predecessors, and the owning cell."""
    v = np.concatenate([np.asarray(c, dtype=np.float64) for c in cells])
    n = np.array([len(c) for c in cells])
    start = np.repeat(np.cumsum(n) - n, n)
    local = np.arange(len(v)) - start
    nxt = start + (local + 1) % np.repeat(n, n)
    prv = start + (local - 1) % np.repeat(n, n)
    return v, nxt, prv, np.repeat(np.arange(len(cells)), n), local


def convexity_defects_exact(cells) -> list[dict]:
    r"""Cells that are not convex, counter-clockwise polygons turning exactly once.

    A vertex fails if it turns right (reflex), is a spike (collinear and
    reversing) or repeats its successor; a cell fails if its edge directions
    turn around more or less than once (a doubly wound star, a clockwise
    cell).  Collinear vertices are allowed.

    Parameters
    ----------
    cells : sequence of array_like (n_i, 2)

    Returns
    -------
    list of dict
        ``{"cell", "vertex", "reason"}`` (``vertex`` is ``None`` for the winding).

    Examples
    --------
    >>> dart = [[0, 0], [2, 0], [1, 1e-300], [1, 1]]
    >>> convexity_defects_exact([[[0, 0], [1, 0], [1, 1]], dart])
    [{'cell': 1, 'vertex': 2, 'reason': 'reflex vertex (turns right)'}]
    """
    if not len(cells):
        return []
    v, nxt, prv, owner, local = _ring_arrays(cells)
    e = v[nxt] - v  # edge leaving each vertex; signs of float differences are exact
    turn = orient_sign(v[prv], v, v[nxt])
    zero_edge = np.all(v[nxt] == v, axis=1)
    coll = np.flatnonzero((turn == 0) & ~zero_edge & ~zero_edge[prv])
    back = np.zeros(len(v), bool)
    if len(coll):
        (P, V, N) = exact_ints((v[prv[coll]], v[coll], v[nxt[coll]]))
        dot = ((V[:, 0] - P[:, 0]) * (N[:, 0] - V[:, 0]) + (V[:, 1] - P[:, 1]) * (N[:, 1] - V[:, 1]))
        back[coll] = np.array([d <= 0 for d in dot.tolist()], bool)
    bad = {}
    for i in np.flatnonzero(zero_edge):
        bad.setdefault(int(owner[i]), (int(local[i]), "repeated vertex (zero-length edge)"))
    for i in np.flatnonzero(turn < 0):
        bad.setdefault(int(owner[i]), (int(local[i]), "reflex vertex (turns right)"))
    for i in np.flatnonzero(back):
        bad.setdefault(int(owner[i]), (int(local[i]), "spike (collinear, reversing)"))
    half = (e[:, 1] > 0) | ((e[:, 1] == 0) & (e[:, 0] > 0))  # direction angle in [0, pi)
    wraps = np.bincount(owner, weights=(~half & half[nxt]).astype(float), minlength=len(cells))
    for k in np.flatnonzero(wraps != 1):
        bad.setdefault(int(k), (None, f"edges turn around {int(wraps[k])} times (clockwise or not simple)"))
    return [{"cell": k, "vertex": vx, "reason": r} for k, (vx, r) in sorted(bad.items())]


def twice_area_exact(rings) -> list:
    r"""Twice the signed areas of rings as exact ``Fraction``\ s (shoelace on exact integers).

    Parameters
    ----------
    rings : sequence of array_like (n_i, 2)

    Returns
    -------
    list of fractions.Fraction

    Examples
    --------
    >>> twice_area_exact([[[0, 0], [0.1, 0], [0.1, 0.1]]])[0] == Fraction(0.1) ** 2
    True
    >>> [float(a) for a in twice_area_exact([[[0, 0], [2, 0], [2, 1]], [[0, 0], [0, 1], [1, 0]]])]
    [2.0, -1.0]
    """
    if not len(rings):
        return []
    v, nxt, _, owner, _ = _ring_arrays(rings)
    (V, W), k = _ints_and_scale((v, v[nxt]))
    cross = V[:, 0] * W[:, 1] - W[:, 0] * V[:, 1]
    sums = [0] * len(rings)
    for i, c in zip(owner.tolist(), cross.tolist()):
        sums[i] += c
    return [Fraction(s, 1 << (2 * k)) for s in sums]


def oriented_rings(polygons) -> list[tuple[np.ndarray, int]]:
    r"""Return the rings of shapely polygons, outer counter-clockwise and holes clockwise (exactly).

    Parameters
    ----------
    polygons : sequence of shapely.Polygon
        The polygons (e.g. the free space's parts).

    Returns
    -------
    list of (ndarray (n, 2), int)
        Each ring without its closing vertex, with the index of its polygon.
    """
    rings, owner, want = [], [], []
    for k, poly in enumerate(polygons):
        for j, ring in enumerate([poly.exterior, *poly.interiors]):
            rings.append(np.asarray(ring.coords, dtype=np.float64)[:-1])
            owner.append(k)
            want.append(1 if j == 0 else -1)
    areas = twice_area_exact(rings)
    return [(r if (a > 0) == (w > 0) else r[::-1].copy(), k) for r, a, w, k in zip(rings, areas, want, owner)]


@dataclass(frozen=True)
class Piece:
    r"""A piece of a line where the edge chain does not cancel.

    Attributes
    ----------
    segment : ((x, y), (x, y))
        Endpoints (input floats).
    multiplicity : int
        Net count of cell edges minus boundary along ``segment``'s direction.
    cells : tuple of int
        Cells with an edge covering the piece.
    on_boundary : bool
        Whether a free-space boundary segment covers it.
    """

    segment: tuple
    multiplicity: int
    cells: tuple
    on_boundary: bool

    def to_dict(self) -> dict:
        """Plain data."""
        return {"segment": [list(p) for p in self.segment], "multiplicity": self.multiplicity,
                "cells": list(self.cells), "on_boundary": self.on_boundary}


def _cancel_identical(p, q, owner):
    """Drop zero-length segments and opposite pairs that are the same floats; the rest's indices."""
    keep = ~np.all(p == q, axis=1)
    swap = (p[:, 0] > q[:, 0]) | ((p[:, 0] == q[:, 0]) & (p[:, 1] > q[:, 1]))
    lo, hi = np.where(swap[:, None], q, p), np.where(swap[:, None], p, q)
    key = np.concatenate([lo, hi], axis=1) + 0.0  # -0.0 -> 0.0
    idx = np.flatnonzero(keep)
    if not len(idx):
        return idx
    _, inv = np.unique(key[idx], axis=0, return_inverse=True)
    net = np.bincount(inv.ravel(), weights=np.where(swap[idx], -1.0, 1.0))
    return idx[net[inv.ravel()] != 0]


def _line_groups(p, q):
    """Per segment: its exact line key and integer positions ``t0 < t1`` with the direction sign."""
    P, Q = exact_ints((p, q))
    groups: dict = {}
    for k, (x1, y1, x2, y2) in enumerate(zip(P[:, 0].tolist(), P[:, 1].tolist(), Q[:, 0].tolist(),
                                              Q[:, 1].tolist())):
        a, b = y2 - y1, x1 - x2
        g = math.gcd(a, b)
        a, b = a // g, b // g
        if a < 0 or (a == 0 and b < 0):
            a, b = -a, -b
        t1, t2 = -b * x1 + a * y1, -b * x2 + a * y2
        groups.setdefault((a, b, a * x1 + b * y1), []).append((min(t1, t2), max(t1, t2), 1 if t2 > t1 else -1, k,
                                                               t1, t2))
    return groups


def partition_residual(cells, rings, *, max_pieces: int | None = None) -> tuple[list[Piece], int]:
    r"""Where the cells' edge chain differs from the free-space boundary chain (exactly).

    Parameters
    ----------
    cells : sequence of array_like (n_i, 2)
        Counter-clockwise cells.
    rings : sequence of array_like (m_j, 2)
        The free-space rings, outer counter-clockwise and holes clockwise
        (:func:`oriented_rings`), without closing vertices.
    max_pieces : int, optional, keyword-only
        Keep at most this many pieces (the count is still complete).

    Returns
    -------
    pieces : list of Piece
        Empty exactly when ``sum_k dC_k == dF`` (see the module's partition theorem).
    count : int
        Number of non-cancelling pieces.

    Examples
    --------
    >>> sq = [[0, 0], [2, 0], [2, 1], [0, 1]]
    >>> halves = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    >>> partition_residual(halves, [sq])
    ([], 0)
    >>> pieces, n = partition_residual(halves[:1], [sq])
    >>> n, sorted((p.cells, p.on_boundary) for p in pieces)
    (4, [((), True), ((), True), ((), True), ((0,), False)])
    """
    segs = [np.asarray(c, dtype=np.float64) for c in cells] + [np.asarray(r, dtype=np.float64)[::-1] for r in rings]
    if not segs:
        return [], 0
    v, nxt, _, owner, _ = _ring_arrays(segs)
    ncell = len(cells)
    p, q = v, v[nxt]
    rest = _cancel_identical(p, q, owner)
    if not len(rest):
        return [], 0
    pieces, count = [], 0
    for segs_on_line in _line_groups(p[rest], q[rest]).values():
        events: dict = {}
        point = {}
        for lo, hi, sgn, k, t1, t2 in segs_on_line:
            events[lo] = events.get(lo, 0) + sgn
            events[hi] = events.get(hi, 0) - sgn
            point[t1], point[t2] = tuple(p[rest[k]].tolist()), tuple(q[rest[k]].tolist())
        ts = sorted(events)
        run = 0
        for t0, t1 in itertools.pairwise(ts):
            run += events[t0]
            if run == 0:
                continue
            count += 1
            if max_pieces is not None and len(pieces) >= max_pieces:
                continue
            cover = [int(owner[rest[k]]) for lo, hi, _, k, _, _ in segs_on_line if lo <= t0 and hi >= t1]
            pieces.append(Piece((point[t0], point[t1]), int(run), tuple(sorted({c for c in cover if c < ncell})),
                                any(c >= ncell for c in cover)))
    return pieces, count


def _edge_pairs(cells, pairs):
    """For pairs ``(i, j)``: every (edge of i, edge of j): pair index, face of i, endpoints ``a, b, c, d``."""
    v, nxt, _, _, _ = _ring_arrays(cells)
    n = np.array([len(c) for c in cells])
    off = np.cumsum(n) - n
    pr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    ni, nj = n[pr[:, 0]], n[pr[:, 1]]
    counts = ni * nj
    row_pair = np.repeat(np.arange(len(pr)), counts)
    r = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    fi, fj = r // nj[row_pair], r % nj[row_pair]
    gi, gj = off[pr[row_pair, 0]] + fi, off[pr[row_pair, 1]] + fj
    return row_pair, fi, v[gi], v[nxt[gi]], v[gj], v[nxt[gj]]


def _covered(lo, hi, start, end) -> bool:
    """Whether the intervals ``[lo_k, hi_k]`` cover ``[start, end]``."""
    reach = start
    for a, b in sorted(zip(lo, hi)):
        if a > reach:
            return False
        reach = max(reach, b)
    return reach >= end


def _collinear_overlaps(a, b, c, d):
    """Rows where segment ``c d`` lies on the line of ``a b`` and overlaps it with positive length.

    Returns the rows and, per row, the position of ``a``, ``b`` along the longer coordinate
    of ``a b``, the sorted ends ``elo, ehi`` of ``a b`` and of the overlap ``lo, hi``.
    """
    live = ~np.all(a == b, axis=1) & ~np.all(c == d, axis=1)
    axis = (np.abs(b[:, 1] - a[:, 1]) > np.abs(b[:, 0] - a[:, 0])).astype(np.int64)  # the longer coordinate
    rows = np.arange(len(a))
    au, bu, cu, du = (x[rows, axis] for x in (a, b, c, d))
    elo, ehi = np.minimum(au, bu), np.maximum(au, bu)
    lo, hi = np.maximum(elo, np.minimum(cu, du)), np.minimum(ehi, np.maximum(cu, du))
    cand = np.flatnonzero(live & (hi > lo))
    coll = cand[(orient_sign(a[cand], b[cand], c[cand]) == 0) & (orient_sign(a[cand], b[cand], d[cand]) == 0)]
    return coll, au, bu, elo, ehi, lo, hi


def face_contacts(cells) -> tuple[np.ndarray, np.ndarray]:
    r"""Pairs of cells whose edges share a segment of positive length (exact), with its length.

    Edges that are the same floats in opposite cells pair up by hashing; only
    the edges left over (T-junctions, partial contacts) are compared, by
    bounding boxes and then exactly (:func:`orient_sign`).  On a partition
    (no overlapping cells) this finds every contact.

    Parameters
    ----------
    cells : sequence of array_like (n_i, 2)

    Returns
    -------
    pairs : ndarray (m, 2) int
        ``i < j``, sorted.
    length : ndarray (m,)
        Shared length (float).

    Examples
    --------
    >>> a, b = [[0, 0], [2, 0], [2, 1], [0, 1]], [[0, 1], [1, 1], [1, 2], [0, 2]]
    >>> c = [[2, 0], [3, 0], [3, 1], [2, 1]]
    >>> p, L = face_contacts([a, b, c])
    >>> p.tolist(), L.tolist()
    ([[0, 1], [0, 2]], [1.0, 1.0])
    """
    import shapely

    v, nxt, _, owner, _ = _ring_arrays(cells)
    p, q = v, v[nxt]
    swap = (p[:, 0] > q[:, 0]) | ((p[:, 0] == q[:, 0]) & (p[:, 1] > q[:, 1]))
    key = np.concatenate([np.where(swap[:, None], q, p), np.where(swap[:, None], p, q)], axis=1) + 0.0
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    same = inv[order][1:] == inv[order][:-1]
    i, j = owner[order][:-1][same], owner[order][1:][same]
    L = np.hypot(*(q - p)[order][:-1][same].T)
    rest = np.flatnonzero(cnt[inv] == 1)
    lines = shapely.linestrings(np.stack([p[rest], q[rest]], axis=1))
    r1, r2 = shapely.STRtree(lines).query(lines)
    keep = owner[rest[r1]] < owner[rest[r2]]
    e1, e2 = rest[r1[keep]], rest[r2[keep]]
    coll, _, _, elo, ehi, lo, hi = _collinear_overlaps(p[e1], q[e1], p[e2], q[e2])
    frac = (hi - lo)[coll] / (ehi - elo)[coll]
    i, j = np.r_[i, owner[e1[coll]]], np.r_[j, owner[e2[coll]]]
    L = np.r_[L, frac * np.hypot(*(q[e1[coll]] - p[e1[coll]]).T)]
    pairs = np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)
    pairs, back = np.unique(pairs[i != j].reshape(-1, 2), axis=0, return_inverse=True)
    return pairs, np.bincount(back.ravel(), weights=L[i != j], minlength=len(pairs))


def shared_lengths(cells, pairs) -> list[dict]:
    r"""Exactly which parts of their faces two cells share (positive-length contacts).

    An edge of ``j`` shares a piece of face ``f`` of ``i`` when both its
    endpoints are collinear with the face (exact orientation) and their
    intervals overlap with positive length.  Collinear points are ordered
    along the line by the coordinate in which the face is longer (exact float
    comparisons), so the overlaps and the "whole face" test need no rounding.

    Parameters
    ----------
    cells : sequence of array_like (n_i, 2)
    pairs : sequence of (int, int)

    Returns
    -------
    list of dict
        Per pair, ``{face f of i: {"pieces": [(t0, t1), ...], "whole": bool, "length": float}}``
        for every face of ``i`` sharing a segment of positive length with an
        edge of ``j``: ``t0 < t1`` are fractions of the face and ``length``
        their total length (floats, for people); ``whole`` says (exactly)
        that the pieces cover the face.

    Examples
    --------
    >>> a = [[0, 0], [2, 0], [2, 1], [0, 1]]
    >>> b = [[1, 1], [2, 1], [2, 2], [1, 2]]
    >>> ab, ba = shared_lengths([a, b], [(0, 1), (1, 0)])
    >>> ab  # half of a's top face (face 2) lies on b's bottom edge
    {2: {'pieces': [(0.0, 0.5)], 'whole': False, 'length': 1.0}}
    >>> ba  # b's bottom face lies wholly on a's top edge
    {0: {'pieces': [(0.0, 1.0)], 'whole': True, 'length': 1.0}}
    """
    out: list[dict] = [{} for _ in pairs]
    if not len(pairs):
        return out
    n_pair, fi, a, b, c, d = _edge_pairs(cells, pairs)
    coll, au, bu, elo, ehi, lo, hi = _collinear_overlaps(a, b, c, d)
    if not len(coll):
        return out
    span = (ehi - elo)[coll]
    rev = (bu < au)[coll]
    t0 = np.where(rev, ehi[coll] - hi[coll], lo[coll] - elo[coll]) / span
    t1 = np.where(rev, ehi[coll] - lo[coll], hi[coll] - elo[coll]) / span
    length = (t1 - t0) * np.hypot(*(b[coll] - a[coll]).T)
    whole_row = (lo[coll] == elo[coll]) & (hi[coll] == ehi[coll])
    _, first, inv = np.unique(np.stack([n_pair[coll], fi[coll]], axis=1), axis=0, return_index=True,
                              return_inverse=True)
    inv = inv.ravel()
    whole = np.bincount(inv, weights=whole_row) > 0
    total = np.bincount(inv, weights=length)
    members: list[list[int]] = [[] for _ in first]
    for r, g in enumerate(inv.tolist()):
        members[g].append(r)
    for g, (k, rs) in enumerate(zip(coll[first].tolist(), members)):
        if not whole[g]:  # several pieces: do they cover the face?
            whole[g] = _covered(lo[coll[rs]].tolist(), hi[coll[rs]].tolist(), float(elo[k]), float(ehi[k]))
        out[int(n_pair[k])][int(fi[k])] = {"pieces": sorted(zip(t0[rs].tolist(), t1[rs].tolist())),
                                           "whole": bool(whole[g]), "length": float(total[g])}
    return out


def point_location(point, rings) -> str:
    r"""Where a point lies with respect to oriented rings: ``"inside"``, ``"boundary"`` or ``"outside"``.

    Exact crossing-number test (inside means a nonzero winding of the rings,
    outer counter-clockwise and holes clockwise).

    Parameters
    ----------
    point : array_like, shape (2,)
        The point, map units.
    rings : list of (ndarray (n, 2), int)
        Oriented rings, as :func:`oriented_rings` returns.

    Examples
    --------
    >>> sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    >>> [point_location(p, [sq]) for p in ([0.5, 0.5], [1, 0.3], [1 + 2 ** -52, 0.5])]
    ['inside', 'boundary', 'outside']
    """
    pt = np.asarray(point, dtype=np.float64)
    wind = 0
    for r in rings:
        r = np.asarray(r, dtype=np.float64)
        a, b = r, np.roll(r, -1, axis=0)
        # edges whose closed y-range holds the point (exact float comparisons)
        near = np.flatnonzero((np.minimum(a[:, 1], b[:, 1]) <= pt[1]) & (np.maximum(a[:, 1], b[:, 1]) >= pt[1]))
        if not len(near):
            continue
        s = orient_sign(a[near], b[near], pt)
        on = (s == 0) & (np.minimum(a[near, 0], b[near, 0]) <= pt[0]) & (np.maximum(a[near, 0], b[near, 0]) >= pt[0])
        if on.any():
            return "boundary"
        up = (a[near, 1] <= pt[1]) & (b[near, 1] > pt[1]) & (s > 0)
        down = (a[near, 1] > pt[1]) & (b[near, 1] <= pt[1]) & (s < 0)
        wind += int(up.sum()) - int(down.sum())
    return "inside" if wind != 0 else "outside"


def convex_overlap(a, b) -> bool:
    r"""Whether two convex counter-clockwise polygons' interiors meet (exact separating-axis test).

    Parameters
    ----------
    a, b : array_like, shape (n, 2)
        The two polygons' vertices, convex, counter-clockwise.

    Examples
    --------
    >>> sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> convex_overlap(sq, [[1, 0], [2, 0], [2, 1], [1, 1]]), convex_overlap(sq, [[1 - 1e-9, 0], [2, 0], [2, 1]])
    (False, True)
    """
    for p, r in ((np.asarray(a, np.float64), np.asarray(b, np.float64)),
                 (np.asarray(b, np.float64), np.asarray(a, np.float64))):
        e0, e1 = p, np.roll(p, -1, axis=0)
        s = orient_sign(e0[:, None], e1[:, None], r[None])
        if np.any(np.all(s <= 0, axis=1)):
            return False
    return True
