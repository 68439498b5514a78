"""Tests of potnav.diskmap: the map phi from a convex cell onto the unit disk."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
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

from potnav.diskmap import DiskMap, as_points, rho_eps, validate_cell_vertices
from potnav.errors import GeometryError, InputError, NumericalError
from helpers import PENTAGON, SQUARE



# ----------------------------------------------------------------- regression
def test_pentagon_regression():
    dm = DiskMap.from_cell(PENTAGON, outlet=3)
    np.testing.assert_allclose(dm.center, [1.702870, 1.077798], atol=5e-7)
    assert dm.beta_center == pytest.approx(8.839143, abs=5e-7)
    assert float(dm.beta(dm.center)) == pytest.approx(8.839143, abs=5e-7)
    a0, a1 = dm.exit_angles
    assert a0 == pytest.approx(-2.238504, abs=5e-7)
    assert a1 == pytest.approx(2.230786, abs=5e-7)
    assert dm.scale == pytest.approx(dm.beta_center ** (1 / 5 - 1))


def test_square_regression():
    dm = DiskMap.from_cell(SQUARE, outlet=2)
    np.testing.assert_allclose(dm.center, [0.5, 0.5], atol=1e-14)
    assert dm.beta_center == pytest.approx(1 / 16, rel=1e-14)
    np.testing.assert_allclose(dm.exit_angles, [-3 * math.pi / 4, 3 * math.pi / 4], atol=1e-14)
    # the outlet midpoint direction is turned to angle pi
    assert abs(float(dm.angle_of([0.5, 1.0]))) == pytest.approx(math.pi, abs=1e-14)
    assert dm.epsilon == pytest.approx(0.25)


def test_identity_rotation_without_outlet():
    dm = DiskMap.from_cell(PENTAGON)
    np.testing.assert_array_equal(dm.rotation, np.eye(2))
    assert dm.exit_angles is None


# ------------------------------------------------------------- supporting lines
def test_collinear_faces_share_a_line():
    # top edge split at (0.3, 1); bottom edge split at the wrap-around vertex (0.5, 0)
    v = np.array([(0.5, 0), (1, 0), (1, 1), (0.3, 1), (0, 1), (0, 0)], dtype=float)
    dm = DiskMap.from_cell(v, outlet=2)
    assert dm.face_line.tolist() == [0, 1, 2, 2, 3, 0]
    assert dm.normals.shape == (4, 2)
    np.testing.assert_allclose(dm.center, [0.5, 0.5], atol=1e-13)
    assert dm.beta_center == pytest.approx(1 / 16)
    # the outlet is the piece (1,1)->(0.3,1): its midpoint is at angle pi
    assert abs(float(dm.angle_of([0.65, 1.0]))) == pytest.approx(math.pi, abs=1e-13)


@given(outlet_cells())
def test_lines_are_the_faces(cell):
    v, outlet = cell
    dm = DiskMap.from_cell(v, outlet=outlet)
    n = len(v)
    ell = cell_length(v)
    # each face's endpoints lie on its line, and the normal points inward (unit length)
    for i in range(n):
        ends = v[[i, (i + 1) % n]]
        assert np.all(np.abs(dm.distances(ends)[:, dm.face_line[i]]) <= 1e-9 * ell)
    np.testing.assert_allclose(np.linalg.norm(dm.normals, axis=1), 1.0)
    assert np.all(dm.distances(v.mean(axis=0)) > 0)
    # distinct lines: no two consecutive lines are parallel
    nxt = np.roll(dm.normals, -1, axis=0)
    assert np.all(np.abs(dm.normals[:, 0] * nxt[:, 1] - dm.normals[:, 1] * nxt[:, 0]) > 1e-9)


@given(convex_cells())
def test_analytic_center_is_stationary(v):
    dm = DiskMap.from_cell(v)
    d = dm.distances(dm.center)
    terms = dm.normals / d[:, None]
    assert np.linalg.norm(terms.sum(axis=0)) <= 1e-10 * np.abs(terms).sum()
    assert dm.beta_center == pytest.approx(float(np.prod(d)), rel=1e-12)
    assert dm.epsilon < d.min()


@given(convex_cells(min_vertices=3, max_vertices=3, collinear=False))
def test_analytic_center_of_triangle_is_centroid(v):
    dm = DiskMap.from_cell(v)
    np.testing.assert_allclose(dm.center, v.mean(axis=0), atol=1e-11 * cell_length(v), rtol=0)


def test_center_newton_failure_raises():
    thin = np.array([(0, 0), (100, 0), (100, 0.01), (0, 1)], dtype=float)
    with pytest.raises(NumericalError):
        DiskMap.from_cell(thin, center_max_iter=1)


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "vertices, error",
    [
        (SQUARE[::-1], GeometryError),  # clockwise
        ([(0, 0), (2, 0), (1, 0.2), (1, 2)], GeometryError),  # reflex vertex at (1, 0.2)
        ([(0, 0), (1, 0), (2, 0)], GeometryError),  # zero area
        ([(0, 0), (1, 0), (1, 0), (0, 1)], GeometryError),  # duplicate vertex
        ([(0, 0), (1, 0), (0.5, 0), (0, 1)], GeometryError),  # reversal
        ([(0, 0), (1, 0), (np.nan, 1)], GeometryError),
        ([(0, 0), (1, 0)], InputError),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], InputError),
        ("abc", InputError),
    ],
)
def test_invalid_vertices(vertices, error):
    with pytest.raises(error):
        DiskMap.from_cell(vertices)


def test_pentagram_rejected():
    k = np.arange(5) * 4 * math.pi / 5
    star = np.column_stack([np.cos(k), np.sin(k)])
    with pytest.raises(GeometryError):
        validate_cell_vertices(star)


@pytest.mark.parametrize("kwargs", [{"eps_frac": 0.0}, {"eps_frac": 1.0}, {"eps_frac": -1}, {"outlet": 4},
                                    {"outlet": -1}, {"outlet": True}, {"outlet": 1.5}, {"center_tol": 0.0}])
def test_invalid_options(kwargs):
    with pytest.raises(InputError):
        DiskMap.from_cell(SQUARE, **kwargs)


def test_points_validation():
    dm = DiskMap.from_cell(SQUARE)
    with pytest.raises(InputError):
        dm.phi(np.zeros((3, 3)))
    with pytest.raises(InputError):
        dm.jacobian(1.0)
    with pytest.raises(InputError):
        dm.evaluate([0.5, 0.5], order=3)
    with pytest.raises(InputError):
        as_points([["a", "b"]])


def test_fields_are_read_only():
    dm = DiskMap.from_cell(PENTAGON, outlet=3)
    for arr in (dm.vertices, dm.normals, dm.offsets, dm.face_line, dm.center, dm.rotation):
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(AttributeError):
        dm.epsilon = 1.0


# ----------------------------------------------------------- map properties
@given(st.data())
def test_boundary_maps_to_circle(data):
    v, outlet = data.draw(outlet_cells())
    dm = DiskMap.from_cell(v, outlet=outlet)
    _, pts = data.draw(face_points(v))
    np.testing.assert_allclose(np.linalg.norm(dm.phi(pts), axis=-1), 1.0, atol=1e-9)
    # vertices too (phi is continuous there), at their own angle
    pv = dm.phi(v)
    np.testing.assert_allclose(np.linalg.norm(pv, axis=-1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(np.arctan2(pv[:, 1], pv[:, 0]) - dm.angle_of(v)), 1.0, atol=1e-12)


@given(st.data())
def test_interior_maps_inside_with_positive_jacobian(data):
    v, outlet = data.draw(outlet_cells())
    dm = DiskMap.from_cell(v, outlet=outlet, eps_frac=data.draw(st.floats(0.05, 0.95)))
    q = data.draw(interior_points(v, margin=0.02))
    p, J, _ = dm.evaluate(q, order=1)
    assert np.all(np.linalg.norm(p, axis=-1) < 1.0)
    assert np.all(np.linalg.det(J) > 0)
    np.testing.assert_allclose(dm.phi(dm.center), 0.0, atol=1e-15)


@st.composite
def maps_and_directions(draw, eps_fracs=st.floats(0.05, 0.95)):
    """A DiskMap of a random outlet cell and a unit direction ``(2,)``."""
    v, outlet = draw(outlet_cells())
    theta = draw(st.floats(-math.pi, math.pi))
    return DiskMap.from_cell(v, outlet=outlet, eps_frac=draw(eps_fracs)), np.array([math.cos(theta), math.sin(theta)])


@given(maps_and_directions())
def test_rays_keep_direction_and_radius_increases(map_and_direction):
    dm, u = map_and_direction
    nu = dm.normals @ u
    t_max = float(np.min(dm.center_distances[nu < 0] / -nu[nu < 0]))
    t = t_max * np.linspace(0.0, 0.999, 400)
    p = dm.phi(dm.center + t[:, None] * u)
    radius = np.linalg.norm(p, axis=-1)
    assert np.all(np.diff(radius) > 0)
    assert radius[-1] < 1.0
    # direction: phi / |phi| = R u
    np.testing.assert_allclose(p[1:] / radius[1:, None], np.broadcast_to(dm.rotation @ u, p[1:].shape), atol=1e-12)


@given(st.data())
def test_jacobian_and_hessian_match_finite_differences(data):
    v, outlet = data.draw(outlet_cells())
    dm = DiskMap.from_cell(v, outlet=outlet, eps_frac=data.draw(st.floats(0.05, 0.95)))
    q = data.draw(interior_points(v, margin=0.05))
    q = np.vstack([q, dm.center, dm.center + 0.3 * dm.epsilon])  # include the blend region
    h = 2e-5 * cell_length(v)
    # phi is C2 but not C3 on the circle |q - q_x| = eps: keep the stencils off it
    q = q[np.abs(np.linalg.norm(q - dm.center, axis=-1) - dm.epsilon) > 3 * h]
    p, J, H = dm.evaluate(q)
    np.testing.assert_array_equal(p, dm.phi(q))
    np.testing.assert_array_equal(J, dm.jacobian(q))
    np.testing.assert_array_equal(H, dm.hessian(q))
    ell = cell_length(v)
    assert_close_per_point(J, central_diff(dm.phi, q, h), 1e-6, 1e-6 / ell)
    assert_close_per_point(H, central_diff(dm.jacobian, q, h), 1e-5, 1e-5 / ell**2)


def test_derivatives_finite_and_exact_on_faces():
    dm = DiskMap.from_cell(PENTAGON, outlet=3)
    q = np.array([[1.25, -0.25], [3.5, 1.75], [0.0, 1.0]])  # face midpoints
    assert np.all(np.abs(dm.beta(q)) < 1e-12)
    p, J, H = dm.evaluate(q)
    assert np.all(np.isfinite(J)) and np.all(np.isfinite(H))
    assert_close_per_point(J, central_diff(dm.phi, q, 1e-6), 1e-6)
    assert_close_per_point(H, central_diff(dm.jacobian, q, 1e-6), 1e-5)


def test_broadcasting_shapes():
    dm = DiskMap.from_cell(PENTAGON, outlet=3)
    q = np.full((3, 4, 2), 1.5)
    p, J, H = dm.evaluate(q)
    assert p.shape == (3, 4, 2) and J.shape == (3, 4, 2, 2) and H.shape == (3, 4, 2, 2, 2)
    assert dm.distances(q).shape == (3, 4, 5) and dm.beta(q).shape == (3, 4)
    assert dm.phi(np.zeros((0, 2))).shape == (0, 2)
    big = np.random.default_rng(1).uniform(0.5, 2.5, (40000, 2))  # several blocks
    np.testing.assert_array_equal(dm.evaluate(big)[2][-5:], dm.evaluate(big[-5:])[2])


# ------------------------------------------------------------------ the blend
def test_rho_blend_is_c2_at_eps():
    eps = 0.37
    below, above = rho_eps([eps * (1 - 1e-12)], eps), rho_eps([eps * (1 + 1e-12)], eps)
    for lo, hi in zip(below, above):
        assert lo[0] == pytest.approx(hi[0], abs=1e-10)
    value, slope, curvature = rho_eps([eps], eps)
    assert (value[0], slope[0], curvature[0]) == (pytest.approx(eps), pytest.approx(1.0), pytest.approx(0.0, abs=1e-12))
    # inner branch: slope and curvature are the derivatives of the value
    t = np.linspace(0.05, 0.95, 7) * eps
    h = 1e-6 * eps
    np.testing.assert_allclose(rho_eps(t, eps)[1], (rho_eps(t + h, eps)[0] - rho_eps(t - h, eps)[0]) / (2 * h), rtol=1e-7)
    np.testing.assert_allclose(rho_eps(t, eps)[2], (rho_eps(t + h, eps)[1] - rho_eps(t - h, eps)[1]) / (2 * h), rtol=1e-6)
    # rho(0) > 0, slope(0) = 0: smooth at the centre; and t*rho' - rho <= 0 (monotone |phi|)
    assert rho_eps(0.0, eps)[0] == pytest.approx(3 * eps / 8) and rho_eps(0.0, eps)[1] == 0.0
    tt = np.linspace(0, 2 * eps, 101)
    val, sl, _ = rho_eps(tt, eps)
    assert np.all(tt * sl - val <= 1e-15)


@given(maps_and_directions(eps_fracs=st.floats(0.1, 0.9)))
def test_phi_second_derivative_continuous_across_blend_radius(map_and_direction):
    dm, u = map_and_direction
    eps = dm.epsilon
    inside, outside = dm.center + eps * (1 - 1e-7) * u, dm.center + eps * (1 + 1e-7) * u
    h_in, h_out = dm.hessian(inside), dm.hessian(outside)
    assert np.linalg.norm(h_in - h_out) <= 1e-4 * np.linalg.norm(h_in)
    # each side's Hessian is the derivative of that side's Jacobian
    q = np.array([dm.center + eps * 0.97 * u, dm.center + eps * 1.03 * u])
    assert_close_per_point(dm.hessian(q), central_diff(dm.jacobian, q, 1e-4 * eps), 1e-5)


# ------------------------------------------------------------ third derivatives
@given(st.data())
def test_third_derivatives_match_finite_differences_of_the_hessian(data):
    v, outlet = data.draw(outlet_cells())
    dm = DiskMap.from_cell(v, outlet=outlet, eps_frac=data.draw(st.floats(0.05, 0.95)))
    q = data.draw(interior_points(v, margin=0.05))
    q = np.vstack([q, dm.center, dm.center + 0.3 * dm.epsilon])  # both branches of the blend
    ell = cell_length(v)
    h = 2e-5 * ell
    # D3 phi jumps on the blend circle |q - q_x| = eps (rho''' does): keep the stencils off it
    q = q[np.abs(np.linalg.norm(q - dm.center, axis=-1) - dm.epsilon) > 3 * h]
    T = dm.third_derivatives(q)
    assert T.shape == q.shape[:1] + (2, 2, 2, 2)
    assert_close_per_point(T, central_diff(dm.hessian, q, h), 1e-6, 1e-6 / ell**3)
    # symmetric in the three differentiation indices
    for perm in ((0, 1, 3, 2, 4), (0, 1, 2, 4, 3), (0, 1, 4, 3, 2)):
        np.testing.assert_allclose(T, T.transpose(perm), rtol=0, atol=1e-12 * np.abs(T).max())
    # the order-3 components leave the lower orders bit for bit unchanged
    c2 = dm.components(q[:, 0], q[:, 1], order=2)
    c3 = dm.components(q[:, 0], q[:, 1], order=3)
    for a, b in ((c2.phi, c3.phi), (c2.jac, c3.jac), (c2.hess, c3.hess)):
        np.testing.assert_array_equal(np.array(a), np.array(b))
    assert c2.third is None


def test_third_derivatives_jump_on_the_blend_circle_by_rho_third():
    """Across |q - q_x| = eps, D3 phi jumps exactly as rho''' does: from -3/eps^2 to 0.

    On the ray q_x + t u, the jump of d3/dt3 phi(q_x + t u) is -(phi rho''')/w (every other
    term is continuous), with rho''' jumping by +3/eps^2.
    """
    dm = DiskMap.from_cell(PENTAGON, outlet=3)
    eps = dm.epsilon
    u = np.array([0.6, -0.8])
    t_in, t_out = eps * (1 - 1e-9), eps * (1 + 1e-9)
    d3 = [np.einsum("kabc,a,b,c->k", dm.third_derivatives(dm.center + t * u), u, u, u) for t in (t_in, t_out)]
    q = dm.center + eps * u
    w = eps + dm.scale * float(dm.beta(q))
    expected = -dm.phi(q) * (3.0 / eps**2) / w
    np.testing.assert_allclose(d3[1] - d3[0], expected, rtol=1e-5)


def test_third_derivatives_finite_and_exact_on_faces():
    dm = DiskMap.from_cell(PENTAGON, outlet=3)
    q = np.array([[1.25, -0.25], [3.5, 1.75], [0.0, 1.0]])  # face midpoints
    T = dm.third_derivatives(q)
    assert np.all(np.isfinite(T))
    assert_close_per_point(T, central_diff(dm.hessian, q, 1e-5), 1e-6)
