"""Cells with many faces: the map and the fields of a 512-, 2000- and 20000-gon.

:math:`\\beta(q_x)` of a 512-gon of radius 1000 is about :math:`10^{1500}`, far past the
float range; the map keeps it as a logarithm and carries the boundary product as a
mantissa and a binary exponent (``potnav.diskmap`` module notes).

Oracle: an independent high-precision evaluation (mpmath, 40 digits) of the formula of
MATH.md section 2 for a regular n-gon, whose analytic centre is its centre by symmetry,
with derivatives by mpmath's numerical differentiation; and the map's defining
properties (faces land on the unit circle, the outlet midpoint at angle pi, the field
minus the gradient of the potential).
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from potnav.cell import Cell
from potnav.diskmap import DiskMap
from strategies import assert_close_per_point, central_diff

RADIUS = 1000.0
OFFSET = np.array([3.0e5, -2.0e4])
EPS_FRAC = 0.5


def regular_polygon(n: int, *, radius: float = RADIUS, offset=OFFSET, phase: float = 0.1) -> np.ndarray:
    """CCW regular n-gon ``(n, 2)`` of circumradius ``radius`` centred on ``offset``."""
    theta = phase + 2 * math.pi * np.arange(n) / n
    return radius * np.c_[np.cos(theta), np.sin(theta)] + offset


def phi_oracle(n: int, outlet: int, q, *, phase: float = 0.1) -> list:
    """phi(q) of the regular n-gon in mpmath's working precision, from the MATH.md formula.

    The caller sets the precision (``mpmath.diff`` raises it while it differentiates).

    Centre ``OFFSET`` and apothem ``a = R cos(pi/n)`` by symmetry; the inward normal of
    face ``i`` points from its midpoint (angle ``phase + (2 i + 1) pi / n``) to the centre.
    """
    cx, cy = mpmath.mpf(OFFSET[0]), mpmath.mpf(OFFSET[1])
    apothem = RADIUS * mpmath.cos(mpmath.pi / n)
    rx, ry = mpmath.mpf(q[0]) - cx, mpmath.mpf(q[1]) - cy
    log_ratio = mpmath.mpf(0)
    for i in range(n):
        ang = phase + (2 * i + 1) * mpmath.pi / n
        log_ratio += mpmath.log(1 - (rx * mpmath.cos(ang) + ry * mpmath.sin(ang)) / apothem)
    beta_tilde = apothem * mpmath.exp(log_ratio)  # c * beta = beta(q_x)^(1/L) * prod d_i/d_i(q_x)
    t = mpmath.sqrt(rx * rx + ry * ry)
    eps = EPS_FRAC * apothem
    rho = t if t >= eps else -t**4 / (8 * eps**3) + 3 * t**2 / (4 * eps) + 3 * eps / 8
    rot = mpmath.pi - (phase + (2 * outlet + 1) * mpmath.pi / n)
    sx = mpmath.cos(rot) * rx - mpmath.sin(rot) * ry
    sy = mpmath.sin(rot) * rx + mpmath.cos(rot) * ry
    w = rho + beta_tilde
    return [sx / w, sy / w]


def sample_points(n: int) -> np.ndarray:
    """Points at 0.2, 0.6 and 0.9 of the apothem in three directions, ``(3, 2)``."""
    apothem = RADIUS * math.cos(math.pi / n)
    frac = np.array([0.2, 0.6, 0.9])
    ang = np.array([0.7, 2.9, -1.8])
    return OFFSET + apothem * frac[:, None] * np.c_[np.cos(ang), np.sin(ang)]


@pytest.mark.parametrize("n", [512, 2000, 20000])
def test_many_faces_build_and_match_the_oracle(n):
    dm = DiskMap.from_cell(regular_polygon(n), outlet=7, eps_frac=EPS_FRAC)
    apothem = RADIUS * math.cos(math.pi / n)
    np.testing.assert_allclose(dm.center, OFFSET, rtol=0, atol=1e-9 * RADIUS)
    assert dm.log_beta_center == pytest.approx(n * math.log(apothem), rel=1e-12)
    assert dm.log_scale == pytest.approx((1 - n) * math.log(apothem), rel=1e-12)
    assert dm.beta_center == math.inf and dm.scale == 0.0
    q = sample_points(n)
    got = dm.phi(q)
    with mpmath.workdps(40):
        want = np.array([[float(c) for c in phi_oracle(n, 7, p)] for p in q])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n", [512, 2000])
def test_many_faces_derivatives_match_the_oracle(n):
    dm = DiskMap.from_cell(regular_polygon(n), outlet=7, eps_frac=EPS_FRAC)
    q = sample_points(n)[1:2]
    _, J, H = dm.evaluate(q)
    for p, Jp, Hp in zip(q, J, H):
        for k in range(2):
            def f(x, y, k=k):
                return phi_oracle(n, 7, (x, y))[k]

            with mpmath.workdps(30):
                grad = [float(mpmath.diff(f, (p[0], p[1]), order)) for order in ((1, 0), (0, 1))]
                hess = [float(mpmath.diff(f, (p[0], p[1]), order)) for order in ((2, 0), (1, 1), (0, 2))]
            scale_j = np.abs(Jp).max()
            np.testing.assert_allclose(Jp[k], grad, rtol=1e-7, atol=1e-9 * scale_j)
            np.testing.assert_allclose(Hp[k][[0, 0, 1], [0, 1, 1]], hess, rtol=1e-6,
                                       atol=1e-8 * np.abs(Hp).max())


@pytest.mark.parametrize("n", [512, 2000, 20000])
def test_many_faces_map_and_field_properties(n):
    v = regular_polygon(n)
    cell = Cell.build(v, outlet=3)
    dm = cell.diskmap
    # the faces land on the unit circle, the outlet midpoint at angle pi
    faces = np.arange(0, n, max(1, n // 50))
    mids = 0.5 * (v[faces] + v[(faces + 1) % n])
    np.testing.assert_allclose(np.hypot(*dm.phi(mids).T), 1.0, rtol=0, atol=1e-9)
    out_mid = 0.5 * (v[3] + v[4])
    np.testing.assert_allclose(dm.phi(out_mid), [-1.0, 0.0], atol=1e-9)
    # the field is finite everywhere sampled, and minus the gradient of the potential
    rng = np.random.default_rng(n)
    w = rng.dirichlet(np.ones(3), size=200)
    idx = rng.integers(0, n, size=(200, 3))
    X, DX = cell.field_and_jacobian(np.einsum("kj,kjd->kd", w, v[idx]), kind="gradient")
    assert np.isfinite(X).all() and np.isfinite(DX).all()
    # c*beta decays like exp(-n r^2 / (4 R^2)) away from the centre: sample where it is O(1)
    width = 2 * RADIUS / math.sqrt(n)
    q = OFFSET + width * np.c_[np.cos([0.3, 2.0, 4.0]), np.sin([0.3, 2.0, 4.0])]
    assert_close_per_point(cell.field(q, kind="gradient"), -central_diff(cell.potential, q, 1e-2 * width), rtol=1e-6)
