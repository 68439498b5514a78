"""The public API: one default field kind, input errors where data enters, short reprs, eq/hash."""

import inspect

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import potnav
from potnav import hybrid, policies, save, simulate
from potnav.cell import DEFAULT_KIND, Cell
from potnav.errors import InputError
from potnav.examples import corridor, grid_maze, maze
from tests.strategies import interior_points, outlet_cells

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


@pytest.fixture(scope="module")
def dep():
    ex = maze()
    return potnav.deploy(ex.free_space, ex.goal)


# ------------------------------------------------------------------ one default kind
def _kind_defaults():
    """Every potnav function or class taking ``kind`` and its default."""
    sim = __import__("potnav.simulation", fromlist=["simulate"])
    found = {}
    for owner in (Cell, sim, hybrid, policies, save):
        for name, obj in vars(owner).items():
            if not callable(obj) or name.startswith("__"):
                continue
            try:
                params = inspect.signature(obj).parameters
            except (TypeError, ValueError):
                continue
            if "kind" in params:
                found[f"{getattr(owner, '__name__', owner)}.{name}"] = params["kind"].default
    return found


def test_every_kind_default_is_unit():
    found = _kind_defaults()
    assert {"Cell.field", "Cell.field_jacobian", "Cell.field_jet", "potnav.simulation.simulate",
            "potnav.hybrid.simulate_hybrid"} <= {k.replace("potnav.cell.", "") for k in found}
    wrong = {k: v for k, v in found.items() if v is not inspect.Parameter.empty and v != DEFAULT_KIND}
    assert DEFAULT_KIND == "unit" and not wrong
    assert potnav.KinematicPolicy().kind == potnav.NominalPolicy().kind == DEFAULT_KIND
    assert simulate is potnav.simulate


@given(outlet_cells(max_vertices=7), st.data())
def test_default_jacobian_is_that_of_the_default_field(cv, data):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    q = data.draw(interior_points(cell.vertices, max_size=4, margin=0.05))
    X, DX = cell.field(q), cell.field_jacobian(q)
    np.testing.assert_array_equal(X, cell.field(q, kind="unit"))
    np.testing.assert_array_equal(DX, cell.field_and_jacobian(q, kind="unit")[1])
    np.testing.assert_allclose(np.linalg.norm(X, axis=-1), 1.0, rtol=1e-12)
    # |X| = 1, so the Jacobian of the unit field has X in its left null space (the gradient
    # field's Jacobian, symmetric and of full rank in general, has not)
    np.testing.assert_allclose(np.einsum("ki,kia->ka", X, DX), 0.0, atol=1e-9 * np.abs(DX).max())
    np.testing.assert_array_equal(cell.field_jet(q)[2], cell.field_hessian(q))
    np.testing.assert_array_equal(cell.field_jet(q)[2], cell.field_jet(q, kind="unit")[2])


# ------------------------------------------------------------------ input errors
BAD_POINTS = [
    ([[0.5, np.nan]], "finite"),
    ([np.inf, 0.5], "finite"),
    ([0.5, 0.5, 0.5], "shape"),
    ([[0.5, 0.5, 0.5]], "shape"),
    (0.5, "shape"),
    ("ab", "numeric"),
    ([[0.5], [0.5, 0.5]], "numeric"),
]


@pytest.mark.parametrize("method", ["field", "field_jacobian", "field_and_jacobian", "field_jet", "field_hessian",
                                    "potential", "potential_gradient", "distances", "contains", "phi",
                                    "phi_jacobian"])
@pytest.mark.parametrize("bad,word", BAD_POINTS)
def test_cell_methods_refuse_bad_points(method, bad, word):
    cell = Cell.build(SQUARE, outlet=2)
    with pytest.raises(InputError, match=word):
        getattr(cell, method)(bad)


def test_goal_cell_refuses_nan_without_warnings():
    cell = Cell.build(SQUARE, goal=[0.5, 0.5])
    with pytest.raises(InputError, match="finite"):
        cell.field(np.array([[0.2, 0.3], [np.nan, 0.1]]), kind="gradient")


@pytest.mark.parametrize("bad,word", BAD_POINTS)
def test_deployment_methods_refuse_bad_points(dep, bad, word):
    with pytest.raises(InputError, match=word):
        dep.locate(bad)
    with pytest.raises(InputError):
        dep.candidates(bad)


@pytest.mark.parametrize("call,word", [
    (lambda d: d.outlet_segment(d.goal_cell), "goal cell"),
    (lambda d: d.outlet_segment(len(d)), "out of range"),
    (lambda d: d.outlet_segment(-1), "out of range"),
    (lambda d: d.outlet_segment(1.0), "integer"),
    (lambda d: d.locate([[1.0, 1.0]], tol=-1.0), "non-negative"),
    (lambda d: d.locate([[1.0, 1.0]], tol=float("nan")), "finite"),
    (lambda d: d.candidates([[1.0, 1.0], [2.0, 2.0]]), "one point"),
])
def test_deployment_methods_refuse_bad_arguments(dep, call, word):
    with pytest.raises(InputError, match=word):
        call(dep)


@pytest.mark.parametrize("kwargs,word", [
    ({"starts": [[0.7, np.nan]]}, "finite"),
    ({"starts": [0.7, 0.7, 0.7]}, "shape"),
    ({"starts": [[0.7], [0.7, 0.7]]}, "numeric"),
    ({"starts": [[0.7, 0.7]], "velocities": [[np.nan, 0.0]], "dynamic": True}, "finite"),
    ({"starts": [[0.7, 0.7]], "velocities": [[0.0, 0.0, 0.0]], "dynamic": True}, "shape"),
])
def test_simulate_refuses_bad_starts(dep, kwargs, word):
    with pytest.raises(InputError, match=word):
        potnav.simulate(dep, **kwargs)


@pytest.mark.parametrize("q0,qdot0,word", [
    ([[0.7, np.nan]], None, "finite"),
    ([[0.7, 0.7, 0.7]], None, "shape"),
    ([[0.7, 0.7]], [[np.inf, 0.0]], "finite"),
    ([[0.7, 0.7]], "fast", "numeric"),
])
def test_simulate_hybrid_refuses_bad_starts(dep, q0, qdot0, word):
    with pytest.raises(InputError, match=word):
        potnav.simulate_hybrid(dep, q0, qdot0, K=5.0, U_max=40.0, V_max=1.5)


# ------------------------------------------------------------------ reprs, eq, hash
def test_reprs_are_short_whatever_the_size(dep):
    big = grid_maze(300, seed=2, given_cells=True)
    big_dep = potnav.deploy(big.free_space, big.goal)
    small = potnav.deploy(potnav.FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]]), (3.5, 0.5),
                          method="triangles")
    res = potnav.simulate(small, [[2.5, 0.5], [3.0, 0.4]])
    hyb = potnav.simulate_hybrid(small, [[3.0, 0.5]], K=5.0, U_max=40.0, V_max=1.5)
    objects = [dep, big_dep, dep.free_space, big.free_space, res, hyb, big, corridor(2000)]
    objects += [c for d in (dep, big_dep) for c in d.cells[:3] + (d.cells[d.goal_cell],)]
    objects += [c.diskmap for c in dep.cells[:2]] + [dep.cells[0].exit_frame, dep.cells[dep.goal_cell].disk_potential]
    for obj in objects:
        text = repr(obj)
        assert len(text) <= 320 and "\n" not in text and "array([" not in text, text
        assert text.startswith(type(obj).__name__ + "("), text
    assert repr(big_dep).startswith(f"Deployment(cells={len(big_dep)}, goal=({big.goal[0]:.6g}, ")
    assert repr(big_dep.cells[big_dep.goal_cell]).startswith("Cell(vertices=4, goal=(")
    assert "reached_goal=2" in repr(res) and "trajectories=2" in repr(res)


def test_equality_and_hash_do_not_raise(dep):
    a, b = Cell.build(SQUARE, outlet=2), Cell.build(SQUARE, outlet=2)
    assert a == a and a != b and (a == b) is False  # noqa: PLR0124 (identity: two builds are two cells)
    assert len({a, b, a}) == 2 and hash(a) == hash(a)
    assert dep.cells.index(dep.cells[3]) == 3 and dep.cells[3] in dep.cells
    assert len({dep, dep}) == 1 and dep != potnav.deploy(dep.free_space, dep.goal)
    for obj in (dep.cells[0].diskmap, dep.cells[0].exit_frame, dep.cells[dep.goal_cell].disk_potential,
                dep.free_space, maze()):
        assert obj == obj and isinstance(hash(obj), int)  # noqa: PLR0124 (must not raise)
    # policies hold no arrays: they compare by value
    assert potnav.NominalPolicy(K=5.0) == potnav.NominalPolicy(K=5.0)


# ------------------------------------------------------------------ singular points
@pytest.mark.parametrize("mesh", ["arena-merged.mesh"])
def test_fields_at_every_vertex_give_nan_only_at_exit_vertices_without_warnings(mesh):
    """At an exit vertex phi = E_k (rounded), where the composition divided by zero (issue 16)."""
    from potnav.examples import data_path

    fs = potnav.FreeSpace.from_mesh(data_path(mesh))
    d = potnav.deploy(fs, np.asarray(fs.cells[0]).mean(axis=0))
    every = np.unique(np.concatenate([c.vertices for c in d.cells]), axis=0)
    for c in d.cells:
        exits = set() if c.is_goal else {tuple(v) for v in c.exit_frame.exit_vertices.tolist()}
        singular = np.array([tuple(v) in exits for v in every.tolist()])
        for kind in ("gradient", "unit", "speed"):
            X, DX = c.field_and_jacobian(every, kind=kind)
            assert np.array_equal(np.isnan(X).any(axis=-1), singular)
            assert np.array_equal(np.isnan(DX).any(axis=(-1, -2)), singular)
        D2X = c.field_jet(every, kind="gradient")[2]
        assert np.array_equal(np.isnan(D2X).any(axis=(-1, -2, -3)), singular)
        assert np.isfinite(c.potential(every)).all()
