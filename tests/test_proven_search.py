"""A search for "proven" claims that an independent simulation contradicts, near the vertices above all (issue 11.5).

Each claim is attacked at states drawn by hypothesis where it is hardest, within 1e-12 ... 1e-3 of the exit
vertices and on the outlet faces, with integrators that are not potnav's (scipy's DOP853 / RK45, or a fixed-step
RK4 here on the 60-digit field of :class:`verify.mpfield.ReferenceField`) and oracles written here:

* ``unit_exit_certified`` (Lemma 3.4's exit claim): the closed loop leaves through the outlet, never an inlet;
* ``savable.handoff`` proven: every claimed exit state (true direction, 60 digits) brakes to a stop inside the
  target (scipy's RK45 on the braking dynamics);
* ``K_min`` (``gain_bound``): at ``K = 1.0001 K_min`` the orientation error ``eta = sin^2(theta)`` decreases at
  every state of the domain: its rate from the definitions with the 60-digit field and Jacobian, and along a
  short closed-loop path integrated by scipy.

The pinned counterexamples of the issue are here against the 60-digit oracle: arena-merged cell 3 at K = 20 from
q0 = (19.999999997516646, 1.999999998042206) (3.2e-9 from the exit vertex (20, 2)) leaves through the outlet by
RK4 on the reference field; cell 43 -> 31 at V 1.5, U 40 is pinned in tests/test_handoff.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from strategies import outlet_cells
from test_handoff import TOL, _claimed_points, _two_cells, braking_path_margin, limits, maps

from potnav import deploy
from potnav.cell import Cell
from verify.edecay import unit_exit_certified
from verify.gain import gain_bound, omega_contains
from verify.checks.handoff import check_handoffs, prove_outlet
from verify.gain.mpfield import ReferenceField

K = 20.0


def _unit(X, DX):
    """The unit field and its Jacobian from the gradient field's: X/|X|, (I - uu^T) DX / |X|."""
    n = np.hypot(*X)
    u = X / n
    return u, (np.eye(2) - np.outer(u, u)) @ DX / n


def _face_distances(v, z, origin):
    """Signed distances (inside > 0) of the points ``origin + z`` to the face lines of the CCW polygon ``v``."""
    a, e = v - origin, np.roll(v, -1, axis=0) - v
    return (e[:, 0] * (z[1] - a[:, 1]) - e[:, 1] * (z[0] - a[:, 0])) / np.hypot(e[:, 0], e[:, 1])


class _Budget(Exception):
    pass


def _exit_face(cell, q0, qdot0, *, scale, horizon=20.0, max_evals=2000):
    """Face through which the closed loop q'' = K(X^ - q') + DX^ q' first leaves (scipy DOP853, rtol 1e-10).

    Coordinates are offsets from the nearest vertex in units of ``scale`` and time is in ``scale`` too, so
    that states 1e-12 from a vertex stay resolved.  ``None``: no face within ``horizon`` (or ``max_evals``
    field evaluations: a path that turns into the cell is followed no further).
    """
    v = cell.vertices
    origin = v[np.argmin(np.hypot(*(v - q0).T))]
    evals = [0]

    def rhs(_, y):
        evals[0] += 1
        if evals[0] > max_evals:
            raise _Budget
        X, DX = cell.field_and_jacobian(origin + scale * y[:2], kind="unit")
        return np.concatenate([y[2:], scale * (K * (X - y[2:]) + DX @ y[2:])])

    events = []
    for k in range(len(v)):
        def ev(_, y, k=k):
            return _face_distances(v, scale * y[:2], origin)[k] + 1e-12 * scale
        ev.terminal, ev.direction = True, -1
        events.append(ev)
    try:
        sol = solve_ivp(rhs, (0.0, horizon), np.concatenate([(q0 - origin) / scale, qdot0]), method="DOP853",
                        rtol=1e-10, atol=1e-13, events=events)
    except _Budget:
        return None
    hit = [k for k, t in enumerate(sol.t_events) if len(t)]
    return min(hit, key=lambda k: sol.t_events[k][0]) if hit else None


@st.composite
def near_exit_vertex_states(draw):
    """A cell, a point 1e-12 ... 1e-3 (times the shortest face) from an exit vertex inside it, an error |e0| < 1."""
    v, outlet = draw(outlet_cells(max_vertices=6, collinear=False))
    k = (outlet + draw(st.integers(0, 1))) % len(v)  # one of the two exit vertices
    a, b, c = v[k - 1], v[k], v[(k + 1) % len(v)]
    t0, t1 = (math.atan2(*(p - b)[::-1]) for p in (c, a))
    ang = t0 + ((t1 - t0) % (2 * math.pi)) * draw(st.floats(0.0, 1.0))  # the interior wedge at b, faces included
    size = float(np.min(np.hypot(*(np.roll(v, -1, axis=0) - v).T)))
    dist = 10.0 ** draw(st.floats(-12.0, -3.0)) * size
    q = b + dist * np.array([math.cos(ang), math.sin(ang)])
    e = draw(st.floats(0.0, 0.99)) * np.array([math.cos(x := draw(st.floats(-math.pi, math.pi))), math.sin(x)])
    return v, outlet, q, e, dist


@settings(max_examples=8)
@given(near_exit_vertex_states())
def test_unit_exit_certified_states_near_exit_vertices_leave_through_the_outlet(case):
    cell, (q, e, dist) = Cell.build(case[0], outlet=case[1]), case[2:]
    if not np.all(cell.distances(q) > 0):  # rounded onto or off a face: not a state of the open cell
        return
    X_ref = _unit(*ReferenceField(cell).field(q))[0]  # the float field that runs is the true one there
    assert np.linalg.norm(cell.field(q, kind="unit") - X_ref) <= 1e-9
    qdot = X_ref + e
    if not unit_exit_certified(cell, q, qdot, K=K):
        return
    face = _exit_face(cell, q, qdot, scale=dist)
    assert face in (None, cell.outlet), f"left through face {face}, not the outlet {cell.outlet}"


def _rk4_unit_flow(ref, q0, *, h, steps, stop):
    """Fixed-step RK4 of q' = X^(q) on the 60-digit field; returns the first state where ``stop(q)``, or None."""
    q = np.asarray(q0, dtype=float)
    for _ in range(steps):
        k1 = _unit(*ref.field(q))[0]
        k2 = _unit(*ref.field(q + 0.5 * h * k1))[0]
        k3 = _unit(*ref.field(q + 0.5 * h * k2))[0]
        k4 = _unit(*ref.field(q + h * k3))[0]
        q = q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if stop(q):
            return q
    return None


def test_pinned_arena_cell3_counterexample_leaves_through_the_outlet_by_rk4_on_the_60_digit_field():
    """arena-merged cell 3, K = 20, q0 3.2e-9 from (20, 2), q_dot0 = X^(q0): e0 = 0 stays 0, the path is the flow."""
    cell = Cell.build([[19, 1], [20, 1], [20, 2], [19, 2]], outlet=2)
    q0 = np.array([19.999999997516646, 1.999999998042206])
    ref = ReferenceField(cell)
    qdot0 = _unit(*ref.field(q0))[0]
    assert math.degrees(math.atan2(qdot0[1], qdot0[0])) == pytest.approx(121.86, abs=0.01)
    assert unit_exit_certified(cell, q0, cell.field(q0, kind="unit"), K=K).item()
    out = _rk4_unit_flow(ref, q0, h=2e-10, steps=40, stop=lambda q: q[0] >= 20.0 or q[1] >= 2.0)
    assert out is not None and out[1] >= 2.0 and out[0] < 20.0, out  # through the top (outlet), not x = 20


@pytest.mark.slow
@settings(max_examples=20)
@given(near_exit_vertex_states())
def test_search_exit_claims_by_rk4_on_the_60_digit_field(case):
    """The kinematic flow (e0 = 0) from certified states near exit vertices, integrated on the reference field."""
    v, outlet, q, _, dist = case
    cell = Cell.build(v, outlet=outlet)
    if not np.all(cell.distances(q) > 0):
        return
    ref = ReferenceField(cell, dps=40)
    if not unit_exit_certified(cell, q, cell.field(q, kind="unit"), K=K):
        return
    out = _rk4_unit_flow(ref, q, h=dist / 8.0, steps=200, stop=lambda p: np.any(cell.distances(p) < 0))
    if out is not None:
        d = cell.distances(out)
        assert d[cell.face_line[outlet]] < 0 and np.all(np.delete(d, cell.face_line[outlet]) >= -1e-12 * dist), d


# ------------------------------------------------------------------ savable.handoff
def _handoff_claims(geo, lim, fr, speed):
    """A proven two-cell hand-off: its claimed exit states near both exit vertices with their 60-digit directions."""
    dep = deploy(*_two_cells(*geo))
    V, U = lim
    (r,) = check_handoffs(dep, U_max=U, V_max=V, n_samples=100, n_excluded=100)
    if r.status != "proven":
        return dep, []
    proof = prove_outlet(dep.cells[0], dep.cells[1], dep.outlet_segment(0), U_max=U, V_max=V)
    ref = ReferenceField(dep.cells[0])
    states = []
    for q in _claimed_points(dep, 0, proof, fr):
        X = ref.field(q)[0]
        states.append((q, speed * V * X / np.hypot(*X)))
    return dep, states


@settings(max_examples=3)
@given(maps, limits, st.lists(st.floats(-12.0, -3.0), min_size=2, max_size=2), st.floats(0.0, 1.0))
def test_proven_handoff_states_brake_to_a_stop_in_the_target(geo, lim, logd, speed):
    dep, states = _handoff_claims(geo, lim, [10.0**x for x in logd] + [0.5], speed)
    for q, qdot in states:
        assert braking_path_margin(dep.cells[1].vertices, q, qdot, lim[1], skip_face=dep.cells[1].outlet) >= -TOL


# ------------------------------------------------------------------ K_min
@pytest.fixture(scope="module")
def square_gain():
    cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    g = gain_bound(cell, delta=0.1, theta_lo=0.3, kind="unit")
    assert g.status == "proven" and g.K_found <= g.K_min
    return cell, g


def _eta_rate(u, Du, qdot, k):
    """d/dt sin^2(theta), theta the angle from u to q_dot, along q'' = k(u - q') + Du q' (from the definitions)."""
    qdd = k * (u - qdot) + Du @ qdot
    theta = math.atan2(u[0] * qdot[1] - u[1] * qdot[0], u @ qdot)
    rate = (qdot[0] * qdd[1] - qdot[1] * qdd[0]) / (qdot @ qdot) - (u[0] * (Du @ qdot)[1] - u[1] * (Du @ qdot)[0])
    return math.sin(2 * theta) * rate, theta


@st.composite
def omega_states(draw, delta=0.1, theta=(0.3, math.pi / 2), ratio=(0.5, 2.0)):
    """States of the gain domain of the unit square near the excluded discs: |q - vertex| in delta (1 + [1e-12, 1e-3])."""
    k = draw(st.integers(0, 3))
    corner = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)[k]
    ang = math.pi / 2 * (k + draw(st.floats(0.0, 1.0)))
    q = corner + delta * (1 + 10.0 ** draw(st.floats(-12.0, -3.0))) * np.array([math.cos(ang), math.sin(ang)])
    th = draw(st.floats(*theta)) * draw(st.sampled_from([-1.0, 1.0]))
    return q, th, draw(st.floats(*ratio))


@settings(max_examples=25)
@given(omega_states())
def test_orientation_error_decreases_at_K_slightly_above_K_min(square_gain, state):
    cell, g = square_gain
    q, th, s = state
    if not omega_contains(cell, q, delta=0.1).item():
        return
    u, Du = _unit(*ReferenceField(cell).field(q))
    c, sn = math.cos(th), math.sin(th)
    qdot = s * np.array([c * u[0] - sn * u[1], sn * u[0] + c * u[1]])
    k = 1.0001 * g.K_min
    rate, _ = _eta_rate(u, Du, qdot, k)
    assert rate < 0, (q, qdot, rate)

    def rhs(_, y):
        X, DX = cell.field_and_jacobian(y[:2], kind="unit")
        return np.concatenate([y[2:], k * (X - y[2:]) + DX @ y[2:]])

    T = 1e-3 * 0.1 / s  # a short path: it stays near the domain's boundary
    sol = solve_ivp(rhs, (0.0, T), np.concatenate([q, qdot]), method="DOP853", rtol=1e-10, atol=1e-14,
                    dense_output=True)
    eta = []
    for t in np.linspace(0.0, T, 6):
        y = sol.sol(t)
        X = cell.field(y[:2], kind="unit")
        eta.append((X[0] * y[3] - X[1] * y[2]) ** 2 / ((X @ X) * (y[2:] @ y[2:])))
    assert np.all(np.diff(eta) <= 1e-12), eta
