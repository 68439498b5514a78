r"""Exact, conservative tracing of a grid's free pixels into polygons.

The traced set is exactly the union of the closed free pixel squares: every
vertex lies on a pixel corner, every edge on a pixel edge, so every point of
the polygon lies in (the closure of) a free pixel. Straight runs of pixel edges
are merged, so a ring has one vertex per corner of the pixel boundary.

Connectivity: free pixels are **4-connected**. Two free pixels that touch only
at a corner (a *saddle*) are not joined: no zero-width passage is created
through a single point. At a saddle the boundary turns around each free pixel
(the two regions, or the two lobes of one region, touch at that point only); a
ring that would pass a saddle twice is split there, so every ring is simple and
the result is a valid shapely polygon (holes may touch their shell, and the
parts of a MultiPolygon each other, at saddle points only). Obstacles are thus
8-connected.

Method (vectorised numpy; no union of pixel boxes): the 2 x 2 neighbourhood of
every pixel corner gives its type (corner, saddle, straight or none); the next
corner along a boundary edge is the neighbouring corner in the same grid line
(straight runs never hold another corner); the successor map is a permutation
whose cycles are the rings (ordered by pointer doubling); rings are labelled by
the 4-connected free component to their left (:func:`scipy.ndimage.label`), the
counter-clockwise one is its shell, the others its holes.

Notation
--------
=========  =================================================================
F          ``(H, W)`` bool array, True where a pixel is free; row 0 is the top
(r, c)     a pixel corner: row ``0..H`` (top to bottom), column ``0..W``
(X, Y)     grid frame: ``X = c``, ``Y = H - r`` (y up), one unit a pixel
ring       closed sequence of corners, free space on its left in (X, Y)
=========  =================================================================
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy import ndimage

from potnav.errors import GeometryError, InputError

__all__ = ["trace_free", "trace_rings"]

# directions: 0 east (col + 1), 1 north (row - 1), 2 west (col - 1), 3 south (row + 1)
# corner types from the 2 x 2 block code a*8 + b*4 + c*2 + d (a top-left, b top-right,
# c bottom-left, d bottom-right; 1 = free): (in direction, out direction) pairs, free on the left
# in the y-up frame. A saddle has two pairs; each turns around one free pixel (4-connectivity).
_PAIRS = {
    1: [(2, 3)], 2: [(1, 2)], 4: [(3, 0)], 8: [(0, 1)],          # one free pixel: convex corner
    14: [(1, 0)], 13: [(0, 3)], 11: [(2, 1)], 7: [(3, 2)],      # three free: reflex corner
    9: [(0, 1), (2, 3)],                                           # a and d free (saddle)
    6: [(3, 0), (1, 2)],                                           # b and c free (saddle)
}
_MAX_SPLIT_ROUNDS = 64


def _table() -> tuple[np.ndarray, np.ndarray]:
    """(16, 2, 2) table of (in, out) pairs per code (-1: none) and the pair count per code."""
    table = np.full((16, 2, 2), -1, dtype=np.int64)
    count = np.zeros(16, dtype=np.int64)
    for code, pairs in _PAIRS.items():
        count[code] = len(pairs)
        for k, pair in enumerate(pairs):
            table[code, k] = pair
    return table, count


_TABLE, _COUNT = _table()


def _free_mask(free) -> np.ndarray:
    F = np.asarray(free)
    if F.ndim != 2 or F.dtype != bool:
        raise InputError(f"a free mask must be a 2-d bool array, got {F.dtype} of shape {F.shape}")
    if not F.any():
        raise GeometryError("the grid has no free pixel")
    return F


def _corner_nodes(F: np.ndarray):
    """Corner nodes: their corner (r, c), in and out directions; saddles give two nodes."""
    P = np.pad(F, 1).view(np.uint8)
    code = (P[:-1, :-1] << 3) | (P[:-1, 1:] << 2) | (P[1:, :-1] << 1) | P[1:, 1:]
    r, c = np.nonzero(_COUNT[code] > 0)  # row-major: sorted by (r, c)
    kind = code[r, c]
    n = _COUNT[kind]
    vertex = np.repeat(np.arange(len(r)), n)
    slot = np.arange(len(vertex)) - np.repeat(np.cumsum(n) - n, n)
    pairs = _TABLE[kind[vertex], slot]
    return r, c, vertex, pairs[:, 0], pairs[:, 1]


def _successors(r, c, vertex, d_in, d_out) -> np.ndarray:
    """Next node along the boundary for every node (a permutation)."""
    nv = len(r)
    by_col = np.lexsort((r, c))              # corners sorted by (c, r); by (r, c) they already are
    pos_col = np.empty(nv, dtype=np.int64)
    pos_col[by_col] = np.arange(nv)
    horizontal = (d_out % 2) == 0
    step = np.where((d_out == 0) | (d_out == 3), 1, -1)  # east: next in its row; south: next in its column
    pos = np.clip(np.where(horizontal, vertex, pos_col[vertex]) + step, 0, nv - 1)
    target = np.where(horizontal, pos, by_col[pos])
    slot_of = np.full((nv, 4), -1, dtype=np.int64)
    slot_of[vertex, d_in] = np.arange(len(vertex))
    nxt = slot_of[target, d_out]
    same_line = np.where(horizontal, r[target] == r[vertex], c[target] == c[vertex])
    if not ((nxt >= 0) & same_line).all():  # pragma: no cover - the corner table guarantees an end corner
        raise AssertionError("tracing: a boundary edge has no end corner")
    return nxt


def _doublings(n: int) -> int:
    return int(np.ceil(np.log2(max(n, 2)))) + 1


def _cycles(nxt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ring label of every node (its cycle's smallest node) and its distance to the ring's last node."""
    n = len(nxt)
    label, jump = np.arange(n), nxt.copy()
    for _ in range(_doublings(n)):  # minimum over the cycle by pointer doubling
        label = np.minimum(label, label[jump])
        jump = jump[jump]
    # list ranking: cut every cycle before its smallest node, count the steps to the cut
    end = nxt == label
    link = np.where(end, np.arange(n), nxt)
    dist = (~end).astype(np.int64)
    for _ in range(_doublings(n)):
        dist = dist + dist[link]
        link = link[link]
    return label, dist


def _split_saddles(nxt, d_out, vertex, label) -> bool:
    """Swap the successors of the two nodes of a saddle on one ring (splitting it there); True if any."""
    first = np.flatnonzero(np.diff(vertex) == 0)  # the two nodes of a saddle are adjacent
    a = first[label[first] == label[first + 1]]
    if len(a) == 0:
        return False
    b = a + 1
    nxt[a], nxt[b] = nxt[b].copy(), nxt[a].copy()
    d_out[a], d_out[b] = d_out[b].copy(), d_out[a].copy()
    return True


def trace_rings(free) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Return the boundary rings of the free pixels, in the grid frame.

    Parameters
    ----------
    free : (H, W) bool array
        True where a pixel is free; row 0 is the top of the image.

    Returns
    -------
    coords : (n, 2) float array
        Ring vertices (pixel corners ``(X, Y) = (c, H - r)``), ring after ring,
        each ring open (first vertex not repeated), free space on its left.
    ring : (n,) int array
        Ring index of each vertex, non-decreasing.
    component : (n_rings,) int array
        The 4-connected free component (1-based, :func:`scipy.ndimage.label`)
        to the left of each ring.

    Raises
    ------
    InputError
        ``free`` is not a 2-d bool array.
    GeometryError
        No free pixel.

    Examples
    --------
    >>> coords, ring, comp = trace_rings(np.array([[True, True], [True, False]]))
    >>> coords.tolist()
    [[0.0, 2.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]
    >>> ring.tolist(), comp.tolist()
    ([0, 0, 0, 0, 0, 0], [1])
    """
    F = _free_mask(free)
    r, c, vertex, d_in, d_out = _corner_nodes(F)
    nxt = _successors(r, c, vertex, d_in, d_out)
    for _ in range(_MAX_SPLIT_ROUNDS):
        label, dist = _cycles(nxt)
        if not _split_saddles(nxt, d_out, vertex, label):
            break
    else:  # pragma: no cover - planar rings split in one or two rounds
        raise AssertionError("tracing: rings still touch themselves")
    order = np.lexsort((-dist, label))
    _, ring = np.unique(label[order], return_inverse=True)
    vr, vc = r[vertex[order]], c[vertex[order]]
    coords = np.column_stack([vc, F.shape[0] - vr]).astype(float)
    # the free pixel left of each ring's first edge names the ring's component
    first = order[np.searchsorted(ring, np.arange(ring[-1] + 1))]
    d = d_out[first]
    pr = r[vertex[first]] - ((d == 0) | (d == 1))
    pc = c[vertex[first]] - ((d == 1) | (d == 2))
    labels, _ = ndimage.label(F)
    return coords, ring, labels[pr, pc]


def trace_free(free) -> shapely.Polygon | shapely.MultiPolygon:
    r"""Return the union of the closed free pixel squares, exactly, in the grid frame.

    Parameters
    ----------
    free : (H, W) bool array_like
        True where a pixel is free; row 0 is the top.

    Returns
    -------
    shapely.Polygon or shapely.MultiPolygon
        Valid; one polygon per 4-connected free component; pixel ``(i, j)``
        is the square ``[j, j + 1] x [H - i - 1, H - i]``.

    Raises
    ------
    GeometryError
        No free pixel.

    Examples
    --------
    >>> g = trace_free([[True, True, True], [True, False, True], [True, True, True]])
    >>> g.geom_type, g.area, len(g.interiors)
    ('Polygon', 8.0, 1)
    >>> trace_free([[True, False], [False, True]]).geom_type  # diagonal pixels are not joined
    'MultiPolygon'
    """
    F = _free_mask(np.asarray(free))
    coords, ring, component = trace_rings(F)
    n_rings = len(component)
    first = np.searchsorted(ring, np.arange(n_rings))
    last = np.r_[first[1:], len(ring)] - 1
    succ = np.arange(1, len(ring) + 1)
    succ[last] = first
    x, y = coords[:, 0], coords[:, 1]
    hole = np.bincount(ring, weights=x * y[succ] - x[succ] * y, minlength=n_rings) < 0
    closed = np.insert(coords, last + 1, coords[first], axis=0)
    rings = shapely.linearrings(closed, indices=np.insert(ring, last + 1, np.arange(n_rings)))
    order = np.lexsort((hole, component))
    comps, index = np.unique(component[order], return_inverse=True)
    if np.count_nonzero(~hole) != len(comps):  # pragma: no cover - one shell per component
        raise AssertionError("tracing: a component without exactly one shell")
    polys = shapely.polygons(rings[order], indices=index)
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(list(polys))
