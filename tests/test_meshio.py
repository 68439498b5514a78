"""Tests for potnav.meshio: the polyanya version 2 mesh reader and writer.

The arena meshes and the format example come from the polyanya data
(Copyright (c) 2017 Michael Cui, Daniel Harabor; MIT licence), bundled with
potnav as package data (``potnav.examples.data_path``).
"""

from __future__ import annotations


import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from helpers import DATA
from potnav.decomposition import decompose
from potnav.errors import FormatError, InputError
from potnav.meshio import Mesh, format_mesh, parse_mesh, read_mesh, vertex_neighbours, write_mesh

MESHES = [DATA / "arena.mesh", DATA / "arena-merged.mesh"]

# the example of format.txt
EXAMPLE = """mesh
2
4 2
0.0 0.0 2 0 -1
1.5 0.0 3 0 1 -1
1.5 1.5 2 1 -1
0.0 1.5 3 -1 1 0
3 0 1 3 -1 -1 1
3 1 2 3 0 -1 -1
"""


def rotations(values: list[int]) -> list[list[int]]:
    return [values[k:] + values[:k] for k in range(len(values))]


def test_format_example():
    mesh = parse_mesh(EXAMPLE)
    assert mesh.vertices.tolist() == [[0, 0], [1.5, 0], [1.5, 1.5], [0, 1.5]]
    assert [p.tolist() for p in mesh.polygons] == [[0, 1, 3], [1, 2, 3]]
    assert [p.tolist() for p in mesh.polygon_neighbours] == [[-1, -1, 1], [0, -1, -1]]
    assert [p.tolist() for p in mesh.vertex_neighbours] == [[0, -1], [0, 1, -1], [1, -1], [-1, 1, 0]]
    assert not mesh.vertices.flags.writeable and not mesh.polygons[0].flags.writeable


@given(st.data())
def test_whitespace_insensitive(data):
    tokens = EXAMPLE.split()
    gaps = data.draw(st.lists(st.sampled_from([" ", "\n", "\t", "   ", "\r\n", " \n\t "]),
                              min_size=len(tokens), max_size=len(tokens)))
    text = "".join(gap + token for gap, token in zip(gaps, tokens))
    assert parse_mesh(text) == parse_mesh(EXAMPLE)


@pytest.mark.parametrize("path", MESHES, ids=lambda p: p.name)
def test_arena_round_trip(path, tmp_path):
    mesh = read_mesh(path)
    assert parse_mesh(format_mesh(mesh)) == mesh
    write_mesh(tmp_path / "copy.mesh", mesh)
    assert read_mesh(tmp_path / "copy.mesh") == mesh


@pytest.mark.parametrize("path", MESHES, ids=lambda p: p.name)
def test_neighbours_computed_from_cells_match_the_file(path):
    """The file's neighbour arrays (written by polyanya's tools) are the oracle."""
    mesh = read_mesh(path)
    rebuilt = Mesh.from_cells(mesh.cells())
    # from_cells numbers vertices by sorted coordinates: map the file's ids
    new_id = {tuple(p): k for k, p in enumerate(rebuilt.vertices.tolist())}
    mapping = np.array([new_id[tuple(p)] for p in mesh.vertices.tolist()])
    for old, new in zip(mesh.polygons, rebuilt.polygons):
        assert mapping[old].tolist() == new.tolist()
    for old, new in zip(mesh.polygon_neighbours, rebuilt.polygon_neighbours):
        assert old.tolist() == new.tolist()
    for i, listed in enumerate(mesh.vertex_neighbours):
        assert rebuilt.vertex_neighbours[mapping[i]].tolist() in rotations(listed.tolist())


def free_space_with_holes() -> Polygon:
    holes = [box(1, 1, 2, 2).exterior.coords, [(3, 1), (4, 1.5), (3.2, 2.5)]]
    return Polygon([(0, 0), (5, 0), (5, 3), (2.5, 4), (0, 3)], holes)


@pytest.mark.parametrize("method", ["hm", "triangles"])
def test_writer_neighbours_agree_with_shapely(method):
    region = free_space_with_holes()
    mesh = parse_mesh(format_mesh(Mesh.from_cells(decompose(region, method=method))))
    pieces = [Polygon(c) for c in mesh.cells()]
    for j, (ring, nbrs) in enumerate(zip(mesh.polygons, mesh.polygon_neighbours)):
        for k in range(len(ring)):
            a, b = mesh.vertices[ring[k - 1]], mesh.vertices[ring[k]]
            edge = shapely.LineString([a, b])
            if nbrs[k] >= 0:
                assert pieces[j].intersection(pieces[nbrs[k]]).length == pytest.approx(edge.length)
            else:
                assert region.boundary.covers(edge)
    on_boundary = shapely.intersects(region.boundary, shapely.points(mesh.vertices))
    for i, listed in enumerate(mesh.vertex_neighbours):
        users = {j for j, ring in enumerate(mesh.polygons) if i in ring}
        assert set(listed.tolist()) - {-1} == users
        assert listed.tolist().count(-1) == int(on_boundary[i])


def test_vertex_neighbours_are_counter_clockwise():
    # four squares around the origin, listed in a scrambled order
    cells = [box(0, 0, 1, 1), box(-1, -1, 0, 0), box(-1, 0, 0, 1), box(0, -1, 1, 0)]
    mesh = Mesh.from_cells([shapely.get_coordinates(c)[:-1] for c in cells])  # box() is CCW
    centre = mesh.vertices.tolist().index([0.0, 0.0])
    listed = vertex_neighbours(mesh.vertices, mesh.polygons, mesh.polygon_neighbours)[centre]
    assert listed.tolist() in rotations([0, 2, 1, 3])  # NE, NW, SW, SE


def mutate(index: int, value: str | None) -> str:
    tokens = EXAMPLE.split()
    if value is None:
        del tokens[index]
    else:
        tokens[index] = value
    return " ".join(tokens)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "ended early: expected the header"),
        (mutate(0, "mush"), "line 1: expected the header 'mesh', got 'mush'"),
        (mutate(1, "1"), "unsupported mesh version 1"),
        (mutate(2, "-1"), "vertex count V must be >= 0"),
        (mutate(39, None), "ended early: expected polygon 1's neighbours"),
        (EXAMPLE + "7", "line 10: unexpected token '7' after the last polygon"),
        (mutate(4, "a"), "expected a number for vertex 0's x, got 'a'"),
        (mutate(15, "nan"), "vertex 2's x is not finite"),
        (mutate(6, "2.5"), "expected an integer for vertex 0's neighbour count, got '2.5'"),
        (mutate(27, "9"), r"polygon 0: vertex index 9 is out of range \[0, 4\)"),
        (mutate(32, "5"), r"polygon 0: neighbour index 5 is out of range \[-1, 2\)"),
        (mutate(8, "-2"), r"vertex 0: neighbour index -2 is out of range \[-1, 2\)"),
        (mutate(26, "2"), "polygon 0's vertex count must be >= 3"),
        (mutate(29, "1"), "polygon 0 repeats a vertex"),
        (mutate(32, "0"), "polygon 0 lists itself"),
        (mutate(32, "-1"), r"polygon 0: p\[2\] = -1, but the polygon across edge \(1, 3\) is 1"),
        (mutate(7, "1"), r"vertex 0 lists polygons \[1\] but is used by polygons \[0\]"),
        (EXAMPLE.replace("3 1 2 3 0 -1 -1", "3 3 2 1 0 -1 -1"), r"polygons 0 and 1 both traverse edge \(1 -> 3\)"),
    ],
)
def test_malformed_mesh(text, match):
    with pytest.raises(FormatError, match=match) as info:
        parse_mesh(text)
    error = info.value
    assert "\n" not in str(error)
    assert error.__cause__ is None and (error.__context__ is None or error.__suppress_context__)


def test_neighbour_check_can_be_switched_off():
    mesh = parse_mesh(mutate(32, "-1"), check_neighbours=False)
    assert mesh.polygon_neighbours[0].tolist() == [-1, -1, -1]


def test_missing_file_and_wrong_types():
    with pytest.raises(InputError, match="cannot read"):
        read_mesh(DATA / "no-such.mesh")
    with pytest.raises(InputError, match="must be a str"):
        parse_mesh(b"mesh 2 0 0")  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"cell 0 must have shape \(n, 2\)"):
        Mesh.from_cells([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]])
