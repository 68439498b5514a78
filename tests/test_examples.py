"""The generated maps of potnav.examples: valid, deterministic, about the number of cells asked."""

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import potnav
from potnav.decomposition import check_exact, decompose
from potnav.errors import InputError
from potnav.examples import HM_CELLS_PER_NODE, corridor, grid_maze


def _assert_squares_partition(fs):
    """The given cells are unit-width squares whose union is the free space, interiors disjoint."""
    cells = np.stack(fs.cells)
    assert cells.shape[1:] == (4, 2)
    polys = shapely.polygons(cells)
    assert np.allclose(shapely.area(polys), shapely.area(polys[0]))
    assert np.isclose(shapely.area(polys).sum(), fs.area, rtol=1e-12)
    assert shapely.coverage_union_all(polys).symmetric_difference(fs.geometry).area <= 1e-9 * fs.area


@settings(max_examples=12)
@given(st.integers(10, 400), st.integers(0, 2**16), st.sampled_from([0.0, 0.15]), st.booleans())
def test_grid_maze_is_a_valid_map_of_about_n_cells(n, seed, loops, given_cells):
    ex = grid_maze(n, seed=seed, loops=loops, given_cells=given_cells)
    fs = ex.free_space
    assert fs.geometry.is_valid and len(fs.components()) == 1
    assert (len(fs.geometry.interiors) > 0) <= (loops > 0)  # holes only with loops
    assert fs.contains(ex.goal) and fs.contains(ex.starts).all() and len(ex.starts) == 5
    W, H = map(int, ex.name.split("-")[2].split("x"))
    if given_cells:
        _assert_squares_partition(fs)
        assert len(fs.cells) >= 2 * W * H - 1  # the spanning tree's squares, plus loops
        if loops == 0:
            assert len(fs.cells) == 2 * W * H - 1 and abs(len(fs.cells) - n) <= 0.1 * n + 6
    else:
        assert fs.cells is None
        raw = decompose(fs.geometry)
        assert check_exact(fs.geometry, raw).ok
        if loops == 0:
            assert abs(len(raw) - n) <= 0.25 * n + 3, (len(raw), n)
            assert abs(len(raw) / (W * H) - HM_CELLS_PER_NODE) <= 0.2


def test_grid_maze_is_deterministic_and_seeded():
    a, b, c = grid_maze(500, seed=7), grid_maze(500, seed=7), grid_maze(500, seed=8)
    assert a.free_space.geometry.equals_exact(b.free_space.geometry, 0.0)
    assert np.array_equal(a.starts, b.starts) and np.array_equal(a.goal, b.goal)
    assert not a.free_space.geometry.equals(c.free_space.geometry)
    sa, sb = grid_maze(500, seed=7, given_cells=True), grid_maze(500, seed=7, given_cells=True)
    assert all(np.array_equal(p, q) for p, q in zip(sa.free_space.cells, sb.free_space.cells))


@pytest.mark.parametrize("n", [10, 300])
def test_grid_maze_deploys_every_cell_toward_the_goal(n):
    ex = grid_maze(n, seed=3)
    dep = potnav.deploy(ex.free_space, ex.goal)
    assert not dep.unreachable and abs(len(dep) - n) <= 0.25 * n + 3
    assert dep.locate(ex.goal) == dep.goal_cell
    assert sum(s is None for s in dep.successor) == 1
    if n <= 10:
        res = potnav.simulate(dep, ex.starts[:2])
        assert res.status.tolist() == ["reached_goal"] * 2


@pytest.mark.parametrize("goal", ["first", "last"])
def test_corridor_is_a_chain_of_n_squares_with_the_goal_at_the_chosen_end(goal):
    n = 12
    ex = corridor(n, goal=goal, width=2.0)
    _assert_squares_partition(ex.free_space)
    dep = potnav.deploy(ex.free_space, ex.goal)
    assert len(dep) == n and dep.method == "given"
    end = 0 if goal == "first" else n - 1
    assert dep.goal_cell == end and np.allclose(ex.goal, [2.0 * end + 1.0, 1.0])
    # every cell hands over to its neighbour toward the goal: depth n - 1
    step = -1 if goal == "first" else 1
    assert all(s == i + step for i, s in enumerate(dep.successor) if s is not None)
    assert max(dep.distance) > 0 and np.argmax(dep.distance) == n - 1 - end
    far = ex.starts[-1] if goal == "first" else ex.starts[0]
    res = potnav.simulate(dep, far)
    assert res.status.tolist() == ["reached_goal"]


@pytest.mark.parametrize("call", [
    lambda: grid_maze(9), lambda: grid_maze(10.5), lambda: grid_maze(True), lambda: grid_maze(20, loops=2),
    lambda: grid_maze(20, width=0), lambda: corridor(0), lambda: corridor(5, goal="middle"),
    lambda: corridor(5, width=float("nan")),
])
def test_generators_refuse_bad_arguments(call):
    with pytest.raises(InputError):
        call()
