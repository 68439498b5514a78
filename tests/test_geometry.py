"""Tests for potnav.geometry: FreeSpace constructors, validation and queries.

The arena meshes come from the polyanya data (Copyright (c) 2017 Michael Cui,
Daniel Harabor; MIT licence), bundled with potnav as package data
(``potnav.examples.data_path``).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import MultiPolygon, Polygon

from helpers import DATA
from potnav.decomposition import check_exact
from potnav.errors import FormatError, GeometryError, InputError, OutsideFreeSpaceError
from potnav.geometry import FreeSpace, as_polygonal, convexity_defects, parse_vertex_list
from potnav.meshio import Mesh, format_mesh

SHELL = [(0, 0), (4, 0), (4, 4), (0, 4)]
HOLE = [(1, 1), (2, 1), (2, 2), (1, 2)]
WKT = "POLYGON ((0 0, 4 0, 4 4, 0 4, 0 0), (1 1, 2 1, 2 2, 1 2, 1 1))"
GEOJSON = {"type": "Polygon", "coordinates": [[list(p) for p in SHELL + SHELL[:1]], [list(p) for p in HOLE]]}
VERTEX_TEXT = "# room with a pillar\n0 0\n4 0\n4 4\n0 4\n\n\n1,1\n2, 1  # comment\n2,2\n1,2\n"
EXPECTED = Polygon(SHELL, [HOLE])


def assert_oriented(geometry) -> None:
    for polygon in getattr(geometry, "geoms", [geometry]):
        assert polygon.exterior.is_ccw
        assert all(not ring.is_ccw for ring in polygon.interiors)


@pytest.mark.parametrize(
    "build",
    [
        lambda: FreeSpace.from_vertices(SHELL, holes=[HOLE]),
        lambda: FreeSpace.from_vertices(SHELL[::-1] + SHELL[-1:], holes=[HOLE[::-1]]),  # CW, closed
        lambda: FreeSpace.from_wkt(WKT),
        lambda: FreeSpace.from_geojson(json.dumps(GEOJSON)),
        lambda: FreeSpace.from_geojson(GEOJSON),
        lambda: FreeSpace.from_geojson({"type": "Feature", "properties": {}, "geometry": GEOJSON}),
        lambda: FreeSpace.from_geojson({"type": "FeatureCollection", "features": [
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [0.5, 0.5]}},
            {"type": "Feature", "geometry": GEOJSON}]}),
        lambda: FreeSpace.from_vertices(*parse_vertex_list(VERTEX_TEXT)),
        lambda: FreeSpace(EXPECTED),
    ],
)
def test_constructors_agree_and_normalise(build):
    free = build()
    assert free.geometry.normalize().equals_exact(EXPECTED.normalize(), 0.0)
    assert_oriented(free.geometry)
    assert free.area == 15.0 and free.bounds == (0.0, 0.0, 4.0, 4.0)
    assert free.cells is None and len(free.components()) == 1


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("room.wkt", WKT),
        ("room.geojson", json.dumps(GEOJSON)),
        ("room.JSON", json.dumps(GEOJSON)),
        ("room.txt", VERTEX_TEXT),
        ("room.csv", "0,0\n4,0\n4,4\n0,4\n\n1,1\n2,1\n2,2\n1,2\n"),
        ("room.mesh", format_mesh(Mesh.from_cells([
            [(0, 0), (4, 0), (2, 1), (1, 1)], [(4, 0), (4, 4), (2, 2), (2, 1)],
            [(4, 4), (0, 4), (1, 2), (2, 2)], [(0, 4), (0, 0), (1, 1), (1, 2)]]))),
    ],
)
def test_load_dispatches_on_extension(tmp_path, name, content):
    path = tmp_path / name
    path.write_text(content)
    free = FreeSpace.load(path)
    assert free.geometry.normalize().equals_exact(EXPECTED.normalize(), 0.0)
    assert str(path) in free.source
    assert (free.cells is not None) == name.endswith(".mesh")


def test_multipolygon_components_and_third_coordinate():
    data = {"type": "MultiPolygon", "coordinates": [
        [[[0, 0, 9], [1, 0, 9], [0, 1, 9]]],
        [[[2, 0], [3, 0], [3, 1], [2, 1]]]]}
    free = FreeSpace.from_geojson(data)
    assert isinstance(free.geometry, MultiPolygon) and len(free.components()) == 2
    assert free.area == pytest.approx(1.5)
    assert_oriented(free.geometry)


def test_immutable():
    free = FreeSpace.from_mesh(DATA / "arena.mesh")
    with pytest.raises(dataclasses.FrozenInstanceError):
        free.source = "elsewhere"  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        free.cells[0][0, 0] = 99.0


def check_error(call, error, match) -> None:
    with pytest.raises(error, match=match) as info:
        call()
    raised = info.value
    assert type(raised) is error
    assert "\n" not in str(raised)
    assert raised.__cause__ is None and (raised.__context__ is None or raised.__suppress_context__)


BOX = [(0, 0), (4, 0), (4, 4), (0, 4)]


@pytest.mark.parametrize(
    ("shell", "holes", "error", "match"),
    [
        ([(0, 0), (2, 2), (2, 0), (0, 2)], [], GeometryError, r"^shell self-intersects at \(1, 1\)$"),
        (BOX, [[(1, 1), (3, 3), (3, 1), (1, 3)]], GeometryError, r"^hole 0 self-intersects at \(2, 2\)$"),
        ([(0, 0), (1, 1), (2, 2)], [], GeometryError, "shell has zero area"),
        ([(0, 0), (np.nan, 0), (1, 1)], [], GeometryError, r"shell has a non-finite coordinate at vertex 1"),
        ([(0, 0), (np.inf, 0), (1, 1)], [], GeometryError, "non-finite"),
        ([(0, 0), (1, 0), (1, 1), (0, 1), (1, 0), (0.5, -1)], [], GeometryError, r"repeats the point \(1, 0\)"),
        ([(0, 0), (1, 0), (0, 0)], [], GeometryError, "2 distinct vertices; a ring needs at least 3"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], InputError, r"shell must have shape \(n, 2\)"),
        ([("a", 0), (1, 0), (0, 1)], [], InputError, "shell must be an array of numbers"),
        (BOX, [[(5, 5), (6, 5), (6, 6)]], GeometryError, "hole 0 is not inside the shell"),
        (BOX, [[(3, 1), (5, 1), (5, 2)]], GeometryError, "hole 0 is not inside the shell"),
        (BOX, [[(1, 1), (3, 1), (3, 3), (1, 3)], [(2, 2), (2.5, 2), (2.5, 2.5)]], GeometryError,
         r"polygon has a hole inside another hole at \(2, 2\)"),
        (BOX, [[(1, 1), (2, 1), (2, 2), (1, 2)], [(1.5, 1.5), (3, 1.5), (3, 3), (1.5, 3)]], GeometryError,
         "polygon self-intersects at"),
        (BOX, [[(1, 1), (2, 1), (np.nan, 2)]], GeometryError, "hole 0 has a non-finite coordinate"),
    ],
)
def test_invalid_vertices(shell, holes, error, match):
    check_error(lambda: FreeSpace.from_vertices(shell, holes=holes), error, match)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: FreeSpace.from_wkt("POLYGON ((0 0, 1 0, 1 1))"), FormatError, "invalid WKT: .*closed linestring"),
        (lambda: FreeSpace.from_wkt("POLYGON ((0 0, 1 0"), FormatError, "invalid WKT"),
        (lambda: FreeSpace.from_wkt("eval('1')"), FormatError, "invalid WKT"),
        (lambda: FreeSpace.from_wkt("POINT (0 0)"), FormatError, "WKT holds Point"),
        (lambda: FreeSpace.from_wkt("POLYGON EMPTY"), GeometryError, "empty"),
        (lambda: FreeSpace.from_wkt("POLYGON ((0 0, NaN 0, 1 1, 0 0))"), GeometryError, "non-finite"),
        (lambda: FreeSpace.from_wkt("MULTIPOLYGON (((0 0, 1 0, 1 1, 0 1, 0 0)), ((1 0, 2 0, 2 1, 1 1, 1 0)))"),
         GeometryError, "multipolygon self-intersects at .* components overlap or share an edge"),
        (lambda: FreeSpace.from_wkt(3), InputError, "WKT must be a str"),
        (lambda: FreeSpace.from_geojson('{"type": "Polygon", "coordinates": [[[0, 0]]'), FormatError,
         "invalid JSON at line 1 column"),
        (lambda: FreeSpace.from_geojson("[" * 100_000), FormatError, "invalid JSON"),
        (lambda: FreeSpace.from_geojson('{"type": "Point", "coordinates": [0, 0]}'), FormatError,
         "has type 'Point'; expected Polygon"),
        (lambda: FreeSpace.from_geojson('[1, 2]'), FormatError, "must be a JSON object, got list"),
        (lambda: FreeSpace.from_geojson('{"type": "Polygon", "coordinates": [[[0, 0], [1, true], [0, 1]]]}'),
         FormatError, "ring 0 position 1 must be \\[x, y\\] numbers"),
        (lambda: FreeSpace.from_geojson('{"type": "Polygon", "coordinates": [[[0, 0], ["1", 0], [0, 1]]]}'),
         FormatError, "position 1 must be"),
        (lambda: FreeSpace.from_geojson('{"type": "Polygon", "coordinates": []}'), FormatError,
         "non-empty list of rings"),
        (lambda: FreeSpace.from_geojson('{"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [NaN, 1]]]}'),
         GeometryError, "non-finite"),
        (lambda: FreeSpace.from_geojson({"type": "FeatureCollection", "features": []}), FormatError,
         "has 0 polygonal features; expected exactly one"),
        (lambda: FreeSpace.from_geojson({"type": "FeatureCollection", "features": [
            {"type": "Feature", "geometry": GEOJSON}, {"type": "Feature", "geometry": GEOJSON}]}),
         FormatError, "has 2 polygonal features"),
        (lambda: parse_vertex_list("0 0\n1 0\nzero 1\n"), FormatError, "line 3: expected two numbers"),
        (lambda: parse_vertex_list("0 0\n1 0 5\n0 1\n"), FormatError, "line 2: expected two numbers"),
        (lambda: parse_vertex_list("# nothing\n\n"), FormatError, "has no vertices"),
        (lambda: FreeSpace.load("room.shp"), FormatError, "cannot tell the format of 'room.shp'"),
        (lambda: FreeSpace.load(DATA / "missing.wkt"), FileNotFoundError, "missing.wkt"),
        (lambda: FreeSpace.from_mesh(42), InputError, "expected a mesh path or mesh text"),
        (lambda: FreeSpace.from_mesh("mesh 2 0 0"), GeometryError, "has no polygons"),
        (lambda: as_polygonal(shapely.Point(0, 0)), InputError, "expected a FreeSpace, Polygon"),
    ],
)
def test_malformed_input(call, error, match):
    check_error(call, error, match)


def mesh_text(*cells) -> str:
    return format_mesh(Mesh.from_cells(cells))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (mesh_text([(0, 0), (0, 1), (1, 0)]), "mesh polygon 0 is clockwise"),
        (mesh_text([(0, 0), (2, 0), (2, 2), (1.7, 1)]), "mesh polygon 0 has a reflex angle at vertex 3"),
        (mesh_text([(0, 0), (2, 0), (2, 2), (0, 2)], [(1, 1), (3, 1), (3, 3), (1, 3)]),
         r"mesh polygons 0 and 1 overlap \(intersection area 1\)"),
        ("mesh 2 3 1  0 0 1 0  1 0 1 0  0 x 1 0  3 0 1 2 -1 -1 -1", "line 1: expected a number for vertex 2's y"),
    ],
)
def test_bad_mesh_polygons(text, match):
    check_error(lambda: FreeSpace.from_mesh(text), FormatError, match)


@pytest.mark.parametrize("name", ["arena.mesh", "arena-merged.mesh"])
def test_arena_meshes(name):
    free = FreeSpace.from_mesh(DATA / name)
    assert free.area == pytest.approx(2054.0, abs=1e-9)
    pieces = [Polygon(c) for c in free.cells]
    assert shapely.union_all(pieces).area == pytest.approx(sum(p.area for p in pieces), abs=1e-9)
    for piece in pieces:
        assert piece.exterior.is_ccw and piece.convex_hull.area == pytest.approx(piece.area, abs=1e-12)
    assert convexity_defects(free.cells) == ()
    report = check_exact(free, free.cells)
    assert report.ok, report.messages
    assert free.geometry.symmetric_difference(FreeSpace.from_mesh(DATA / "arena.mesh").geometry).area == 0.0
    assert_oriented(free.geometry)
    text = (DATA / name).read_text()
    assert FreeSpace.from_mesh(text).geometry.equals_exact(free.geometry, 0.0)


# a 4 x 4 box with the hole (1, 2) x (1, 2): the analytic oracle for contains
coordinate = st.floats(-1.0, 5.0, allow_nan=False)


def inside_box_with_hole(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    in_box = (0 < x) & (x < 4) & (0 < y) & (y < 4)
    in_hole_closure = (1 <= x) & (x <= 2) & (1 <= y) & (y <= 2)
    return in_box & ~in_hole_closure


@given(st.lists(st.tuples(coordinate, coordinate), min_size=12, max_size=12))
def test_contains_matches_the_closed_form(points):
    free = FreeSpace.from_vertices(SHELL, holes=[HOLE])
    q = np.array(points).reshape(3, 4, 2)
    result = free.contains(q)
    assert result.shape == (3, 4) and result.dtype == bool
    np.testing.assert_array_equal(result, inside_box_with_hole(q[..., 0], q[..., 1]))
    assert free.contains(q[1, 2]).shape == ()


def test_contains_rejects_bad_shapes():
    free = FreeSpace.from_vertices(SHELL)
    check_error(lambda: free.contains([1.0, 2.0, 3.0]), InputError, r"shape \(\.\.\., 2\)")
    check_error(lambda: free.contains("here"), InputError, "points must")


@pytest.mark.parametrize(
    ("q", "name", "match"),
    [
        ([5, 5], "goal", r"^goal \(5, 5\) is outside the free space$"),
        ([1.5, 1.5], "goal", r"^goal \(1.5, 1.5\) lies in a hole of the free space$"),
        ([4, 1], "start", r"^start \(4, 1\) lies on the boundary of the free space$"),
        ([1, 1.5], "goal", "lies on the boundary"),
        ([[0.5, 0.5], [3.5, 3.5], [-1, 2]], "start", r"^start\[2\] \(-1, 2\) is outside"),
        ([np.nan, 0.5], "goal", "is not a finite point"),
    ],
)
def test_require_inside(q, name, match):
    free = FreeSpace.from_vertices(SHELL, holes=[HOLE])
    check_error(lambda: free.require_inside(q, name=name), OutsideFreeSpaceError, match)


def test_require_inside_returns_a_copy():
    free = FreeSpace.from_vertices(SHELL, holes=[HOLE])
    q = np.array([[0.5, 0.5], [3.0, 3.5]])
    out = free.require_inside(q)
    np.testing.assert_array_equal(out, q)
    assert out is not q


def test_components_of_a_multipolygon_with_holes():
    free = FreeSpace.from_wkt(
        "MULTIPOLYGON (((0 0, 3 0, 3 3, 0 3, 0 0), (1 1, 2 1, 2 2, 1 2, 1 1)), ((5 0, 6 0, 5 1, 5 0)))"
    )
    parts = free.components()
    assert [p.area for p in parts] == [8.0, 0.5]
    assert free.bounds == (0.0, 0.0, 6.0, 3.0)
    check_error(lambda: free.require_inside([[0.5, 0.5], [5.2, 0.2], [4, 0.5]]), OutsideFreeSpaceError,
                r"goal\[2\] \(4, 0.5\) is outside")


def test_convexity_defects_reasons():
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    pentagram = [(math.cos(a), math.sin(a)) for a in np.pi / 2 + 4 * np.pi * np.arange(5) / 5]
    spike = [(0, 0), (3, 0), (2, 0), (2, -1), (4, -1), (4, 1), (0, 1)]  # doubles back at (3, 0)
    defects = dict(convexity_defects([square, pentagram, [(0, 0), (1, 0)], spike, [(0, 0), (0, 0), (1, 1)]]))
    assert 0 not in defects
    assert defects[1] == "winds around more than once"
    assert defects[2].startswith("has 2 vertices")
    assert defects[3] == "has a spike (its boundary reverses) at vertex 1"
    assert defects[4] == "repeats a vertex (zero-length edge)"


# ------------------------------------------------- what GIS tools and spreadsheets write
DUP_WKT = "POLYGON ((0 0, 4 0, 4 0, 4 4, 0 4, 0 0, 0 0), (1 1, 2 1, 2 2, 2 2, 1 2, 1 1))"


def _dropped(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "potnav.geometry" and r.levelname == "INFO"]


def test_wkt_with_duplicate_consecutive_points_is_cleaned(caplog):
    with caplog.at_level("INFO", logger="potnav.geometry"):
        X = FreeSpace.from_wkt(DUP_WKT)
    oracle = shapely.remove_repeated_points(shapely.from_wkt(DUP_WKT))  # shapely's own cleaning
    assert shapely.equals(X.geometry, oracle) and X.area == oracle.area == 15.0
    assert shapely.get_num_coordinates(X.geometry) == shapely.get_num_coordinates(oracle) == 10
    assert _dropped(caplog) == ["shell: dropped 2 repeated consecutive points",
                                "hole 0: dropped 1 repeated consecutive point"]


@pytest.mark.parametrize("build", [
    lambda: FreeSpace.from_geojson({"type": "Polygon", "coordinates": [
        [[0, 0], [4, 0], [4, 0], [4, 4], [0, 4], [0, 0], [0, 0]], [[1, 1], [2, 1], [2, 2], [2, 2], [1, 2], [1, 1]]]}),
    lambda: FreeSpace.from_vertices(*parse_vertex_list("0 0\n4 0\n4 0\n4 4\n0 4\n0 0\n0 0\n\n1 1\n2 1\n2 2\n2 2\n1 2\n")),
    lambda: FreeSpace(shapely.from_wkt(DUP_WKT)),
])
def test_duplicates_cleaned_in_every_format(build, caplog):
    with caplog.at_level("INFO", logger="potnav.geometry"):
        X = build()
    assert shapely.equals(X.geometry, FreeSpace.from_wkt(WKT).geometry)
    assert shapely.get_num_coordinates(X.geometry) == 10
    assert "shell: dropped 2 repeated consecutive points" in _dropped(caplog)
    assert "hole 0: dropped 1 repeated consecutive point" in _dropped(caplog)


def test_clean_input_logs_nothing(caplog):
    with caplog.at_level("INFO", logger="potnav.geometry"):
        FreeSpace.from_wkt(WKT)
        FreeSpace.from_vertices(SHELL, holes=[HOLE])
    assert _dropped(caplog) == []


def test_non_consecutive_repeat_is_still_an_error():
    with pytest.raises(GeometryError, match=r"repeats the point \(1, 0\)"):
        FreeSpace.from_wkt("POLYGON ((0 0, 1 0, 1 1, 0 1, 1 0, 0.5 -1, 0 0))")


def test_mesh_with_coincident_consecutive_vertices(caplog):
    # vertices 1 and 2 are two records of the point (1, 0), both used by the polygon
    text = ("mesh 2 5 1  0 0 2 0 -1  1 0 2 0 -1  1 0 2 0 -1  1 1 2 0 -1  0 1 2 0 -1"
            "  5 0 1 2 3 4 -1 -1 -1 -1 -1")
    with caplog.at_level("INFO", logger="potnav.geometry"):
        X = FreeSpace.from_mesh(text)
    assert X.area == 1.0 and [c.tolist() for c in X.cells] == [[[0, 0], [1, 0], [1, 1], [0, 1]]]
    assert "mesh polygon 0: dropped 1 repeated consecutive point" in _dropped(caplog)


@pytest.mark.parametrize(("text", "header"), [
    ("x,y\n0,0\n2,0\n2,1\n0,1\n", "x,y"),
    ("X;Y\n0;0\n2;0\n2;1\n0;1\n", "X;Y"),
    ("# exported\n\n  easting northing  \n0 0\n2 0\n2 1\n0 1\n", "easting northing"),
    ("x1\ty1\n0\t0\n2\t0\n2\t1\n0\t1\n", "x1\ty1"),
])
def test_vertex_list_header_is_skipped(text, header, caplog):
    with caplog.at_level("INFO", logger="potnav.geometry"):
        shell, holes = parse_vertex_list(text)
    assert shell.tolist() == [[0, 0], [2, 0], [2, 1], [0, 1]] and holes == []
    line = 1 + text.split(header)[0].count("\n")
    assert _dropped(caplog) == [f"vertex list line {line}: skipped the header {header!r}"]


@pytest.mark.parametrize(("text", "match"), [
    ("0 0\nx,y\n2 0\n2 1\n", "line 2: expected two numbers"),
    ("x,y\nx,y\n0 0\n2 0\n2 1\n", "line 2: expected two numbers"),
    ("0 0\n4 0\n0 4\n\nx,y\n1 1\n2 1\n1 2\n", "line 5: expected two numbers"),
    ("x,y\n0,0\n1,0\n0,5;1,5\n", "line 4: expected two numbers"),
    ("x,y\n", "has no vertices"),
])
def test_vertex_list_only_first_line_may_be_a_header(text, match):
    with pytest.raises(FormatError, match=match):
        parse_vertex_list(text)


def test_load_spreadsheet_csv(tmp_path):
    path = tmp_path / "room.csv"
    path.write_text("X;Y\n0;0\n3;0\n3;0\n3;2\n0;2\n0;0\n")
    assert FreeSpace.load(path).geometry.equals(shapely.box(0, 0, 3, 2))


# ------------------------------------------------------------------ coordinate range
@pytest.mark.parametrize(("build", "match"), [
    (lambda: FreeSpace.from_wkt("POLYGON ((0 0, 1e308 0, 1e308 1e308, 0 1e308, 0 0))"),
     r"^shell has the coordinate 1e\+308 \(vertex 1\); coordinates must lie within \+-1e\+12$"),
    (lambda: FreeSpace.from_vertices(SHELL, holes=[[(1, 1), (2, 1), (2, -2e12)]]),
     r"^hole 0 has the coordinate -2e\+12 \(vertex 2\)"),
    (lambda: FreeSpace.from_geojson({"type": "Polygon", "coordinates": [[[0, 0], [1e13, 0], [0, 1]]]}),
     r"coordinate 1e\+13"),
    (lambda: FreeSpace.from_mesh("mesh 2 3 1  0 0 1 0  5e12 0 1 0  0 1 1 0  3 0 1 2 -1 -1 -1"),
     r"^the mesh text has the coordinate 5e\+12 \(vertex 1\)"),
    (lambda: FreeSpace(shapely.box(0, 0, 1, 1), cells=[[[0, 0], [1, 0], [0, 1e20]]]),
     r"^cell 0 has the coordinate 1e\+20 \(vertex 2\)"),
])
def test_coordinates_beyond_the_limit_are_refused(build, match):
    with pytest.raises(InputError, match=match) as info:
        build()
    assert "\n" not in str(info.value)


def test_coordinates_at_the_limit_are_accepted():
    from potnav.geometry import COORDINATE_LIMIT

    L = COORDINATE_LIMIT
    X = FreeSpace.from_vertices([(-L, -L), (L, -L), (L, L), (-L, L)])
    assert X.bounds == (-L, -L, L, L) and X.area == 4 * L * L
    with pytest.raises(GeometryError, match="non-finite"):  # non-finite values stay a geometry error
        FreeSpace.from_wkt("POLYGON ((0 0, inf 0, 1 1, 0 0))")
