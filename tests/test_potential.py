"""Tests of potnav.potential (disk potentials) and potnav.speed (speed profiles)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import quad
from strategies import assert_close_per_point, central_diff

from potnav.errors import InputError
from potnav.potential import DiskPotential, GoalPotential, OutletPotential
from potnav.speed import ConstantSpeed, CornerSlowdown, SpeedProfile

alpha0s = st.floats(-math.pi + 0.05, -0.05)
alpha1s = st.floats(0.05, math.pi - 0.05)


@st.composite
def disk_points(draw, *, r_max=0.9, min_size=1, max_size=8):
    """Points of the disk of radius ``r_max``, shape (k, 2)."""
    raw = draw(st.lists(st.tuples(st.floats(0.0, r_max), st.floats(-math.pi, math.pi)),
                        min_size=min_size, max_size=max_size))
    r, t = np.array(raw).T
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def poisson(alpha0, alpha1, V_b, p):
    """Poisson integral of V_b * indicator[alpha0, alpha1] at the disk point p."""
    r, theta = math.hypot(*p), math.atan2(p[1], p[0])

    def kernel(t):
        return (1 - r * r) / (1 - 2 * r * math.cos(theta - t) + r * r)

    val, _ = quad(kernel, alpha0, alpha1, epsabs=1e-13, epsrel=1e-12, limit=200)
    return V_b * val / (2 * math.pi)


# ------------------------------------------------------------ outlet potential
def test_regression_values_at_centre():
    assert float(OutletPotential(-2.238504, 2.230786).value([0, 0])) == pytest.approx(0.711310, abs=1e-6)
    assert float(OutletPotential(-3 * math.pi / 4, 3 * math.pi / 4).value([0, 0])) == pytest.approx(0.75)
    assert float(OutletPotential(-1.0, 2.0, V_b=3.0).value([0, 0])) == pytest.approx(3 * 3 / (2 * math.pi))


@given(alpha0s, alpha1s, st.floats(0.1, 10.0), disk_points(r_max=0.95))
def test_matches_poisson_integral(a0, a1, vb, p):
    g = OutletPotential(a0, a1, V_b=vb)
    expected = np.array([poisson(a0, a1, vb, x) for x in p])
    np.testing.assert_allclose(g.value(p), expected, atol=1e-9 * vb, rtol=1e-9)


@given(alpha0s, alpha1s, disk_points(r_max=0.8))
def test_harmonic_by_finite_difference_laplacian(a0, a1, p):
    g = OutletPotential(a0, a1)
    h = 1e-3
    lap = sum(g.value(p + e) + g.value(p - e) for e in (np.array([h, 0]), np.array([0, h])))
    lap = (lap - 4 * g.value(p)) / h**2
    hess_scale = np.linalg.norm(g.hessian(p), axis=(-2, -1))
    assert np.all(np.abs(lap) <= 1e-4 * (1 + hess_scale))
    np.testing.assert_allclose(np.trace(g.hessian(p), axis1=-2, axis2=-1), 0.0, atol=1e-12 * (1 + hess_scale.max()))


@given(alpha0s, alpha1s, st.floats(0.1, 10.0), st.floats(0.02, 0.98))
def test_boundary_values_near_circle(a0, a1, vb, frac):
    g = OutletPotential(a0, a1, V_b=vb)
    r = 1 - 1e-8
    inlet = a0 + 0.01 + frac * (a1 - a0 - 0.02)
    outlet = a1 + 0.01 + frac * (2 * math.pi - (a1 - a0) - 0.02)
    val_in = g.value(r * np.array([math.cos(inlet), math.sin(inlet)]))
    val_out = g.value(r * np.array([math.cos(outlet), math.sin(outlet)]))
    assert float(val_in) == pytest.approx(vb, abs=1e-4 * vb)
    assert float(val_out) == pytest.approx(0.0, abs=1e-4 * vb)


@given(alpha0s, alpha1s, st.floats(0.1, 10.0), disk_points(r_max=0.95))
def test_outlet_derivatives_match_finite_differences(a0, a1, vb, p):
    g = OutletPotential(a0, a1, V_b=vb)
    value, grad, hess = g.evaluate(p)
    np.testing.assert_array_equal(value, g.value(p))
    np.testing.assert_array_equal(grad, g.gradient(p))
    assert_close_per_point(grad, central_diff(g.value, p, 1e-4), 1e-7, 1e-8 * vb)
    assert_close_per_point(hess, central_diff(g.gradient, p, 1e-4), 1e-7, 1e-8 * vb)


def test_outlet_validation():
    for args in [(1.0, 0.5), (-1.0, -1.5), (0.5, 0.5), (-4.0, 1.0), (-1.0, 4.0), (float("nan"), 1.0)]:
        with pytest.raises(InputError):
            OutletPotential(*args)
    with pytest.raises(InputError):
        OutletPotential(-1.0, 1.0, V_b=0.0)
    with pytest.raises(InputError):
        OutletPotential(-1.0, 1.0).value(np.zeros(3))
    # angles outside the paper's (pi/2, pi) intervals are accepted
    assert OutletPotential(-0.3, 0.4).alpha1 == 0.4
    assert OutletPotential(0.1, 0.4).alpha0 == 0.1  # an inlet arc not through 0 is fine too
    assert isinstance(OutletPotential(-1.0, 1.0), DiskPotential)


def test_outlet_frozen():
    g = OutletPotential(-1.0, 1.0)
    with pytest.raises(AttributeError):
        g.V_b = 2.0


# -------------------------------------------------------------- goal potential
goal_centres = disk_points(r_max=0.9, min_size=1, max_size=1).map(lambda a: a[0])


@given(goal_centres, disk_points(r_max=0.97))
def test_goal_potential_values(c, p):
    F = GoalPotential(c)
    assert float(F.value(c)) == pytest.approx(0.0, abs=1e-30)
    np.testing.assert_allclose(F.gradient(c), 0.0, atol=1e-15)
    t = np.linspace(-math.pi, math.pi, 13)
    np.testing.assert_allclose(F.value(np.column_stack([np.cos(t), np.sin(t)])), 0.5, atol=1e-12)
    # independent closed form: F = 1/2 * (|p - c|^2 / |1 - conj(c) p|^2)
    pc, cc = p[:, 0] + 1j * p[:, 1], complex(*c)
    np.testing.assert_allclose(F.value(p), 0.5 * np.abs(pc - cc) ** 2 / np.abs(1 - cc.conjugate() * pc) ** 2,
                               rtol=1e-12, atol=1e-15)


@given(goal_centres, disk_points(r_max=0.97))
def test_goal_potential_increases_away_from_c(c, p):
    F = GoalPotential(c)
    away = p - c
    far = np.linalg.norm(away, axis=-1) > 1e-6
    # unique critical point: the gradient is nonzero and points away from c along rays from c
    assert np.all(np.einsum("...i,...i", F.gradient(p[far]), away[far]) > 0)


@given(goal_centres, disk_points(r_max=0.95))
def test_goal_derivatives_match_finite_differences(c, p):
    F = GoalPotential(c)
    value, grad, hess = F.evaluate(p)
    np.testing.assert_array_equal(hess, F.hessian(p))
    assert_close_per_point(grad, central_diff(F.value, p, 1e-4), 1e-7, 1e-8)
    assert_close_per_point(hess, central_diff(F.gradient, p, 1e-4), 1e-7, 1e-8)


def test_goal_validation():
    for c in ([1.0, 0.0], [0.9, 0.9], [np.nan, 0.0], [0.1], "x"):
        with pytest.raises(InputError):
            GoalPotential(c)
    F = GoalPotential([0.1, 0.2])
    with pytest.raises(ValueError):
        F.c[0] = 0.0
    with pytest.raises(InputError):
        F.evaluate([0.0, 0.0], order=5)


# ---------------------------------------------------------------- speed profiles
def test_constant_speed():
    s = ConstantSpeed(2.5)
    v, g = s.evaluate(np.zeros((3, 4, 2)))
    assert v.shape == (3, 4) and np.all(v == 2.5) and g.shape == (3, 4, 2) and np.all(g == 0)
    assert isinstance(s, SpeedProfile)
    for bad in (0.0, -1.0, float("inf"), "x"):
        with pytest.raises(InputError):
            ConstantSpeed(bad)


@given(st.floats(0.1, 5.0), st.floats(0.05, 2.0), disk_points(r_max=2.0, min_size=1, max_size=5),
       disk_points(r_max=2.0, min_size=1, max_size=10))
def test_corner_slowdown(v_max, radius, corners, q):
    s = CornerSlowdown(v_max=v_max, radius=radius, vertices=corners)
    assert isinstance(s, SpeedProfile)
    v, g = s.evaluate(q)
    d2 = ((q[:, None, :] - corners[None, :, :]) ** 2).sum(-1)
    np.testing.assert_allclose(v, v_max * np.prod(d2 / (d2 + radius**2), axis=1), rtol=1e-12, atol=1e-300)
    assert np.all((v >= 0) & (v <= v_max))
    h = 1e-6 * radius
    np.testing.assert_allclose(g, central_diff(s.value, q, h), rtol=1e-5, atol=1e-6 * v_max / radius)
    np.testing.assert_allclose(s.value(corners), 0.0, atol=1e-300)
    assert np.all(np.isfinite(s.gradient(corners)))


def test_corner_slowdown_validation():
    with pytest.raises(InputError):
        CornerSlowdown(radius=0.0, vertices=[[0, 0]])
    with pytest.raises(InputError):
        CornerSlowdown(radius=1.0, vertices=[0, 0, 0])
    with pytest.raises(TypeError):
        CornerSlowdown(1.0, 1.0, [[0, 0]])  # keyword-only


# ------------------------------------------------------------ third derivatives
@given(alpha0s, alpha1s, st.floats(0.1, 10.0), disk_points(r_max=0.85))
def test_outlet_third_derivatives_match_differences_and_are_harmonic(a0, a1, V_b, p):
    g = OutletPotential(a0, a1, V_b)
    T = g.third(p)
    h = 1e-5
    scale = np.abs(T).max() + V_b
    assert_close_per_point(T, central_diff(g.hessian, p, h), 1e-6, 1e-7 * scale)
    # gamma_d is harmonic, so is each of its derivatives: Laplacian of the gradient is 0
    np.testing.assert_allclose(T[:, 0, 0, 0] + T[:, 0, 1, 1], 0.0, atol=1e-12 * scale)
    np.testing.assert_allclose(T[:, 1, 0, 0] + T[:, 1, 1, 1], 0.0, atol=1e-12 * scale)
    np.testing.assert_array_equal(T, T.transpose(0, 2, 1, 3))
    np.testing.assert_array_equal(T, T.transpose(0, 3, 2, 1))


def test_outlet_third_derivative_closed_form_at_the_centre():
    """At p = 0: f''' = 2(E0^-3 - E1^-3), gamma_xxx = (V_b/pi) Im f''', gamma_yyy = -(V_b/pi) Re f'''."""
    a0, a1, V_b = -2.0, 2.5, 3.0
    f3 = 2 * (np.exp(-3j * a0) - np.exp(-3j * a1))
    t = OutletPotential(a0, a1, V_b).third([0.0, 0.0])
    k = V_b / math.pi
    np.testing.assert_allclose([t[0, 0, 0], t[0, 0, 1], t[1, 1, 1]], [k * f3.imag, k * f3.real, -k * f3.real],
                               rtol=1e-13)


@given(disk_points(r_max=0.7, min_size=1, max_size=1), disk_points(r_max=0.8))
def test_goal_third_derivatives_match_differences(c, p):
    F = GoalPotential(c[0])
    T = F.third(p)
    assert_close_per_point(T, central_diff(F.hessian, p, 1e-5), 1e-6, 1e-7 * (np.abs(T).max() + 1.0))
    np.testing.assert_array_equal(T, T.transpose(0, 2, 1, 3))
