"""Tests of potnav.bending: curvature of the integral curves and other bending indicators, exact gradients."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from strategies import assert_close_per_point, cell_length, central_diff, interior_points, outlet_cells

from potnav.bending import INDICATORS, bending, direction_jet
from potnav.cell import Cell
from potnav.errors import InputError

PENTA = [[0, 0], [2, 0], [2.5, 1.2], [1, 2], [-0.3, 1]]


def classical_curvature(cell, q):
    r"""Signed-free curvature of the integral curves from X and DX only: |X x (DX X)| / |X|^3."""
    X, DX = cell.field_and_jacobian(q, kind="gradient")
    a = np.einsum("nij,nj->ni", DX, X)
    return np.abs(X[:, 0] * a[:, 1] - X[:, 1] * a[:, 0]) / np.hypot(*X.T) ** 3


@given(st.data())
def test_indicators_and_exact_gradients_against_closed_forms_and_differences(data):
    v, outlet = data.draw(outlet_cells())
    cell = Cell.build(v, outlet=outlet, eps_frac=data.draw(st.floats(0.05, 0.95)))
    ell = cell_length(v)
    q = data.draw(interior_points(v, margin=0.05))
    h = 2e-5 * ell
    q = q[np.abs(np.linalg.norm(q - cell.diskmap.center, axis=-1) - cell.diskmap.epsilon) > 3 * h]
    kappa, gk = bending(cell, q, indicator="curvature")
    np.testing.assert_allclose(kappa, classical_curvature(cell, q), rtol=1e-9, atol=1e-12 / ell)
    F, gF = bending(cell, q, indicator="frobenius")
    assert np.all(F >= kappa * (1 - 1e-12))
    k0 = 1.0 / ell
    s, gs = bending(cell, q, indicator="smoothed", kappa0=k0)
    np.testing.assert_allclose(s, np.hypot(kappa, k0), rtol=1e-14)
    # exact gradients against differences of the exact values (kappa only away from its zeros,
    # where it is not differentiable)
    smooth = kappa > 1e-2 / ell
    for ind, val, grad, keep in (("curvature", kappa, gk, smooth), ("frobenius", F, gF, np.ones_like(smooth)),
                                 ("smoothed", s, gs, np.ones_like(smooth))):
        if not keep.any():
            continue
        fd = central_diff(lambda p, ind=ind: bending(cell, p, indicator=ind, kappa0=k0)[0], q[keep], h)
        assert_close_per_point(grad[keep], fd, 1e-5, 1e-6 * (np.abs(val).max() + 1 / ell) / ell)


def test_direction_jet_is_the_unit_field_jet_in_outlet_cells():
    cell = Cell.build(PENTA, outlet=2)
    q = np.random.default_rng(0).uniform([0.3, 0.3], [2.0, 1.5], (40, 2))
    for a, b in zip(direction_jet(cell, q), cell.field_jet(q, kind="unit")):
        np.testing.assert_array_equal(a, b)


def test_curvature_is_the_turning_rate_of_a_traced_integral_curve():
    """Independent oracle: trace the curve of X-hat with RK4 and difference its heading along arclength."""
    cell = Cell.build(PENTA, outlet=2)
    q0 = np.array([[0.6, 0.5], [1.5, 0.4], [1.0, 1.4], [0.2, 0.9]])
    ds = 1e-4

    def unit(p):
        return cell.field(p, kind="unit")

    pts = [q0]
    for _ in range(2):
        p = pts[-1]
        k1 = unit(p)
        k2 = unit(p + 0.5 * ds * k1)
        k3 = unit(p + 0.5 * ds * k2)
        k4 = unit(p + ds * k3)
        pts.append(p + ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    headings = [np.arctan2(*unit(p).T[::-1]) for p in pts]
    turning = np.abs(np.angle(np.exp(1j * (headings[2] - headings[0])))) / (2 * ds)
    kappa = bending(cell, pts[1], indicator="curvature")[0]
    np.testing.assert_allclose(kappa, turning, rtol=1e-5)


def test_undefined_where_the_field_vanishes_and_validation():
    cell = Cell.build(PENTA, goal=[1.0, 1.0])
    for ind in INDICATORS:
        val, grad = bending(cell, [[1.0, 1.0], [0.5, 0.5]], indicator=ind, kappa0=1.0)
        assert val[0] == np.inf and np.all(grad[0] == 0) and np.isfinite(val[1])
    with pytest.raises(InputError):
        bending(cell, [1.0, 1.0], indicator="torsion")
    with pytest.raises(InputError):
        bending(cell, [1.0, 1.0], indicator="smoothed")  # needs kappa0 > 0
