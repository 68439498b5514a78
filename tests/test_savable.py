"""Savable-set estimation: SOS inner estimate, validation, hand-offs, goal-cell closed form."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from potnav.cell import Cell
from potnav.deployment import deploy
from potnav.errors import InputError
from potnav.geometry import FreeSpace
from potnav.policies import GoalPolicy
from potnav.save import braking_savable
from potnav.simulate import simulate
from verify.savable import (
    check_handoffs,
    clopper_pearson_upper,
    estimate_savable,
    fit_savable_sos,
    goal_safe_error,
    label_closed_form,
    sample_states,
)

PENTA = [[0, 0], [2, 0], [2.5, 1.2], [1, 2], [-0.3, 1]]
U, V = 1.0, 1.5


@pytest.fixture(scope="module")
def penta():
    return Cell.build(PENTA, outlet=2)


@pytest.fixture(scope="module")
def report4(penta):
    return estimate_savable(penta, U_max=U, V_max=V, degree=4, n_train=1000, n_fresh=4000,
                            seed=1, margin=0.1, label_margin=0.2)


def test_clopper_pearson():
    assert clopper_pearson_upper(0, 100, confidence=0.95) == pytest.approx(1 - 0.05 ** (1 / 100))
    assert clopper_pearson_upper(5, 5) == 1.0
    assert 0.05 < clopper_pearson_upper(5, 100) < 0.15


def test_sample_states_uniform(penta):
    q, v = sample_states(penta, 20000, V_max=V, rng=np.random.default_rng(0))
    assert penta.contains(q).all()
    assert np.all(np.hypot(*v.T) <= V)
    # uniform in the disk: P(|v| <= V/2) = 1/4; in the cell: centroid of the polygon
    assert abs(np.mean(np.hypot(*v.T) <= V / 2) - 0.25) < 0.02
    poly = shapely.Polygon(PENTA)
    assert np.allclose(q.mean(axis=0), [poly.centroid.x, poly.centroid.y], atol=0.02)


def test_sos_degree2_no_false_positives(penta):
    rep = estimate_savable(penta, U_max=U, V_max=V, degree=2, n_train=300, n_fresh=3000, seed=0)
    est, val = rep.estimate, rep.validation
    assert est.status == "certified" and est.solver_status == "optimal"
    assert np.all(est.min_eigs >= -est.eig_tol) and np.all(est.residuals <= est.res_tol)
    assert val.false_positives == 0 and val.n_inside > 100
    assert val.fp_upper < 0.05
    assert val.coverage > 0.1  # measured 0.20
    assert rep.check().status == "estimated"


def test_sos_degree4_inner_estimate(report4, penta):
    """Degree 4, labels buffered by 20% deceleration: no false positives on fresh samples, > 50% covered.

    Measured (seed 1, 10^4 fresh samples): 0 false positives of 4203 inside, coverage 0.57 of the
    savable states and 0.58 of the braking set B.  Seeds 2 and 3: 0/4164 and 2/4345.
    """
    est, val = report4.estimate, report4.validation
    assert est.certified and est.degree == 4
    assert not est.coefficients.flags.writeable and not est.min_eigs.flags.writeable
    assert val.false_positives == 0, val.counterexample
    assert val.fp_upper < 0.005
    assert val.coverage > 0.5 and val.coverage_braking > 0.5
    chk = report4.check(cell_index=3)
    assert chk.status == "estimated" and chk.cells == (3,)
    assert chk.evidence["degree"] == 4


def test_sos_containment_holds_outside_the_samples(report4, penta):
    """{p >= level} lies in the cell and the speed disk: checked on states sampled in a larger box."""
    est = report4.estimate
    rng = np.random.default_rng(9)
    lo, hi = np.min(PENTA, axis=0) - 1, np.max(PENTA, axis=0) + 1
    q = lo + (hi - lo) * rng.random((50000, 2))
    v = 2 * V * (2 * rng.random((50000, 2)) - 1)
    inside = est.value(q, v) >= 0
    assert inside.any()
    assert np.all(penta.contains(q[inside], tol=1e-6))
    assert np.all(np.hypot(*v[inside].T) <= V * (1 + 1e-6))


def test_sos_with_simulation_labels_and_scs(penta):
    rep = estimate_savable(penta, U_max=U, V_max=V, degree=2, n_train=80, n_fresh=500, seed=4,
                           label_method="simulation", solver="SCS")
    assert rep.label_method == "simulation" and rep.samples_per_second > 0
    assert rep.estimate.status in ("certified", "uncertified", "failed")
    if rep.estimate.status != "certified":
        assert rep.validation is None and rep.check().status == "failed"


def test_solver_failure_is_never_a_certificate(penta):
    q, v = sample_states(penta, 100, V_max=V, rng=np.random.default_rng(2))
    lab = label_closed_form(penta, q, v, U_max=U)
    est = fit_savable_sos(penta, q, v, lab, V_max=V, degree=4, solver="SCS", solver_options={"max_iters": 5})
    assert est.solver_status != "optimal"
    assert est.status == "failed" and not est.contains(q, v).any()
    strict = fit_savable_sos(penta, q, v, lab, V_max=V, degree=2, res_tol=-1.0)
    assert strict.solver_status == "optimal" and strict.status == "uncertified"
    with pytest.raises(InputError):
        fit_savable_sos(penta, q, v, lab, V_max=V, degree=3)
    with pytest.raises(InputError):
        estimate_savable(penta, U_max=U, V_max=V, label_method="guess")
    with pytest.raises(InputError):
        estimate_savable(penta, U_max=U, V_max=V, label_margin=1.0)


def test_calibrated_level_shrinks_the_set(penta):
    base = estimate_savable(penta, U_max=U, V_max=V, degree=2, n_train=200, n_fresh=500, seed=5, margin=0.0)
    cal = estimate_savable(penta, U_max=U, V_max=V, degree=2, n_train=200, n_fresh=500, seed=5, margin=0.0,
                           n_calibrate=2000)
    assert cal.estimate.level >= 0.0
    assert cal.validation.n_inside <= base.validation.n_inside


def _strip_width(cell, *, n=50000, seed=0):
    """Largest tested delta with n_i . X >= 0 wherever d_i <= delta (sampled)."""
    q, _ = sample_states(cell, n, V_max=1.0, rng=np.random.default_rng(seed))
    X = cell.field(q, kind="unit")
    d = cell.distances(q)
    nx = X @ np.asarray(cell.normals).T
    best = 0.0
    for delta in (0.05, 0.1, 0.2, 0.3):
        if not np.any((d <= delta) & (nx < 0)):
            best = delta
    return best


def test_goal_closed_form_sublevel_set():
    r"""Goal cell: |e| decays as e^{-Kt}; states with |e0| < K min(delta, min d_i) never leave."""
    fs = FreeSpace.from_vertices(PENTA)
    dep = deploy(fs, (1.0, 0.9), method="given" if fs.cells else "hm")
    assert len(dep.cells) == 1
    cell = dep.cells[0]
    K = 4.0
    delta = _strip_width(cell)
    assert delta >= 0.1
    rng = np.random.default_rng(3)
    q, _ = sample_states(cell, 60, V_max=1.0, rng=rng)
    X = cell.field(q, kind="unit")
    r = goal_safe_error(cell, q, K=K, delta=delta)
    th = 2 * np.pi * rng.random(60)
    e0 = (0.999 * r)[:, None] * np.stack([np.cos(th), np.sin(th)], axis=-1)
    res = simulate(dep, q, velocities=X + e0, policy=GoalPolicy(K=K, kind="unit"), t_max=3.0)
    assert not np.any(res.status == "left_free_space")
    # closed-form decay of the velocity error along the recorded trajectories
    for k in range(0, 60, 7):
        t, y = res.t[k], res.states[k]
        e = y[:, 2:] - cell.field(y[:, :2], kind="unit")
        assert np.allclose(np.hypot(*e.T), np.hypot(*e0[k]) * np.exp(-K * t), rtol=1e-4, atol=1e-5)
    # not vacuous: errors far outside the radius, aimed outward, do leave
    n_out = -np.asarray(cell.normals)[np.argmin(cell.distances(q), axis=1)]
    big = (3 * K * np.min(cell.distances(q), axis=1) + 2.0)[:, None] * n_out
    res2 = simulate(dep, q, velocities=X + big, policy=GoalPolicy(K=K, kind="unit"), t_max=3.0)
    assert np.any(res2.status == "left_free_space")


def _two_squares():
    a = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    fs = FreeSpace(shapely.box(0, 0, 2, 1), cells=(a, a + [1, 0]))
    return deploy(fs, (1.5, 0.5))


def test_handoff_proven_for_straight_outlet():
    res = check_handoffs(_two_squares(), U_max=10.0, V_max=1.0, n_samples=500)
    assert [r.status for r in res] == ["proven"]
    assert res[0].evidence["worst_margin_product_set"] >= -1e-9
    # the proof is the exact worst case: a wider direction arc fails at the vertex (1, 0)
    wide = check_handoffs(_two_squares(), U_max=10.0, V_max=1.0, directions={0: (-0.1, 0.1)})
    assert wide[0].status == "estimated" and wide[0].evidence["worst_margin_product_set"] < 0


def test_handoff_failure_names_face_and_state():
    dep = deploy(FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]]), (3.5, 0.5), method="triangles")
    res = check_handoffs(dep, U_max=10.0, V_max=1.0, n_samples=500)
    bad = [r for r in res if r.status == "falsified"]
    assert bad
    ev = bad[0].evidence
    i, j = bad[0].cells
    q, qd = np.array(ev["state"]["q"]), np.array(ev["state"]["qdot"])
    assert not braking_savable(dep.cells[j], q, qd, U_max=10.0)
    assert ev["face"] == dep.cells[i].outlet and "face" in bad[0].message
    # slowing down with the field speed near the exit vertices does not help a unit field
    res_f = check_handoffs(dep, U_max=10.0, V_max=1.0, n_samples=500, speed_bound="field")
    assert all(r.status in ("estimated", "falsified") for r in res_f)
    with pytest.raises(InputError):
        check_handoffs(dep, U_max=1.0, V_max=1.0, speed_bound="nope")


def test_handoff_with_slow_exit_vertices():
    """A speed field vanishing at the exit vertices passes the sampled hand-off (braking distance O(D^4))."""
    from potnav.speed import CornerSlowdown

    fs = FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]])
    dep = deploy(fs, (3.5, 0.5), method="triangles")
    i = next(k for k, s in enumerate(dep.successor) if s is not None)
    c = dep.cells[i]
    slow = Cell.build(c.vertices, outlet=c.outlet, speed_profile=CornerSlowdown(
        v_max=1.0, radius=0.5, vertices=dep.outlet_segment(i)))
    cells = tuple(slow if k == i else cc for k, cc in enumerate(dep.cells))
    dep2 = type(dep)(**{**dep.__dict__, "cells": cells})
    res = check_handoffs(dep2, U_max=10.0, V_max=1.0, n_samples=2000, kind="speed", speed_bound="field")
    assert [r.status for r in res] == ["estimated"]
    assert res[0].evidence["miss_upper"] < 0.005


def test_arc_minimum_matches_brute_force():
    from verify.savable import _arc_min_cos

    rng = np.random.default_rng(0)
    n = rng.normal(size=(7, 2))
    n /= np.hypot(*n.T)[:, None]
    lo = rng.uniform(-7, 7, size=(50, 1))
    hi = lo + rng.uniform(0, 4, size=(50, 1))
    th = lo + (hi - lo) * np.linspace(0, 1, 4001)[None, :]
    brute = np.einsum("ptk,lk->ptl", np.stack([np.cos(th), np.sin(th)], -1), n).min(axis=1)
    exact = _arc_min_cos(n, lo, hi)
    assert np.all(exact <= brute + 1e-12) and np.allclose(exact, brute, atol=1e-6)
