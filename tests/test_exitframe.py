"""The field near the vertices against an independent 60-digit reference (issue 11, item 2).

The counterexample pinned here: arena-merged.mesh cell 3 (the square [19, 20] x [1, 2], outlet
the top face), 3.2e-9 from the exit vertex (20, 2), where the float composition pointed at 51.2°
and the true field at 121.9°, so that the closed loop at K = 20 "certified" by
``unit_exit_certified`` left through the inlet x = 20.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from strategies import outlet_cells

from potnav.cell import Cell
from verify.edecay.geometry import unit_exit_certified
from verify.gain.mpfield import ReferenceField, error_curve

SQUARE3 = [[19, 1], [20, 1], [20, 2], [19, 2]]  # arena-merged cell 3, outlet face 2 (the top)
Q0 = np.array([19.999999997516646, 1.999999998042206])


def _angle(X) -> float:
    return math.degrees(math.atan2(X[1], X[0]))


def test_counterexample_field_points_where_the_reference_does():
    cell = Cell.build(SQUARE3, outlet=2)
    X_ref, DX_ref = ReferenceField(cell).field(Q0)
    X, DX = cell.field_and_jacobian(Q0, kind="gradient")
    assert abs(_angle(X_ref) - 121.86) < 0.01
    np.testing.assert_allclose(X, X_ref, rtol=1e-12)
    np.testing.assert_allclose(DX, DX_ref, rtol=1e-12)
    plain = dataclasses.replace(cell, exit_frame=None)  # the composition alone: 70 degrees off
    assert abs(_angle(plain.field(Q0, kind="gradient")) - _angle(X_ref)) > 60


def _exit_face(cell, q0) -> str:
    """The face through which the kinematic flow q' = X^(q) leaves (scipy's DOP853, events at 1e-12).

    With q_dot0 = X^(q0) the velocity error e = q_dot - X^ is 0 and stays 0 (e' = -K e exactly),
    so the closed loop's path at any K is this flow's.
    """
    v = np.array([20.0, 2.0])  # offsets from the exit vertex keep the 1e-9 scale resolved

    def inlet(_, z):  # x = 20
        return -z[0] - 1e-12

    def outlet(_, z):  # y = 2
        return -z[1] - 1e-12

    for ev in (inlet, outlet):
        ev.terminal, ev.direction = True, -1
    sol = solve_ivp(lambda _, z: cell.field(v + z, kind="unit"), (0.0, 1e-7), q0 - v, method="DOP853", rtol=1e-8,
                    atol=1e-20, events=(inlet, outlet))
    return "inlet" if len(sol.t_events[0]) else "outlet" if len(sol.t_events[1]) else "none"


def test_counterexample_closed_loop_leaves_through_the_outlet_as_certified():
    cell = Cell.build(SQUARE3, outlet=2)
    qdot0 = cell.field(Q0, kind="unit")
    assert unit_exit_certified(cell, Q0, qdot0, K=20.0).item()
    assert _exit_face(cell, Q0) == "outlet"


@st.composite
def _near_vertex_cases(draw):
    # no collinear insertions: they lie on their face only up to rounding, so "the" face line is defined only to
    # ~1e-16 of the cell's size, which moves the field by ~1e-16 L / r at distance r from a vertex
    v, outlet = draw(outlet_cells(max_vertices=6, collinear=False))
    k = draw(st.integers(0, len(v) - 1))
    log_dist = draw(st.floats(-12.0, -3.0))
    frac = draw(st.floats(0.02, 0.98))
    return v, outlet, k, log_dist, frac


@settings(max_examples=25)
@given(_near_vertex_cases())
def test_field_near_any_vertex_matches_the_reference(case):
    v, outlet, k, log_dist, frac = case
    cell = Cell.build(v, outlet=outlet)
    a, b, c = v[k - 1], v[k], v[(k + 1) % len(v)]
    t0, t1 = (math.atan2(*(p - b)[::-1]) for p in (c, a))
    ang = t0 + ((t1 - t0) % (2 * math.pi)) * frac  # inside the interior wedge at b
    size = np.min(np.hypot(*(np.roll(v, -1, axis=0) - v).T))
    q = b + 10.0**log_dist * size * np.array([math.cos(ang), math.sin(ang)])
    if not np.all(cell.distances(q) > 0):  # rounding put it on a face: nothing to compare
        return
    X_ref, DX_ref = ReferenceField(cell, dps=40).field(q)
    X, DX = cell.field_and_jacobian(q, kind="gradient")
    assert np.linalg.norm(X - X_ref) <= 1e-9 * np.linalg.norm(X_ref)
    assert np.linalg.norm(DX - DX_ref) <= 1e-9 * np.linalg.norm(DX_ref)
    assert abs(float(cell.potential(q)) - ReferenceField(cell, dps=40).potential(q)) <= 1e-12 * cell.V_b


def test_frame_and_composition_agree_where_they_meet():
    cell = Cell.build([[0, 0], [2.5, -0.5], [4, 1], [3, 2.5], [0, 2]], outlet=3)
    ef = cell.exit_frame
    rng = np.random.default_rng(0)
    for vert, r in zip(ef.vertices, ef.radius):
        ang = rng.uniform(0, 2 * np.pi, 400)
        q = vert + np.stack([np.cos(ang), np.sin(ang)], -1) * r * rng.uniform(0.5, 1.0, (400, 1))
        q = q[np.all(cell.distances(q) > 0, axis=-1)]
        plain = dataclasses.replace(cell, exit_frame=None)
        X, DX = cell.field_and_jacobian(q, kind="gradient")
        X1, DX1 = plain.field_and_jacobian(q, kind="gradient")
        assert np.all(np.linalg.norm(X - X1, axis=-1) <= 1e-9 * np.linalg.norm(X1, axis=-1))
        assert np.all(np.linalg.norm(DX - DX1, axis=(-2, -1)) <= 1e-8 * np.linalg.norm(DX1, axis=(-2, -1)))
        np.testing.assert_allclose(cell.potential(q), plain.potential(q), rtol=0, atol=1e-12)


def test_error_curve_reports_the_plain_composition_failing_and_the_field_not():
    cells = [Cell.build(SQUARE3, outlet=2)]
    rows = error_curve(cells, [1e-10], per_distance=8, seed=1)
    assert rows[0]["points"] == 8
    assert rows[0]["X_max"] < 1e-12 and rows[0]["DX_max"] < 1e-12
    assert rows[0]["X_max_plain"] > 1e-3


def test_field_on_the_faces_next_to_the_vertices_matches_the_reference():
    """Exit states lie on the outlet face: there the field used to be off by 1e-2 at 1e-6 of the vertex.

    The second cell is arena-merged cell 19, whose top line wraps past vertex 0 (faces 6, 7, 0).
    """
    cells = [Cell.build(SQUARE3, outlet=2),
             Cell.build([[31, 47], [30, 47], [29, 46], [31, 35], [34, 35], [47, 35], [47, 47], [35, 47]], outlet=4)]
    for cell in cells:
        ref = ReferenceField(cell)
        v, n = cell.vertices, len(cell.vertices)
        for k in range(n):
            for nb in (v[(k + 1) % n], v[k - 1]):
                for dist in (1e-12, 1e-9, 1e-6, 1e-3):
                    q = v[k] + dist * (nb - v[k]) / np.linalg.norm(nb - v[k])
                    if np.any(cell.distances(q) < 0):  # rounded off a slanted face, outside the cell
                        continue
                    X_ref, DX_ref = ref.field(q)
                    X, DX = cell.field_and_jacobian(q, kind="gradient")
                    assert np.linalg.norm(X - X_ref) <= 1e-12 * np.linalg.norm(X_ref), (k, dist)
                    assert np.linalg.norm(DX - DX_ref) <= 1e-12 * np.linalg.norm(DX_ref), (k, dist)
