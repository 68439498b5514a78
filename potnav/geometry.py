r"""The free space: a validated polygon with holes, and its input formats.

The free space is a shapely ``Polygon`` or ``MultiPolygon``, valid, with every
exterior ring counter-clockwise and every hole clockwise. It may carry a given
decomposition into convex cells (for instance the polygons of a navigation
mesh), which :func:`potnav.decomposition.check_exact` can verify.

Input formats (:meth:`FreeSpace.load` picks one by extension):

``.wkt``
    Well-known text, ``POLYGON`` or ``MULTIPOLYGON``.
``.geojson``, ``.json``
    GeoJSON ``Polygon``, ``MultiPolygon``, ``Feature``, or a
    ``FeatureCollection`` with exactly one polygonal feature (other features,
    such as points, are ignored). A third coordinate (altitude) is dropped.
``.mesh``
    A polyanya version 2 navigation mesh (:mod:`potnav.meshio`); the free
    space is the union of its polygons and the polygons are the cells.
``.txt``, ``.csv``
    A vertex list: one vertex a line, ``x y``, ``x,y`` or ``x;y``, after an
    optional header line (such as ``x,y``). The first block of lines is the
    shell; each further block, after one or more blank lines, is a hole. ``#``
    starts a comment. Rings may be given in either orientation and may repeat
    their first vertex at the end.
``.yaml``, ``.yml``, ``.map``
    An occupancy grid (ROS map_server / Nav2 YAML with its image, or a MovingAI
    grid), traced exactly to the union of its free pixels (:meth:`FreeSpace.from_occupancy`,
    :mod:`potnav.occupancy`).

Repeated consecutive points (which GIS tools write) are dropped in every format,
and logged at INFO (:func:`drop_repeated_points`). Coordinates must lie within
:data:`COORDINATE_LIMIT` in absolute value.

Every invalid input raises a one-line :class:`~potnav.errors.FormatError`
(text that does not parse) or :class:`~potnav.errors.GeometryError` (a ring
or polygon that is not a valid free space).

Notation
--------
=========  ================================================================
X          the free space (open set), ``FreeSpace.geometry``
q          point(s), array of shape ``(..., 2)``
shell      exterior ring, ``(n, 2)``, counter-clockwise after normalisation
holes      interior rings, ``(n_h, 2)`` each, clockwise after normalisation
cells      convex counter-clockwise polygons ``(n_k, 2)`` whose union is X
turn       signed exterior angle at a vertex, ``atan2(e_prev x e_next, e_prev . e_next)``
=========  ================================================================
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from potnav.errors import FormatError, GeometryError, InputError, OutsideFreeSpaceError
from potnav.meshio import parse_mesh, read_mesh
from potnav.reprs import brief
from potnav.textio import parse_json, read_text

__all__ = [
    "FreeSpace",
    "as_polygonal",
    "parse_vertex_list",
    "convexity_defects",
    "exact_turn",
    "intersecting_pairs",
    "as_cells",
    "check_coordinates",
    "drop_repeated_points",
    "COORDINATE_LIMIT",
]

logger = logging.getLogger(__name__)

Polygonal = Polygon | MultiPolygon
_Rings = tuple[np.ndarray, list[np.ndarray]]


def _fmt(point: Sequence[float]) -> str:
    return "(" + ", ".join(f"{float(c):g}" for c in point) + ")"


#: Largest absolute coordinate accepted (any unit). The construction forms products of up to
#: four coordinates (squared distances, squared areas, Jacobian products); below this limit
#: they stay under 1e48, far from the double overflow at 1.8e308 (room for products of 25),
#: where 1e308 coordinates crashed deep inside (a KD-tree's distances overflowed). A
#: coordinate of 1e12 still has an absolute resolution of 1.2e-4 (its ulp), so features
#: larger than about 1 keep a relative precision of 1e-4 or better; 1e12 mm is 25 times
#: the Earth's circumference. (Scaled test maps certify unchanged up to 1e50 and overflow
#: at 1e100: the limit keeps a margin of 38 orders of magnitude.)
COORDINATE_LIMIT = 1e12


def check_coordinates(points: Any, *, what: str = "points", limit: float = COORDINATE_LIMIT) -> None:
    r"""Refuse coordinates whose absolute value exceeds ``limit`` (see :data:`COORDINATE_LIMIT`).

    Parameters
    ----------
    points : (..., 2) array_like of finite floats
    what : str, keyword-only
        What the points are, for the message.
    limit : float, keyword-only

    Raises
    ------
    InputError
        Naming the first offending value and the limit.

    Examples
    --------
    >>> check_coordinates([[0, 0], [1e6, -1e9]])
    >>> check_coordinates([[0, 0], [1e308, 1]], what="shell")
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: shell has the coordinate 1e+308 (vertex 1); coordinates must lie within +-1e+12
    """
    values = np.asarray(points, dtype=float)
    big = np.abs(values) > limit
    if big.any():
        index = np.argwhere(big)[0]
        vertex = f" (vertex {int(index[0])})" if values.ndim == 2 else ""
        raise InputError(
            f"{what} has the coordinate {float(values[tuple(index)]):g}{vertex}; "
            f"coordinates must lie within +-{limit:g}"
        )


def drop_repeated_points(ring: Any, *, what: str = "ring") -> np.ndarray:
    r"""Drop vertices equal to the one before them, cyclically; log how many went.

    GIS tools write such duplicates (valid WKT; shapely, GDAL and QGIS accept them); they
    add nothing to the polygon. The last vertex counts as repeated when it equals the first
    (so a ring given closed loses its closing vertex). The count is logged at INFO.

    Parameters
    ----------
    ring : (n, 2) array_like
    what : str, keyword-only
        What the ring is, for the log message.

    Returns
    -------
    (m, 2) float array, m <= n
        A ring of equal points keeps one.

    Examples
    --------
    >>> drop_repeated_points([[0, 0], [1, 0], [1, 0], [0, 1], [0, 0]]).tolist()
    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    """
    points = np.asarray(ring, dtype=float)
    if len(points) < 2:
        return points
    keep = np.r_[True, (points[1:] != points[:-1]).any(axis=1)]
    if len(points) > 1 and keep.sum() > 1:
        last = np.flatnonzero(keep)[-1]
        keep[last] = not np.array_equal(points[last], points[0])
    dropped = int(len(points) - keep.sum())
    if dropped:
        logger.info("%s: dropped %d repeated consecutive point%s", what, dropped, "" if dropped == 1 else "s")
    return points[keep]


def _ring(values: Any, what: str) -> np.ndarray:
    """Validate one ring; return its distinct vertices, shape (n, 2), not closed."""
    try:
        ring = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be an array of numbers with shape (n, 2)") from None
    if ring.ndim != 2 or ring.shape[1] != 2:
        raise InputError(f"{what} must have shape (n, 2), got {ring.shape}")
    finite = np.isfinite(ring).all(axis=1)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        raise GeometryError(f"{what} has a non-finite coordinate at vertex {k}: {_fmt(ring[k])}")
    check_coordinates(ring, what=what)
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]  # the closing vertex of WKT and GeoJSON: dropped without a word
    ring = drop_repeated_points(ring, what=what)
    if len(ring) < 3:
        raise GeometryError(f"{what} has {len(ring)} distinct vertices; a ring needs at least 3")
    _, first, counts = np.unique(ring, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        k = int(first[counts > 1].min())
        again = int(np.flatnonzero((ring == ring[k]).all(axis=1))[1])
        raise GeometryError(f"{what} repeats the point {_fmt(ring[k])} (vertices {k} and {again})")
    offset = ring - ring[0]
    far = offset[np.argmax(np.abs(offset).sum(axis=1))]
    if not (offset[:, 0] * far[1] - offset[:, 1] * far[0]).any():
        raise GeometryError(f"{what} has zero area (its vertices are collinear)")
    return ring


_REASON = re.compile(r"^(?P<text>.*?)\s*\[(?P<x>\S+)\s+(?P<y>\S+)\]\s*$")
_PHRASES = {
    "self-intersection": "self-intersects",
    "ring self-intersection": "has a ring that touches or crosses itself",
    "hole lies outside shell": "has a hole outside its shell",
    "holes are nested": "has a hole inside another hole",
    "interior is disconnected": "has its interior cut apart by holes",
    "nested shells": "has one component inside another",
    "too few points": "has a ring with too few points",
}


def _invalid_message(geometry: Polygonal, what: str) -> str | None:
    reason = str(shapely.is_valid_reason(geometry))
    if reason == "Valid Geometry":
        return None
    match = _REASON.match(reason)
    if match is None:
        return f"{what} is invalid: {reason}"
    text = match["text"]
    phrase = _PHRASES.get(text.lower(), f"is invalid ({text.lower()})")
    return f"{what} {phrase} at ({float(match['x']):g}, {float(match['y']):g})"


def _polygon(shell: Any, holes: Iterable[Any], what: str) -> Polygon:
    outer = _ring(shell, f"{what}shell")
    inner = [_ring(h, f"{what}hole {k}") for k, h in enumerate(holes)]
    region = Polygon(outer)
    rings = [(region, f"{what}shell")] + [(Polygon(h), f"{what}hole {k}") for k, h in enumerate(inner)]
    for ring, name in rings:  # each ring alone first: shapely predicates need valid input
        problem = _invalid_message(ring, name)
        if problem:
            raise GeometryError(problem)
    for k, (hole, _) in enumerate(rings[1:]):
        if not region.covers(hole):
            raise GeometryError(f"{what}hole {k} is not inside the shell (it lies outside or crosses it)")
    polygon = Polygon(outer, inner)
    problem = _invalid_message(polygon, (what or "polygon ").rstrip())
    if problem:
        raise GeometryError(problem)
    return polygon


def _from_parts(parts: Sequence[_Rings]) -> Polygonal:
    """Return the validated, oriented polygonal geometry from (shell, holes) parts."""
    if not parts:
        raise GeometryError("the free space has no polygon")
    if len(parts) == 1:
        geometry: Polygonal = _polygon(parts[0][0], parts[0][1], "")
    else:
        geometry = MultiPolygon([_polygon(s, h, f"polygon {k} ") for k, (s, h) in enumerate(parts)])
        problem = _invalid_message(geometry, "multipolygon")
        if problem:
            raise GeometryError(problem + " (its components overlap or share an edge)")
    return shapely.orient_polygons(geometry, exterior_cw=False)


def _parts_of(geometry: Polygonal) -> list[_Rings]:
    polygons = geometry.geoms if isinstance(geometry, MultiPolygon) else [geometry]
    return [
        (
            shapely.get_coordinates(p.exterior),
            [shapely.get_coordinates(r) for r in p.interiors],
        )
        for p in polygons
    ]


def as_polygonal(obj: Any) -> Polygonal:
    r"""Validate a free space given as a FreeSpace or a shapely polygon.

    Parameters
    ----------
    obj : FreeSpace, shapely.Polygon or shapely.MultiPolygon

    Returns
    -------
    shapely.Polygon or shapely.MultiPolygon
        Valid, exterior rings counter-clockwise, holes clockwise.

    Raises
    ------
    InputError
        If ``obj`` is of another type or empty.
    GeometryError
        If it is not a valid free space (see :class:`FreeSpace`).

    Examples
    --------
    >>> g = as_polygonal(Polygon([(0, 0), (0, 1), (1, 1), (1, 0)]))
    >>> g.exterior.is_ccw
    True
    """
    if isinstance(obj, FreeSpace):
        return obj.geometry
    if not isinstance(obj, (Polygon, MultiPolygon)):
        raise InputError(f"expected a FreeSpace, Polygon or MultiPolygon, got {type(obj).__name__}")
    if obj.is_empty:
        raise InputError(f"the {obj.geom_type} is empty")
    return _from_parts(_parts_of(obj))


def _split_pair(line: str) -> list[str]:
    for separator in (";", ","):
        if separator in line:
            return [part.strip() for part in line.split(separator)]
    return line.split()


def _pair(line: str) -> list[float] | None:
    """Return the two numbers of a vertex line, or None if it is not two numbers."""
    tokens = _split_pair(line)
    try:
        return [float(tokens[0]), float(tokens[1])] if len(tokens) == 2 else None
    except ValueError:
        return None


def parse_vertex_list(text: str) -> tuple[np.ndarray, list[np.ndarray]]:
    r"""Parse the plain vertex-list format.

    One vertex a line, ``x y``, ``x,y`` or ``x;y``; blank lines separate the shell
    (first block) from the holes (further blocks); ``#`` starts a comment. The
    first non-blank line may be a header (``x,y``, ``X;Y``: anything that is not
    two numbers, as spreadsheets and GIS tools write); it is skipped and logged at
    INFO. Decimal commas are not read.

    Parameters
    ----------
    text : str

    Returns
    -------
    shell : (n, 2) float array
    holes : list of (n_h, 2) float arrays

    Raises
    ------
    FormatError
        On a line after the first that is not two numbers, or on empty input.

    Examples
    --------
    >>> shell, holes = parse_vertex_list("x,y\n0 0\n4 0\n4 4\n0 4\n\n1,1\n1,2\n2,1\n")
    >>> shell.shape, [h.shape for h in holes]
    ((4, 2), [(3, 2)])
    """
    if not isinstance(text, str):
        raise InputError(f"vertex-list text must be a str, got {type(text).__name__}")
    blocks: list[list[list[float]]] = [[]]
    first = True
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            if blocks[-1]:
                blocks.append([])
            continue
        pair = _pair(line)
        if pair is None and first:
            logger.info("vertex list line %d: skipped the header %r", lineno, line)
        elif pair is None:
            raise FormatError(f"line {lineno}: expected two numbers 'x y', 'x,y' or 'x;y', got {line!r}")
        else:
            blocks[-1].append(pair)
        first = False
    rings = [np.array(b) for b in blocks if b]
    if not rings:
        raise FormatError("the vertex list has no vertices")
    return rings[0], rings[1:]


def _geojson_number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError
    return float(value)


def _geojson_ring(ring: Any, where: str) -> np.ndarray:
    if not isinstance(ring, list):
        raise FormatError(f"{where} must be a list of positions")
    points = []
    for k, position in enumerate(ring):
        try:
            if not isinstance(position, list) or len(position) not in (2, 3):
                raise ValueError
            points.append([_geojson_number(position[0]), _geojson_number(position[1])])
        except ValueError:
            raise FormatError(f"{where} position {k} must be [x, y] numbers, got {position!r:.60}") from None
    return np.array(points).reshape(-1, 2)


def _geojson_polygon(coordinates: Any, where: str) -> _Rings:
    if not isinstance(coordinates, list) or not coordinates:
        raise FormatError(f"{where} coordinates must be a non-empty list of rings")
    rings = [_geojson_ring(r, f"{where} ring {k}") for k, r in enumerate(coordinates)]
    return rings[0], rings[1:]


_POLYGONAL = ("Polygon", "MultiPolygon")


def _geojson_parts(obj: Any, where: str) -> list[_Rings]:
    if not isinstance(obj, Mapping):
        raise FormatError(f"{where} must be a JSON object, got {type(obj).__name__}")
    kind = obj.get("type")
    if kind == "FeatureCollection":
        features = obj.get("features")
        if not isinstance(features, list):
            raise FormatError(f"{where} FeatureCollection has no 'features' list")
        polygonal = [
            f
            for f in features
            if isinstance(f, Mapping) and isinstance(f.get("geometry"), Mapping)
            and f["geometry"].get("type") in _POLYGONAL
        ]
        if len(polygonal) != 1:
            raise FormatError(
                f"{where} FeatureCollection has {len(polygonal)} polygonal features; expected exactly one"
            )
        return _geojson_parts(polygonal[0], "GeoJSON feature")
    if kind == "Feature":
        return _geojson_parts(obj.get("geometry"), f"{where} Feature geometry")
    if kind not in _POLYGONAL:
        raise FormatError(
            f"{where} has type {kind!r}; expected Polygon, MultiPolygon, Feature or FeatureCollection"
        )
    coordinates = obj.get("coordinates")
    if kind == "Polygon":
        return [_geojson_polygon(coordinates, f"{where} Polygon")]
    if not isinstance(coordinates, list) or not coordinates:
        raise FormatError(f"{where} MultiPolygon coordinates must be a non-empty list of polygons")
    return [_geojson_polygon(c, f"{where} MultiPolygon polygon {k}") for k, c in enumerate(coordinates)]


def exact_turn(a: Sequence[float], b: Sequence[float], c: Sequence[float]) -> int:
    """Exact sign of the turn ``a -> b -> c`` of float points: +1 left, 0 straight, -1 right.

    Rational arithmetic on the floats as given (:class:`fractions.Fraction`), so no rounding:
    three points a float computation finds straight within 1e-16 get their true side.

    Parameters
    ----------
    a, b, c : sequence of 2 floats

    Returns
    -------
    int

    Examples
    --------
    >>> a, b, c = (3.2000084171999825, -7.999991582800017), (3.300008417199984, -8.099991582800017), (3.5000084171999832, -8.299991582800017)
    >>> exact_turn(a, b, c), exact_turn((0, 0), (1, 1), (2, 2)), exact_turn((0, 0), (1, 0), (1, 1))
    (-1, 0, 1)
    """
    ax, ay, bx, by, cx, cy = (Fraction(float(t)) for t in (*a, *b, *c))
    det = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
    return (det > 0) - (det < 0)


def _ring_data(cells: Sequence[np.ndarray]):
    """Flat vertex data of many rings: offsets, edge vectors and turns."""
    sizes = np.array([len(c) for c in cells], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    xy = np.concatenate(cells) if len(cells) else np.zeros((0, 2))
    owner = np.repeat(np.arange(len(cells)), sizes)
    local = np.arange(len(xy)) - start[owner]
    following = start[owner] + (local + 1) % sizes[owner]
    edge = xy[following] - xy  # edge k: vertex k -> k+1
    previous = start[owner] + (local - 1) % sizes[owner]
    e_in = edge[previous]  # edge arriving at vertex k
    cross = e_in[:, 0] * edge[:, 1] - e_in[:, 1] * edge[:, 0]
    dot = (e_in * edge).sum(axis=1)
    turn = np.arctan2(cross, dot)
    twice_area = np.add.reduceat(xy[:, 0] * xy[following, 1] - xy[following, 0] * xy[:, 1], start)
    return start, edge, turn, twice_area


def _shape_defect(array: np.ndarray) -> str | None:
    """Return what makes ``array`` no vertex list ``(n >= 3, 2)`` of finite points, or None."""
    if array.ndim != 2 or array.shape[1] != 2:
        return f"must have shape (n, 2), got {array.shape}"
    if len(array) < 3:
        return f"has {len(array)} vertices; a cell needs at least 3"
    if not np.isfinite(array).all():
        return "has a non-finite coordinate"
    return None


def convexity_defects(
    cells: Sequence[Any], *, collinear_tol: float = 1e-9
) -> tuple[tuple[int, str], ...]:
    r"""Find the cells that are not convex counter-clockwise polygons.

    A cell passes when it has at least 3 finite vertices, no zero-length edge,
    positive signed area, every turn :math:`\ge -` ``collinear_tol`` (collinear
    consecutive vertices are allowed), no spike (turn near :math:`\pi`) and a
    total turn of :math:`2\pi` (it winds once).

    Parameters
    ----------
    cells : sequence of (n_k, 2) arrays
    collinear_tol : float, keyword-only
        Radians; a turn in ``[-collinear_tol, 0)`` counts as collinear.

    Returns
    -------
    tuple of (index, reason)
        One entry per defective cell, in order; ``reason`` is a short phrase.

    Examples
    --------
    >>> square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> dart = [[0, 0], [2, 0], [1, 0.5], [1, 2]]
    >>> convexity_defects([square, square[::-1], dart])
    ((1, 'is clockwise or has zero area'), (2, 'has a reflex angle at vertex 2'))
    """
    arrays, result = [], {}
    for k, cell in enumerate(cells):
        array = np.asarray(cell, dtype=float)
        if (defect := _shape_defect(array)) is not None:
            result[k] = defect
        else:
            arrays.append((k, array))
    if arrays:
        ids = [k for k, _ in arrays]
        start, edge, turn, twice_area = _ring_data([a for _, a in arrays])
        short = np.add.reduceat((edge == 0).all(axis=1).astype(int), start)
        reflex = np.minimum.reduceat(turn, start)
        spike = np.maximum.reduceat(turn, start)
        total = np.add.reduceat(turn, start)
        for m, k in enumerate(ids):
            lo, hi = start[m], start[m] + len(arrays[m][1])
            if short[m]:
                result[k] = "repeats a vertex (zero-length edge)"
            elif twice_area[m] <= 0:
                result[k] = "is clockwise or has zero area"
            elif reflex[m] < -collinear_tol:
                result[k] = f"has a reflex angle at vertex {int(np.argmin(turn[lo:hi]))}"
            elif spike[m] > math.pi - collinear_tol:
                result[k] = f"has a spike (its boundary reverses) at vertex {int(np.argmax(turn[lo:hi]))}"
            elif total[m] > 3 * math.pi:
                result[k] = "winds around more than once"
    return tuple(sorted(result.items()))


def intersecting_pairs(polygons: Sequence[Polygon]) -> tuple[np.ndarray, np.ndarray]:
    r"""Pairs of polygons whose closures intersect, with their overlap areas.

    Parameters
    ----------
    polygons : sequence of shapely polygons, length P

    Returns
    -------
    pairs : (M, 2) int array
        Index pairs ``i < j``, sorted.
    areas : (M,) float array
        Area of ``polygons[i] & polygons[j]`` (0 where they only touch).

    Examples
    --------
    >>> from shapely import box
    >>> pairs, areas = intersecting_pairs([box(0, 0, 2, 1), box(1, 0, 3, 1), box(3, 0, 4, 1)])
    >>> pairs.tolist(), areas.tolist()
    ([[0, 1], [1, 2]], [1.0, 0.0])
    """
    items = np.asarray(polygons, dtype=object)
    if len(items) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    i, j = shapely.STRtree(items).query(items, predicate="intersects")
    keep = i < j
    pairs = np.unique(np.stack([i[keep], j[keep]], axis=1), axis=0).reshape(-1, 2)
    areas = shapely.area(shapely.intersection(items[pairs[:, 0]], items[pairs[:, 1]]))
    return pairs, np.asarray(areas, dtype=float)


def as_cells(cells: Iterable[Any]) -> tuple[np.ndarray, ...]:
    r"""Validate cell arrays and return read-only float copies.

    Only shapes and finiteness are checked here; convexity is checked by
    :func:`convexity_defects`.

    Parameters
    ----------
    cells : iterable of (n_k, 2) array_like, n_k >= 3

    Returns
    -------
    tuple of (n_k, 2) float arrays, read-only

    Raises
    ------
    InputError
        A cell of the wrong shape, with non-numeric or non-finite values, or with a
        coordinate beyond :data:`COORDINATE_LIMIT`.

    Examples
    --------
    >>> cells = as_cells([[[0, 0], [1, 0], [0, 1]]])
    >>> cells[0].dtype, cells[0].flags.writeable
    (dtype('float64'), False)
    """
    result = []
    for k, cell in enumerate(cells):
        try:
            array = np.array(cell, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"cell {k} must be an array of numbers with shape (n, 2)") from None
        if array.ndim != 2 or array.shape[1] != 2 or len(array) < 3:
            raise InputError(f"cell {k} must have shape (n, 2) with n >= 3, got {array.shape}")
        if not np.isfinite(array).all():
            raise InputError(f"cell {k} has a non-finite coordinate")
        check_coordinates(array, what=f"cell {k}")
        array.setflags(write=False)
        result.append(array)
    return tuple(result)


@dataclass(frozen=True, eq=False)
class FreeSpace:
    r"""A validated free space X, optionally with a given convex decomposition.

    Build it with one of the constructors (:meth:`from_vertices`,
    :meth:`from_wkt`, :meth:`from_geojson`, :meth:`from_mesh`, :meth:`load`);
    direct construction from a shapely geometry validates it too.

    Attributes
    ----------
    geometry : shapely.Polygon or shapely.MultiPolygon
        Valid; exterior rings counter-clockwise, holes clockwise; no repeated
        points in a ring.
    cells : tuple of (n_k, 2) float arrays, read-only, or None
        A given decomposition (for example the polygons of a mesh), each
        counter-clockwise; None when none was given.
    source : str
        Where the free space came from.

    Examples
    --------
    >>> X = FreeSpace.from_vertices([[0, 0], [4, 0], [4, 4], [0, 4]],
    ...                             holes=[[[1, 1], [1, 2], [2, 2], [2, 1]]])
    >>> X.area, X.bounds
    (15.0, (0.0, 0.0, 4.0, 4.0))
    >>> X
    FreeSpace(area=15, bounds=(0, 0, 4, 4), components=1, holes=1, cells=None, source='vertex arrays')
    >>> X.contains(np.array([[0.5, 0.5], [1.5, 1.5], [5.0, 0.0]])).tolist()
    [True, False, False]
    """

    geometry: Polygonal
    cells: tuple[np.ndarray, ...] | None = None
    source: str = "shapely geometry"

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        geometry = as_polygonal(self.geometry)
        shapely.prepare(geometry)
        object.__setattr__(self, "geometry", geometry)
        if self.cells is not None:
            object.__setattr__(self, "cells", as_cells(self.cells))
        object.__setattr__(self, "source", str(self.source))

    # ----------------------------------------------------------- constructors
    @classmethod
    def from_vertices(
        cls, shell: Any, holes: Iterable[Any] = (), *, source: str = "vertex arrays"
    ) -> FreeSpace:
        r"""Free space from a shell ring and hole rings.

        Parameters
        ----------
        shell : (n, 2) array_like
            Either orientation; a closing vertex and repeated consecutive
            vertices are dropped.
        holes : iterable of (n_h, 2) array_like
        source : str, keyword-only

        Returns
        -------
        FreeSpace

        Raises
        ------
        InputError
            Wrong shapes or non-numeric values.
            A coordinate beyond :data:`COORDINATE_LIMIT` in absolute value.
        GeometryError
            Non-finite coordinates, fewer than 3 distinct vertices, a point
            repeated non-consecutively, zero area, self-intersection, holes
            outside the shell, overlapping or nested holes. (Repeated
            consecutive points are dropped, see :func:`drop_repeated_points`.)

        Examples
        --------
        >>> FreeSpace.from_vertices([[0, 0], [0, 1], [1, 0]]).geometry.exterior.is_ccw
        True
        """
        return cls(_from_parts([(shell, list(holes))]), source=source)

    @classmethod
    def from_wkt(cls, text: str, *, source: str = "WKT text") -> FreeSpace:
        r"""Free space from well-known text (``POLYGON`` or ``MULTIPOLYGON``).

        Parameters
        ----------
        text : str
        source : str, keyword-only

        Returns
        -------
        FreeSpace

        Raises
        ------
        FormatError
            Text that is not WKT, or WKT of another geometry type.
        GeometryError
            See :meth:`from_vertices`.

        Examples
        --------
        >>> FreeSpace.from_wkt("POLYGON ((0 0, 3 0, 3 3, 0 3, 0 0), (1 1, 2 1, 2 2, 1 2, 1 1))").area
        8.0
        """
        if not isinstance(text, str):
            raise InputError(f"WKT must be a str, got {type(text).__name__}")
        try:
            with np.errstate(all="ignore"):
                geometry = shapely.from_wkt(text, on_invalid="raise")
        except shapely.errors.ShapelyError as error:
            first = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise FormatError(f"invalid WKT: {first}") from None
        if geometry is None or not isinstance(geometry, (Polygon, MultiPolygon)):
            kind = "nothing" if geometry is None else geometry.geom_type
            raise FormatError(f"WKT holds {kind}; expected a POLYGON or MULTIPOLYGON")
        if geometry.is_empty:
            raise GeometryError(f"the WKT {geometry.geom_type} is empty")
        return cls(_from_parts(_parts_of(geometry)), source=source)

    @classmethod
    def from_geojson(cls, data: str | Mapping[str, Any], *, source: str = "GeoJSON") -> FreeSpace:
        r"""Free space from GeoJSON text or an already-parsed mapping.

        Parameters
        ----------
        data : str or mapping
            A ``Polygon``, ``MultiPolygon``, ``Feature``, or a
            ``FeatureCollection`` with exactly one polygonal feature.
        source : str, keyword-only

        Returns
        -------
        FreeSpace

        Raises
        ------
        FormatError
            Invalid JSON, wrong types, malformed coordinates.
        GeometryError
            See :meth:`from_vertices`.

        Examples
        --------
        >>> FreeSpace.from_geojson('{"type": "Polygon", "coordinates": [[[0, 0], [2, 0], [0, 2]]]}').area
        2.0
        """
        if isinstance(data, str):
            try:
                data = json.loads(data)
            except json.JSONDecodeError as error:
                raise FormatError(
                    f"invalid JSON at line {error.lineno} column {error.colno}: {error.msg}"
                ) from None
            except RecursionError:
                raise FormatError("invalid JSON: nested too deeply") from None
        return cls(_from_parts(_geojson_parts(data, "GeoJSON")), source=source)

    @classmethod
    def from_mesh(
        cls, mesh: str | os.PathLike[str], *, tol: float = 1e-9, source: str | None = None
    ) -> FreeSpace:
        r"""Free space from a polyanya version 2 mesh; its polygons become the cells.

        Parameters
        ----------
        mesh : str or path-like
            A path, or the mesh text itself: a str whose first whitespace-separated
            token is ``mesh`` is read as text.
        tol : float, keyword-only
            Turns within ``tol`` radians of straight count as collinear; two
            polygons overlap when their intersection exceeds ``tol`` times the
            total area.
        source : str or None, keyword-only
            Defaults to a description of the file or text.

        Returns
        -------
        FreeSpace
            ``geometry`` is the union of the polygons, ``cells`` the polygons.

        Raises
        ------
        InputError
            A vertex beyond :data:`COORDINATE_LIMIT`.
        FormatError
            Malformed mesh (see :func:`potnav.meshio.parse_mesh`), a polygon
            that is clockwise or not convex, overlapping polygons.
        GeometryError
            A mesh without polygons.

        Examples
        --------
        >>> X = FreeSpace.from_mesh("mesh 2 4 2  0 0 2 0 -1  1.5 0 3 0 1 -1  1.5 1.5 2 1 -1"
        ...                         "  0 1.5 3 -1 1 0  3 0 1 3 -1 -1 1  3 1 2 3 0 -1 -1")
        >>> X.area, len(X.cells)
        (2.25, 2)
        """
        if isinstance(mesh, str) and mesh.split(maxsplit=1)[:1] == ["mesh"]:
            parsed, where = parse_mesh(mesh), "mesh text"
        elif isinstance(mesh, (str, os.PathLike)):
            parsed, where = read_mesh(mesh), f"mesh file {os.fspath(mesh)}"
        else:
            raise InputError(f"expected a mesh path or mesh text, got {type(mesh).__name__}")
        check_coordinates(parsed.vertices, what=f"the {where}")
        cells = [drop_repeated_points(c, what=f"mesh polygon {k}") for k, c in enumerate(parsed.cells())]
        if not cells:
            raise GeometryError(f"the {where} has no polygons")
        defects = convexity_defects(cells, collinear_tol=tol)
        if defects:
            k, reason = defects[0]
            raise FormatError(f"mesh polygon {k} {reason}")
        polygons = [Polygon(c) for c in cells]
        total = float(sum(p.area for p in polygons))
        pairs, areas = intersecting_pairs(polygons)
        overlap = areas > tol * total
        if overlap.any():
            (i, j), area = pairs[overlap][0], areas[overlap][0]
            raise FormatError(f"mesh polygons {i} and {j} overlap (intersection area {area:g})")
        union = shapely.union_all(np.asarray(polygons, dtype=object))
        label = source or f"{where} ({len(cells)} polygons)"
        return cls(union, cells=cells, source=label)

    @classmethod
    def from_occupancy(cls, grid, *, unknown: str = "obstacle", simplify: float | None = None,
                       robot_radius: float | None = None) -> FreeSpace:
        r"""Free space of an occupancy grid: a map_server YAML, a MovingAI ``.map``, or an OccupancyGrid.

        The exact union of the free pixels (:mod:`potnav.occupancy`), eroded by a disk robot's
        radius and simplified when asked (:func:`potnav.mapload.from_grid`; both only remove
        free space).

        Parameters
        ----------
        grid : str, path-like or potnav.occupancy.OccupancyGrid
        unknown : {"obstacle", "free"}, keyword-only
        simplify, robot_radius : float or None, keyword-only
            Map units.

        Returns
        -------
        FreeSpace

        Examples
        --------
        >>> from potnav.occupancy import OccupancyGrid
        >>> FreeSpace.from_occupancy(OccupancyGrid(np.array([[0, 0], [0, 100]]), resolution=0.5)).area
        0.75
        """
        from potnav.mapload import from_grid, load_map
        from potnav.occupancy import OccupancyGrid

        options = {"simplify": simplify, "robot_radius": robot_radius}
        if isinstance(grid, OccupancyGrid):
            return from_grid(grid, unknown=unknown, **options).free_space
        from potnav.mapload import is_grid_path

        if not isinstance(grid, (str, os.PathLike)) or not is_grid_path(grid):
            raise InputError(f"expected an OccupancyGrid or a .yaml/.yml/.map path, got {grid!r:.80}")
        return load_map(grid, unknown=unknown, **options).free_space

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, unknown: str | None = None, simplify: float | None = None,
             robot_radius: float | None = None) -> FreeSpace:
        r"""Load a free space from a file, choosing the format by extension.

        ``.wkt``; ``.geojson`` or ``.json``; ``.mesh``; ``.txt`` or ``.csv``
        (vertex list, see :func:`parse_vertex_list`); occupancy grids ``.yaml``/``.yml``
        (map_server) and ``.map`` (MovingAI), see :meth:`from_occupancy`.

        Parameters
        ----------
        path : str or path-like
        unknown, simplify, robot_radius : keyword-only
            See :func:`potnav.mapload.load_map` (``unknown`` for grids only).

        Returns
        -------
        FreeSpace

        Raises
        ------
        OSError
            The file cannot be read (passed through).
        FormatError
            Unknown extension, an empty or non-UTF-8 file, or content that does not parse
            (JSON nested deeper than :data:`potnav.textio.MAX_JSON_DEPTH` included).
        GeometryError
            Content that is not a valid free space.

        Examples
        --------
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     path = Path(tmp) / "room.txt"
        ...     _ = path.write_text("0 0\n2 0\n2 1\n0 1\n")
        ...     FreeSpace.load(path).area
        2.0
        """
        name = os.fspath(path)
        suffix = Path(name).suffix.lower()
        if suffix in (".yaml", ".yml", ".map") or (simplify, robot_radius, unknown) != (None, None, None):
            from potnav.mapload import load_map

            return load_map(name, unknown=unknown, simplify=simplify, robot_radius=robot_radius).free_space
        source = f"file {name}"
        if suffix == ".mesh":
            return cls.from_mesh(Path(name))
        readers = {
            ".wkt": lambda text: cls.from_wkt(text, source=source),
            ".geojson": lambda text: cls.from_geojson(parse_json(text, source=name), source=source),
            ".json": lambda text: cls.from_geojson(parse_json(text, source=name), source=source),
            ".txt": lambda text: cls.from_vertices(*parse_vertex_list(text), source=source),
            ".csv": lambda text: cls.from_vertices(*parse_vertex_list(text), source=source),
        }
        if suffix not in readers:
            raise FormatError(
                f"cannot tell the format of {name!r} from its extension {suffix!r}; "
                "expected .wkt, .geojson, .json, .mesh, .txt, .csv, .yaml, .yml or .map"
            )
        return readers[suffix](read_text(name, what="free space"))

    # ---------------------------------------------------------------- queries
    def contains(self, q: Any) -> np.ndarray:
        r"""Whether points lie in the open free space (not on its boundary).

        Parameters
        ----------
        q : (..., 2) array_like

        Returns
        -------
        (...,) bool array

        Examples
        --------
        >>> X = FreeSpace.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> X.contains([[0.5, 0.5], [1.0, 0.5]]).tolist()
        [True, False]
        """
        points = _points(q)
        return np.asarray(shapely.contains_xy(self.geometry, points[..., 0], points[..., 1]), dtype=bool)

    def require_inside(self, q: Any, *, name: str = "goal") -> np.ndarray:
        r"""Check that every point lies in the open free space.

        Parameters
        ----------
        q : (..., 2) array_like
        name : str, keyword-only
            What the points are, for the message.

        Returns
        -------
        (..., 2) float array
            A copy of ``q``.

        Raises
        ------
        OutsideFreeSpaceError
            Naming the first offending point: outside the free space, in a
            hole, or on the boundary.

        Examples
        --------
        >>> X = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 3], [0, 3]],
        ...                             holes=[[[1, 1], [2, 1], [2, 2], [1, 2]]])
        >>> X.require_inside([1.5, 1.5])
        Traceback (most recent call last):
        ...
        potnav.errors.OutsideFreeSpaceError: goal (1.5, 1.5) lies in a hole of the free space
        """
        points = _points(q)
        inside = self.contains(points)
        if inside.all():
            return points
        index = tuple(int(i) for i in np.argwhere(~inside)[0])
        point = points[index]
        label = f"{name}{list(index)}" if index else name
        where = f"{label} {_fmt(point)}"
        if not np.isfinite(point).all():
            raise OutsideFreeSpaceError(f"{where} is not a finite point")
        x, y = point
        if shapely.intersects_xy(self.geometry.boundary, x, y):
            raise OutsideFreeSpaceError(f"{where} lies on the boundary of the free space")
        shells = [Polygon(p.exterior) for p in self.components()]
        if any(shapely.contains_xy(s, x, y) for s in shells):
            raise OutsideFreeSpaceError(f"{where} lies in a hole of the free space")
        raise OutsideFreeSpaceError(f"{where} is outside the free space")

    def components(self) -> tuple[Polygon, ...]:
        r"""Return the connected components, as polygons.

        Returns
        -------
        tuple of shapely.Polygon

        Examples
        --------
        >>> X = FreeSpace.from_wkt("MULTIPOLYGON (((0 0, 1 0, 0 1, 0 0)), ((2 0, 3 0, 2 1, 2 0)))")
        >>> len(X.components())
        2
        """
        if isinstance(self.geometry, MultiPolygon):
            return tuple(self.geometry.geoms)
        return (self.geometry,)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        r"""Bounding box ``(x_min, y_min, x_max, y_max)``.

        Examples
        --------
        >>> FreeSpace.from_vertices([[0, 0], [2, 0], [0, 1]]).bounds
        (0.0, 0.0, 2.0, 1.0)
        """
        x0, y0, x1, y1 = self.geometry.bounds
        return (float(x0), float(y0), float(x1), float(y1))

    @property
    def area(self) -> float:
        r"""Area of the free space.

        Examples
        --------
        >>> FreeSpace.from_vertices([[0, 0], [2, 0], [0, 1]]).area
        1.0
        """
        return float(self.geometry.area)

    def __repr__(self) -> str:
        """Return a one-line summary."""
        parts = self.components()
        holes = sum(len(p.interiors) for p in parts)
        cells = "None" if self.cells is None else str(len(self.cells))
        box = ", ".join(f"{v:.6g}" for v in self.bounds)
        return (f"FreeSpace(area={self.area:.6g}, bounds=({box}), components={len(parts)}, holes={holes}, "
                f"cells={cells}, source={brief(self.source)})")


def _points(q: Any) -> np.ndarray:
    try:
        points = np.array(q, dtype=float)
    except (TypeError, ValueError):
        raise InputError("points must be numbers with shape (..., 2)") from None
    if points.ndim == 0 or points.shape[-1] != 2:
        raise InputError(f"points must have shape (..., 2), got {points.shape}")
    return points
