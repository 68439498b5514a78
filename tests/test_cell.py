"""Tests of potnav.cell: pulled-back potentials, the three field kinds and their Jacobians."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from strategies import (
    assert_close_per_point,
    cell_length,
    central_diff,
    convex_cells,
    face_points,
    interior_points,
    outlet_cells,
)

from potnav.cell import FIELD_KINDS, Cell
from potnav.errors import GeometryError, InputError
from potnav.potential import GoalPotential, OutletPotential
from potnav.speed import ConstantSpeed, CornerSlowdown
from helpers import PENTAGON, SQUARE



def slowdown(v):
    """A corner slow-down scaled to the cell."""
    return CornerSlowdown(v_max=2.0, radius=0.3 * cell_length(v), vertices=v)


@st.composite
def cells(draw, *, goal=None):
    """Outlet cells and goal cells (``goal=None``: either), with a corner slow-down."""
    v, outlet = draw(outlet_cells())
    ell = cell_length(v)
    is_goal = draw(st.booleans()) if goal is None else goal
    common = {"V_b": draw(st.floats(0.1, 10.0)), "eps_frac": draw(st.floats(0.05, 0.95)),
              "speed_profile": slowdown(v)}
    if is_goal:
        g = draw(interior_points(v, min_size=1, max_size=1, margin=0.1))[0]
        return Cell.build(v, goal=g, goal_a=(0.3 * ell) ** 2, **common)
    return Cell.build(v, outlet=outlet, **common)


# ----------------------------------------------------------------- regression
@pytest.mark.parametrize("eps_frac", [0.01, 0.5, 0.99])
def test_regression_potential_at_centre(eps_frac):
    cell = Cell.build(PENTAGON, outlet=3, eps_frac=eps_frac)
    assert float(cell.potential(cell.diskmap.center)) == pytest.approx(0.711310, abs=1e-6)
    a0, a1 = cell.alpha
    assert (a0, a1) == (pytest.approx(-2.238504, abs=1e-6), pytest.approx(2.230786, abs=1e-6))
    assert isinstance(cell.disk_potential, OutletPotential) and not cell.is_goal
    sq = Cell.build(SQUARE, outlet=2, eps_frac=eps_frac, V_b=2.0)
    assert float(sq.potential([0.5, 0.5])) == pytest.approx(1.5)
    np.testing.assert_allclose(sq.alpha, [-3 * math.pi / 4, 3 * math.pi / 4])


def test_square_field_points_to_outlet_by_symmetry():
    cell = Cell.build(SQUARE, outlet=2)
    q = np.array([[0.5, 0.1], [0.5, 0.5], [0.5, 0.9]])
    X = cell.field(q, kind="gradient")
    np.testing.assert_allclose(X[:, 0], 0.0, atol=1e-14)
    assert np.all(X[:, 1] > 0)
    # mirror symmetry x -> 1 - x
    p = np.array([[0.2, 0.3], [0.8, 0.3]])
    Xp = cell.field(p, kind="gradient")
    np.testing.assert_allclose(Xp[0] * [-1, 1], Xp[1], rtol=1e-12)


# ------------------------------------------------------------- boundary behaviour
@given(st.data())
def test_field_orthogonal_to_faces_inward_on_inlet_outward_on_outlet(data):
    v, outlet = data.draw(outlet_cells())
    cell = Cell.build(v, outlet=outlet, V_b=data.draw(st.floats(0.1, 10.0)),
                      eps_frac=data.draw(st.floats(0.05, 0.95)))
    faces, pts = data.draw(face_points(v))
    X = cell.field(pts, kind="gradient")
    n = cell.normals[cell.face_line[faces]]
    along = np.einsum("ki,ki->k", X, n)
    across = X[:, 0] * n[:, 1] - X[:, 1] * n[:, 0]
    assert np.all(np.abs(across) <= 1e-7 * np.abs(along))
    inlet = faces != outlet
    assert np.all(along[inlet] > 0)
    assert np.all(along[~inlet] < 0)
    # and the potential takes the boundary data: V_b on the inlet, 0 on the outlet
    gamma = cell.potential(pts)
    np.testing.assert_allclose(gamma[inlet], cell.V_b, atol=1e-6 * cell.V_b)
    np.testing.assert_allclose(gamma[~inlet], 0.0, atol=1e-6 * cell.V_b)


@given(st.data())
def test_outlet_field_nonzero_and_potential_in_range_inside(data):
    v, outlet = data.draw(outlet_cells())
    cell = Cell.build(v, outlet=outlet, speed_profile=slowdown(v))
    q = data.draw(interior_points(v, margin=1e-3))
    X = cell.field(q, kind="gradient")
    assert np.all(np.linalg.norm(X, axis=-1) > 0)
    gamma = cell.potential(q)
    assert np.all((gamma > 0) & (gamma < cell.V_b))
    np.testing.assert_allclose(np.linalg.norm(cell.field(q, kind="unit"), axis=-1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cell.field(q, kind="speed"), axis=-1),
                               cell.speed_profile.value(q), rtol=1e-12)


# ------------------------------------------------------------------ Jacobians
@given(st.data())
def test_field_jacobians_match_finite_differences(data):
    cell = data.draw(cells())
    v = cell.vertices
    ell = cell_length(v)
    q = np.vstack([data.draw(interior_points(v, margin=0.05)), cell.diskmap.center, 0.5 * (v[0] + v.mean(axis=0))])
    h = 2e-5 * ell
    # phi is C2 but not C3 on |q - q_x| = eps; the unit/speed goal fields are only C1 at the goal
    q = q[np.abs(np.linalg.norm(q - cell.diskmap.center, axis=-1) - cell.diskmap.epsilon) > 3 * h]
    if cell.is_goal:
        q = q[np.linalg.norm(q - cell.goal, axis=-1) > 1e-2 * ell]
    for kind in FIELD_KINDS:
        X, DX = cell.field_and_jacobian(q, kind=kind)
        np.testing.assert_array_equal(X, cell.field(q, kind=kind))
        np.testing.assert_array_equal(DX, cell.field_jacobian(q, kind=kind))
        scale = np.abs(X).max() / ell
        fd = central_diff(lambda p, kind=kind: cell.field(p, kind=kind), q, h)
        assert_close_per_point(DX, fd, 1e-6, 1e-7 * scale)
        if kind == "gradient":  # minus a Hessian
            np.testing.assert_allclose(DX[:, 0, 1], DX[:, 1, 0], rtol=1e-9, atol=1e-12 * scale)


@given(st.data())
def test_potential_gradient_is_minus_gradient_field(data):
    cell = data.draw(cells())
    q = data.draw(interior_points(cell.vertices, margin=0.05))
    grad = cell.potential_gradient(q)
    np.testing.assert_array_equal(grad, -cell.field(q, kind="gradient"))
    ell = cell_length(cell.vertices)
    assert_close_per_point(grad, central_diff(cell.potential, q, 2e-5 * ell), 1e-6, 1e-8 * cell.V_b / ell)


# ------------------------------------------------------------------- goal cell
@given(st.data())
def test_goal_gradient_descent_converges_to_goal(data):
    v = data.draw(convex_cells())
    ell = cell_length(v)
    goal = data.draw(interior_points(v, min_size=1, max_size=1, margin=0.1))[0]
    cell = Cell.build(v, goal=goal)
    assert isinstance(cell.disk_potential, GoalPotential)
    np.testing.assert_array_equal(cell.diskmap.rotation, np.eye(2))
    q = data.draw(interior_points(v, margin=0.02, max_size=6))
    step = np.full(len(q), ell**2)
    value = cell.potential(q)
    for _ in range(5000):  # linear rate; a goal near a vertex is ill-conditioned (kappa ~ 50)
        X = cell.field(q, kind="gradient")
        trial = q + step[:, None] * X
        tval = cell.potential(trial)
        ok = cell.contains(trial) & (tval <= value - 0.25 * step * np.einsum("ki,ki->k", X, X))
        q = np.where(ok[:, None], trial, q)
        value = np.where(ok, tval, value)
        step = np.where(ok, 2.0 * step, 0.5 * step)
        if np.all(np.linalg.norm(q - goal, axis=-1) < 1e-6 * ell):
            break
    np.testing.assert_allclose(q, np.broadcast_to(goal, q.shape), atol=1e-6 * ell)
    assert float(cell.potential(goal)) == 0.0


@given(st.data())
def test_goal_fields_decrease_potential_and_vanish_at_goal(data):
    cell = data.draw(cells(goal=True))
    q = data.draw(interior_points(cell.vertices, margin=1e-3))
    q = q[np.linalg.norm(q - cell.goal, axis=-1) > 1e-6 * cell_length(cell.vertices)]
    grad = cell.potential_gradient(q)
    for kind in FIELD_KINDS:
        assert np.all(np.einsum("ki,ki->k", cell.field(q, kind=kind), grad) < 0)
        X, DX = cell.field_and_jacobian(cell.goal, kind=kind)
        assert np.all(X == 0)
        if kind != "gradient":
            assert np.all(DX == 0)
    d2 = np.sum((q - cell.goal) ** 2, axis=-1)
    S = d2 / (d2 + cell.goal_a)
    np.testing.assert_allclose(np.linalg.norm(cell.field(q, kind="unit"), axis=-1), S, rtol=1e-12)


# ---------------------------------------------------------------- API details
def test_validation():
    with pytest.raises(InputError):
        Cell.build(SQUARE)  # neither outlet nor goal
    with pytest.raises(InputError):
        Cell.build(SQUARE, outlet=0, goal=[0.5, 0.5])
    for kwargs in ({"goal": [1.0, 0.5]}, {"goal": [2.0, 0.5]}, {"goal": [0.5]}, {"goal": [np.nan, 0.5]},
                   {"outlet": 0, "V_b": 0.0}, {"outlet": 0, "V_b": np.inf}, {"outlet": 0, "goal_a": -1.0},
                   {"outlet": 4}, {"outlet": 0, "eps_frac": 1.5}, {"outlet": 0, "speed_profile": 3.0}):
        with pytest.raises(InputError):
            Cell.build(SQUARE, **kwargs)
    with pytest.raises(GeometryError):
        Cell.build(SQUARE[::-1], outlet=0)
    cell = Cell.build(SQUARE, outlet=0)
    with pytest.raises(InputError):
        cell.field([0.5, 0.5], kind="fast")
    with pytest.raises(InputError):
        cell.field_and_jacobian(np.zeros((2, 3)), kind="gradient")


def test_immutable_and_delegated():
    cell = Cell.build(PENTAGON, goal=[1.0, 1.0])
    with pytest.raises(AttributeError):
        cell.V_b = 2.0
    for arr in (cell.vertices, cell.goal, cell.normals, cell.offsets, cell.face_line):
        with pytest.raises(ValueError):
            arr[0] = 0
    assert cell.is_goal and cell.alpha is None and cell.outlet is None
    assert isinstance(cell.speed_profile, ConstantSpeed)
    np.testing.assert_array_equal(cell.distances([1.0, 1.0]), cell.diskmap.distances([1.0, 1.0]))
    np.testing.assert_array_equal(cell.phi_jacobian([1.0, 1.0]), cell.diskmap.jacobian([1.0, 1.0]))


def test_contains_with_tolerance():
    cell = Cell.build(PENTAGON, outlet=3)
    q = np.array([[1.0, 1.0], [1.25, -0.25], [1.25, -0.3], [-0.05, 1.0]])
    assert cell.contains(q).tolist() == [True, True, False, False]
    assert cell.contains(q, tol=0.1).tolist() == [True, True, True, True]


def test_shapes_blocks_and_default_speed():
    cell = Cell.build(PENTAGON, outlet=3)
    q = np.random.default_rng(0).uniform([0.5, 0.5], [2.5, 1.5], (5, 9000, 2))  # several blocks
    X, DX = cell.field_and_jacobian(q, kind="speed")
    assert X.shape == (5, 9000, 2) and DX.shape == (5, 9000, 2, 2)
    Xu, DXu = cell.field_and_jacobian(q[3, -7:], kind="unit")
    np.testing.assert_allclose(X[3, -7:], Xu, rtol=1e-15)  # ConstantSpeed(1) == unit
    np.testing.assert_allclose(DX[3, -7:], DXu, rtol=1e-15)
    assert cell.potential(q).shape == (5, 9000)
    assert cell.field(np.zeros((0, 2)), kind="gradient").shape == (0, 2)


def test_field_finite_on_faces_and_vanishes_at_other_vertices():
    cell = Cell.build(PENTAGON, outlet=3)
    mids = 0.5 * (PENTAGON + np.roll(PENTAGON, -1, axis=0))
    X, DX = cell.field_and_jacobian(mids, kind="gradient")
    assert np.all(np.isfinite(X)) and np.all(np.isfinite(DX))
    # approaching a vertex that is not an exit vertex, the field vanishes
    t = np.array([1e-2, 1e-3, 1e-4])[:, None]
    norms = np.linalg.norm(cell.field(PENTAGON[1] + t * (cell.diskmap.center - PENTAGON[1]), kind="gradient"), axis=-1)
    assert np.all(np.diff(norms) < 0) and norms[-1] < 2e-2 * norms[0]  # linear decay


# ------------------------------------------------------------ second derivatives
@given(st.data())
def test_field_hessians_match_finite_differences_of_the_exact_jacobian(data):
    cell = data.draw(cells())
    v = cell.vertices
    ell = cell_length(v)
    q = np.vstack([data.draw(interior_points(v, margin=0.05)), cell.diskmap.center])
    h = 2e-5 * ell
    # D2X is one-sided on the blend circle (phi is C2, not C3, there); unit goal fields are C1 at the goal
    q = q[np.abs(np.linalg.norm(q - cell.diskmap.center, axis=-1) - cell.diskmap.epsilon) > 3 * h]
    if cell.is_goal:
        q = q[np.linalg.norm(q - cell.goal, axis=-1) > 1e-2 * ell]
    assume(len(q) > 0)  # every drawn point (and the centre) may fall in an excluded band
    for kind in ("gradient", "unit"):
        X, DX, D2X = cell.field_jet(q, kind=kind)
        X1, DX1 = cell.field_and_jacobian(q, kind=kind)
        np.testing.assert_allclose(X, X1, rtol=1e-12, atol=1e-14 * np.abs(X1).max())
        np.testing.assert_allclose(DX, DX1, rtol=1e-10, atol=1e-12 * np.abs(DX1).max())
        np.testing.assert_array_equal(D2X, cell.field_hessian(q, kind=kind))
        scale = np.abs(DX).max() / ell
        fd = central_diff(lambda p, kind=kind: cell.field_jacobian(p, kind=kind), q, h)
        assert_close_per_point(D2X, fd, 1e-6, 1e-7 * scale)
        np.testing.assert_allclose(D2X, D2X.swapaxes(-1, -2), rtol=0, atol=1e-11 * np.abs(D2X).max())
        if kind == "gradient":  # minus third derivatives of gamma: symmetric in all three indices
            np.testing.assert_allclose(D2X, D2X.transpose(0, 2, 1, 3), rtol=0, atol=1e-11 * np.abs(D2X).max())


def test_unit_field_second_derivative_keeps_unit_length():
    """|X-hat| = 1, so X-hat . d_ab X-hat = -d_a X-hat . d_b X-hat (differentiate X-hat . X-hat twice)."""
    cell = Cell.build(PENTAGON, outlet=3)
    q = np.random.default_rng(2).uniform([0.8, 0.4], [2.8, 1.6], (50, 2))
    Xh, DXh, D2Xh = cell.field_jet(q, kind="unit")
    lhs = np.einsum("ni,niab->nab", Xh, D2Xh)
    rhs = -np.einsum("nia,nib->nab", DXh, DXh)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-12 * np.abs(rhs).max())


def test_field_jet_shapes_and_kinds():
    cell = Cell.build(PENTAGON, outlet=3)
    q = np.full((3, 4, 2), 1.5)
    X, DX, D2X = cell.field_jet(q, kind="gradient")
    assert X.shape == (3, 4, 2) and DX.shape == (3, 4, 2, 2) and D2X.shape == (3, 4, 2, 2, 2)
    with pytest.raises(InputError):
        cell.field_jet(q, kind="speed")  # would need the speed profile's Hessian
    with pytest.raises(InputError):
        cell.field_hessian(q, kind="fast")


def test_with_speed_profile_swaps_only_the_profile():
    cell = Cell.build(PENTAGON, outlet=3)
    prof = slowdown(PENTAGON)
    other = cell.with_speed_profile(prof)
    assert other.speed_profile is prof and other.diskmap is cell.diskmap and cell.speed_profile is not prof
    q = np.array([[1.0, 1.0], [2.0, 0.5]])
    rebuilt = Cell.build(PENTAGON, outlet=3, speed_profile=prof)
    np.testing.assert_array_equal(other.field_jacobian(q, kind="speed"), rebuilt.field_jacobian(q, kind="speed"))
    with pytest.raises(InputError):
        cell.with_speed_profile(2.0)
