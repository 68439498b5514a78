"""Tests for potnav.decomposition: CDT, Hertel-Mehlhorn, the optimal DP, check_exact.

Oracles: shapely (areas, convex hulls, polygonize) and a brute-force search over
sets of non-crossing diagonals for the minimum convex decomposition.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import LineString, MultiPolygon, Polygon, box

from potnav.decomposition import ExactnessReport, check_exact, decompose
from potnav.errors import DecompositionError, GeometryError, InputError
from potnav.geometry import FreeSpace

# ------------------------------------------------------------------ strategies


@st.composite
def star_polygons(draw, min_n: int = 3, max_n: int = 12) -> Polygon:
    """Star-shaped polygon: sorted angles (every gap < pi) with random radii."""
    n = draw(st.integers(min_n, max_n))
    gaps = np.array(draw(st.lists(st.floats(0.6, 1.0), min_size=n, max_size=n)))
    radii = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    theta = 2 * math.pi * np.cumsum(gaps) / gaps.sum()
    return Polygon(np.c_[radii * np.cos(theta), radii * np.sin(theta)])


@st.composite
def boxes_with_holes(draw) -> Polygon:
    """A box with a toothed bottom edge and small squares/triangles on a grid."""
    rows, cols = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    teeth = draw(st.lists(st.floats(-0.3, 0.0), min_size=1, max_size=6))
    xs = np.linspace(0, cols, len(teeth) + 2)[1:-1]
    shell = [(0.0, 0.0), *zip(xs, teeth), (cols, 0.0), (cols, rows), (0.0, rows)]
    holes = []
    for r, c in itertools.product(range(rows), range(cols)):
        kind = draw(st.sampled_from(["none", "square", "triangle"]))
        if kind == "none":
            continue
        size = draw(st.floats(0.1, 0.35))
        dx, dy = draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.1, 0.1))
        phase = draw(st.floats(0.0, 2 * math.pi))
        corners = 4 if kind == "square" else 3
        angles = phase + 2 * math.pi * np.arange(corners) / corners
        holes.append(np.c_[c + 0.5 + dx + size * np.cos(angles), r + 0.5 + dy + size * np.sin(angles)])
    return Polygon(shell, holes)


@st.composite
def skylines(draw, max_columns: int = 3) -> Polygon:
    """Rectilinear polygon over unit columns with integer top and bottom profiles.

    Equal neighbouring heights leave collinear vertices in the boundary, and the
    grid makes diagonals collinear with edges: the degenerate cases.
    """
    tops = draw(st.lists(st.integers(1, 3), min_size=1, max_size=max_columns))
    bottoms = draw(st.lists(st.integers(-2, 0), min_size=len(tops), max_size=len(tops)))
    ring = [p for c, y in enumerate(bottoms) for p in ((c, y), (c + 1, y))]
    ring += [p for c, y in reversed(list(enumerate(tops))) for p in ((c + 1, y), (c, y))]
    return Polygon([p for k, p in enumerate(ring) if p != ring[k - 1]])


# --------------------------------------------------------------------- oracles


def vertex_set(geometry) -> set[tuple[float, float]]:
    return {tuple(p) for p in shapely.get_coordinates(geometry).tolist()}


def cell_vertex_set(cells) -> set[tuple[float, float]]:
    return {tuple(p) for cell in cells for p in cell.tolist()}


def is_convex(polygon: Polygon, rtol: float = 1e-9) -> bool:
    return polygon.convex_hull.area - polygon.area <= rtol * polygon.area


def assert_convex_ccw(cells) -> None:
    for cell in cells:
        polygon = Polygon(cell)
        assert polygon.is_valid and polygon.exterior.is_ccw and polygon.area > 0
        assert is_convex(polygon)


def brute_force_min_convex(polygon: Polygon) -> int:
    """Fewest convex pieces, trying sets of non-crossing diagonals by size."""
    xy = shapely.get_coordinates(polygon.exterior)[:-1]
    n = len(xy)
    diagonals = []
    for i, j in itertools.combinations(range(n), 2):
        if j - i == 1 or (i, j) == (0, n - 1):
            continue
        segment = LineString([xy[i], xy[j]])
        touch = segment.intersection(polygon.exterior)
        inside = polygon.contains(segment.interpolate(0.5, normalized=True))
        if inside and touch.geom_type == "MultiPoint" and len(touch.geoms) == 2:
            diagonals.append((i, j))
    edges = [LineString([xy[k], xy[(k + 1) % n]]) for k in range(n)]
    for size in range(n - 2):
        for chosen in itertools.combinations(diagonals, size):
            if any(a < c < b < d or c < a < d < b for (a, b), (c, d) in itertools.combinations(chosen, 2)):
                continue
            lines = edges + [LineString([xy[a], xy[b]]) for a, b in chosen]
            faces = shapely.get_parts(shapely.polygonize(lines))
            if len(faces) == size + 1 and all(is_convex(f) for f in faces):
                return size + 1
    raise AssertionError("no convex decomposition found")


# ----------------------------------------------------------------------- tests

L_SHAPE = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
PLUS = Polygon(
    [(1, 0), (2, 0), (2, 1), (3, 1), (3, 2), (2, 2), (2, 3), (1, 3), (1, 2), (0, 2), (0, 1), (1, 1)]
)


@pytest.mark.parametrize(
    ("polygon", "counts"),
    [
        (box(0, 0, 1, 1), {"triangles": 2, "hm": 1, "optimal": 1}),
        (L_SHAPE, {"triangles": 4, "hm": 2, "optimal": 2}),
        (PLUS, {"triangles": 10, "optimal": 3}),
    ],
)
def test_known_counts(polygon, counts):
    for method, expected in counts.items():
        cells = decompose(polygon, method=method)
        assert len(cells) == expected, method
        assert check_exact(polygon, cells).ok


def test_collinear_vertices_stay_in_one_cell():
    square = Polygon([(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 2), (0, 2), (0, 1)])
    for method in ("hm", "optimal"):
        (cell,) = decompose(square, method=method)
        assert len(cell) == 8 and Polygon(cell).area == pytest.approx(4.0)
        assert check_exact(square, [cell]).ok


@given(boxes_with_holes())
def test_triangles_are_an_exact_cdt(polygon):
    cells = decompose(polygon, method="triangles")
    n = len(shapely.get_coordinates(polygon)) - 1 - len(polygon.interiors)
    assert len(cells) == n + 2 * len(polygon.interiors) - 2  # Euler, no added vertices
    assert all(len(c) == 3 for c in cells)
    assert cell_vertex_set(cells) == vertex_set(polygon)
    assert check_exact(polygon, cells).ok


@given(st.one_of(boxes_with_holes(), star_polygons()))
def test_hm_is_exact_and_maximal(polygon):
    cells = decompose(polygon)
    report = check_exact(polygon, cells)
    assert report.ok, report.messages
    assert_convex_ccw(cells)
    assert len(cells) <= len(decompose(polygon, method="triangles"))
    assert cell_vertex_set(cells) == vertex_set(polygon)
    pieces = [Polygon(c) for c in cells]
    for a, b in itertools.combinations(pieces, 2):
        if a.intersection(b).length > 0:  # neighbours: their union must not be convex
            # strict oracle: a dent HM rejected (reflex beyond collinear_tol) may be tiny in area
            assert not is_convex(a.union(b), rtol=1e-14)


@given(star_polygons(max_n=9))
def test_optimal_equals_brute_force(polygon):
    optimal = decompose(polygon, method="optimal")
    hm = decompose(polygon, method="hm")
    assert len(optimal) == brute_force_min_convex(polygon)
    assert len(optimal) <= len(hm) <= 4 * len(optimal)
    assert check_exact(polygon, optimal).ok
    assert_convex_ccw(optimal)


@given(skylines())
def test_optimal_equals_brute_force_with_collinear_vertices(polygon):
    optimal = decompose(polygon, method="optimal")
    assert len(optimal) == brute_force_min_convex(polygon)
    assert len(optimal) <= len(decompose(polygon, method="hm"))
    assert check_exact(polygon, optimal).ok


@given(star_polygons(min_n=10, max_n=40))
def test_optimal_is_exact_and_not_worse_than_hm(polygon):
    optimal = decompose(polygon, method="optimal")
    assert check_exact(polygon, optimal).ok
    assert len(optimal) <= len(decompose(polygon))


@pytest.mark.parametrize(
    ("geometry", "match"),
    [
        (Polygon(box(0, 0, 3, 3).exterior, [box(1, 1, 2, 2).exterior.coords]), "has 1 hole"),
        (MultiPolygon([box(0, 0, 1, 1), box(2, 0, 3, 1)]), "has 2 components"),
    ],
)
def test_optimal_refuses_holes_and_components(geometry, match):
    with pytest.raises(DecompositionError, match=match) as info:
        decompose(geometry, method="optimal")
    assert "\n" not in str(info.value)


def test_multipolygon_decomposes_each_component():
    geometry = MultiPolygon([L_SHAPE, Polygon(box(3, 0, 6, 3).exterior, [box(4, 1, 5, 2).exterior.coords])])
    for method in ("hm", "triangles"):
        cells = decompose(FreeSpace(geometry), method=method)
        assert check_exact(geometry, cells).ok
        for cell in cells:
            assert sum(Polygon(cell).within(part) for part in geometry.geoms) == 1


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: decompose(L_SHAPE, method="keil"), InputError, "unknown decomposition method 'keil'"),
        (lambda: decompose("POLYGON ((0 0, 1 0, 0 1, 0 0))"), InputError, "expected a FreeSpace"),
        (lambda: decompose(Polygon([(0, 0), (2, 2), (2, 0), (0, 2)])), GeometryError, r"shell self-intersects at \(1, 1\)"),
        (lambda: check_exact(L_SHAPE, [[[0, 0], [1, 0]]]), InputError, "cell 0 must have shape"),
    ],
)
def test_bad_input(call, error, match):
    with pytest.raises(error, match=match) as info:
        call()
    assert "\n" not in str(info.value)


def wiggly_free_space(n_shell: int = 7500, n_holes: int = 50, hole_vertices: int = 50) -> Polygon:
    rng = np.random.default_rng(7)
    theta = np.linspace(0, 2 * math.pi, n_shell, endpoint=False)
    radius = 100 + 5 * np.sin(37 * theta) + rng.uniform(-1, 1, n_shell)
    shell = np.c_[radius * np.cos(theta), radius * np.sin(theta)]
    side = math.ceil(math.sqrt(n_holes))
    centres = [(-50 + 100 * (a + 0.5) / side, -50 + 100 * (b + 0.5) / side) for a in range(side) for b in range(side)]
    phi = np.linspace(0, 2 * math.pi, hole_vertices, endpoint=False)
    holes = []
    for cx, cy in centres[:n_holes]:
        r = 3 + 0.5 * rng.uniform(-1, 1, hole_vertices)
        holes.append(np.c_[cx + r * np.cos(phi), cy + r * np.sin(phi)])
    return Polygon(shell, holes)


def test_ten_thousand_vertices_with_holes_decompose_exactly():
    """Correctness only; the time is measured by ``potnav bench`` (verify/bench/bench.py)."""
    polygon = wiggly_free_space()
    assert len(shapely.get_coordinates(polygon)) - 51 == 10_000
    cells = decompose(polygon)
    report = check_exact(polygon, cells)
    assert report.ok, report.messages
    # every vertex is used, none is added, and Hertel-Mehlhorn merged triangles
    used = np.unique(np.concatenate(cells), axis=0)
    np.testing.assert_array_equal(used, np.unique(shapely.get_coordinates(polygon), axis=0))
    assert len(cells) < len(decompose(polygon, method="triangles"))


# ----------------------------------------------------------------- check_exact

SQUARE = box(0, 0, 2, 2)
LEFT = [[0, 0], [1, 0], [1, 2], [0, 2]]
RIGHT = [[1, 0], [2, 0], [2, 2], [1, 2]]


def test_exact_report_fields_when_ok():
    report = check_exact(SQUARE, [LEFT, RIGHT])
    assert report == ExactnessReport(True, 0.0, (), (), (), True, ())
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.ok = False  # type: ignore[misc]


def test_t_junction_is_reported_and_a_collinear_vertex_fixes_it():
    quarters = [[[1, 0], [2, 0], [2, 1], [1, 1]], [[1, 1], [2, 1], [2, 2], [1, 2]]]
    report = check_exact(SQUARE, [LEFT, *quarters])
    assert not report.ok and not report.coverage_valid
    assert report.partial_contacts == ((0, 1), (0, 2))
    assert report.coverage_error == 0.0 and report.overlaps == () and report.nonconvex == ()
    split = [[0, 0], [1, 0], [1, 1], [1, 2], [0, 2]]  # the same cell with the junction vertex
    assert check_exact(SQUARE, [split, *quarters]).ok


def test_overlap_gap_outside_and_nonconvex_are_reported():
    overlap = check_exact(SQUARE, [[[0, 0], [1.5, 0], [1.5, 2], [0, 2]], RIGHT])
    assert overlap.overlaps == ((0, 1),) and overlap.coverage_error == 0.0  # the union is still exact
    gap = check_exact(SQUARE, [LEFT])
    assert gap.coverage_error == pytest.approx(2.0) and any("miss area 2" in m for m in gap.messages)
    outside = check_exact(box(0, 0, 1, 2), [LEFT, RIGHT])
    assert outside.coverage_error == pytest.approx(2.0) and any("outside" in m for m in outside.messages)
    dart = [[1, 0], [2, 0], [2, 2], [1.7, 1]]
    nonconvex = check_exact(SQUARE, [LEFT, dart, [[1, 0], [1.7, 1], [2, 2], [1, 2]]])
    assert nonconvex.nonconvex == (1,) and any("cell 1 has a reflex angle" in m for m in nonconvex.messages)
    clockwise = check_exact(SQUARE, [LEFT, RIGHT[::-1]])
    assert clockwise.nonconvex == (1,) and not clockwise.ok
    for report in (overlap, gap, outside, nonconvex, clockwise):
        assert not report.ok and report.messages and all("\n" not in m for m in report.messages)


@pytest.mark.parametrize(("shift", "ok"), [(1e-12, True), (1e-3, False)])
def test_a_gap_counts_only_above_the_tolerance(shift, ok):
    moved = [[1 + shift, 0], [2, 0], [2, 2], [1, 2]]  # leaves a sliver of area shift
    report = check_exact(SQUARE, [LEFT, moved], tol=1e-9)
    assert report.ok is ok
    assert report.coverage_error == pytest.approx(shift, rel=1e-3)
