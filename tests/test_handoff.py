"""The hand-off proof near the exit vertices, against independent oracles (issue 11, items 1 and 5).

Oracles, none of them the code under test: the 60-digit field :class:`verify.gain.mpfield.ReferenceField`
(mpmath, the cell's definition term by term) for the exit direction; the braking margin in the
target written here from the target's vertices (lines through consecutive vertices, CCW inward
normals); and scipy's ``solve_ivp`` of the braking dynamics :math:`\\ddot q = -U\\dot q/|\\dot q|`.

The pinned counterexample: arena-merged.mesh, goal in cell 31, cell 43 (the triangle
(35, 18), (47, 19), (34, 19), outlet y = 19 from (47, 19) to (34, 19)) at V_max 1.5, U_max 40,
q = (46.999999, 19), 1e-6 from the exit vertex (47, 19): the old proof (512 float probes) claimed
it; the margin with the float direction of that time was -2.57e-6.
"""

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from helpers import DATA
from potnav import FreeSpace, deploy
from verify.checks.handoff import check_handoffs, prove_outlet
from verify.gain.mpfield import ReferenceField

GOAL_31 = (40.5, 25.5)  # a goal inside arena-merged cell 31
TOL = 1e-9


def own_margin(target_vertices, q, qdot, U, *, skip_face=None):
    """min over the target's inlet lines of d(q + |qdot| qdot / 2U): lines through its vertices (CCW)."""
    v = np.asarray(target_vertices, dtype=float)
    s = np.asarray(q, dtype=float) + math.hypot(*qdot) / (2 * U) * np.asarray(qdot, dtype=float)
    out = math.inf
    for k in range(len(v)):
        if k == skip_face:
            continue
        a, b = v[k], v[(k + 1) % len(v)]
        e = b - a
        out = min(out, (e[0] * (s[1] - a[1]) - e[1] * (s[0] - a[0])) / math.hypot(*e))  # left of a->b: inside
    return out


def braking_path_margin(target_vertices, q, qdot, U, *, skip_face=None):
    """The same by integrating the braking dynamics (scipy RK45, rtol 1e-11): min distance along the path."""
    speed = math.hypot(*qdot)
    if speed == 0:
        return own_margin(target_vertices, q, qdot, U, skip_face=skip_face)
    w = np.asarray(qdot) / speed
    sol = solve_ivp(lambda t, y: [y[2], y[3], -U * w[0], -U * w[1]], (0.0, speed / U),
                    [*q, *qdot], rtol=1e-11, atol=1e-14, dense_output=True)
    ts = np.linspace(0.0, speed / U, 50)
    return min(own_margin(target_vertices, sol.sol(t)[:2], [0.0, 0.0], U, skip_face=skip_face) for t in ts)


def _inlet_skip(dep, j):
    """The target's outlet face (not an inlet face) or None for the goal cell."""
    return dep.cells[j].outlet


def _claimed_points(dep, i, proof, fractions):
    """Outlet points at the given distances (fractions of the outlet) from each end, the proven ones only."""
    a, b = dep.outlet_segment(i)
    L = math.hypot(*(b - a))
    pts = []
    for f in fractions:
        for end, other, r in ((a, b, proof.radius[0]), (b, a, proof.radius[1])):
            if f * L >= r:
                pts.append(end + f * (other - end))
    return pts


def _check_claimed_states(dep, i, proof, pts, *, U, V, integrate=False):
    """At every claimed point: the true direction lies in its piece's enclosure and the braking margin is >= 0."""
    j = dep.successor[i]
    ref = ReferenceField(dep.cells[i])
    a, b = dep.outlet_segment(i)
    L2 = float(np.dot(b - a, b - a))
    tv = dep.cells[j].vertices
    for q in pts:
        X = ref.field(q)[0]
        t = float(np.dot(q - a, b - a)) / L2
        k = int(np.searchsorted(proof.edges, t, side="right")) - 1
        k = min(max(k, 0), len(proof.margin) - 1)
        box = proof.X[k]
        slack = 1e-12 * np.hypot(*X)  # the reference's own parameters (exact exit angles) vs the stored floats
        assert box[0] - slack <= X[0] <= box[1] + slack and box[2] - slack <= X[1] <= box[3] + slack, (q, X, box)
        w = X / np.hypot(*X)
        for s in (V, 0.5 * V):
            m = own_margin(tv, q, s * w, U, skip_face=_inlet_skip(dep, j))
            assert m >= -TOL, (q, s, m)
            assert m >= proof.margin[k] - 1e-12
        if integrate:
            assert braking_path_margin(tv, q, V * w, U, skip_face=_inlet_skip(dep, j)) >= -TOL


@pytest.fixture(scope="module")
def arena31():
    dep = deploy(FreeSpace.from_mesh(DATA / "arena-merged.mesh"), GOAL_31)
    assert dep.goal_cell == 31 and dep.successor[43] == 31
    assert np.allclose(dep.outlet_segment(43), [[47, 19], [34, 19]])
    return dep


@pytest.mark.parametrize("V, U", [(1.5, 40.0), (1.0, 2.0)])
def test_arena_cell43_counterexample_is_not_claimed_and_the_claim_holds(arena31, V, U):
    dep = arena31
    cell, target = dep.cells[43], dep.cells[31]
    proof = prove_outlet(cell, target, dep.outlet_segment(43), U_max=U, V_max=V)
    assert proof.proven
    # the counterexample state, 1e-6 from (47, 19), is inside the excluded neighbourhood: not claimed
    q = np.array([46.999999, 19.0])
    assert proof.radius[0] > 1e-6 and proof.radius[0] <= 0.01 * 13
    # and its true exit direction (60 digits) is the outlet normal: the true margin is d = 1e-6 >= 0
    X = ReferenceField(cell).field(q)[0]
    assert abs(X[0]) < 1e-40 < X[1]
    assert own_margin(target.vertices, q, V * X / np.hypot(*X), U) == pytest.approx(1e-6, rel=1e-6)
    # every claimed state near both exit vertices holds by the oracles
    fr = np.geomspace(1e-9, 1e-2, 15)
    pts = _claimed_points(dep, 43, proof, fr)
    assert len(pts) >= 8
    _check_claimed_states(dep, 43, proof, pts, U=U, V=V, integrate=(V == 1.5))
    # the enclosure pieces tile the claimed set: from radius[0] to L - radius[1]
    L = 13.0
    assert proof.edges[0] * L == pytest.approx(proof.radius[0], rel=1e-12)
    assert (1 - proof.edges[-1]) * L == pytest.approx(proof.radius[1], rel=1e-12)
    assert np.all(np.diff(proof.edges) > 0) and np.all(proof.margin >= -TOL)


def test_arena_cell43_certificate_entry_states_the_set(arena31):
    """The check on cell 43 only: the result says what was proven over which set, the excluded part sampled."""
    sub = type(arena31)(**{**arena31.__dict__, "successor": tuple(s if k == 43 else None
                                                                  for k, s in enumerate(arena31.successor))})
    (r,) = check_handoffs(sub, U_max=40.0, V_max=1.5, n_samples=300, n_excluded=300)
    ev = r.evidence
    assert r.cells == (43, 31)
    assert [e["vertex"] for e in ev["excluded"]] == [[47.0, 19.0], [34.0, 19.0]]
    assert ev["proof"]["excluded"][0]["radius"] == ev["excluded"][0]["radius"] > 1e-6
    assert ev["excluded_sampling"]["n_samples"] == 300
    p = ev["proof"]
    assert len(p["edges"]) == len(p["X"]) + 1 == len(p["margin"]) + 1
    assert (p["U_max"], p["V_max"], p["tol"], p["angle_slack"]) == (40.0, 1.5, TOL, 0.0)
    if r.status == "proven":
        assert "minus its points within" in r.message and min(p["margin"]) >= -TOL
    else:  # a sampled miss must be a real one (for the float field that runs)
        assert r.status == "falsified"
        q, v = ev["state"]["q"], ev["state"]["qdot"]
        assert own_margin(arena31.cells[31].vertices, q, v, 40.0) < -TOL


# ------------------------------------------------------------------ the search
def _two_cells(h, w, s1, s2, ell, psi0, psi1, theta):
    """A trapezoid source with its outlet x = 0 (0 to h) and a target trapezoid beyond it, rotated by theta.

    The target's interior angles at the outlet vertices are 90 deg + psi0 (at (0, 0)) and + psi1.
    """
    src = np.array([[-w, -s1], [0.0, 0.0], [0.0, h], [-w, h + s2]])
    tgt = np.array([[0.0, 0.0], [ell, -ell * math.tan(psi0)], [ell, h + ell * math.tan(psi1)], [0.0, h]])
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[c, -s], [s, c]])
    src, tgt = src @ R.T, tgt @ R.T
    fs = FreeSpace(shapely.union_all([shapely.Polygon(src), shapely.Polygon(tgt)]), cells=(src, tgt))
    return fs, tgt.mean(axis=0)


maps = st.tuples(st.floats(0.5, 3.0), st.floats(0.5, 3.0), st.floats(-0.3, 0.5), st.floats(-0.3, 0.5),
                 st.floats(0.5, 3.0), st.floats(-0.2, 0.45), st.floats(-0.2, 0.45), st.floats(-math.pi, math.pi))
limits = st.tuples(st.floats(0.2, 2.0), st.floats(1.0, 50.0))


@pytest.mark.slow
@settings(max_examples=12)
@given(maps, limits, st.lists(st.floats(-9.0, -2.0), min_size=3, max_size=3))
def test_search_proven_handoffs_hold_near_the_vertices(geo, lim, logd):
    """Random two-cell maps and limits: every state the check claims proven is braking-savable (oracles)."""
    fs, goal = _two_cells(*geo)
    dep = deploy(fs, goal)
    assert dep.successor[0] == 1
    V, U = lim
    (r,) = check_handoffs(dep, U_max=U, V_max=V, n_samples=200, n_excluded=200)
    if r.status == "falsified":  # a sampled miss is a real one
        q, v = r.evidence["state"]["q"], r.evidence["state"]["qdot"]
        assert own_margin(dep.cells[1].vertices, q, v, U) < -TOL
        return
    if r.status != "proven":
        return
    p = r.evidence["proof"]
    proof = prove_outlet(dep.cells[0], dep.cells[1], dep.outlet_segment(0), U_max=U, V_max=V)
    assert proof.radius == tuple(e["radius"] for e in p["excluded"]) and proof.edges.tolist() == p["edges"]
    a, b = dep.outlet_segment(0)
    L = math.hypot(*(b - a))
    fr = [10.0**x for x in logd]
    claimed = _claimed_points(dep, 0, proof, fr)
    _check_claimed_states(dep, 0, proof, claimed, U=U, V=V)
    # the unclaimed ones are inside the stated neighbourhoods
    for f in fr:
        for rad in proof.radius:
            assert (f * L >= rad) or (rad <= 0.01 * L * (1 + 1e-12))
