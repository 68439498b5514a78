r"""Convex decomposition of the free space, and the check that one is exact.

Three methods, none of which adds a vertex (no Steiner points):

``"triangles"``
    Constrained Delaunay triangulation (``shapely.constrained_delaunay_triangles``).
``"hm"`` (default)
    The triangulation, then Hertel–Mehlhorn merging: a diagonal is removed
    whenever both of its end angles stay convex (at most :math:`\pi`; an
    angle within ``collinear_tol`` of it is decided in exact arithmetic, so
    the cells are convex exactly). One pass over the diagonals
    on a half-edge structure, :math:`O(n)` after the triangulation; the result
    has at most 4 times the optimal number of pieces.
``"optimal"``
    The minimum number of convex pieces for a *simple* polygon (no holes), by
    dynamic programming over the sub-polygons cut off by diagonals, keeping
    for each the Pareto front of the two end angles of the piece on the
    diagonal (after Greene 1983 and Keil 1985). Straight angles (collinear
    vertices, common in rectilinear maps) are allowed in a piece, as in
    "hm", so the optimum never has more pieces than "hm". :math:`O(n^3 \log n)`
    time; about 1.5 s for 200 vertices in convex position, meant for polygons
    of up to a few hundred vertices. With holes the problem is NP-hard and a
    :class:`~potnav.errors.DecompositionError` is raised.

Notation
--------
==========  =============================================================
X           free space, a valid polygon or multipolygon
P_ij        sub-polygon with vertices i, i+1, ..., j, closed by chord (i, j)
w(i, j)     minimum number of convex pieces of P_ij
Q           the piece of a decomposition of P_ij that contains chord (i, j)
a_i, a_j    interior angles of Q at i and at j
tol         relative tolerance: areas over tol * area(X), lengths over
            tol * diameter(X), angles over tol radians count
==========  =============================================================
"""

from __future__ import annotations

import logging
import math
from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from potnav.errors import DecompositionError, InputError
from potnav.geometry import as_cells, as_polygonal, convexity_defects, exact_turn, intersecting_pairs

__all__ = ["decompose", "check_exact", "ExactnessReport", "METHODS"]

logger = logging.getLogger(__name__)

METHODS = ("hm", "triangles", "optimal")


def decompose(
    geometry: Any, *, method: str = "hm", collinear_tol: float = 1e-9
) -> tuple[np.ndarray, ...]:
    r"""Cut a free space into convex cells without adding vertices.

    Parameters
    ----------
    geometry : FreeSpace, shapely.Polygon or shapely.MultiPolygon
        Validated with :func:`potnav.geometry.as_polygonal`; any given cells
        of a FreeSpace are ignored.
    method : {"hm", "triangles", "optimal"}, keyword-only
    collinear_tol : float, keyword-only
        Radians; an angle up to :math:`\pi` + ``collinear_tol`` counts as
        convex when merging ("optimal"; "hm" decides an angle that close to
        :math:`\pi` exactly).

    Returns
    -------
    tuple of (n_k, 2) float arrays, read-only
        Counter-clockwise cells whose union is the free space; consecutive
        collinear vertices may occur.

    Raises
    ------
    InputError
        Unknown method or input type.
    GeometryError
        Invalid geometry.
    DecompositionError
        "optimal" on a polygon with holes or on several components.

    Examples
    --------
    >>> L = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    >>> len(decompose(L, method="triangles")), len(decompose(L)), len(decompose(L, method="optimal"))
    (4, 2, 2)
    """
    polygonal = as_polygonal(geometry)
    if method == "triangles":
        xy, triangles = _triangulate(polygonal)
        return _cells(xy, triangles)
    if method == "hm":
        xy, triangles = _triangulate(polygonal)
        return _cells(xy, _hertel_mehlhorn(xy, triangles, collinear_tol))
    if method == "optimal":
        return _optimal(polygonal, collinear_tol)
    raise InputError(f"unknown decomposition method {method!r}; expected one of {', '.join(METHODS)}")


def _cells(xy: np.ndarray, faces: Sequence[Sequence[int]]) -> tuple[np.ndarray, ...]:
    return as_cells(xy[np.asarray(face)] for face in faces)


# --------------------------------------------------------------- triangulation
def _triangulate(polygonal: Polygon | MultiPolygon) -> tuple[np.ndarray, np.ndarray]:
    """CDT as unique vertices (V, 2) and counter-clockwise triangles (m, 3)."""
    parts = shapely.get_parts(shapely.constrained_delaunay_triangles(polygonal))
    rings = shapely.get_exterior_ring(parts)
    if len(parts) == 0 or (shapely.get_num_coordinates(rings) != 4).any():
        raise DecompositionError("the constrained Delaunay triangulation did not return triangles")
    corners = shapely.get_coordinates(rings).reshape(-1, 4, 2)[:, :3]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    twice_area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    corners = np.where((twice_area < 0)[:, None, None], corners[:, ::-1], corners)
    corners = corners[twice_area != 0]
    xy, inverse = np.unique(corners.reshape(-1, 2), axis=0, return_inverse=True)
    if not np.array_equal(xy, np.unique(shapely.get_coordinates(polygonal), axis=0)):
        raise DecompositionError("the triangulation added or dropped vertices")
    return xy, inverse.reshape(-1, 3)


def _convex_turn(xy: list[tuple[float, float]], p: int, u: int, r: int, tol: float) -> bool:
    """Whether the path p -> u -> r turns left or goes straight; within tol of straight, decided exactly.

    A merged cell must be convex in exact arithmetic (``geometry.decomposition`` decides it so):
    three corners of an eroded pixel staircase on a 45 degree line turn right by a rounding.
    """
    (px, py), (ux, uy), (rx, ry) = xy[p], xy[u], xy[r]
    ax, ay, bx, by = ux - px, uy - py, rx - ux, ry - uy
    angle = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
    return angle > 0 if abs(angle) > tol else exact_turn(xy[p], xy[u], xy[r]) >= 0


def _hertel_mehlhorn(xy: np.ndarray, triangles: np.ndarray, tol: float) -> list[list[int]]:
    r"""Merge counter-clockwise triangles across inessential diagonals.

    Half-edge ``h = 3 t + k`` runs from ``triangles[t, k]`` to
    ``triangles[t, (k + 1) % 3]``; ``next``/``prev`` link each face's cycle and
    a union-find over triangles names the face. Removing diagonal ``u -> v``
    (twin ``v -> u``) joins the two cycles; it is allowed when the new angles
    at ``u`` and ``v`` are convex. Angles only grow as faces merge, so a
    diagonal refused once stays essential and one pass suffices.
    """
    n_vertices = len(xy)
    origin = triangles.reshape(-1)
    target = triangles[:, [1, 2, 0]].reshape(-1)
    keys = origin * n_vertices + target
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    if (np.diff(sorted_keys) == 0).any():
        raise DecompositionError("the triangulation uses a directed edge twice")
    wanted = target * n_vertices + origin
    slot = np.minimum(np.searchsorted(sorted_keys, wanted), len(keys) - 1)
    twin = np.where(sorted_keys[slot] == wanted, order[slot], -1)
    half = np.arange(len(keys))
    base = half - half % 3
    nxt = (base + (half % 3 + 1) % 3).tolist()
    prv = (base + (half % 3 + 2) % 3).tolist()
    diagonals = np.flatnonzero(twin > half).tolist()
    twin_of, org, dst = twin.tolist(), origin.tolist(), target.tolist()
    points = [tuple(p) for p in xy.tolist()]
    parent = list(range(len(triangles)))

    def find(t: int) -> int:
        while parent[t] != t:
            parent[t] = parent[parent[t]]
            t = parent[t]
        return t

    alive = [True] * len(keys)
    for a in diagonals:
        b = twin_of[a]
        face_a, face_b = find(a // 3), find(b // 3)
        if face_a == face_b:
            continue
        pa, na, pb, nb = prv[a], nxt[a], prv[b], nxt[b]
        if not (
            _convex_turn(points, org[pa], org[a], dst[nb], tol)
            and _convex_turn(points, org[pb], org[b], dst[na], tol)
        ):
            continue
        nxt[pa], prv[nb], nxt[pb], prv[na] = nb, pa, na, pb
        alive[a] = alive[b] = False
        parent[face_a] = face_b
    faces, seen = [], [False] * len(keys)
    for start in range(len(keys)):
        if not alive[start] or seen[start]:
            continue
        face, h = [], start
        while not seen[h]:
            seen[h] = True
            face.append(org[h])
            h = nxt[h]
        faces.append(face)
    return faces


# -------------------------------------------------------------------- optimal
def _angle(xy: np.ndarray, o: np.ndarray | int, a: np.ndarray | int, b: np.ndarray | int) -> np.ndarray:
    """Unsigned angle at vertex o between the directions to a and to b, in [0, pi]."""
    u, v = xy[a] - xy[o], xy[b] - xy[o]
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return np.arctan2(np.abs(cross), (u * v).sum(axis=-1))


@dataclass(frozen=True)
class _Chords:
    r"""Which vertex pairs (a < b) may bound a sub-polygon P_ab or a piece side.

    ``valid[a, b]``: the closed segment lies in the closed polygon and no vertex
    with index strictly between a and b lies on it (vertices from outside the
    range may touch it: that is how a piece gets a straight angle at j).
    ``straight[a, b]``: the segment lies in the closed polygon and passes
    through vertices a < u_1 < ... < b in order, each step a valid chord; the
    list is the whole chain. It is the straight side of a piece at its apex.
    """

    valid: np.ndarray
    straight: dict[tuple[int, int], list[int]]

    @classmethod
    def of(cls, polygon: Polygon, xy: np.ndarray) -> _Chords:
        n = len(xy)
        a, b = np.triu_indices(n, k=1)
        segments = shapely.linestrings(np.stack([xy[a], xy[b]], axis=1))
        shapely.prepare(polygon)
        covered = shapely.covers(polygon, segments)
        # every vertex on every segment, decided by GEOS's exact predicates
        on_segment, vertex = shapely.STRtree(shapely.points(xy)).query(segments, predicate="intersects")
        inside = (vertex > a[on_segment]) & (vertex < b[on_segment])
        on_segment, vertex = on_segment[inside], vertex[inside]
        blocked = np.zeros(len(a), dtype=bool)
        blocked[on_segment] = True
        valid = np.zeros((n, n), dtype=bool)
        valid[a, b] = covered & ~blocked
        straight: dict[tuple[int, int], list[int]] = {}
        for s in np.flatnonzero(covered & blocked).tolist():
            chain = [int(a[s]), *sorted(vertex[on_segment == s].tolist()), int(b[s])]
            along = (xy[chain] - xy[chain[0]]) @ (xy[chain[-1]] - xy[chain[0]])
            if (np.diff(along) > 0).all() and all(valid[p, q] for p, q in zip(chain, chain[1:])):
                straight[chain[0], chain[-1]] = chain
        return cls(valid, straight)


@dataclass
class _Front:
    """Pareto-optimal pieces on one chord: a_i ascending, a_j descending."""

    count: int
    a_i: list[float]
    minus_a_j: list[float]  # ascending, for bisect
    t: list[int]  # vertex before j on the piece
    back: list[int]  # entry of chord (i, t) merged into the piece; -1: base triangle (i, t, j)


def _pareto(count: int, candidates: list[tuple[float, float, int, int]]) -> _Front:
    front = _Front(count, [], [], [], [])
    for a_i, a_j, t, back in sorted(candidates):
        if front.minus_a_j and -a_j <= front.minus_a_j[-1]:
            continue
        front.a_i.append(a_i)
        front.minus_a_j.append(-a_j)
        front.t.append(t)
        front.back.append(back)
    return front


def _require_simple(polygonal: Polygon | MultiPolygon) -> None:
    """Raise :class:`DecompositionError` unless ``polygonal`` is one polygon without holes."""
    if isinstance(polygonal, MultiPolygon):
        raise DecompositionError(
            f"method 'optimal' needs one simple polygon; this free space has "
            f"{len(polygonal.geoms)} components (use 'hm', or decompose each component)"
        )
    if len(polygonal.interiors):
        raise DecompositionError(
            f"method 'optimal' needs a simple polygon; this one has {len(polygonal.interiors)} "
            "hole(s), for which the optimum is NP-hard (use 'hm')"
        )


def _optimal(polygonal: Polygon | MultiPolygon, tol: float) -> tuple[np.ndarray, ...]:
    r"""Minimum convex decomposition of a simple polygon (no Steiner points).

    For a chord (i, j), the piece Q containing it has vertices
    i = v_0 < v_1 < ... < v_k = j. Fanning Q from i, Q is its part on chord
    (i, t), t = v_{k-1}, plus the triangle (i, t, j): a merge, allowed when the
    angles at i and t stay at most :math:`\pi` (the triangle may be flat, with
    j on segment (i, t), giving Q a straight angle at j); or, when the part on
    (i, t) is empty, a base triangle whose side (i, t) is a chord or a straight
    chain. A merge needs only a minimum-count decomposition of P_it (a worse
    one is never better than cutting), and among those only the Pareto front
    of (a_i, a_t); so each chord keeps its minimum count and that front.
    """
    _require_simple(polygonal)
    xy = shapely.get_coordinates(polygonal.exterior)[:-1]
    n = len(xy)
    chords = _Chords.of(polygonal, xy)
    fronts: dict[tuple[int, int], _Front] = {}
    limit = math.pi + tol
    for length in range(2, n):
        for i in range(0, n - length):
            if chords.valid[i, i + length]:
                fronts[i, i + length] = _chord_front(i, i + length, xy, chords, fronts, limit)
    return _cells(xy, _rebuild(fronts, chords, n))


def _count(fronts: dict, i: int, j: int) -> int:
    """Minimum number of pieces on chord (i, j) (none on a polygon edge)."""
    return 0 if j == i + 1 else fronts[i, j].count


def _side(fronts: dict, chords: _Chords, i: int, t: int) -> int:
    """Pieces below side (i, t) of a base triangle: a chord's, or the sum along a straight chain."""
    chain = chords.straight.get((i, t), [i, t])
    return sum(_count(fronts, p, q) for p, q in zip(chain, chain[1:]))


def _chord_front(i: int, j: int, xy: np.ndarray, chords: _Chords, fronts: dict, limit: float) -> _Front:
    """Return the minimum count and Pareto front of chord (i, j), from those of the shorter chords (see :func:`_optimal`)."""
    valid = chords.valid
    ts = np.arange(i + 1, j)
    ts = ts[(valid[i, ts] | [(i, t) in chords.straight for t in ts.tolist()]) & valid[ts, j]]
    e1, e2 = xy[ts] - xy[i], xy[j] - xy[i]
    cross = e1[:, 0] * e2[1] - e1[:, 1] * e2[0]
    tri_i, tri_j, tri_t = _angle(xy, i, ts, j), _angle(xy, j, i, ts), _angle(xy, ts, i, j)
    options: list[tuple[int, float, float, int, int]] = []
    for t, c, ai, aj, at in zip(*(column.tolist() for column in (ts, cross, tri_i, tri_j, tri_t))):
        if c < 0:
            continue
        merged = _merge_option(i, j, t, ai, aj, at, fronts, limit) if valid[i, t] and t > i + 1 else None
        if merged is not None:
            options.append(merged)
        elif c > 0:
            options.append((1 + _side(fronts, chords, i, t) + _count(fronts, t, j), ai, aj, t, -1))
    if not options:
        raise DecompositionError(f"no convex piece fits on chord ({i}, {j}) of the polygon")
    best = min(o[0] for o in options)
    return _pareto(best, [o[1:] for o in options if o[0] == best])


def _merge_option(i: int, j: int, t: int, ai: float, aj: float, at: float, fronts: dict, limit: float):
    """Return the option of merging triangle (i, t, j) into the best piece on chord (i, t), or None if no angle fits."""
    below = fronts[i, t]
    # entries with a_t small enough form a suffix; its first has the least a_i
    s = bisect_left(below.minus_a_j, at - limit)
    if s < len(below.a_i) and below.a_i[s] + ai <= limit:
        return (_count(fronts, i, t) + _count(fronts, t, j), below.a_i[s] + ai, aj, t, s)
    return None


def _rebuild(fronts: dict[tuple[int, int], _Front], chords: _Chords, n: int) -> list[list[int]]:
    """Pieces of the optimal decomposition, following the fronts' back-pointers."""
    pieces, stack = [], [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        tail, e, k = [j], 0, j
        while True:
            front = fronts[i, k]
            t, back = front.t[e], front.back[e]
            cuts = [(t, k)]
            if back < 0:
                chain = chords.straight.get((i, t), [i, t])
                cuts += list(zip(chain, chain[1:]))
                tail += chain[:0:-1]
            else:
                tail.append(t)
            stack.extend(c for c in cuts if c[1] > c[0] + 1)
            if back < 0:
                break
            k, e = t, back
        pieces.append([i, *reversed(tail)])
    return pieces


# --------------------------------------------------------------- exactness
@dataclass(frozen=True)
class ExactnessReport:
    r"""Result of :func:`check_exact`.

    Attributes
    ----------
    ok : bool
        All of: coverage error within tolerance, no overlaps, no non-convex
        cells, no partial contacts, and a valid shapely coverage.
    coverage_error : float
        Area of the symmetric difference between the union of the cells and
        the free space.
    overlaps : tuple of (i, j)
        Cell pairs, ``i < j``, whose intersection has positive area.
    nonconvex : tuple of int
        Cells that are not convex counter-clockwise polygons.
    partial_contacts : tuple of (i, j)
        Cell pairs that touch along a segment that is not a whole edge of
        both (T-junctions).
    coverage_valid : bool
        ``shapely.coverage_is_valid`` of the cells (exactly matching edges).
    messages : tuple of str
        One line per problem; empty when ``ok``.

    Examples
    --------
    >>> report = check_exact(Polygon([(0, 0), (1, 0), (1, 1), (0, 1)]),
    ...                      [[[0, 0], [1, 0], [0, 1]], [[1, 0], [1, 1], [0, 1]]])
    >>> report.ok, report.messages
    (True, ())
    """

    ok: bool
    coverage_error: float
    overlaps: tuple[tuple[int, int], ...]
    nonconvex: tuple[int, ...]
    partial_contacts: tuple[tuple[int, int], ...]
    coverage_valid: bool
    messages: tuple[str, ...]


def _pair_vertices(cells: Sequence[np.ndarray], which: np.ndarray):
    """Flat indices of the vertices of cells ``which[m]``, and their m."""
    sizes = np.array([len(c) for c in cells], dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    counts = sizes[which]
    owner = np.repeat(np.arange(len(which)), counts)
    offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return first[which][owner] + offset, owner


def _partial_contacts(
    cells: Sequence[np.ndarray], polygons: np.ndarray, pairs: np.ndarray, length_tol: float
) -> np.ndarray:
    """Mask over ``pairs``: they share a segment whose vertices do not match."""
    if len(pairs) == 0:
        return np.zeros(0, dtype=bool)
    boundaries = shapely.boundary(polygons)
    shared = shapely.intersection(boundaries[pairs[:, 0]], boundaries[pairs[:, 1]])
    touching = np.flatnonzero(shapely.length(shared) > length_tol)
    points = shapely.points(np.concatenate(cells))
    corners = np.asarray([shapely.multipoints(c) for c in cells], dtype=object)
    partial = np.zeros(len(pairs), dtype=bool)
    for side in (0, 1):
        mine, other = pairs[touching, side], pairs[touching, 1 - side]
        vertex, m = _pair_vertices(cells, mine)
        on_segment = shapely.dwithin(points[vertex], shared[touching][m], length_tol)
        matched = shapely.dwithin(points[vertex], corners[other][m], length_tol)
        bad = np.bincount(m, weights=on_segment & ~matched, minlength=len(touching)) > 0
        partial[touching[bad]] = True
    return partial


def check_exact(geometry: Any, cells: Sequence[Any], *, tol: float = 1e-9) -> ExactnessReport:
    r"""Check that cells form an exact convex decomposition of a free space.

    Exact: the union equals the free space, interiors are pairwise disjoint,
    every cell is convex and counter-clockwise (collinear vertices allowed),
    and cells meet only along whole shared edges with matching vertices.

    Parameters
    ----------
    geometry : FreeSpace, shapely.Polygon or shapely.MultiPolygon
    cells : sequence of (n_k, 2) array_like
    tol : float, keyword-only
        Relative tolerance: areas below ``tol * area``, lengths below
        ``tol * diameter`` (of the free space's bounding box) and turns below
        ``tol`` radians count as zero.

    Returns
    -------
    ExactnessReport

    Raises
    ------
    InputError
        Cells of the wrong shape or with non-finite values.
    GeometryError
        An invalid free space.

    Examples
    --------
    >>> square = Polygon([(0, 0), (2, 0), (2, 2), (0, 2)])
    >>> halves = [[[0, 0], [1, 0], [1, 2], [0, 2]], [[1, 0], [2, 0], [2, 2], [1, 2]]]
    >>> check_exact(square, halves).ok
    True
    >>> t_junction = [halves[0], [[1, 0], [2, 0], [2, 1], [1, 1]], [[1, 1], [2, 1], [2, 2], [1, 2]]]
    >>> check_exact(square, t_junction).partial_contacts
    ((0, 1), (0, 2))
    """
    polygonal = as_polygonal(geometry)
    arrays = as_cells(cells)
    x0, y0, x1, y1 = polygonal.bounds
    area_tol = tol * polygonal.area
    length_tol = tol * math.hypot(x1 - x0, y1 - y0)
    messages: list[str] = []
    defects = convexity_defects(arrays, collinear_tol=tol)
    messages += [f"cell {k} {reason}" for k, reason in defects]
    polygons = np.asarray([Polygon(c) for c in arrays], dtype=object)
    if len(polygons):
        polygons = shapely.make_valid(polygons)
        union = shapely.union_all(polygons)
    else:
        union = Polygon()
    missing = float(shapely.difference(polygonal, union).area)
    extra = float(shapely.difference(union, polygonal).area)
    if missing > area_tol:
        messages.append(f"the cells miss area {missing:g} of the free space")
    if extra > area_tol:
        messages.append(f"the cells cover area {extra:g} outside the free space")
    pairs, areas = intersecting_pairs(polygons)
    overlapping = areas > area_tol
    messages += [
        f"cells {i} and {j} overlap (area {a:g})" for (i, j), a in zip(pairs[overlapping], areas[overlapping])
    ]
    partial = _partial_contacts(arrays, polygons, pairs, length_tol) & ~overlapping
    messages += [
        f"cells {i} and {j} meet along a segment that is not a whole edge of both (T-junction)"
        for i, j in pairs[partial]
    ]
    try:
        coverage_valid = bool(shapely.coverage_is_valid(polygons))
    except shapely.errors.ShapelyError:
        coverage_valid = False
    if not coverage_valid:
        messages.append(
            "shapely.coverage_is_valid is False: edges of neighbouring cells do not match exactly"
        )
    return ExactnessReport(
        ok=not messages,
        coverage_error=missing + extra,
        overlaps=tuple((int(i), int(j)) for i, j in pairs[overlapping]),
        nonconvex=tuple(k for k, _ in defects),
        partial_contacts=tuple((int(i), int(j)) for i, j in pairs[partial]),
        coverage_valid=coverage_valid,
        messages=tuple(messages),
    )
