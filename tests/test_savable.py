"""Savable-set estimation: SOS inner estimate, validation, hand-offs, goal-cell closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from potnav.cell import Cell
from potnav.deployment import deploy
from potnav.errors import InputError
from potnav.geometry import FreeSpace
from potnav.policies import GoalPolicy
from potnav.save import braking_savable
from potnav.simulation import simulate
from verify.checks.handoff import check_handoffs
from verify.savable.estimate import estimate_savable, fit_savable_sos, goal_safe_error
from verify.savable.labels import clopper_pearson_upper, label_closed_form, sample_states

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
    # the proof is the worst case over the enclosed arcs: with the arc widened to (-0.1, 0.1) the braking
    # reach V^2/2U sin(0.1) = 0.005 leaves the target near both vertices, so the excluded neighbourhoods grow
    # past it; with (-0.3, 0.3) (reach 0.0148 > exclude_max = 1 % of the outlet) the proof fails
    wide = check_handoffs(_two_squares(), U_max=10.0, V_max=1.0, directions={0: (-0.1, 0.1)}, n_samples=200)
    assert all(e["radius"] >= 0.05 * math.sin(0.1) for e in wide[0].evidence["excluded"])
    wider = check_handoffs(_two_squares(), U_max=10.0, V_max=1.0, directions={0: (-0.3, 0.3)}, n_samples=200)
    assert wider[0].status == "estimated" and wider[0].evidence["worst_margin_product_set"] < 0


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
    from verify.checks.outlet_proof import _arc_min_cos

    rng = np.random.default_rng(0)
    n = rng.normal(size=(7, 2))
    n /= np.hypot(*n.T)[:, None]
    lo = rng.uniform(-7, 7, size=(50, 1))
    hi = lo + rng.uniform(0, 4, size=(50, 1))
    th = lo + (hi - lo) * np.linspace(0, 1, 4001)[None, :]
    brute = np.einsum("ptk,lk->ptl", np.stack([np.cos(th), np.sin(th)], -1), n).min(axis=1)
    exact = _arc_min_cos(n, lo, hi)
    assert np.all(exact <= brute + 1e-12) and np.allclose(exact, brute, atol=1e-6)


# ------------------------------------------------------------------ higher domains of the target
def _automaton_ranks(dep, j, q, v, *, K, U_max, V_max, kind="unit"):
    """Oracle: the automaton's own domain expressions (parsed text, not numpy code) of cell j."""
    from verify.model.automaton import build_automaton, cell_functions
    from verify.model.expressions import evaluate_condition

    A = build_automaton(dep, K=K, V_max=V_max, U_max=U_max, field_kind=kind)
    fn = cell_functions(dep.cells[j], kind=kind)
    state = np.concatenate([q, v], axis=-1)
    modes = sorted((m for m in A.modes if m.cell == j), key=lambda m: m.rank)
    ok = np.stack([evaluate_condition(m.domain, state, functions=fn, tol=1e-9) for m in modes], axis=-1)
    return np.sum(np.cumprod(ok, axis=-1), axis=-1) - 1


def test_handoff_domains_agree_with_the_automaton_domains():
    from verify.checks.handoff import handoff_domains

    dep = _two_squares()
    rng = np.random.default_rng(7)
    for j in (0, 1):
        cell = dep.cells[j]
        q, v = sample_states(cell, 3000, V_max=1.6, rng=rng)  # speeds beyond V_max = 1 too
        X = cell.field(q, kind="unit")
        v[::3] = X[::3] * rng.uniform(0.8, 1.2, size=(1000, 1))  # near the field: nominal states exist
        rank = handoff_domains(cell, q, v, U_max=10.0, V_max=1.0, K=20.0)
        assert np.array_equal(rank, _automaton_ranks(dep, j, q, v, K=20.0, U_max=10.0, V_max=1.0))
        assert {-1, 0, 1, 2} <= set(rank.tolist())


def test_constructed_states_land_in_the_right_domain():
    r"""In S but too fast (intermediate fails); in the intermediate domain but |u_nom| > U_max; on the field."""
    from verify.checks.handoff import handoff_domains

    dep = _two_squares()
    target = dep.cells[1]  # the goal cell [1, 2] x [0, 1], goal (1.5, 0.5)
    q = np.array([[1.3, 0.5], [1.2, 0.5], [1.2, 0.5], [1.5, 0.5]])
    X = target.field(q, kind="unit")
    v = np.array([[-1.2, 0.0],  # |v| > V_max; stops after 1.44/20 = 0.072 < 0.3: in S only
                  [0.0, 0.9],   # slow enough, but K |X - v| >> U_max
                  X[2],         # on the field: e = 0, u_nom = DX X
                  [0.0, -5.0]])  # stops after 25/20 > 0.5: crosses the bottom face
    assert braking_savable(target, q[:3], v[:3], U_max=10.0).all()
    assert not braking_savable(target, q[3:], v[3:], U_max=10.0).any()
    # oracle for u_nom = K (X - v) + DX v: the Jacobian term by central differences of the field
    h = 1e-6
    dxv = (target.field(q + h * v, kind="unit") - target.field(q - h * v, kind="unit")) / (2 * h)
    u = np.hypot(*(20.0 * (X - v) + dxv).T)
    assert u[1] > 10.0 and u[2] <= 10.0
    rank = handoff_domains(target, q, v, U_max=10.0, V_max=1.0, K=20.0)
    assert rank.tolist() == [0, 1, 2, -1]


def test_handoff_higher_domains_two_squares():
    """Straight outlet: S and the intermediate domain proven; the nominal domain falsified at low exit speed."""
    dep = _two_squares()
    res = check_handoffs(dep, U_max=10.0, V_max=1.0, K=20.0, n_samples=800, seed=3)
    (r,) = res
    ev = r.evidence
    assert r.status == "proven"
    assert ev["domains"]["save"]["status"] == "proven" and ev["domains"]["intermediate"]["status"] == "proven"
    nom = ev["domains"]["nominal"]
    assert nom["status"] == "falsified" and nom["face"] == dep.cells[0].outlet
    assert sum(ev["landing"].values()) == 800 and ev["landing"]["none"] == 0
    assert ev["landing"]["nominal"] == nom["hits"] and ev["landing"]["intermediate"] == nom["misses"]
    assert nom["miss_upper"] == pytest.approx(clopper_pearson_upper(nom["misses"], 800))
    # the named state: on the outlet, not in the automaton's nominal domain of the target, in its intermediate one
    q, v = np.array([nom["state"]["q"]]), np.array([nom["state"]["qdot"]])
    assert abs(q[0, 0] - 1.0) < 1e-12
    assert _automaton_ranks(dep, 1, q, v, K=20.0, U_max=10.0, V_max=1.0)[0] == 1
    # unit fields agree on the shared face: exit velocity s * X, so u_nom ~ K (1 - s) X; the nominal share
    # of the exit speeds is about the share with K |1 - s| <= U_max, i.e. s >= 1/2
    assert 0.4 < nom["hits"] / 800 < 0.6
    # a small gain and slow exits: K |X - v| <= 2 everywhere, yet the nominal domain still misses exit states,
    # only near the exit vertices, where the target's D_qX is unbounded (finding: no speed > 0 is nominal there)
    from verify.checks.handoff import handoff_domains

    slow = check_handoffs(dep, U_max=10.0, V_max=0.1, K=2.0, n_samples=2000)[0].evidence["domains"]["nominal"]
    assert 0 < slow["misses"] < 0.05 * 2000 and slow["status"] == "falsified"
    assert min(slow["state"]["q"][1], 1 - slow["state"]["q"][1]) < 0.01
    t = np.linspace(1e-4, 1 - 1e-4, 4001)
    q = np.stack([np.ones_like(t), t], axis=-1)
    v = 0.1 * dep.cells[0].field(q, kind="unit")
    miss = handoff_domains(dep.cells[1], q, v, U_max=10.0, V_max=0.1, K=2.0) < 2
    assert miss.any() and np.all(np.minimum(t, 1 - t)[miss] < 0.02)


def test_failing_handoff_names_face_and_state_in_every_domain():
    dep = deploy(FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]]), (3.5, 0.5), method="triangles")
    for r in check_handoffs(dep, U_max=10.0, V_max=1.0, n_samples=500):
        i, j = r.cells
        for name, d in r.evidence["domains"].items():
            if d["status"] != "falsified":
                continue
            assert d["face"] == dep.cells[i].outlet
            q, v = np.array([d["state"]["q"]]), np.array([d["state"]["qdot"]])
            rank = _automaton_ranks(dep, j, q, v, K=20.0, U_max=10.0, V_max=1.0)[0]
            assert rank < ("save", "intermediate", "nominal").index(name)
        if r.status == "falsified":
            assert r.evidence["domains"]["save"]["status"] == "falsified"
            assert r.evidence["landing"]["none"] == r.evidence["misses"] > 0


# ------------------------------------------------------------------ certificate entry and slices
def test_entry_named_fields(report4, penta):
    import json

    from verify.model.certificate_schema import CERTIFICATE_SCHEMA
    from verify.result import plain
    from verify.model.schema import validate

    e = plain(report4.entry())
    validate(e, {"$ref": "#/$defs/savable", "$defs": CERTIFICATE_SCHEMA["$defs"]}, name="entry")
    json.dumps(e)
    assert e["status"] == report4.check().status == "estimated"
    q, v = np.asarray(report4.q), np.asarray(report4.qdot)
    # exact and B fractions recomputed independently of the report
    assert e["exact_fraction"] == pytest.approx(label_closed_form(penta, q, v, U_max=U).mean())
    assert e["braking_fraction"] == pytest.approx(braking_savable(penta, q, v, U_max=U).mean())
    # B is an inner estimate of the exact set; labels at 0.8 U_max are a subset of the exact labels
    assert e["braking_fraction"] <= e["exact_fraction"] and e["savable_fraction"] <= e["exact_fraction"]
    assert e["label_agreement"] == 1.0 and e["label_margin"] == 0.2 and e["n_train"] == 1000
    assert len(e["min_eigs"]) == len(e["residuals"]) == len(penta.offsets) + 1
    assert max(e["residuals"]) <= e["res_tol"] and min(e["min_eigs"]) >= -e["eig_tol"]
    assert e["false_positives"] == 0 and e["n_inside"] > 1000 and 0.5 < e["coverage"] < 1


def test_simulated_labels_agree_with_the_closed_form(penta):
    rep = estimate_savable(penta, U_max=U, V_max=V, degree=2, n_train=150, n_fresh=200, seed=8,
                           label_method="simulation")
    assert rep.label_agreement >= 0.97  # misses only within integration tolerance of the boundary
    assert rep.entry()["label_method"] == "simulation"


def test_savable_slices_against_the_closed_form():
    r"""Unit square, outlet on top: heading down at speed s is savable iff y >= s^2/(2U) (exact oracle)."""
    from verify.savable.slices import savable_slices, slice_headings

    cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    assert slice_headings(cell) == pytest.approx((np.pi / 2, 3 * np.pi / 2))
    rep = estimate_savable(cell, U_max=1.0, V_max=1.0, degree=4, n_train=400, n_fresh=1000, seed=2,
                           label_margin=0.2)
    sl = savable_slices(cell, rep, speeds=(0.5, 1.0), n_grid=41)
    gy, inside = sl["grid_y"], sl["inside"]
    assert np.allclose([(p["heading"], p["speed"]) for p in sl["panels"]],
                       [(np.pi / 2, 0.5), (np.pi / 2, 1.0), (3 * np.pi / 2, 0.5), (3 * np.pi / 2, 1.0)])
    interior = np.min(cell.distances(np.stack([sl["grid_x"], gy], axis=-1)), axis=-1) > 1e-9
    assert np.array_equal(interior, inside & interior) and interior.sum() == 39 * 39
    for p in sl["panels"]:
        if p["heading"] < np.pi:  # toward the outlet: every state is savable (stops or leaves through it)
            assert np.all(p["exact"][interior]) and not np.any(p["exact"][~inside])
        else:
            stop = p["speed"] ** 2 / 2.0
            clear = (np.abs(gy - stop) > 1e-9) & interior
            assert np.array_equal(p["exact"][clear], (inside & (gy >= stop))[clear])
            assert np.array_equal(p["braking"][clear] >= 0, (gy - stop)[clear] >= 0)
        # the SOS estimate lies in the cell; where it says savable the exact set agrees (no false positive)
        sos_in = np.nan_to_num(p["sos"], nan=-1.0) >= 0
        assert not np.any(sos_in & ~inside)
        assert np.mean(sos_in & ~p["exact"]) < 0.01
        # dots: training samples near the slice velocity, with their labels
        for d, lab in zip(p["dots"], p["dot_savable"]):
            k = np.flatnonzero(np.all(rep.q == d, axis=1))[0]
            assert rep.labels[k] == lab
            assert abs(np.hypot(*rep.qdot[k]) - p["speed"]) <= 0.125 + 1e-12
    assert sum(len(p["dots"]) for p in sl["panels"]) > 10
    assert not np.any(np.nan_to_num(sl["panels"][1]["sos"], nan=-1.0) >= 0)  # {p >= 0} lies in |v| < V_max


def test_slice_figure_is_deterministic(tmp_path, penta, report4):
    from reports.figures import plot_savable_slices
    from verify.savable.slices import savable_slices

    sl = savable_slices(penta, report4, speeds=(0.5,), n_grid=24)
    for name in ("a.png", "b.png"):
        plot_savable_slices(penta.vertices, penta.outlet, sl, path=tmp_path / name, title="penta")
    data = (tmp_path / "a.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data == (tmp_path / "b.png").read_bytes()
    assert b"Software" not in data and b"matplotlib" not in data.lower()


def test_a_second_solver_is_tried_when_the_first_is_not_certified(penta, monkeypatch):
    """A non-optimal first solve is recorded, never certified; the next solver in the list gets its turn."""
    import dataclasses

    import verify.savable.estimate as sv

    real = sv.fit_savable_sos

    def inaccurate_clarabel(*args, solver, **kw):
        est = real(*args, solver=solver, **kw)
        return dataclasses.replace(est, status="failed", solver_status="optimal_inaccurate") if solver == "CLARABEL" else est

    monkeypatch.setattr(sv, "fit_savable_sos", inaccurate_clarabel)
    one = sv.estimate_savable(penta, U_max=2.0, V_max=1.0, degree=2, n_train=200, n_fresh=200, solver="CLARABEL")
    assert one.attempts == (("CLARABEL", "optimal_inaccurate", "failed"),) and not one.estimate.certified
    assert one.check().status == "failed" and one.validation is None
    two = sv.estimate_savable(penta, U_max=2.0, V_max=1.0, degree=2, n_train=200, n_fresh=200,
                              solver=("CLARABEL", "SCS"))
    assert [a[0] for a in two.attempts] == ["CLARABEL", "SCS"] and two.estimate.solver == "SCS"
    assert two.entry()["attempts"][0] == ["CLARABEL", "optimal_inaccurate", "failed"]
    assert two.check().status in ("estimated", "falsified") if two.estimate.certified else two.validation is None
