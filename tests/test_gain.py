"""Tests of verify.gain: soundness against simulation, a closed-form supremum, curves, map."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from potnav.cell import Cell
from potnav.errors import InputError
from tests.strategies import outlet_cells
from tests.test_symbolic import eta_of, fd_eta_dot
from verify import gain as gm
from verify.gain import gain_bound, gain_curve_delta, gain_curve_theta, omega_contains, required_gain_map
from verify.interval import Interval

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


class RotationCell:
    r"""A box with the rotation field X = omega (-(y - y0), x - x0): A/B = sigma omega s (1 - s c)/sn.

    For s in [s_lo, s_hi] with cos(theta_hi) >= s_hi and 1/(2 cos theta_lo) in the speed range,
    the supremum is omega / (2 sin(2 theta_lo)), attained at theta_lo, s = 1/(2 cos theta_lo).
    """

    is_goal = False

    def __init__(self, omega=2.0, center=(-1.0, -0.5)):
        self.omega = float(omega)
        self.c0 = np.array(center, dtype=float)
        self.vertices = np.array([[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]])
        self.normals = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])
        self.offsets = np.array([1.0, -2.0, -2.0, 1.0])

    def distances(self, q):
        return np.asarray(q, dtype=float) @ self.normals.T - self.offsets

    def contains(self, q, *, tol=0.0):
        return np.all(self.distances(q) >= -tol, axis=-1)

    def field_and_jacobian(self, q, *, kind="gradient"):
        q = np.asarray(q, dtype=float)
        r = q - self.c0
        X = self.omega * np.stack([-r[..., 1], r[..., 0]], axis=-1)
        DX = np.broadcast_to(np.array([[0.0, -self.omega], [self.omega, 0.0]]), q.shape[:-1] + (2, 2)).copy()
        if kind == "unit":
            n = np.linalg.norm(X, axis=-1, keepdims=True)
            e = X / n
            P = np.eye(2) - e[..., :, None] * e[..., None, :]
            return e, P @ DX / n[..., None]
        return X, DX

    def field(self, q, *, kind="gradient"):
        return self.field_and_jacobian(q, kind=kind)[0]

    def interval_pipeline(self, x, y):
        rx, ry = x - float(self.c0[0]), y - float(self.c0[1])
        z = rx * 0.0
        return (-(ry * self.omega), rx * self.omega), ((z, z - self.omega), (z + self.omega, z))


def test_closed_form_supremum_found_within_tolerance():
    cell = RotationCell()
    th_lo, th_hi, sr = 0.1, 0.6, (0.2, 0.8)
    exact = cell.omega / (2 * math.sin(2 * th_lo))
    g = gain_bound(cell, delta=0.05, theta_lo=th_lo, theta_hi=th_hi, speed_ratio=sr, rtol=0.01,
                   falsifier_starts=3)
    assert g.status == "proven"
    assert exact <= g.K_min <= exact * 1.01 + 1e-9
    assert exact * (1 - 1e-6) <= g.K_found <= exact * (1 + 1e-9)
    # dense-grid oracle of the same closed form
    th, s = np.meshgrid(np.linspace(th_lo, th_hi, 801), np.linspace(*sr, 801))
    grid = cell.omega * s * np.abs(1 - s * np.cos(th)) / np.sin(th)
    assert grid.max() <= g.K_min


def test_rotation_unit_field_closed_form():
    cell = RotationCell(omega=1.0)
    g = gain_bound(cell, delta=0.05, theta_lo=0.2, theta_hi=0.5, speed_ratio=(0.3, 0.7), kind="unit",
                   rtol=0.02, falsifier_starts=3)
    # M_ee = M_ep = M_pp = 0, M_pe = 1/r: A/B = sigma c s (c - s)/(r sn), max at s = c/2, theta_lo,
    # and at the box point nearest the centre
    r_min = np.hypot(*(np.array([1.0, 1.0]) - cell.c0))
    exact = math.cos(0.2) ** 3 / (4 * r_min * math.sin(0.2))
    assert g.status == "proven"
    assert exact * (1 - 1e-9) <= g.K_min <= exact * 1.02 + 1e-9
    assert g.K_found <= g.K_min


def _omega_states(cell, g, rng, n):
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    q = rng.uniform(lo, hi, (40 * n, 2))
    q = q[omega_contains(cell, q, delta=g.domain["delta"])][:n]
    k = len(q)
    theta = rng.uniform(g.domain["theta_lo"], g.domain["theta_hi"], k)
    s = rng.uniform(*g.domain["speed_ratio"], k)
    sigma = rng.choice([-1.0, 1.0], k)
    X = cell.field(q)
    return q, theta, s, sigma, gm._velocity(X, theta, s, sigma)


@settings(max_examples=4)
@given(cv=outlet_cells(min_vertices=3, max_vertices=5, scale_exponents=(-0.3, 0.3), collinear=False,
                       max_gap_ratio=2.0))
def test_certified_gain_makes_eta_decrease_in_simulation(cv):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    edge = float(np.min(np.hypot(*(np.roll(vertices, -1, axis=0) - vertices).T)))
    g = gain_bound(cell, delta=0.25 * edge, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.25), rtol=0.1,
                   max_seconds=20, falsifier_starts=3)
    assert g.status == "proven", g.message
    assert g.K_found <= g.K_min
    K = g.K_min * (1 + 1e-9)
    rng = np.random.default_rng(0)
    q, theta, s, sigma, qd = _omega_states(cell, g, rng, 200)
    X, DX = cell.field_and_jacobian(q)
    T = 1.0 / (np.max(np.linalg.norm(DX, axis=(1, 2))) + K)
    z = np.concatenate([q, qd], axis=1)
    fd = fd_eta_dot(cell, z, K, 1e-3 * T)
    assert np.all(fd < 0), fd.max()
    # and the falsifier's state is a genuine violation just below K_found
    if g.K_found > 0:
        zw = g.worst_state.reshape(1, 4)
        assert fd_eta_dot(cell, zw, g.K_found * (1 - 1e-2), 1e-4 * T)[0] > 0


def test_square_cell_gradient_and_unit():
    cell = Cell.build(SQUARE, outlet=2)
    for kind in ("gradient", "unit"):
        g = gain_bound(cell, delta=0.2, theta_lo=0.3, theta_hi=1.3, speed_ratio=(0.5, 2.0), kind=kind,
                       rtol=0.05, falsifier_starts=3)
        assert g.status == "proven" and g.field == kind
        assert g.K_found <= g.K_min <= g.K_found * 1.05 + 1e-9
        d = g.to_dict()
        for key in ("K_min", "K_found", "field", "domain", "method", "status", "boxes", "seconds", "worst_state"):
            assert key in d
        assert set(d["domain"]) == {"delta", "theta_lo", "theta_hi", "speed_ratio"}
        # the sampled pointwise map never exceeds the certified bound
        m = required_gain_map(cell, delta=0.2, theta_lo=0.3, theta_hi=1.3, speed_ratio=(0.5, 2.0), kind=kind,
                              n=24, n_theta=16)
        assert np.nanmax(m.K) <= g.K_min and m.label == "estimate"


def test_wrong_bound_is_reported_failed(monkeypatch):
    real = gm._quad_max
    monkeypatch.setattr(gm, "_quad_max", lambda P, Q, a, b: 0.5 * real(P, Q, a, b))
    g = gain_bound(RotationCell(), delta=0.05, theta_lo=0.1, theta_hi=0.6, speed_ratio=(0.2, 0.8),
                   rtol=0.05, falsifier_starts=2)
    assert g.status == "failed" and g.K_found > g.K_min


def test_budget_exhaustion_is_unknown_with_sound_bound():
    cell = Cell.build(SQUARE, outlet=2)
    g = gain_bound(cell, delta=0.1, theta_lo=0.1, speed_ratio=(0.5, 2.0), rtol=1e-4, max_boxes=5000,
                   falsifier_starts=1)
    assert g.status == "unknown" and g.K_min >= g.K_found


def test_theta_curve_grows_like_one_over_theta():
    cell = Cell.build(SQUARE, outlet=2)
    c = gain_curve_theta(cell, [0.2, 0.1, 0.05], delta=0.3, theta_hi=1.0, speed_ratio=(0.5, 2.0), rtol=0.1,
                         falsifier_starts=1)
    assert c.unbounded and 0.8 < c.rate < 1.2
    assert np.all(np.diff(c.K_min) > 0)
    # speed matched (s = 1): the 1/theta term cancels, the curve stays bounded
    c1 = gain_curve_theta(cell, [0.2, 0.05], delta=0.3, theta_hi=1.0, speed_ratio=(1.0, 1.0), rtol=0.1,
                          falsifier_starts=1)
    assert not c1.unbounded and c1.rate < 0.2


def test_delta_curve_reports_growth_rate():
    cell = Cell.build(SQUARE, outlet=2)
    c = gain_curve_delta(cell, [0.3, 0.2, 0.13], theta_lo=0.5, theta_hi=1.2, speed_ratio=(1.0, 1.0), rtol=0.1,
                         falsifier_starts=1)
    assert c.unbounded and c.rate > 1.0
    assert np.all(np.isfinite(c.K_min))


def test_domain_validation():
    cell = Cell.build(SQUARE, outlet=2)
    for bad in ({"theta_lo": 0.0}, {"theta_lo": 0.5, "theta_hi": 2.0}, {"theta_lo": 0.1, "speed_ratio": (0, 1)}):
        with pytest.raises(InputError):
            gain_bound(cell, delta=0.1, **bad)
    goal = Cell.build(SQUARE, goal=[0.5, 0.5])
    with pytest.raises(InputError):
        gain_bound(goal, delta=0.1, theta_lo=0.1)


def test_box_filter_is_conservative():
    cell = Cell.build(SQUARE, outlet=2)
    rng = np.random.default_rng(5)
    c = rng.uniform(-0.2, 1.2, (500, 2))
    h = rng.uniform(0.001, 0.1, (500, 1))
    keep = gm._boxes_meet_omega(cell, Interval.of(c[:, 0], c[:, 0] + h[:, 0]),
                                Interval.of(c[:, 1], c[:, 1] + h[:, 0]), 0.15)
    for _ in range(30):
        q = c + rng.uniform(0, 1, (500, 2)) * h
        assert not np.any(omega_contains(cell, q, delta=0.15) & ~keep)
    assert eta_of is not None


@settings(max_examples=10)
@given(cv=outlet_cells(max_vertices=6, collinear=True))
def test_box_bounds_exceed_symbolic_ratio_at_sampled_states(cv):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    rng = np.random.default_rng(11)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    L = float(np.max(hi - lo))
    for kind in ("gradient", "unit"):
        search = gm._Search(cell, kind, 0.5, 2.0, 0.05 * L, 16)
        k = 300
        c = rng.uniform(lo, hi, (k, 2))
        w = L * rng.uniform(1e-4, 0.05, (k, 2))
        tl = rng.uniform(0.05, 1.2, k)
        th = np.minimum(tl * rng.uniform(1.0, 2.0, k), np.pi / 2)
        ub, _ = search.bound(c[:, 0], c[:, 0] + w[:, 0], c[:, 1], c[:, 1] + w[:, 1], tl, th)
        for _ in range(4):
            q = c + rng.uniform(0, 1, (k, 2)) * w
            theta = tl + rng.uniform(0, 1, k) * (th - tl)
            s = rng.uniform(0.5, 2.0, k)
            sigma = rng.choice([-1.0, 1.0], k)
            r = gm.ratio_at(cell, q, theta, s, sigma, kind=kind)
            fine = np.isfinite(r)
            assert np.all(r[fine] <= ub[fine] + 1e-9 * np.abs(r[fine]) + 1e-12)
