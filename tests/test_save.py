"""Save policy, braking savable set, intermediate/nominal policies under limits, speed profile."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

from potnav.cell import Cell
from potnav.errors import InputError
from potnav.policies import NominalPolicy
from potnav.save import (
    INLET,
    OUTLET,
    STOPS,
    CurvatureSpeed,
    IntermediatePolicy,
    SavePolicy,
    SteeringSavePolicy,
    braking_outcome,
    braking_savable,
    braking_stop,
    curve_acceleration,
    inlet_lines,
    nominal_limits,
)
from tests.strategies import outlet_cells
from verify.savable.labels import label_by_simulation, label_closed_form, sample_states

PENTA = [[0, 0], [2, 0], [2.5, 1.2], [1, 2], [-0.3, 1]]


@pytest.fixture(scope="module")
def penta():
    return Cell.build(PENTA, outlet=2)


def _near_boundary(cell, q, v, U, rel=1e-6):
    """States whose closed-form outcome flips under a relative perturbation of the speed/direction."""
    c, s = np.cos(rel), np.sin(rel)
    rot = np.array([[c, -s], [s, c]])
    base = braking_outcome(cell, q, v, U_max=U)
    flips = np.zeros(len(q), dtype=bool)
    for vv in (v * (1 + rel), v * (1 - rel), v @ rot.T, v @ rot):
        flips |= braking_outcome(cell, q, vv, U_max=U) != base
    return flips


def test_stop_point_and_path_are_the_closed_form(penta):
    """Simulated braking runs along the straight segment to q + |v| v / (2U)."""
    from verify.savable.labels import sim_deployment
    from potnav.simulation import simulate

    U = 2.0
    q = np.array([[1.0, 0.8], [0.5, 0.5]])
    v = np.array([[0.3, 0.4], [-0.2, 0.1]])
    dep, ci, _ = sim_deployment(penta)
    eps = 1e-4
    res = simulate(dep, q, velocities=v, policy=SavePolicy(U_max=U, rest_speed=eps), t_max=0.24,
                   rtol=1e-10, atol=1e-13)
    stop = braking_stop(q, v, U_max=U)
    # |v| / U = 0.25, 0.11: the second stops (its path lengthened by eps^2 / (2U) by the rest zone)
    for k in range(2):
        path = res.states[k][:, :2]
        w = v[k] / np.hypot(*v[k])
        off = (path - q[k]) @ np.array([-w[1], w[0]])
        assert np.max(np.abs(off)) < 1e-9  # straight
    assert np.linalg.norm(res.final[1, :2] - stop[1]) <= eps**2 / (2 * U) + 1e-8
    assert np.linalg.norm(res.final[0, :2] - q[0]) <= np.linalg.norm(stop[0] - q[0]) + 1e-9


def test_braking_set_relation_to_exact_outcome(penta):
    r"""B holds every STOPS state, no INLET state, and the OUTLET states stopping in the inlet half-planes."""
    U = 1.0
    q, v = sample_states(penta, 20000, V_max=2.0, rng=np.random.default_rng(3))
    out = braking_outcome(penta, q, v, U_max=U)
    B = braking_savable(penta, q, v, U_max=U)
    assert set(np.unique(out)) == {STOPS, OUTLET, INLET}
    assert np.all(B[out == STOPS])
    assert not np.any(B[out == INLET])
    # B is a strict inner estimate of "savable, outlet allowed"
    strict = (out == OUTLET) & ~B
    assert strict.any()
    d_stop = penta.distances(braking_stop(q, v, U_max=U))[:, inlet_lines(penta)].min(axis=1)
    assert np.array_equal(B, d_stop >= 0)


@settings(max_examples=15)
@given(outlet_cells())
def test_braking_set_exact_on_random_cells(cell_and_outlet):
    """On random cells: B = {stopping point in every inlet half-plane}, and B implies savable."""
    verts, outlet = cell_and_outlet
    cell = Cell.build(verts, outlet=outlet)
    size = float(np.ptp(cell.vertices, axis=0).max())
    q, v = sample_states(cell, 500, V_max=size, rng=np.random.default_rng(0))
    U = size
    B = braking_savable(cell, q, v, U_max=U)
    lab = label_closed_form(cell, q, v, U_max=U)
    assert np.all(lab[B])
    out = braking_outcome(cell, q, v, U_max=U)
    assert np.all(B[out == STOPS])


def test_simulated_labels_agree_with_closed_form(penta):
    """Batched simulation with the Save policy object reproduces the exact labels (boundary states aside)."""
    U, V = 1.0, 1.5
    q, v = sample_states(penta, 150, V_max=V, rng=np.random.default_rng(11))
    sim = label_by_simulation(penta, q, v, U_max=U)
    exact = label_closed_form(penta, q, v, U_max=U)
    dis = sim != exact
    assert np.all(_near_boundary(penta, q[dis], v[dis], U, rel=1e-3)), np.flatnonzero(dis)
    assert dis.mean() <= 0.01
    assert 0.2 < exact.mean() < 0.9  # a nontrivial set


def test_goal_cell_has_no_outlet():
    cell = Cell.build(PENTA, goal=[1.0, 0.9])
    assert inlet_lines(cell).all()
    q, v = sample_states(cell, 60, V_max=1.5, rng=np.random.default_rng(2))
    sim = label_by_simulation(cell, q, v, U_max=1.0)
    exact = label_closed_form(cell, q, v, U_max=1.0)
    assert np.array_equal(exact, braking_savable(cell, q, v, U_max=1.0))  # no outlet: B is exact
    dis = sim != exact
    assert np.all(_near_boundary(cell, q[dis], v[dis], 1.0, rel=1e-3))


def test_save_policy_control():
    p = SavePolicy(U_max=3.0)
    v = np.random.default_rng(0).normal(size=(50, 2))
    u = p.control(None, np.zeros_like(v), v)
    assert np.allclose(np.hypot(*u.T), 3.0)
    assert np.allclose(np.einsum("ij,ij->i", u, v), -3.0 * np.hypot(*v.T))
    soft = SavePolicy(U_max=3.0, rest_speed=10.0).control(None, np.zeros_like(v), v)
    assert np.all(np.hypot(*soft.T) <= 3.0 + 1e-12)
    with pytest.raises(InputError):
        SavePolicy(U_max=-1.0)
    with pytest.raises(InputError):
        SavePolicy(U_max=1.0, rest_speed=-1.0)


def test_steering_policy_limits_and_gain(penta):
    """|u| = U_max, the speed decreases, beta = 0 is braking, and it saves at least what braking saves."""
    U, V = 1.0, 1.5
    q, v = sample_states(penta, 60, V_max=V, rng=np.random.default_rng(5))
    pol = SteeringSavePolicy(U_max=U, beta=2.0, rho=0.5)
    u = pol.control(penta, q, v)
    assert np.allclose(np.hypot(*u.T), U)
    assert np.all(np.einsum("ij,ij->i", u, v) < 0)
    assert np.allclose(SteeringSavePolicy(U_max=U, beta=0.0).control(penta, q, v),
                       SavePolicy(U_max=U).control(penta, q, v))
    steer = label_by_simulation(penta, q, v, U_max=U,
                                policy=SteeringSavePolicy(U_max=U, beta=2.0, rho=0.5, rest_speed=1.5e-3))
    brake = label_closed_form(penta, q, v, U_max=U)
    lost = brake & ~steer
    assert np.all(_near_boundary(penta, q[lost], v[lost], U, rel=1e-3))
    assert steer.sum() >= brake.sum()


def test_intermediate_policy(penta):
    q, v = sample_states(penta, 200, V_max=2.0, rng=np.random.default_rng(1))
    pol = IntermediatePolicy(U_max=2.0, kind="unit", e_small=1e-2)
    u = pol.control(penta, q, v)
    X = penta.field(q, kind="unit")
    e = X - v
    assert np.all(np.hypot(*u.T) <= 2.0 + 1e-12)
    far = np.hypot(*e.T) > 1e-2
    assert np.allclose(u[far] / 2.0, e[far] / np.hypot(*e[far].T)[:, None])
    assert pol.rhs(penta, np.concatenate([q, v], axis=1)).shape == (200, 4)
    # d|e|/dt = e_hat . (u - DX qdot) <= -U_max + |DX qdot|: the error shrinks where U_max dominates
    X, DX = penta.field_and_jacobian(q, kind="unit")
    err = v - X
    edot = u - np.einsum("kij,kj->ki", DX, v)
    rate = np.einsum("ki,ki->k", err, edot)[far] / np.hypot(*err[far].T)
    ff = np.hypot(*np.einsum("kij,kj->ki", DX, v)[far].T)
    assert np.all(rate <= -2.0 + ff + 1e-9)
    assert np.mean(rate < 0) > 0.5


def test_nominal_limits_match_policy(penta):
    q, v = sample_states(penta, 300, V_max=2.0, rng=np.random.default_rng(4))
    lim = nominal_limits(penta, q, v, K=5.0, U_max=5.0, V_max=1.0)
    u = NominalPolicy(K=5.0, kind="unit").control(penta, q, v)
    assert np.allclose(lim.u, u)
    assert np.array_equal(lim.accel_ok, np.hypot(*u.T) <= 5.0)
    assert np.array_equal(lim.speed_ok, np.hypot(*v.T) <= 1.0)
    assert lim.ok.dtype == bool and not lim.ok.flags.writeable
    assert 0 < lim.accel_ok.mean() < 1  # some states need more than U_max


def test_curvature_speed_bounds_normal_acceleration(penta):
    """v^2 kappa <= U_max / c exactly; the full along-curve acceleration is only improved, not bounded.

    Measured on this cell (U_max = 0.5, V_max = 1, c = 1): |DY Y| <= U_max at 66% of the
    points against 34% for the constant speed; the tangential term v dv/ds is the limitation.
    """
    U, V = 0.5, 1.0
    prof = CurvatureSpeed(cell=penta, U_max=U, V_max=V, c=1.0)
    q, _ = sample_states(penta, 2000, V_max=1.0, rng=np.random.default_rng(6))
    v, gv = prof.evaluate(q)
    kap = prof.curvature(q)
    ok = np.isfinite(kap)
    assert np.all(v[ok] ** 2 * kap[ok] <= U * (1 + 1e-12))
    assert np.all((v <= V) & (v >= 0))
    # gradient: the profile's gradient matches differences of its value
    h = 1e-5
    num = np.stack([(prof.value(q[:50] + [h, 0]) - prof.value(q[:50] - [h, 0])) / (2 * h),
                    (prof.value(q[:50] + [0, h]) - prof.value(q[:50] - [0, h])) / (2 * h)], axis=-1)
    assert np.allclose(gv[:50], num, rtol=1e-3, atol=1e-3 * V)
    acc = curve_acceleration(penta, q, v, gv)
    Xh = penta.field(q, kind="unit")
    normal = acc - np.einsum("ij,ij->i", acc, Xh)[:, None] * Xh
    assert np.all(np.hypot(*normal[ok].T) <= U * (1 + 1e-9) + 1e-12)
    within = np.mean(np.hypot(*acc.T) <= U * (1 + 1e-9))
    acc_const = np.hypot(*curve_acceleration(penta, q, np.full(len(q), V), np.zeros_like(q)).T)
    within_const = np.mean(acc_const <= U)
    assert within >= within_const + 0.2, (within, within_const)
    # usable as the cell's speed profile
    cell = Cell.build(PENTA, outlet=2, speed_profile=prof)
    assert np.all(np.isfinite(cell.field(q[:10], kind="speed")))


def test_curvature_speed_exact_gradient(penta):
    """grad_method="exact": the gradient from the third derivatives matches differences of the value,
    and the difference-based default wherever kappa is smooth; the speed field's Jacobian is then exact."""
    from strategies import assert_close_per_point, central_diff

    U, V = 0.5, 1.0
    q, _ = sample_states(penta, 300, V_max=1.0, rng=np.random.default_rng(7))
    fd_prof = CurvatureSpeed(cell=penta, U_max=U, V_max=V)
    exact = CurvatureSpeed(cell=penta, U_max=U, V_max=V, grad_method="exact")
    v, g = exact.evaluate(q)
    np.testing.assert_allclose(v, fd_prof.value(q), rtol=1e-13)  # same value, up to rounding
    kap = exact.curvature(q)
    smooth = kap > 0.05  # kappa = |DXh Xh| is not differentiable where the vector vanishes
    h = 1e-5
    assert_close_per_point(g[smooth], central_diff(exact.value, q[smooth], h), 1e-6, 1e-8)
    assert_close_per_point(g[smooth], fd_prof.gradient(q[smooth]), 1e-5, 1e-7)
    cell = penta.with_speed_profile(exact)
    assert_close_per_point(cell.field_jacobian(q[smooth], kind="speed"),
                           central_diff(lambda p: cell.field(p, kind="speed"), q[smooth], h), 1e-6, 1e-8)
    # other indicators: smooth everywhere X != 0, larger than kappa, so slower and the normal part still bounded
    for ind, k0 in (("frobenius", 0.0), ("smoothed", 1.0)):
        prof = CurvatureSpeed(cell=penta, U_max=U, V_max=V, indicator=ind, kappa0=k0, grad_method="exact")
        vi, gi = prof.evaluate(q)
        assert np.all(vi <= v * (1 + 1e-12))
        assert_close_per_point(gi, central_diff(prof.value, q, h), 1e-6, 1e-8)
        acc = curve_acceleration(penta, q, vi, gi)
        Xh = penta.field(q, kind="unit")
        normal = acc - np.einsum("ij,ij->i", acc, Xh)[:, None] * Xh
        assert np.all(np.hypot(*normal.T) <= U * (1 + 1e-9))
    for kwargs in ({"grad_method": "spline"}, {"indicator": "torsion"}, {"indicator": "smoothed"}):
        with pytest.raises(InputError):
            CurvatureSpeed(cell=penta, U_max=U, V_max=V, **kwargs)
