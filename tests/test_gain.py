"""Tests of verify.gain.bound: soundness against simulation, a closed-form supremum, curves, map."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from dataclasses import dataclass

from hypothesis import given, settings
from hypothesis import strategies as st

from potnav.cell import Cell
from potnav.errors import InputError
from potnav.speed import ConstantSpeed, CornerSlowdown
from tests.strategies import outlet_cells
from tests.test_symbolic import fd_eta_dot
from verify.gain.boxes import BoxSearch, decode_boxes
from verify.gain import ratio as gr
from verify.gain.bound import gain_bound
from verify.gain.curves import gain_curve_delta, gain_curve_theta, required_gain_map
from verify.gain.domain import omega_contains
from verify.interval.arithmetic import Interval
from verify.interval.field import field_enclosure
from helpers import PENTAGON, SQUARE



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
    # and at the point of Omega nearest the centre: (1, 1 + delta), where the vertex ball meets the
    # face x = 1 (the vertex itself is excluded; a search fine enough goes below its value)
    r_min = np.hypot(*(np.array([1.0, 1.05]) - cell.c0))
    assert r_min < np.hypot(*(np.array([1.05, 1.0]) - cell.c0))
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
    X = cell.field(q, kind="gradient")
    return q, theta, s, sigma, gr.velocity_at(X, theta, s, sigma)


@settings(max_examples=4)
@given(cv=outlet_cells(min_vertices=3, max_vertices=5, scale_exponents=(-0.3, 0.3), collinear=False,
                       max_gap_ratio=2.0))
def test_certified_gain_makes_eta_decrease_in_simulation(cv):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    edge = float(np.min(np.hypot(*(np.roll(vertices, -1, axis=0) - vertices).T)))
    g = gain_bound(cell, delta=0.25 * edge, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.25), rtol=0.1,
                   falsifier_starts=3)
    assert g.status == "proven", g.message
    assert g.K_found <= g.K_min
    K = g.K_min * (1 + 1e-9)
    rng = np.random.default_rng(0)
    q, theta, s, sigma, qd = _omega_states(cell, g, rng, 200)
    X, DX = cell.field_and_jacobian(q, kind="gradient")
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


def test_wrong_bound_is_reported_failed():
    def wrong(P, Q, a, b):
        return 0.5 * gr.quad_max(P, Q, a, b)

    g = gain_bound(RotationCell(), delta=0.05, theta_lo=0.1, theta_hi=0.6, speed_ratio=(0.2, 0.8),
                   rtol=0.05, falsifier_starts=2, quad_max=wrong)
    assert g.status == "failed" and g.K_found > g.K_min


def test_budget_exhaustion_is_unknown_with_sound_bound():
    cell = Cell.build(SQUARE, outlet=2)
    g = gain_bound(cell, delta=0.1, theta_lo=0.1, speed_ratio=(0.5, 2.0), rtol=1e-4, max_boxes=5000,
                   falsifier_starts=1)
    assert g.status == "unknown" and g.K_min >= g.K_found


@pytest.mark.slow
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
    for bad in ({"theta_lo": 0.0}, {"theta_lo": 0.5, "theta_hi": 2.0}, {"theta_lo": 0.1, "speed_ratio": (0, 1)},
                {"theta_lo": 0.1, "goal_delta": 0.1}, {"theta_lo": 0.1, "kind": "curl"}):
        with pytest.raises(InputError):
            gain_bound(cell, delta=0.1, **bad)
    goal = Cell.build(SQUARE, goal=[0.5, 0.5])
    with pytest.raises(InputError):
        gain_bound(goal, delta=0.1, goal_delta=-1.0, theta_lo=0.1)


def _omega_points(cell, rng, n, delta, goal_delta=None):
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    q = rng.uniform(lo, hi, (40 * n, 2))
    return q[omega_contains(cell, q, delta=delta, goal_delta=goal_delta)][:n]


def _in_boxes(search, boxes, q):
    """Whether each point lies in some box (Cartesian, or polar around its sector centre)."""
    hit = np.zeros(len(q), dtype=bool)
    for b in boxes:
        if b[6] < 0:
            hit |= (b[0] <= q[:, 0]) & (q[:, 0] <= b[1]) & (b[2] <= q[:, 1]) & (q[:, 1] <= b[3])
        else:
            cx, cy = search.sectors[int(b[6]), :2]
            r = np.hypot(q[:, 0] - cx, q[:, 1] - cy)
            phi = np.arctan2(q[:, 1] - cy, q[:, 0] - cx)
            phi = phi + 2 * np.pi * np.ceil((b[2] - phi) / (2 * np.pi))  # the representative >= b[2]
            hit |= (b[0] <= r) & (r <= b[1]) & (phi <= b[3])
    return hit


@pytest.mark.parametrize("goal", [None, [0.7, 0.3]])
def test_initial_cover_and_splits_cover_omega(goal):
    """Every point of Omega lies in a kept box, before and after splitting (polar sectors included)."""
    V = [[0, 0], [1, -0.2], [1.4, 0.6], [0.8, 1.0], [0.0, 0.9]]
    cell = Cell.build(V, goal=goal) if goal else Cell.build(V, outlet=2)
    gd = 0.1 if goal else None
    rng = np.random.default_rng(4)
    search = BoxSearch(cell, "gradient", 0.5, 2.0, 0.12, 4, gd)
    boxes = search.initial(6, np.array([0.1, 1.5]))
    q = _omega_points(cell, rng, 400, 0.12, gd)
    d = np.hypot(q[:, None, 0] - search.sectors[None, :, 0], q[:, None, 1] - search.sectors[None, :, 1])
    assert (d < 0.3).any(axis=1).sum() > 30  # the sectors are exercised
    assert np.all(_in_boxes(search, boxes, q))
    for dim in (0, 1):  # split every box along one coordinate, filter, and check again
        a, b = boxes.copy(), boxes.copy()
        mid = 0.5 * (boxes[:, 2 * dim] + boxes[:, 2 * dim + 1])
        a[:, 2 * dim + 1] = mid
        b[:, 2 * dim] = mid
        kids = np.concatenate([a, b])
        assert np.all(_in_boxes(search, kids[search.meets_omega(kids)], q))
    far = np.array([[5.0, 5.1, 5.0, 5.1, 0.1, 1.5, -1.0], [0.2, 0.21, 0.2, 0.21, 0.1, 1.5, -1.0]])
    assert search.meets_omega(far).tolist() == [False, False]  # outside; inside the vertex-0 sector's disk


class KindView:
    """A cell seen through one field kind (for the finite-difference oracle of tests.test_symbolic,
    which asks for the gradient field: the view answers with its own kind instead)."""

    def __init__(self, cell, kind):
        self.cell, self.kind = cell, kind

    def field(self, q, *, kind=None):
        return self.cell.field(q, kind=self.kind)

    def field_and_jacobian(self, q, *, kind=None):
        return self.cell.field_and_jacobian(q, kind=self.kind)


CORNERS = CornerSlowdown(v_max=1.5, radius=0.6, vertices=PENTAGON[1:4])


@pytest.mark.parametrize("goal,kind,profile", [
    ([2.0, 1.0], "gradient", None),
    ([2.0, 1.0], "unit", None),
    ([1.0, 0.6], "speed", CORNERS),
    (None, "speed", CORNERS),
    (None, "speed", ConstantSpeed(2.0)),
])
def test_goal_and_speed_gain_makes_eta_decrease_in_simulation(goal, kind, profile):
    kw = {"goal": goal} if goal else {"outlet": 2}
    cell = Cell.build(PENTAGON, speed_profile=profile, **kw)
    extra = {"goal_delta": 0.3} if goal else {}
    g = gain_bound(cell, delta=0.5, theta_lo=0.6, theta_hi=1.1, speed_ratio=(0.8, 1.25), kind=kind, rtol=0.25,
                   falsifier_starts=2, **extra)
    assert g.status == "proven", g.message
    assert g.field == kind and g.K_found <= g.K_min <= 1.25 * g.K_found + 1e-9
    assert g.domain.get("goal_delta") == (0.3 if goal else None)
    view = KindView(cell, kind)
    rng = np.random.default_rng(1)
    q = _omega_points(cell, rng, 200, 0.5, extra.get("goal_delta"))
    theta = rng.uniform(0.6, 1.1, len(q))
    s = rng.uniform(0.8, 1.25, len(q))
    sigma = rng.choice([-1.0, 1.0], len(q))
    X, DX = view.field_and_jacobian(q)
    qd = gr.velocity_at(X, theta, s, sigma)
    K = g.K_min * (1 + 1e-9)
    T = 1.0 / (np.max(np.linalg.norm(DX, axis=(1, 2))) + K)
    fd = fd_eta_dot(view, np.concatenate([q, qd], axis=1), K, 1e-3 * T)
    assert np.all(fd < 0), fd.max()
    zw = g.worst_state.reshape(1, 4)
    assert omega_contains(cell, zw[:, :2], delta=0.5, goal_delta=extra.get("goal_delta"))[0]
    assert fd_eta_dot(view, zw, g.K_found * (1 - 1e-2), 1e-4 * T)[0] > 0


def test_speed_frame_is_v_times_unit_frame():
    """M_pe = v M-hat_pe, M_pp = v M-hat_pp, M_ee = grad v . e: A/B of v X-hat vs X-hat at the same states."""
    cell_c = Cell.build(PENTAGON, outlet=2, speed_profile=ConstantSpeed(2.5))
    cell_u = Cell.build(PENTAGON, outlet=2)
    rng = np.random.default_rng(2)
    q = _omega_points(cell_u, rng, 100, 0.3)
    th, s, sg = rng.uniform(0.2, 1.4, len(q)), rng.uniform(0.5, 2.0, len(q)), rng.choice([-1.0, 1.0], len(q))
    np.testing.assert_allclose(gr.ratio_at(cell_c, q, th, s, sg, kind="speed"),
                               2.5 * gr.ratio_at(cell_u, q, th, s, sg, kind="unit"), rtol=1e-9)
    # with a varying speed the frame entries are (grad v . e, grad v . p, v M_pe, v M_pp)
    cell = Cell.build(PENTAGON, outlet=2, speed_profile=CORNERS)
    Y, DY = cell.field_and_jacobian(q, kind="speed")
    M = gr.reduced_frame(Y[:, 0], Y[:, 1], DY[:, 0, 0], DY[:, 0, 1], DY[:, 1, 0], DY[:, 1, 1])
    X, DX = cell.field_and_jacobian(q, kind="gradient")
    v, gv = CORNERS.evaluate(q)
    M2 = gr.reduced_frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1], (v, gv[:, 0], gv[:, 1]))
    for a, b in zip(M, M2):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(a).max())


@dataclass(frozen=True)
class WavySpeed:
    """A speed profile with no interval version."""

    def evaluate(self, q):
        q = np.asarray(q, dtype=float)
        v = 1.0 + 0.5 * np.sin(q[..., 0])
        return v, np.stack([0.5 * np.cos(q[..., 0]), np.zeros_like(v)], -1)

    def value(self, q):
        return self.evaluate(q)[0]

    def gradient(self, q):
        return self.evaluate(q)[1]


def test_speed_profile_without_interval_version_is_unknown():
    cell = Cell.build(SQUARE, outlet=2, speed_profile=WavySpeed())
    g = gain_bound(cell, delta=0.2, theta_lo=0.3, theta_hi=1.2, speed_ratio=(0.8, 1.2), kind="speed",
                   falsifier_starts=2)
    assert g.status == "unknown" and g.K_min == np.inf and np.isfinite(g.K_found)
    assert "no interval version" in g.message and "WavySpeed" in g.message
    with pytest.raises(InputError, match="no interval version"):
        field_enclosure(cell, Interval.of([0.4], [0.5]), Interval.of([0.4], [0.5]), kind="speed")


def _random_boxes(search, rng, lo, hi, L, k):
    """Random Cartesian and polar boxes (7 columns) and random points in them."""
    c = rng.uniform(lo, hi, (k, 2))
    w = L * rng.uniform(1e-4, 0.05, (k, 2))
    owner = rng.integers(-1, search.sectors.shape[0], k).astype(float)
    pol = owner >= 0
    S = search.sectors[np.maximum(owner, 0).astype(int)]
    r0 = S[:, 2] + rng.uniform(0, 1, k) * (S[:, 3] - S[:, 2])
    p0 = S[:, 4] + rng.uniform(0, 1, k) * (S[:, 5] - S[:, 4])
    a0 = np.where(pol, r0, c[:, 0])
    b0 = np.where(pol, p0, c[:, 1])
    wb = np.where(pol, w[:, 1] / L, w[:, 1])
    tl = rng.uniform(0.05, 1.2, k)
    th = np.minimum(tl * rng.uniform(1.0, 2.0, k), np.pi / 2)
    boxes = np.stack([a0, a0 + w[:, 0], b0, b0 + wb, tl, th, owner], -1)
    pts = []
    for _ in range(4):
        u = boxes[:, 0] + rng.uniform(0, 1, k) * w[:, 0]
        v = boxes[:, 2] + rng.uniform(0, 1, k) * wb
        q = np.where(pol[:, None], S[:, :2] + u[:, None] * np.stack([np.cos(v), np.sin(v)], -1),
                     np.stack([u, v], -1))
        pts.append((q, tl + rng.uniform(0, 1, k) * (th - tl)))
    return boxes, pts


@settings(max_examples=10)
@given(cv=outlet_cells(max_vertices=6, collinear=True), goal=st.booleans(), seed=st.integers(0, 2**16))
def test_box_bounds_exceed_symbolic_ratio_at_sampled_states(cv, goal, seed):
    vertices, outlet = cv
    rng = np.random.default_rng(seed)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    L = float(np.max(hi - lo))
    prof = CornerSlowdown(v_max=1.3, radius=0.3 * L, vertices=vertices)
    if goal:
        cell = Cell.build(vertices, goal=vertices.mean(axis=0), speed_profile=prof)
    else:
        cell = Cell.build(vertices, outlet=outlet, speed_profile=prof)
    for kind in ("gradient", "unit", "speed"):
        search = BoxSearch(cell, kind, 0.5, 2.0, 0.05 * L, 16, 0.05 * L if goal else None)
        boxes, pts = _random_boxes(search, rng, lo, hi, L, 300)
        ub, _ = search.bound(*boxes.T)
        for q, theta in pts:
            s = rng.uniform(0.5, 2.0, len(q))
            sigma = rng.choice([-1.0, 1.0], len(q))
            r = gr.ratio_at(cell, q, theta, s, sigma, kind=kind)
            fine = np.isfinite(r)
            assert np.all(r[fine] <= ub[fine] + 1e-9 * np.abs(r[fine]) + 1e-12)


@pytest.mark.parametrize("goal", [False, True])
def test_recorded_tree_decodes_to_boxes_whose_bounds_reproduce_K_min(goal):
    """The evidence's bisection tree: every leaf re-bounded is <= K_min (the largest equals it), the
    leaves cover sampled points of Omega, every dropped box is outside Omega, the evaluated count
    matches (budget exhaustion keeps the open leaves), and a tree with a node missing is rejected."""
    cell = Cell.build(PENTAGON, goal=[2.0, 1.0]) if goal else Cell.build(PENTAGON, outlet=3)
    gd = 0.3 if goal else None
    for budget in (10_000_000, 300):
        g = gain_bound(cell, delta=0.3, goal_delta=gd, theta_lo=0.3, theta_hi=1.4, speed_ratio=(0.5, 2.0),
                       kind="unit", rtol=0.1, max_boxes=budget, falsifier_starts=2)
        doc = json.loads(json.dumps(g.to_dict()))
        dec = decode_boxes(doc["tree"])
        search = BoxSearch(cell, "unit", 0.5, 2.0, 0.3, 16, gd)
        ub, _ = search.bound(*dec["leaves"].T)
        K_min = float(doc["K_min"])  # "inf" (a string) when some open leaf has no finite bound yet
        assert float(ub.max()) == K_min == g.K_min and np.all(ub <= K_min)
        assert not search.meets_omega(dec["outside"]).any()
        assert dec["nodes"].shape[0] - dec["outside"].shape[0] == doc["boxes"]
        q = _omega_points(cell, np.random.default_rng(1), 300, 0.3, gd)
        assert np.all(_in_boxes(search, dec["leaves"], q))  # the leaves cover Omega
        assert g.status == ("proven" if budget > 300 else "unknown")
    tree = dict(doc["tree"], nodes=doc["tree"]["nodes"] - 1)
    with pytest.raises(ValueError):
        decode_boxes(tree)
