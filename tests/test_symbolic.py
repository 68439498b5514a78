"""Tests of verify.gain.symbolic: eq. (5), the A - K B split, and eta_u_dot against simulation."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from potnav.cell import Cell
from tests.strategies import interior_points, outlet_cells
from verify.gain import symbolic as sy


def _random_states(rng, k):
    X = rng.normal(size=(k, 2))
    DX = rng.normal(size=(k, 2, 2))
    qd = rng.normal(size=(k, 2))
    return X, DX, qd


def test_eq5_agrees_symbolically_and_numerically():
    import sympy as sp

    d = sy.derivation()
    assert d.eq5_agrees and d.eq5_difference == 0
    f5 = sp.lambdify(d.symbols, d.eq5, "numpy")
    rng = np.random.default_rng(1)
    X, DX, qd = _random_states(rng, 500)
    K = rng.uniform(0.1, 50, 500)
    args = (X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1], qd[:, 0], qd[:, 1], K)
    ours = np.array([sy.eta_dot_numeric(X[i], DX[i], qd[i], K=K[i]) for i in range(20)])
    np.testing.assert_allclose(ours, f5(*args)[:20], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sy.A_numeric(X, DX, qd) - K * sy.B_numeric(X, DX, qd), f5(*args),
                               rtol=1e-8, atol=1e-10)


@pytest.mark.slow
def test_derived_facts_hold():
    f = sy.derived_facts()
    assert f["eq5_agrees"] and f["B_closed_form"] and f["B_polar_checked"]
    assert f["ratio_reduction"] and f["theta_limit_checked"] and f["theta_derivatives_checked"]


def test_B_sign_structure_numerically():
    rng = np.random.default_rng(2)
    X, DX, qd = _random_states(rng, 2000)
    B = sy.B_numeric(X, DX, qd)
    dot = np.sum(X * qd, axis=-1)
    assert np.all((B >= 0) == (dot >= 0))
    # B = 2 (|X|/|qd|) cos sin^2
    nx, nq = np.linalg.norm(X, axis=-1), np.linalg.norm(qd, axis=-1)
    c = dot / (nx * nq)
    np.testing.assert_allclose(B, 2 * nx / nq * c * (1 - c * c), rtol=1e-9, atol=1e-12)
    # theta = 0 (and pi/2): B = 0, A = 0 at theta = 0
    aligned = 1.7 * X
    assert np.allclose(sy.B_numeric(X, DX, aligned), 0, atol=1e-12)
    assert np.allclose(sy.A_numeric(X, DX, X), 0, atol=1e-9)


def test_ratio_polar_matches_generated_functions():
    rng = np.random.default_rng(3)
    k = 400
    X, DX, _ = _random_states(rng, k)
    theta = rng.uniform(0.05, np.pi / 2 - 0.01, k)
    s = rng.uniform(0.1, 3.0, k)
    sigma = rng.choice([-1.0, 1.0], k)
    e = X / np.linalg.norm(X, axis=-1, keepdims=True)
    p = np.stack([-e[:, 1], e[:, 0]], axis=-1)
    ang = sigma * theta
    w = np.stack([np.cos(ang) * e[:, 0] - np.sin(ang) * e[:, 1], np.sin(ang) * e[:, 0] + np.cos(ang) * e[:, 1]], -1)
    qd = s[:, None] * np.linalg.norm(X, axis=-1, keepdims=True) * w
    M = {ab: np.einsum("ki,kij,kj->k", a, DX, b) for ab, (a, b) in
         {"ee": (e, e), "ep": (e, p), "pe": (p, e), "pp": (p, p)}.items()}
    red = sy.ratio_polar(M["ee"], M["ep"], M["pe"], M["pp"], theta, s, sigma)
    np.testing.assert_allclose(red, sy.ratio_numeric(X, DX, qd), rtol=1e-8, atol=1e-9)


def _closed_loop_rhs(cell, K):
    def rhs(z):
        q, v = z[:, :2], z[:, 2:]
        X, DX = cell.field_and_jacobian(q, kind="gradient")
        u = K * (X - v) + np.einsum("kij,kj->ki", DX, v)
        return np.concatenate([v, u], axis=1)

    return rhs


def _rk4(rhs, z, h):
    k1 = rhs(z)
    k2 = rhs(z + 0.5 * h * k1)
    k3 = rhs(z + 0.5 * h * k2)
    k4 = rhs(z + h * k3)
    return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def eta_of(cell, z):
    """sin^2(theta) of states z = (q, qd), from the float field."""
    X = cell.field(z[:, :2], kind="gradient")
    v = z[:, 2:]
    cross = X[:, 0] * v[:, 1] - X[:, 1] * v[:, 0]
    return cross**2 / (np.sum(X * X, -1) * np.sum(v * v, -1))


def fd_eta_dot(cell, z, K, h):
    """Central difference of sin^2(theta) along RK4 steps of the exact closed loop."""
    rhs = _closed_loop_rhs(cell, K)
    return (eta_of(cell, _rk4(rhs, z, h)) - eta_of(cell, _rk4(rhs, z, -h))) / (2 * h)


@settings(max_examples=8)
@given(data=st.data(), cv=outlet_cells(max_vertices=6, scale_exponents=(-0.5, 0.5), collinear=False))
def test_eta_dot_matches_simulated_finite_differences(data, cv):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    q = data.draw(interior_points(vertices, min_size=3, max_size=6, margin=0.3))
    rng = np.random.default_rng(len(q))
    X, DX = cell.field_and_jacobian(q, kind="gradient")
    theta = rng.uniform(0.1, 1.4, len(q)) * rng.choice([-1, 1], len(q))
    s = rng.uniform(0.5, 2.0, len(q))
    c, sn = np.cos(theta), np.sin(theta)
    qd = s[:, None] * np.stack([c * X[:, 0] - sn * X[:, 1], sn * X[:, 0] + c * X[:, 1]], -1)
    K = 3.0
    z = np.concatenate([q, qd], axis=1)
    T = 1.0 / np.max(np.linalg.norm(DX, axis=(1, 2)) + K)  # time scale
    fd = fd_eta_dot(cell, z, K, 1e-3 * T)
    ours = sy.eta_dot_numeric(X, DX, qd, K=K)
    np.testing.assert_allclose(ours, fd, rtol=1e-4, atol=1e-6 / T)


def test_derivation_not_run_at_import():
    code = "import verify.gain.symbolic as s; import sys; assert s.derivation.cache_info().currsize == 0"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_bad_shapes_raise():
    from potnav.errors import InputError

    with pytest.raises(InputError):
        sy.A_numeric(np.zeros(3), np.zeros((2, 2)), np.zeros(2))


def test_zero_orientation_error_is_not_invariant_when_speed_mismatched():
    # derived: theta * A/B -> sigma s (1 - s) M_pe as theta -> 0, so with |qd| != |X| on a curved
    # flow line theta leaves 0 whatever K; with |qd| = |X| it stays 0 (e = 0 exactly, e' = -K e).
    cell = Cell.build([[0, 0], [2.5, -0.5], [4, 1], [3, 2.5], [0, 2]], outlet=2)
    q = np.array([[1.0, 0.5]])
    X, DX = cell.field_and_jacobian(q, kind="gradient")
    e = X / np.linalg.norm(X)
    M_pe = float(np.array([-e[0, 1], e[0, 0]]) @ DX[0] @ e[0])
    assert abs(M_pe) > 1e-3  # curved flow line here
    rhs = _closed_loop_rhs(cell, 50.0)
    out = {}
    for s in (1.0, 2.0):
        z = np.concatenate([q, s * X], axis=1)
        for _ in range(200):
            z = _rk4(rhs, z, 1e-4)
        out[s] = float(eta_of(cell, z)[0])
    assert out[1.0] < 1e-16 and out[2.0] > 1e-8
