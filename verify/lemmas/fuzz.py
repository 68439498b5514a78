r"""Hypothesis strategies for fuzzing the paper's lemmas (``potnav fuzz``).

The package must not import ``tests/``, so the cell generators live here.

Notation
--------
=============  ==================================================================
symbol         meaning
=============  ==================================================================
``vertices``   CCW convex cell, ``(n, 2)``
``outlet``     outlet face index (face ``i`` is ``vertices[i] -> vertices[i+1]``)
``L``          the cell's length scale, :math:`\sqrt{\text{area}}`
``q``          a point, ``(2,)``
``qdot``       a velocity, ``(2,)``
``s, psi``     velocity as ``|qdot| = s |X(q)|`` at angle ``psi`` from ``X(q)``
``k``          dimensionless gain; the gain is ``K = k / T``, ``T`` a crossing time
=============  ==================================================================

Cell families (:func:`cells`): ``ellipse`` (corners on an ellipse, affine map, aspect
down to ``min_aspect``: slivers), ``many`` (up to ``max_vertices`` corners), ``collinear``
(faces split by a vertex pushed outward by a relative ``10**-6 .. 10**-2``: nearly
collinear edges; or, ``splits="collinear"``, by a vertex exactly on the face), all at
scales ``10**scale_exponents`` (tiny and huge).  A cell can also be drawn from a list of
``(vertices, outlet)`` pairs (:func:`cells_from_map`).  The test suite's cell strategies
(``tests/strategies.py``) are this one with other defaults.

Targeted search (:func:`exit_position_params`, :func:`grazing_velocity_params`): points
within ``10**-6 L .. 10**-1 L`` (log-uniform) of the two exit vertices and of the inlet
faces next to them, and velocities almost orthogonal to ``X``; the simplest draws (what
Hypothesis shrinks toward) are the closest ones.

Examples
--------
>>> from hypothesis import find, settings
>>> v, o = find(outlet_cells(), lambda c: len(c[0]) >= 4, settings=settings(database=None))
>>> v.shape[1], 0 <= o < len(v)
(2, True)
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from potnav.polygon import polygon_area
from potnav.errors import InputError

__all__ = [
    "cell_length",
    "cells",
    "cells_from_map",
    "exit_position_params",
    "gains",
    "grazing_velocity_params",
    "outlet_cells",
    "position_params",
    "place_point",
    "velocity_params",
]

_unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


def cell_length(vertices) -> float:
    """Square root of the polygon's area (shoelace), a length scale ``L``.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        The polygon's vertices.

    Examples
    --------
    >>> cell_length([[0, 0], [2, 0], [2, 2], [0, 2]])
    2.0
    """
    return math.sqrt(polygon_area(vertices))


@st.composite
def cells(
    draw,
    *,
    min_vertices: int = 3,
    max_vertices: int = 24,
    min_aspect: float = 0.02,
    scale_exponents: tuple[float, float] = (-4.0, 4.0),
    max_gap_ratio: float = 6.0,
    bump_exponents: tuple[float, float] = (-6.0, -2.0),
    max_offset: float = 5.0,
    splits: str = "bump",
) -> np.ndarray:
    r"""Return a random convex CCW polygon ``(n, 2)``.

    Parameters
    ----------
    min_vertices, max_vertices : int
        Number of corners before face splits.
    min_aspect : float
        Smallest axis ratio of the ellipse (slivers), in (0, 1].
    scale_exponents : (float, float)
        Size ``10**e``, ``e`` in this range.
    max_gap_ratio : float
        Largest ratio of two angular gaps between corners.
    bump_exponents : (float, float)
        A split face gets a vertex pushed outward by ``10**e`` times the face length.
    max_offset : float
        Translation, in units of the size, per coordinate in ``[-max_offset, max_offset]``.
    splits : {"bump", "collinear", "none"}
        How faces are split: ``"bump"`` (a quarter of the faces, vertex pushed outward),
        ``"collinear"`` (a quarter of the faces, a vertex *on* the face at a fraction in
        ``[0.2, 0.8]``, as T-junctions produce) or not at all.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        Convex in exact arithmetic (corners on an ellipse; bumps are smaller than the
        turning they sit in), counter-clockwise, no duplicate consecutive vertices;
        :meth:`potnav.cell.Cell.build` may still reject it.

    Raises
    ------
    InputError
        Unknown ``splits``.

    Examples
    --------
    >>> from hypothesis import find, settings
    >>> v = find(cells(), lambda v: len(v) > 5, settings=settings(database=None))
    >>> v.ndim, v.shape[1]
    (2, 2)
    """
    if splits not in ("bump", "collinear", "none"):
        raise InputError(f"splits must be 'bump', 'collinear' or 'none', got {splits!r}")
    n = draw(st.integers(min_vertices, max_vertices))
    w = np.array(draw(st.lists(st.floats(1.0, max_gap_ratio), min_size=n, max_size=n)))
    ang = draw(st.floats(0.0, 2 * math.pi)) + 2 * math.pi * np.cumsum(w) / w.sum()
    aspect = draw(st.floats(min_aspect, 1.0))
    pts = np.column_stack([np.cos(ang), aspect * np.sin(ang)])
    rot = draw(st.floats(0.0, 2 * math.pi))
    c, s = math.cos(rot), math.sin(rot)
    size = 10.0 ** draw(st.floats(*scale_exponents))
    off = np.array(draw(st.tuples(st.floats(-max_offset, max_offset), st.floats(-max_offset, max_offset))))
    pts = size * (pts @ np.array([[c, s], [-s, c]]) + off)
    if splits == "none":
        return pts
    out = []
    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        out.append(a)
        if splits == "collinear":
            if draw(st.booleans()) and draw(st.booleans()):
                out.append(a + draw(st.floats(0.2, 0.8)) * (b - a))
        elif draw(st.integers(0, 3)) == 0:
            e = b - a
            bump = 10.0 ** draw(st.floats(*bump_exponents))
            # outward normal of a CCW face is (e_y, -e_x); keep the bump below the turning
            out.append(0.5 * (a + b) + bump * 0.25 * np.array([e[1], -e[0]]) * _turn(pts, i))
    return np.array(out)


def _turn(pts: np.ndarray, i: int) -> float:
    """Return the smaller exterior turning angle (radians) at the two ends of face ``i``."""
    n = len(pts)

    def ext(j):
        u = pts[j] - pts[j - 1]
        v = pts[(j + 1) % n] - pts[j]
        return abs(math.atan2(u[0] * v[1] - u[1] * v[0], u @ v))

    return min(ext(i), ext((i + 1) % n))


@st.composite
def outlet_cells(draw, *, pool=None, polygons=None) -> tuple[np.ndarray, int]:
    """``(vertices, outlet)``: a random cell (or one of ``pool``) and an outlet face.

    Parameters
    ----------
    pool : sequence of (ndarray (n, 2), int), optional
        Cells with their outlets (e.g. :func:`cells_from_map`); drawn from instead.
    polygons : SearchStrategy of ndarray (n, 2), optional
        Strategy of the cell's vertices (CCW, convex) when there is no ``pool``; default
        :func:`cells` with its defaults (``cells(max_vertices=6)`` etc. for others).

    Examples
    --------
    >>> from hypothesis import find, settings
    >>> sq = (np.array([[0., 0], [1, 0], [1, 1], [0, 1]]), 2)
    >>> v, o = find(outlet_cells(pool=[sq]), lambda c: True, settings=settings(database=None))
    >>> o
    2
    """
    if pool:
        return draw(st.sampled_from(list(pool)))
    v = draw(cells() if polygons is None else polygons)
    return v, draw(st.integers(0, len(v) - 1))


def position_params() -> st.SearchStrategy[tuple]:
    """Raw parameters ``(kind, face, a, b, margin_exp)`` of a point; see :func:`place_point`.

    ``kind`` is ``"interior"`` (fan triangle of the vertex mean), ``"near_vertex"``,
    ``"near_face"`` or ``"face"`` (on a face, for inlet starts).
    """
    return st.tuples(
        st.sampled_from(["interior", "near_vertex", "near_face", "face"]),
        st.integers(0, 10_000),
        _unit,
        _unit,
        st.floats(-6.0, -1.0),
    )


def exit_position_params() -> st.SearchStrategy[tuple]:
    r"""Raw parameters ``(kind, side, a, b, c)`` of a point near an exit vertex; see :func:`place_point`.

    ``kind`` is ``"exit_inlet"`` (near the inlet face next to the exit vertex ``side``:
    ``a`` sets the distance along the face, ``b`` the distance from it) or
    ``"exit_vertex"`` (polar about the exit vertex: ``a`` the radius, ``b`` the angle as a
    fraction of the interior angle, from the inlet face).  ``side`` 0 is the outlet's first
    vertex, 1 its second; ``a, b, c`` are in ``[0, 1]`` and 0 is the closest (Hypothesis
    shrinks toward it); ``c`` is unused (it keeps the shape of :func:`position_params`).
    """
    return st.tuples(st.sampled_from(["exit_inlet", "exit_vertex"]), st.integers(0, 1), _unit, _unit, _unit)


def _log_distance(u: float, *, lo: float = -6.0, hi: float = -1.0) -> float:
    """``10**(lo + (hi - lo) u)``: ``u`` in ``[0, 1]`` to a log-uniform relative distance."""
    return 10.0 ** (lo + (hi - lo) * float(u))


def _ray_length(v: np.ndarray, p: np.ndarray, d: np.ndarray) -> float:
    """Largest ``t`` with ``p + t d`` in the closed convex CCW polygon ``v`` ``(n, 2)`` (``p`` inside)."""
    e = np.roll(v, -1, axis=0) - v
    n_in = np.column_stack([-e[:, 1], e[:, 0]])  # inward normals (unnormalised) of a CCW polygon
    dist = np.einsum("fk,fk->f", p - v, n_in)
    rate = n_in @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rate < 0, dist / -rate, np.inf)
    return float(max(t.min(), 0.0))


def _exit_point(v: np.ndarray, outlet: int, params) -> np.ndarray:
    """Return a point near an exit vertex of the cell ``v`` (see :func:`exit_position_params`)."""
    kind, side, a, b, _ = params
    n = len(v)
    if side % 2 == 0:  # first outlet vertex; its inlet face comes before the outlet
        V, W, U = v[outlet % n], v[(outlet - 1) % n], v[(outlet + 1) % n]
    else:
        V, W, U = v[(outlet + 1) % n], v[(outlet + 2) % n], v[outlet % n]
    t_in = (W - V) / np.hypot(*(W - V))  # along the inlet face, away from the vertex
    t_out = (U - V) / np.hypot(*(U - V))  # along the outlet face
    L = cell_length(v)
    if kind == "exit_inlet":
        foot = V + min(_log_distance(a) * L, 0.5 * float(np.hypot(*(W - V)))) * t_in
        n_in = t_out - (t_out @ t_in) * t_in  # inward normal of the inlet face
        n_in = n_in / np.hypot(*n_in)
        return foot + min(_log_distance(b) * L, 0.5 * _ray_length(v, foot, n_in)) * n_in
    psi = math.atan2(abs(t_in[0] * t_out[1] - t_in[1] * t_out[0]), float(t_in @ t_out))
    f = min(max(float(b), 1e-6), 1.0 - 1e-6)
    c, s = math.cos(f * psi), math.sin(f * psi)
    sign = 1.0 if t_in[0] * t_out[1] - t_in[1] * t_out[0] > 0 else -1.0
    d = np.array([c * t_in[0] - sign * s * t_in[1], sign * s * t_in[0] + c * t_in[1]])
    return V + min(_log_distance(a) * L, 0.5 * _ray_length(v, V, d)) * d


def place_point(vertices, params, *, face_margin: float = 0.02, outlet: int | None = None) -> np.ndarray:
    r"""Turn :func:`position_params` or :func:`exit_position_params` into a point ``(2,)`` of the closed cell.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
    params : tuple
        ``(kind, face, a, b, margin_exp)``; ``face`` is taken modulo ``n``.  For the exit
        kinds ``(kind, side, a, b, c)``.
    face_margin : float
        ``"face"`` points sit at a fraction in ``[face_margin, 1 - face_margin]`` of a face.
    outlet : int, optional
        The outlet face; needed by the exit kinds.

    Returns
    -------
    numpy.ndarray, shape (2,)

    Raises
    ------
    InputError
        An exit kind without ``outlet``.

    Examples
    --------
    >>> sq = np.array([[0., 0], [1, 0], [1, 1], [0, 1]])
    >>> place_point(sq, ("face", 0, 0.5, 0.0, -3.0)).tolist()
    [0.5, 0.0]
    >>> bool(np.all(np.abs(place_point(sq, ("near_vertex", 1, 0.5, 0.5, -4.0)) - [1, 0]) < 1e-3))
    True
    >>> q = place_point(sq, ("exit_inlet", 0, 0.0, 0.0, 0.0), outlet=2)  # 1e-6 from (1, 1) and x = 1
    >>> np.round((1 - q) * 1e6, 6).tolist()
    [1.0, 1.0]
    """
    v = np.asarray(vertices, dtype=float)
    kind, face, a, b, me = params
    if kind in ("exit_inlet", "exit_vertex"):
        if outlet is None:
            raise InputError(f"a {kind!r} point needs the outlet")
        return _exit_point(v, int(outlet), params)
    n = len(v)
    i = int(face) % n
    p0, p1 = v[i], v[(i + 1) % n]
    c = v.mean(axis=0)
    m = 10.0**me
    if kind == "face":
        f = face_margin + (1 - 2 * face_margin) * a
        return p0 + f * (p1 - p0)
    if kind == "near_face":
        f = face_margin + (1 - 2 * face_margin) * a
        return (1 - m) * (p0 + f * (p1 - p0)) + m * c
    if kind == "near_vertex":
        # toward the mean from the vertex, spread over the fan between its faces
        tgt = p0 + (1 - b) * (c - p0) + b * 0.5 * (p1 - p0)
        return p0 + m * (0.5 + a) / 1.5 * (tgt - p0)
    if a + b > 1.0:
        a, b = 1.0 - a, 1.0 - b
    return c + (1.0 - m) * (a * (p0 - c) + b * (p1 - c))


def velocity_params(*, max_angle: float = math.pi / 2, speed_exponents=(-2.0, 1.0)):
    r"""Velocity parameters ``(s, psi)``: ``|qdot| = s |X|`` at angle ``psi`` from ``X``.

    With ``max_angle = pi/2`` (open bound) every velocity satisfies
    :math:`\dot q^T X > 0`, the hypothesis of Lemmas 3.3 and 3.4; ``psi = 0``, ``s = 1``
    is the integral curve itself.

    Parameters
    ----------
    max_angle : float, keyword-only
        Bound of ``|psi|``, radians.
    speed_exponents : (float, float), keyword-only
        Range of ``e`` in the speed ratio ``s = 10**e``.

    Examples
    --------
    >>> from hypothesis import find, settings
    >>> s, psi = find(velocity_params(), lambda p: True, settings=settings(database=None))
    >>> bool(s > 0 and abs(psi) < np.pi / 2)
    True
    """
    lim = math.nextafter(max_angle, 0.0)
    return st.tuples(
        st.floats(*speed_exponents).map(lambda e: 10.0**e),
        st.floats(-lim, lim),
    )


def grazing_velocity_params(*, max_angle: float = math.pi / 2, speed_exponents=(-2.0, 1.0)):
    r"""Velocity parameters ``(s, psi)``, ``|psi| = (1 - 10**-6 .. 10**-1) max_angle``.

    Velocities almost orthogonal to ``X`` that still satisfy :math:`\dot q^T X > 0`
    (``max_angle = pi/2``); ``u = 0`` (the shrink target) is the farthest from ``max_angle``.

    Parameters
    ----------
    max_angle : float, keyword-only
        Bound of ``|psi|``, radians.
    speed_exponents : (float, float), keyword-only
        Range of ``e`` in the speed ratio ``s = 10**e``.

    Examples
    --------
    >>> from hypothesis import find, settings
    >>> s, psi = find(grazing_velocity_params(), lambda p: True, settings=settings(database=None))
    >>> bool(0.9 * np.pi / 2 <= abs(psi) < np.pi / 2)
    True
    """
    def build(p):
        s, sign, u = p
        return s, sign * max_angle * (1.0 - _log_distance(1.0 - u))

    return st.tuples(st.floats(*speed_exponents).map(lambda e: 10.0**e), st.sampled_from([1.0, -1.0]),
                     _unit).map(build)


def gains(*, exponents=(-2.0, 2.0)) -> st.SearchStrategy[float]:
    """Dimensionless gains ``k = 10**e`` (the gain is ``K = k / T``).

    Parameters
    ----------
    exponents : (float, float), keyword-only
        Range of ``e`` in ``k = 10**e``.

    Examples
    --------
    >>> from hypothesis import find, settings
    >>> k = find(gains(), lambda k: True, settings=settings(database=None))
    >>> 0.01 <= k <= 100
    True
    """
    return st.floats(*exponents).map(lambda e: 10.0**e)


def cells_from_map(path, *, method: str = "auto") -> list[tuple[np.ndarray, int]]:
    """``(vertices, outlet)`` of every non-goal cell of a deployed map.

    The map is loaded with :meth:`potnav.geometry.FreeSpace.load` and deployed toward a
    representative interior point of its largest component.

    Parameters
    ----------
    path : str or path-like
    method : str
        Decomposition method for :func:`potnav.deployment.deploy`.

    Returns
    -------
    list of (numpy.ndarray (n, 2), int)

    Raises
    ------
    InputError
        The map has no cell with an outlet.
    """
    import shapely

    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace

    fs = FreeSpace.load(path)
    geom = fs.geometry
    parts = list(getattr(geom, "geoms", [geom]))
    big = max(parts, key=lambda g: g.area)
    goal = np.array(shapely.point_on_surface(big).coords[0])
    dep = deploy(fs, goal, method=method)
    out = [(np.asarray(c.vertices, dtype=float), int(c.outlet)) for c in dep.cells if c.outlet is not None]
    if not out:
        raise InputError(f"{path}: the deployment has no cell with an outlet")
    return out
