r"""Conservative shrinking of a free space: a disk robot's configuration space, and simplification.

Both operations return a subset of the input, so what potnav certifies on the
result holds on the input too.

:func:`erode` is the configuration space of a disk robot of radius ``R``:
``X_R = {q : the closed disk of radius R about q lies in X}`` (the erosion of X
by the disk). The default draws it with shapely's ``buffer(-R)`` and *mitre*
joins: every edge moves inwards by exactly ``R``, and around an obstacle's
corner the arc of ``X_R`` is replaced by the two offset lines extended to their
meeting point (bevelled no closer than ``mitre_limit R``), a polygon that
encloses the arc; so the result lies inside ``X_R`` and has no more vertices
than X (a pixel map's corners are square: the loss is ``(1 - pi/4) R^2`` per
obstacle corner). With ``join_style="round"`` the arcs are drawn as chords of a
circle of radius ``R / cos(pi / (4 quad_segs))``, tangent to the circle of
radius ``R`` (every edge then moves by that raised distance). A margin ``atol``
guards against rounding. Components of X that vanish, or split into several,
are reported.

:func:`simplify_inside` reduces the vertex count (staircases of traced pixels)
by at most ``tol``: X is eroded by ``tol / 2`` (mitre joins), simplified by
``tol / 2`` (Douglas-Peucker, topology preserved), intersected with X and rid
of slivers smaller than ``(tol / 10)^2``. Passages narrower than ``tol`` may close.

Notation
--------
=========  ======================================================
X          the free space (closed polygon set)
R          robot radius (map units), ``R >= 0``
X_R        the eroded free space (configuration space of the disk)
tol        simplification tolerance (map units)
=========  ======================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import shapely
from shapely.geometry import MultiPolygon, Polygon

from potnav.errors import GeometryError, InputError

__all__ = ["Erosion", "erode", "polygon_parts", "simplify_inside"]


def polygon_parts(geometry) -> list[Polygon]:
    """Return the non-empty polygons of a shapely geometry (collections flattened; points and lines dropped).

    Parameters
    ----------
    geometry : shapely.Geometry
        Any geometry (a polygon, a multi-polygon, a collection).

    Returns
    -------
    list of shapely.Polygon
        Its polygons of positive area.
    """
    parts = shapely.get_parts(geometry)
    polygons = []
    for part in parts:
        if isinstance(part, Polygon) and not part.is_empty and part.area > 0:
            polygons.append(part)
        elif isinstance(part, (MultiPolygon, shapely.GeometryCollection)):
            polygons.extend(polygon_parts(part))
    return polygons


def _polygonal(parts: list[Polygon]):
    if not parts:
        return shapely.Polygon()
    return parts[0] if len(parts) == 1 else MultiPolygon(parts)


def _nonnegative(value: float, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{name} must be finite and >= 0, got {value!r}")
    return value


@dataclass(frozen=True)
class Erosion:
    r"""The result of :func:`erode`.

    Attributes
    ----------
    geometry : shapely.Polygon or shapely.MultiPolygon
        Inside the true erosion ``X_R``; may be empty.
    radius : float
        ``R``.
    buffer_distance : float
        The distance actually used (``R`` raised for the chords, plus ``atol``).
    components_before, components_after : int
    vanished : tuple of int
        Indices of X's components (in ``shapely.get_parts`` order) of which nothing is left.
    split : tuple of (int, int)
        ``(component, number of parts)`` for components that fell apart.
    """

    geometry: object
    radius: float
    buffer_distance: float
    components_before: int
    components_after: int
    vanished: tuple[int, ...]
    split: tuple[tuple[int, int], ...]

    def summary(self) -> str:
        """One line: what the erosion did to the components."""
        text = (f"robot radius {self.radius:g}: {self.components_before} free-space component(s) -> "
                f"{self.components_after}")
        if self.vanished:
            text += f"; vanished: {', '.join(map(str, self.vanished))}"
        if self.split:
            text += "; split: " + ", ".join(f"{k} into {n}" for k, n in self.split)
        return text

    def to_dict(self) -> dict:
        """Plain data (for a certificate)."""
        return {"robot_radius": self.radius, "buffer_distance": self.buffer_distance,
                "components_before": self.components_before, "components_after": self.components_after,
                "vanished": list(self.vanished), "split": [list(s) for s in self.split]}


def erode(geometry, radius: float, *, join_style: str = "mitre", quad_segs: int = 4,
          mitre_limit: float = 10.0, atol: float = 1e-9) -> Erosion:
    r"""Erode a free space by a disk of radius ``R`` (conservatively, see the module docstring).

    Parameters
    ----------
    geometry : shapely.Polygon or shapely.MultiPolygon
    radius : float
        ``R >= 0``.
    join_style : {"mitre", "round"}, keyword-only
    quad_segs : int, keyword-only
        Round joins: segments per quarter circle.
    mitre_limit : float, keyword-only
        Mitre joins: a corner sharper than this ratio is bevelled (at that distance, >= 1).
    atol : float, keyword-only
        Extra buffer distance, relative to ``max(1, extent)`` of the geometry, against rounding.

    Returns
    -------
    Erosion

    Examples
    --------
    >>> room = shapely.box(0, 0, 4, 2).difference(shapely.box(1.9, 0, 2.1, 1.8))
    >>> e = erode(room, 0.2)
    >>> e.components_after, e.split, round(e.geometry.geoms[0].bounds[0], 6)
    (2, ((0, 2),), 0.2)
    >>> bool(shapely.distance(room.boundary, e.geometry.boundary) >= 0.2)
    True
    """
    R = _nonnegative(radius, "robot radius")
    if join_style not in ("mitre", "round"):
        raise InputError(f"join_style must be 'mitre' or 'round', got {join_style!r}")
    if not isinstance(quad_segs, int) or quad_segs < 1:
        raise InputError(f"quad_segs must be a positive integer, got {quad_segs!r}")
    if not mitre_limit >= 1:
        raise InputError(f"mitre_limit must be >= 1, got {mitre_limit!r}")
    before = polygon_parts(geometry)
    if R == 0:
        return Erosion(geometry, 0.0, 0.0, len(before), len(before), (), ())
    x0, y0, x1, y1 = shapely.total_bounds(geometry)
    distance = R / math.cos(math.pi / (4 * quad_segs)) if join_style == "round" else R
    distance += atol * max(1.0, x1 - x0, y1 - y0)
    eroded = [polygon_parts(shapely.buffer(p, -distance, quad_segs=quad_segs, join_style=join_style,
                                           mitre_limit=mitre_limit)) for p in before]
    vanished = tuple(k for k, parts in enumerate(eroded) if not parts)
    split = tuple((k, len(parts)) for k, parts in enumerate(eroded) if len(parts) > 1)
    after = [p for parts in eroded for p in parts]
    return Erosion(_polygonal(after), R, distance, len(before), len(after), vanished, split)


def simplify_inside(geometry, tol: float):
    r"""Fewer vertices, never more free space: a subset of ``geometry`` within about ``tol`` of it.

    Parameters
    ----------
    geometry : shapely.Polygon or shapely.MultiPolygon
    tol : float
        Map units, ``> 0``.

    Returns
    -------
    shapely.Polygon or shapely.MultiPolygon
        Contained in ``geometry``.

    Raises
    ------
    GeometryError
        Nothing is left (every part thinner than about ``tol``).

    Examples
    --------
    >>> stairs = shapely.Polygon([(0, 0), (4, 0), (4, 4), (3, 4), (3, 3), (2, 3), (2, 2), (1, 2), (1, 1), (0, 1)])
    >>> s = simplify_inside(stairs, 1.0)
    >>> len(s.exterior.coords) < len(stairs.exterior.coords), bool(stairs.covers(s))
    (True, True)
    """
    tol = _nonnegative(tol, "simplify tolerance")
    if tol == 0:
        return geometry
    inner = shapely.buffer(geometry, -tol / 2, join_style="mitre")
    simple = shapely.simplify(inner, tol / 2, preserve_topology=True)
    kept = shapely.intersection(shapely.make_valid(simple), geometry)
    parts = [p for p in polygon_parts(kept) if p.area > (tol / 10) ** 2]
    if not parts:
        raise GeometryError(f"nothing of the free space is left after simplifying by {tol:g}")
    return shapely.orient_polygons(_polygonal(parts))
