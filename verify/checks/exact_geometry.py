r"""Exact geometric predicates on float input (orientation, convexity, areas, point location, overlap).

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

The partition of the free space by the cells and the segments two cells share are decided from
these in :mod:`verify.checks.exact_partition`.

Notation
--------
==========  ====================================================
``X, Y``    integer coordinates: ``x * 2**k`` exactly
==========  ====================================================
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

__all__ = [
    "exact_ints",
    "orient_sign",
    "ring_arrays",
    "convexity_defects_exact",
    "twice_area_exact",
    "oriented_rings",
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


def ring_arrays(cells):
    """Return the concatenated vertices of ``cells``, their successors and predecessors, and the owning cell.

    Parameters
    ----------
    cells : sequence of array_like, each of shape (n_k, 2)
        The rings (vertices in order, not closed).

    Returns
    -------
    v : numpy.ndarray, shape (N, 2)
        Every vertex, ring after ring (``N = sum(n_k)``).
    nxt, prv : numpy.ndarray of int, shape (N,)
        The index in ``v`` of each vertex's successor and predecessor in its ring.
    owner : numpy.ndarray of int, shape (N,)
        The ring of each vertex.
    local : numpy.ndarray of int, shape (N,)
        Each vertex's index in its ring.
    """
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
    v, nxt, prv, owner, local = ring_arrays(cells)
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
    v, nxt, _, owner, _ = ring_arrays(rings)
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
