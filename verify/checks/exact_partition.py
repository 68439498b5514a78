r"""The exact partition check and the segments cells share, on float input (:mod:`verify.checks.exact_geometry`).

Edges of two cells that are the same segment bit for bit cancel without arithmetic (identical
floats are identical rationals); the rest is integer arithmetic on the exact coordinates.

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

import numpy as np

from verify.checks.exact_geometry import exact_ints, orient_sign, ring_arrays

__all__ = ["Piece", "face_contacts", "partition_residual", "shared_lengths"]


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
    v, nxt, _, owner, _ = ring_arrays(segs)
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
    v, nxt, _, _, _ = ring_arrays(cells)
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

    v, nxt, _, owner, _ = ring_arrays(cells)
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
