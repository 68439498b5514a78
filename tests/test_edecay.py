"""Tests of verify.edecay.certificate: m_lo against dense sampling, claims against an independent integrator."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.integrate import solve_ivp

from potnav.cell import Cell
from potnav.errors import InputError
from verify.edecay import geometry as eg
from verify.certify.cells import cell_edecay
from verify.edecay.certificate import edecay_certificate
from verify.edecay.search import decode_boxes, m_lo_from_leaves
from verify.edecay.compare import compare_routes, sample_states
from tests.strategies import outlet_cells
from verify.gain.bound import gain_bound
from helpers import PENTAGON, SQUARE

SLIVER = [[0, 0], [3, 0], [3.2, 0.6], [0, 0.8]]  # long and thin, outlet the short right face
CELLS = {"square": (SQUARE, 2), "pentagon": (PENTAGON, 3), "sliver": (SLIVER, 1)}


@pytest.fixture(scope="module")
def certs():
    out = {}
    for name, (v, o) in CELLS.items():
        cell = Cell.build(v, outlet=o)
        out[name] = edecay_certificate(cell, levels=16, rtol=0.1)
    return out


def _dense(cell, delta_e, n=301):
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)), -1).reshape(-1, 2)
    ex = eg.exit_vertices(cell)
    ok = cell.contains(g) & np.all(np.sum((g[:, None] - ex) ** 2, -1) >= delta_e**2, axis=-1)
    g = g[ok]
    return cell.potential(g), np.hypot(*cell.field(g, kind="gradient").T)


@pytest.mark.parametrize("name", list(CELLS))
def test_m_lo_below_dense_minimum_and_close(certs, name):
    """m_lo(c) <= min |X| over a dense grid of D_e with gamma <= c, and at least 0.8 of it (rtol = 0.1)."""
    cert = certs[name]
    assert cert.status == "proven" and cert.converged
    gam, X = _dense(cert.cell, cert.delta_e)
    dense = np.array([X[gam <= c].min() for c in cert.levels])
    assert np.all(cert.m_lo > 0)
    assert np.all(np.diff(cert.m_lo) <= 0) and np.all(np.diff(cert.m_found) <= 0)
    assert np.all(cert.m_lo <= dense)
    assert np.all(cert.m_lo >= 0.8 * dense), (cert.m_lo / dense).min()
    # the falsifier's points are genuine: in D_e, below the level, with the stated |X|
    q = cert.found_q
    assert np.all(eg.in_domain(cert.cell, q, cert.delta_e))
    assert np.all(cert.cell.potential(q) <= cert.levels)
    np.testing.assert_allclose(np.hypot(*cert.cell.field(q, kind="gradient").T), cert.m_found, rtol=1e-12)
    assert np.all(cert.m_found >= cert.m_lo) and np.all(cert.m_found <= 1.02 * dense)


@settings(max_examples=4)
@given(cv=outlet_cells(max_vertices=6, collinear=True))
def test_m_lo_sound_on_random_cells(cv):
    """Random cells (any scale, collinear vertices): m_lo below the dense minimum; close when converged."""
    vertices, outlet = cv
    cert = edecay_certificate(Cell.build(vertices, outlet=outlet), levels=8, rtol=0.2, max_boxes=50_000,
                              falsifier_starts=0)
    assert cert.status == "proven", cert.message
    gam, X = _dense(cert.cell, cert.delta_e, n=201)
    dense = np.array([X[gam <= c].min() if np.any(gam <= c) else np.inf for c in cert.levels])
    assert np.all(cert.m_lo <= dense)
    if cert.converged:
        assert np.all(cert.m_lo[np.isfinite(dense)] >= 0.65 * dense[np.isfinite(dense)])


def test_m_lo_at_uses_next_level_up(certs):
    cert = certs["pentagon"]
    c = cert.levels
    got = cert.m_lo_at(np.array([0.0, c[0], 0.5 * (c[2] + c[3]), c[-1], c[-1] + 1e-9, 2.0]))
    np.testing.assert_array_equal(got, [cert.m_lo[0], cert.m_lo[0], cert.m_lo[3], cert.m_lo[-1], 0.0, 0.0])


def test_a_wrong_bound_is_caught_by_the_falsifier():
    """A mutant that inflates the |X| bounds threefold must end 'failed', never 'proven'."""

    def inflated(cell, boxes, **kw):
        g, X, *rest = eg.box_bounds(cell, boxes, **kw)
        return (g, 3.0 * X, *rest)

    cert = edecay_certificate(Cell.build(SQUARE, outlet=2), levels=8, rtol=0.2, box_bounds=inflated)
    assert cert.status == "failed" and "certificate wrong" in cert.message


# ----------------------------------------------------------------- simulation oracle
def _closed_loop(cell, K):
    def rhs(t, y):
        X, DX = cell.field_and_jacobian(y[:2], kind="gradient")
        u = K * (X - y[2:]) + DX @ y[2:]
        return np.concatenate([y[2:], u])

    return rhs


def _simulate(cell, q0, qd0, K, t_end, delta_e=None, n_out=400):
    """solve_ivp until the cell is left (or an exit ball entered); returns (t, y, how, sol)."""

    def leave(t, y):
        return float(np.min(cell.distances(y[:2])))

    leave.terminal, leave.direction = True, -1
    events = [leave]
    if delta_e is not None:
        ex = eg.exit_vertices(cell)

        def ball(t, y):
            return float(np.min(np.hypot(*(y[:2] - ex).T)) - delta_e)

        ball.terminal, ball.direction = True, -1
        events.append(ball)
    with np.errstate(all="ignore"):
        sol = solve_ivp(_closed_loop(cell, K), (0.0, t_end), np.r_[q0, qd0], method="DOP853", rtol=1e-9,
                        atol=1e-11, events=events, dense_output=True)
    t_stop = sol.t[-1]
    how = "time"
    if sol.t_events[0].size:
        how = "left"
    elif len(events) > 1 and sol.t_events[1].size:
        how = "ball"
    t = np.linspace(0.0, t_stop, n_out)
    return t, sol.sol(t).T, how, sol


def _on_outlet(cell, q, tol=1e-7):
    n = len(cell.vertices)
    a, b = cell.vertices[cell.outlet], cell.vertices[(cell.outlet + 1) % n]
    s = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.hypot(*(a + s * (b - a) - q))) <= tol


@pytest.mark.parametrize("name", ["pentagon", "sliver"])
def test_certified_states_leave_only_through_the_outlet(certs, name):
    cert = certs[name]
    cell, K = cert.cell, 4.0
    q, qd, _ = sample_states(cell, 600, seed=3)
    b = cert.certified_aligned(q, qd)
    a = cert.certified_exit(q, qd, K=K) & ~b
    assert b.sum() >= 8 and a.sum() >= 8
    T = cert.exit_time_bound(q, qd, K=K)
    assert np.all(np.isfinite(T[b]))
    for k in np.flatnonzero(b)[:4]:
        t, y, how, _ = _simulate(cell, q[k], qd[k], K, 1.001 * T[k], delta_e=cert.delta_e)
        assert how in ("left", "ball"), f"state {k} still inside at its exit-time bound {T[k]}"
        if how == "left":
            assert _on_outlet(cell, y[-1, :2])
        X = cell.field(y[:-1, :2], kind="gradient")
        assert np.all(np.einsum("ki,ki->k", y[:-1, 2:], X) > 0)
        assert np.all(np.diff(cell.potential(y[:-1, :2])) < 0)
    c_star = cert.c_star(q, qd, K=K)
    for k in np.flatnonzero(a)[:4]:
        t_end = min(T[k] * 1.001, 10.0)
        t, y, how, _ = _simulate(cell, q[k], qd[k], K, t_end)
        if how == "left":
            assert _on_outlet(cell, y[-1, :2])
        assert np.all(cell.potential(y[:-1, :2]) <= c_star[k] + 1e-9)


def test_the_oracle_sees_an_inlet_exit_that_the_certificate_refuses(certs):
    """A state fast toward the bottom (inlet) face: not certified, and it does leave through the inlet."""
    cert = certs["square"]
    q0, qd0, K = np.array([0.5, 0.2]), np.array([0.0, -3.0]), 1.0
    assert not cert.certified_exit(q0[None], qd0[None], K=K)[0]
    assert not cert.certified_aligned(q0[None], qd0[None])[0]
    t, y, how, _ = _simulate(cert.cell, q0, qd0, K, 20.0)
    assert how == "left" and not _on_outlet(cert.cell, y[-1, :2])


def test_potential_rate_by_finite_differences(certs):
    r"""Along simulated trajectories, d gamma/dt (central differences) = -|X|^2 - e.X <= |e|^2/4."""
    cert = certs["pentagon"]
    cell, K = cert.cell, 2.0
    q, qd, _ = sample_states(cell, 40, seed=5)
    checked = 0
    for k in range(6):
        _, _, _, sol = _simulate(cell, q[k], qd[k], K, 3.0)
        t_end = sol.t[-1]
        if t_end < 0.05:
            continue
        h = 1e-5 * t_end
        t = np.linspace(2 * h, t_end - 2 * h, 200)
        fd = (cell.potential(sol.sol(t + h)[:2].T) - cell.potential(sol.sol(t - h)[:2].T)) / (2 * h)
        y = sol.sol(t).T
        X = cell.field(y[:, :2], kind="gradient")
        e = y[:, 2:] - X
        rate = -np.sum(X * X, -1) - np.sum(e * X, -1)
        np.testing.assert_allclose(fd, rate, rtol=1e-4, atol=1e-6 * np.abs(rate).max())
        assert np.all(fd <= np.sum(e * e, -1) / 4 + 1e-6 * np.abs(rate).max())
        e_exact = np.hypot(*(qd[k] - cell.field(q[k], kind="gradient")))
        np.testing.assert_allclose(np.hypot(*e.T), e_exact * np.exp(-K * t), rtol=1e-6)
        checked += 1
    assert checked >= 3


# ----------------------------------------------------------------- known cells
def test_unit_square_certified_sets(certs):
    """On the square: q_dot = X is aligned almost everywhere, q_dot = -X never; (a) has a closed form."""
    cert = certs["square"]
    cell = cert.cell
    g = np.stack(np.meshgrid(np.linspace(0.01, 0.99, 60), np.linspace(0.01, 0.99, 60)), -1).reshape(-1, 2)
    X = cell.field(g, kind="gradient")
    gam = cell.potential(g)
    aligned = cert.certified_aligned(g, X)
    inside = eg.in_domain(cell, g, cert.delta_e) & (gam < cert.levels[-1])
    assert np.all(aligned == inside)  # e0 = 0 < m_lo wherever m_lo applies
    assert aligned.mean() > 0.7  # the area of D_e below the top level c = 16/17
    assert not np.any(cert.certified_aligned(g, -X))  # |e0| = 2|X| > m(gamma(q0))
    K = 3.0
    expect = gam + np.sum(X * X, -1) / (2 * K)  # gamma + |2X|^2/(8K)
    got = cert.certified_exit(g, -X, K=K)
    clear = np.abs(expect - 1.0) > 1e-6
    assert np.array_equal(got[clear], (expect < 1.0)[clear] & eg.in_domain(cell, g, cert.delta_e)[clear])
    assert 0.05 < got.mean() < 0.95
    # larger K certifies a superset, and the exit-time bound does not grow
    q, qd, _ = sample_states(cell, 400, seed=1)
    for K1, K2 in ((1.0, 2.0), (2.0, 8.0)):
        assert np.all(cert.certified_exit(q, qd, K=K2) >= cert.certified_exit(q, qd, K=K1))
        T1, T2 = cert.exit_time_bound(q, qd, K=K1), cert.exit_time_bound(q, qd, K=K2)
        assert np.all(T2[np.isfinite(T1)] <= T1[np.isfinite(T1)] * (1 + 1e-12))
    t_star = cert.alignment_time(q, qd, K=2.0)
    assert np.all(t_star[cert.certified_aligned(q, qd)] == 0.0)


@pytest.mark.slow
def test_compare_routes_and_cell_entry_point():
    cell = Cell.build(SQUARE, outlet=2)
    cert = edecay_certificate(cell, levels=8, rtol=0.2)
    g = gain_bound(cell, delta=0.2, theta_lo=0.5, theta_hi=1.4, speed_ratio=(0.5, 2.0), kind="gradient",
                   rtol=0.5, falsifier_starts=2)
    Ks = [0.5 * g.K_min, 1.01 * g.K_min, 4 * g.K_min]
    out = compare_routes(cert, K_values=Ks, gain=g, n_states=1000, seed=2)
    rows = out["rows"]
    assert [r["orientation"] == 0.0 for r in rows] == [True, False, False]
    assert rows[1]["orientation"] == rows[2]["orientation"] > 0.05
    assert len({r["aligned"] for r in rows}) == 1
    assert all(r1["exit"] <= r2["exit"] and r1["aligned_after"] <= r2["aligned_after"]
               for r1, r2 in zip(rows, rows[1:]))
    assert all(r["aligned"] <= r["aligned_after"] for r in rows)
    doc = cell_edecay(SQUARE, 2, [0.5, 2.0], {"V_b": 1.0}, K=2.0, levels=8, rtol=0.2, n_states=300,
                      gain={"rtol": 0.5, "theta_lo": 0.5, "delta_frac": 0.2}, K_factors=(1.0,))
    json.dumps(doc)
    assert doc["status"] == "proven" and doc["field"] == "gradient"
    assert doc["domain"]["delta_e"] > 0 and len(doc["m_lo"]) == 8
    assert [r["K"] for r in doc["comparison"]["rows"]][0] == 2.0 and len(doc["comparison"]["rows"]) == 3
    assert cell_edecay(SQUARE, None, [0.5, 0.5], {}, K=2.0) is None


def test_result_is_frozen_and_goal_cell_rejected(certs):
    cert = certs["square"]
    assert not cert.m_lo.flags.writeable and not cert.levels.flags.writeable
    with pytest.raises(AttributeError):
        cert.status = "x"
    with pytest.raises(InputError):
        edecay_certificate(Cell.build(SQUARE, goal=[0.5, 0.5]))
    with pytest.raises(InputError):
        cert.certified_exit([[0.5, 0.5]], [[0.0, 1.0]], K=0.0)


def test_unit_field_variant_in_simulation(certs):
    """|q_dot - X_hat| < 1: the unit-field loop keeps q_dot.X_hat > 0 and leaves through the outlet."""
    cert = certs["pentagon"]
    cell, K = cert.cell, 3.0
    rng = np.random.default_rng(7)
    q, _, _ = sample_states(cell, 200, seed=7)
    Xh = cell.field(q, kind="unit")
    ang = rng.uniform(0, 2 * np.pi, len(q))
    r = rng.uniform(0.0, 1.2, len(q))
    qd = Xh + r[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    ok = cert.certified_aligned_unit(q, qd)
    below = cell.potential(q) + cert.gamma_rtol <= cert.levels[-1]  # where m_lo > 0 applies
    assert np.all(cert.m_lo > 0)
    assert np.array_equal(ok, eg.in_domain(cell, q, cert.delta_e) & below & (r < 1.0))

    def rhs(t, y):
        X, DX = cell.field_and_jacobian(y[:2], kind="unit")
        return np.concatenate([y[2:], K * (X - y[2:]) + DX @ y[2:]])

    def leave(t, y):
        return float(np.min(cell.distances(y[:2])))

    leave.terminal, leave.direction = True, -1
    for k in np.flatnonzero(ok & (r > 0.7))[:4]:
        with np.errstate(all="ignore"):
            sol = solve_ivp(rhs, (0.0, 30.0), np.r_[q[k], qd[k]], rtol=1e-9, atol=1e-11, events=[leave],
                            dense_output=True)
        assert sol.t_events[0].size, "did not leave the cell"
        y = sol.sol(np.linspace(0, sol.t[-1], 300)[:-1]).T
        near = np.min(np.hypot(*(y[:, None, :2] - eg.exit_vertices(cell)).transpose(2, 0, 1)), axis=1)
        y = y[: np.argmax(near < cert.delta_e)] if np.any(near < cert.delta_e) else y
        assert np.all(np.einsum("ki,ki->k", y[:, 2:], cell.field(y[:, :2], kind="unit")) > 0)
        assert _on_outlet(cell, sol.y[:2, -1])


@pytest.mark.slow
@settings(max_examples=12)
@given(outlet_cells(max_vertices=6))
def test_unit_exit_claim_never_leaves_through_an_inlet_in_simulation(cell_and_outlet):
    """Claim (a) of the unit field, by the displacement bound: certified starts never cross an inlet face.

    Oracle: the batched simulator on the cell with a target glued on its outlet; a run that ends
    ``left_free_space`` while still in cell 0 crossed an inlet face of the certified cell.
    """
    from helpers import two_cell_free_space
    from potnav.deployment import deploy
    from potnav.polygon import polygon_area
    from potnav.simulation import simulate

    v, f = cell_and_outlet
    fs, goal = two_cell_free_space(v, f)
    dep = deploy(fs, goal, method="given")
    cell = dep.cells[0]
    L = float(np.sqrt(polygon_area(v)))
    rng = np.random.default_rng(0)
    bary = rng.dirichlet(np.ones(len(v)), size=40)
    q = bary @ v
    ang = rng.uniform(0, 2 * np.pi, 40)
    sp = np.exp(rng.uniform(np.log(0.1), np.log(6.0), 40))
    qd = sp[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    K = 4.0 / L
    ok = eg.unit_exit_certified(cell, q, qd, K=K)
    res = simulate(dep, q, velocities=qd, dynamic=True, K=K, kind="unit", record=False)
    crossed_inlet = np.array([s == "left_free_space" and tuple(c) == (0,) for s, c in zip(res.status, res.cells)])
    assert not np.any(ok & crossed_inlet), (q[ok & crossed_inlet], qd[ok & crossed_inlet])
    # the claim is not vacuous: every slow start (|e0| <= 1 gives r = 0) is certified
    e0 = np.hypot(*(qd - cell.field(q, kind="unit")).T)
    assert np.all(ok[e0 < 0.999])


def test_unit_exit_claim_rejects_a_start_that_does_cross_an_inlet():
    """A fast start toward the bottom inlet face of the square: refused, and the simulation crosses it."""
    from helpers import two_cell_free_space
    from potnav.deployment import deploy
    from potnav.simulation import simulate

    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    fs, goal = two_cell_free_space(v, 2)
    dep = deploy(fs, goal, method="given")
    q, qd = np.array([[0.5, 0.2]]), np.array([[0.0, -5.0]])  # e0 = 6: the path dips 0.32 at K = 10
    assert not eg.unit_exit_certified(dep.cells[0], q, qd, K=10.0)[0]
    res = simulate(dep, q, velocities=qd, dynamic=True, K=10.0, kind="unit", record=False)
    assert res.status[0] == "left_free_space" and tuple(res.cells[0]) == (0,)
    assert eg.unit_exit_certified(dep.cells[0], q, qd, K=40.0)[0]  # r = (ln 6 + 5)/40 < 0.2
    res = simulate(dep, q, velocities=qd, dynamic=True, K=40.0, kind="unit", record=False)
    assert res.status[0] == "reached_goal"


def test_recorded_tree_decodes_to_boxes_that_reproduce_m_lo(certs):
    """Re-evaluating the recorded leaves with box_bounds gives m_lo exactly; dropped boxes are outside
    D_e or above the top level; the evaluated count matches."""
    cert = certs["pentagon"]
    doc = json.loads(json.dumps(cert.to_dict()))
    dec = decode_boxes(doc["tree"])
    tol = cert.gamma_rtol * cert.V_b
    g_lo, X_lo, *_ = eg.box_bounds(cert.cell, dec["leaves"], gamma_tol=tol)
    assert np.array_equal(m_lo_from_leaves(cert.levels, np.stack([g_lo, X_lo], -1)), cert.m_lo)
    assert not eg.boxes_meet_domain(cert.cell, dec["outside"], cert.delta_e).any()
    g_above = eg.box_bounds(cert.cell, dec["above"], gamma_tol=tol)[0]
    assert np.all(g_above > cert.levels[-1])
    assert dec["nodes"].shape[0] - dec["outside"].shape[0] == doc["boxes"]
    assert dec["leaves"].shape[0] == doc["extra"]["final_boxes"]


def test_falsifier_step_at_a_zero_of_the_field_does_not_crash():
    """Maze cell 6: a local search ended where X = 0 (ZeroDivisionError in its Newton step before)."""
    cell = Cell.build([[2.0, 2.5], [3.0, 0.0], [3.0, 5.5], [2.0, 3.5]], outlet=2)
    cert = edecay_certificate(cell)
    assert cert.status == "proven" and np.all(cert.m_lo <= cert.m_found)
