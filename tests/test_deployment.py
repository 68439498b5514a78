import numpy as np
import pytest
import shapely
from hypothesis import given

from potnav import FreeSpace, deploy
from potnav.deployment import build_cells, face_adjacency, split_t_junctions
from potnav.errors import DeploymentError, GeometryError, OutsideFreeSpaceError
from potnav.examples import maze
from strategies import outlet_cells
from helpers import two_cell_free_space


@pytest.fixture(scope="module")
def maze_dep():
    ex = maze()
    return deploy(ex.free_space, ex.goal)


def test_maze_order_is_an_in_tree_toward_the_goal(maze_dep):
    dep = maze_dep
    N = len(dep.cells)
    assert dep.successor[dep.goal_cell] is None
    assert sum(s is None for s in dep.successor) == 1
    for i in range(N):
        # following successors reaches the goal in fewer than N steps, distances strictly decrease
        j, steps = i, 0
        while dep.successor[j] is not None:
            assert dep.distance[dep.successor[j]] < dep.distance[j]
            j = dep.successor[j]
            steps += 1
            assert steps < N
        assert j == dep.goal_cell


def test_maze_outlets_are_the_shared_faces(maze_dep):
    dep = maze_dep
    for i, c in enumerate(dep.cells):
        if i == dep.goal_cell:
            assert c.outlet is None
            continue
        t = dep.cells[dep.successor[i]]
        seg = shapely.LineString(dep.outlet_segment(i))
        shared = shapely.Polygon(c.vertices).intersection(shapely.Polygon(t.vertices))
        assert shared.geom_type == "LineString"
        # the outlet is exactly the shared segment (shapely oracle)
        assert seg.symmetric_difference(shared).length < 1e-9
        assert dep.neighbor[i][c.outlet] == dep.successor[i]


def test_maze_cells_cover_the_free_space(maze_dep):
    dep = maze_dep
    union = shapely.union_all([shapely.Polygon(c.vertices) for c in dep.cells])
    assert union.symmetric_difference(dep.free_space.geometry).area < 1e-9
    assert sum(shapely.Polygon(c.vertices).area for c in dep.cells) == pytest.approx(72.5, abs=1e-9)


def test_t_junctions_are_split_and_matched():
    big = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float)
    a = np.array([[0, 1], [1, 1], [1, 2], [0, 2]], float)
    b = np.array([[1, 1], [2, 1], [2, 2], [1, 2]], float)
    polys = split_t_junctions([big, a, b])
    assert len(polys[0]) == 5 and len(polys[1]) == 4
    nb, ac = face_adjacency(polys)
    assert sorted(nb[0].tolist()) == [-1, -1, -1, 1, 2]
    fs = FreeSpace(shapely.box(0, 0, 2, 2), cells=(big, a, b))
    dep = deploy(fs, (0.5, 1.5), method="given")
    assert dep.goal_cell == 1
    assert dep.successor[0] == 1 and dep.successor[2] == 1
    # the big cell's outlet is only half of its top edge: from (1, 1) to (0, 1)
    assert np.allclose(dep.outlet_segment(0), [[1, 1], [0, 1]])
    # one supporting line for the split top edge (one beta factor)
    assert len(dep.cells[0].normals) == 4


def test_two_components_report_unreachable_cells():
    geom = shapely.union_all([shapely.box(0, 0, 1, 1), shapely.box(2, 0, 3, 1)])
    fs = FreeSpace(geom)
    dep = deploy(fs, (0.5, 0.5))
    assert len(dep.unreachable) >= 1
    assert all(shapely.Polygon(u).within(shapely.box(2, 0, 3, 1).buffer(1e-9)) for u in dep.unreachable)
    assert int(dep.locate((2.5, 0.5))) == -1


def test_goal_errors():
    fs = FreeSpace.from_vertices([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [1, 2], [2, 2], [2, 1]]])
    with pytest.raises(OutsideFreeSpaceError, match="outside"):
        deploy(fs, (5, 5))
    with pytest.raises(OutsideFreeSpaceError, match="hole"):
        deploy(fs, (1.5, 1.5))
    with pytest.raises(Exception, match="finite"):
        deploy(fs, (np.nan, 1.0))


def test_overlapping_cells_are_rejected():
    a = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    geom = shapely.box(0, 0, 1, 1)
    with pytest.raises(DeploymentError, match="more than two cells"):
        deploy(FreeSpace(geom, cells=(a, a.copy(), a.copy())), (0.5, 0.5), method="given")


def test_gap_between_cells_is_rejected():
    a = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    b = np.array([[1, 0], [2, 0], [2, 1], [1, 1]], float)
    geom = shapely.box(0, 0, 3, 1)  # cells cover only two thirds
    with pytest.raises(DeploymentError, match="gap"):
        deploy(FreeSpace(geom, cells=(a, b)), (0.5, 0.5), method="given")


def test_goal_on_a_shared_face_moves_the_attractor_inside_the_ball():
    a = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    b = np.array([[1, 0], [2, 0], [2, 1], [1, 1]], float)
    fs = FreeSpace(shapely.box(0, 0, 2, 1), cells=(a, b))
    dep = deploy(fs, (1.0, 0.5), method="given", goal_radius=0.01)
    assert np.hypot(*(dep.attractor - dep.goal)) <= 0.005 + 1e-12
    c = dep.cells[dep.goal_cell]
    assert np.min(c.distances(dep.attractor)) > 0


@given(outlet_cells(collinear=True, max_vertices=7))
def test_random_cell_with_target_deploys_with_the_right_outlet(cell):
    v, f = cell
    fs, goal = two_cell_free_space(v, f)
    dep = deploy(fs, goal, method="given")
    assert dep.goal_cell == 1 and dep.successor == (1, None)
    assert dep.cells[0].outlet == f


def test_progress_reports_every_cell_built():
    calls = []
    fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    dep = deploy(fs, (0.5, 2.5), method="triangles", progress=lambda done, total: calls.append((done, total)))
    assert calls[0] == (0, len(dep.cells)) and calls[-1] == (len(dep.cells), len(dep.cells))


def test_a_cell_that_fails_to_build_is_named():
    # three collinear vertices: the decomposition of a valid free space never gives one, a mesh may
    cells = [[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0.5, 0.5]]]
    with pytest.raises(GeometryError, match=r"cell 1 \(vertex 0 at \[0\.0, 0\.0\]\): cell has zero area"):
        build_cells([np.array(c, float) for c in cells], [1, None], [1, None], 1, np.array([0.2, 0.1]),
                    V_b=1.0, eps_frac=0.5, goal_a=0.1, collinear_tol=1e-9)
