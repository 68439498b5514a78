"""Tests of potnav.envelope: the speed profile that bounds the along-curve acceleration.

The measured numbers are recorded in the EnvelopeSpeed docstring; these tests re-measure the
pentagon and three maze cells and check the proven inequalities pointwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import beta as beta_dist
from strategies import assert_close_per_point, cell_length, central_diff, outlet_cells

from potnav.cell import Cell
from potnav.deployment import deploy
from potnav.envelope import EnvelopeSpeed, corners, sample_cell
from potnav.errors import InputError
from potnav.examples import maze
from potnav.save import CurvatureSpeed
from potnav.simulation import simulate
from potnav.speed import ConstantSpeed, SpeedProfile

PENTA = [[0, 0], [2, 0], [2.5, 1.2], [1, 2], [-0.3, 1]]
U, V = 0.5, 1.0


@pytest.fixture(scope="module")
def penta():
    cell = Cell.build(PENTA, outlet=2)
    return cell, EnvelopeSpeed.build(cell, U_max=U, V_max=V)


@pytest.fixture(scope="module")
def maze_dep():
    ex = maze()
    return deploy(ex.free_space, ex.goal)


def along_curve(cell, profile, q):
    """|DY Y| / U_max and |Y| from the cell's own ``speed`` field with ``profile``."""
    Y, DY = cell.with_speed_profile(profile).field_and_jacobian(q, kind="speed")
    a = np.einsum("nij,nj->ni", DY, Y)
    return np.hypot(*a.T) / U, np.hypot(*Y.T)


def test_proven_inequalities_hold_pointwise(penta):
    """|grad rho| <= L, rho <= R_i at the samples, rho <= L D at the corners, v <= V_max and
    |DY Y| <= (U/c) sqrt(L^2/4 + (rho kappa)^2) at every point (the module's derivation)."""
    cell, prof = penta
    rng = np.random.default_rng(1)
    q = np.concatenate([sample_cell(cell, 3000, rng), sample_cell(cell, 3000, rng, graded=True, r_min=1e-6)])
    rho, grad = prof.radius(q)
    assert np.all(np.hypot(*grad.T) <= prof.L * (1 + 1e-12))
    D = np.min(np.linalg.norm(q[:, None] - prof.corner_points[None], axis=-1), axis=1)
    assert np.all((rho > 0) & (rho <= prof.L * D * (1 + 1e-12)))
    assert np.all(prof.radius(prof.centers)[0] <= prof.radii * (1 + 1e-12))
    v, _ = prof.evaluate(q)
    assert np.all((v > 0) & (v <= V))
    r, speed = along_curve(cell, prof, q)
    np.testing.assert_allclose(speed, v, rtol=1e-12)
    assert np.all(r * U <= prof.acceleration_bound(q) * (1 + 1e-9))
    # at the corners the speed and the minorant vanish
    v0, g0 = prof.evaluate(prof.corner_points)
    assert np.all(v0 == 0) and np.all(g0 == 0)


@settings(max_examples=15)
@given(outlet_cells(), st.integers(1, 16), st.floats(0.25, 4.0))
def test_proven_inequalities_on_random_cells(cell_and_outlet, p, L):
    v, outlet = cell_and_outlet
    cell = Cell.build(v, outlet=outlet)
    ell = cell_length(v)
    U_max, V_max = 0.5 / ell, 1.0  # scale-free: accelerations in units of V_max^2 / ell
    prof = EnvelopeSpeed.build(cell, U_max=U_max, V_max=V_max, L=L, p=p, n_uniform=200, n_graded=400,
                               n_refine=400, refine_rounds=1, n_check=100)
    rng = np.random.default_rng(0)
    q = np.concatenate([sample_cell(cell, 200, rng), sample_cell(cell, 200, rng, graded=True)])
    rho, grad = prof.radius(q)
    assert np.all(np.hypot(*grad.T) <= L * (1 + 1e-12)) and np.all(rho > 0)
    assert np.all(prof.radius(prof.centers)[0] <= prof.radii * (1 + 1e-12))
    Y, DY = cell.with_speed_profile(prof).field_and_jacobian(q, kind="speed")
    acc = np.hypot(*np.einsum("nij,nj->ni", DY, Y).T)
    assert np.all(acc <= prof.acceleration_bound(q) * (1 + 1e-9))
    assert np.all(np.hypot(*Y.T) <= V_max)
    far = q[np.min(np.linalg.norm(q[:, None] - prof.corner_points[None], axis=-1), axis=1) > 0.05 * ell][:20]
    h = 1e-6 * ell
    assert_close_per_point(prof.gradient(far), central_diff(prof.value, far, h), 1e-6, 1e-8 * V_max / ell)


def test_gradients_are_exact(penta):
    cell, prof = penta
    q = sample_cell(cell, 60, np.random.default_rng(2))
    h = 1e-5
    assert_close_per_point(prof.radius(q)[1], central_diff(lambda p: prof.radius(p)[0], q, h), 1e-7, 1e-9)
    v, g = prof.evaluate(q)
    assert_close_per_point(g, central_diff(prof.value, q, h), 1e-7, 1e-9)
    np.testing.assert_array_equal(prof.gradient(q), g)
    # so the speed field's Jacobian is exact too
    fast = cell.with_speed_profile(prof)
    assert_close_per_point(fast.field_jacobian(q, kind="speed"),
                           central_diff(lambda p: fast.field(p, kind="speed"), q, h), 1e-6, 1e-8)


def test_pentagon_measurements_against_constant_and_curvature_profiles(penta):
    """Fraction of uniform points with |DY Y| <= U_max, 99th percentile and max of |DY Y|/U_max."""
    cell, prof = penta
    q = sample_cell(cell, 4000, np.random.default_rng(3))
    stats = {}
    for name, p in (("constant", ConstantSpeed(V)), ("curvature", CurvatureSpeed(cell=cell, U_max=U, V_max=V)),
                    ("envelope", prof)):
        r, speed = along_curve(cell, p, q)
        stats[name] = (np.mean(r <= 1), np.percentile(r, 99), r.max(), speed.mean())
    assert stats["constant"][0] < 0.40 and stats["constant"][1] > 10  # measured 0.35, 19
    assert 0.6 < stats["curvature"][0] < 0.75 and stats["curvature"][1] > 5  # measured 0.66, 8.1
    assert stats["envelope"][0] == 1.0 and stats["envelope"][2] < 1.0  # measured 1.0, max 0.67
    assert 0.3 < stats["envelope"][3] < 0.45  # the price: mean speed 0.35 V_max (curvature: 0.63)
    # the check recorded by build agrees with a fresh one
    assert prof.check_violations <= 4 and prof.violation_bound < 3e-3
    assert prof.violation_bound == pytest.approx(beta_dist.ppf(0.95, prof.check_violations + 1,
                                                               prof.check_samples - prof.check_violations))


@pytest.mark.parametrize("index", [0, 3, 7])
def test_maze_cells_within_the_limit(maze_dep, index):
    """Maze cells 0 and 3 and the sliver 7 (the worst): constant speed and CurvatureSpeed fail on most points."""
    cell = maze_dep.cells[index]
    prof = EnvelopeSpeed.build(cell, U_max=U, V_max=V, n_uniform=1000, n_graded=2000, n_refine=2000,
                               n_check=2000)
    q = sample_cell(cell, 3000, np.random.default_rng(4))
    r_env, _ = along_curve(cell, prof, q)
    r_const, _ = along_curve(cell, ConstantSpeed(V), q)
    r_curv, _ = along_curve(cell, CurvatureSpeed(cell=cell, U_max=U, V_max=V, grad_method="exact"), q)
    assert np.mean(r_env <= 1) >= 0.99 and np.percentile(r_env, 99) < 1.0
    assert np.mean(r_const <= 1) < 0.4 and np.mean(r_curv <= 1) < 0.8
    # where rho kappa <= 1 the bound is U_max, so every violation is a point where the estimate fails
    bad = r_env > 1 + 1e-9
    assert np.all(prof.curvature_ratio(q[bad]) > 1)


def test_integral_curves_of_the_speed_field_in_the_maze(maze_dep):
    """Kinematic flow q' = Y through the maze (potnav.simulation): |DY Y| along the recorded curves.

    With q' = Y, the nominal policy's |u| = |K(Y - q') + DY q'| is |DY Y|.
    """
    dep = maze_dep
    profiles = [EnvelopeSpeed.build(c, U_max=U, V_max=V, n_uniform=500, n_graded=1000, n_refine=1000,
                                    refine_rounds=2, n_check=200) for c in dep.cells]
    fast = dataclasses.replace(dep, cells=tuple(c.with_speed_profile(p) for c, p in zip(dep.cells, profiles)))
    starts = maze().starts
    res = simulate(fast, starts, kind="speed", t_max=400.0)
    assert res.counts()["reached_goal"] == len(starts)
    ratios = []
    for states, seq in zip(res.states, res.cells):
        q = states[:, :2]
        for ci in seq:
            cell = fast.cells[ci]
            inside = np.all(cell.distances(q) > 1e-9, axis=-1)
            if cell.is_goal:  # the goal cell's S factor is not covered by the bound
                continue
            Y, DY = cell.field_and_jacobian(q[inside], kind="speed")
            ratios.append(np.hypot(*np.einsum("nij,nj->ni", DY, Y).T) / U)
    r = np.concatenate(ratios)
    assert len(r) > 200 and np.mean(r <= 1) >= 0.99 and r.max() < 1.5


def test_goal_cell_measured(maze_dep):
    """The goal cell's field is v S X-hat: not covered by the proof, measured within the limit."""
    cell = maze_dep.cells[maze_dep.goal_cell]
    assert cell.is_goal
    prof = EnvelopeSpeed.build(cell, U_max=U, V_max=V, n_uniform=1000, n_graded=2000, n_refine=2000,
                               n_check=1000)
    r, _ = along_curve(cell, prof, sample_cell(cell, 2000, np.random.default_rng(5)))
    assert np.mean(r <= 1) >= 0.99


def test_corners_sampling_and_validation():
    # a T-junction vertex is no corner, unless it ends the outlet face
    cell = Cell.build([[0, 0], [1, 0], [2, 0], [1, 1]], outlet=0)
    assert corners(cell).tolist() == [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]]
    cell = Cell.build([[0, 0], [1, 0], [2, 0], [1, 1]], outlet=2)
    assert corners(cell).tolist() == [[0.0, 0.0], [2.0, 0.0], [1.0, 1.0]]
    # uniform sampling: the mean is the centroid
    sq = Cell.build([[0, 0], [2, 0], [2, 1], [0, 1]], outlet=1)
    q = sample_cell(sq, 20000, np.random.default_rng(0))
    np.testing.assert_allclose(q.mean(axis=0), [1.0, 0.5], atol=0.02)
    g = sample_cell(sq, 2000, np.random.default_rng(0), graded=True)
    assert np.all(sq.distances(g) > 0) and len(g) < 2000
    prof = EnvelopeSpeed.build(sq, U_max=1.0, V_max=2.0, n_check=100)
    assert isinstance(prof, SpeedProfile)
    with pytest.raises(dataclasses.FrozenInstanceError):
        prof.L = 2.0
    assert not prof.radii.flags.writeable and not prof.centers.flags.writeable
    for kwargs in ({"U_max": 0.0}, {"L": -1.0}, {"p": 0}, {"p": 2.5}, {"n_check": 0}, {"n_uniform": -1},
                   {"refine_rounds": 1.5}):
        args = {"U_max": 1.0, "V_max": 1.0} | kwargs
        with pytest.raises(InputError):
            EnvelopeSpeed.build(sq, **args)
