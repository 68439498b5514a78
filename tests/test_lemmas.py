"""The claims on the paper's construction, at the CI profile's size (60 examples) for the
cheap ones and explicitly fewer for the simulation claims."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import SQUARE as _SQUARE

from verify.lemmas.cases import Case
from verify.lemmas.claims import CLAIMS
from verify.lemmas.construction import PAPER
from verify.lemmas.integrator import integrate
from verify.lemmas.predicates import check_lemma_3_3, check_lemma_3_3_certified
from verify.lemmas.runner import run_claim

CI = 60


#: The unit square as a tuple of tuples (a hashable Case vertex list).
SQUARE = tuple(map(tuple, _SQUARE.tolist()))


@pytest.mark.parametrize("cid", ["harmonic", "no-critical-point", "phi-diffeomorphism", "boundary-orthogonal"])
def test_construction_claims_hold(cid):
    rep = run_claim(cid, examples=CI, seed=0)
    assert not rep.falsified, rep.summary()
    assert rep.examples == CI


@pytest.mark.slow
def test_lemma_3_1_holds():
    rep = run_claim("lemma-3.1", examples=8, seed=0)
    assert not rep.falsified, rep.summary()


@pytest.mark.slow
def test_lemma_3_2_holds():
    rep = run_claim("lemma-3.2", examples=8, seed=0)
    assert not rep.falsified, rep.summary()


def test_alpha_intervals_falsified():
    rep = run_claim("alpha-intervals", examples=400, seed=0)  # ~3% of random cells
    assert rep.falsified
    a0, a1 = rep.result.numbers["alpha0"], rep.result.numbers["alpha1"]
    assert not (-math.pi < a0 < -math.pi / 2 and math.pi / 2 < a1 < math.pi)


def test_lemma_3_3_falsified_from_aligned_start():
    """theta(0) = 0 with |qdot| != |X|: theta rises for every gain, shrinking with K."""
    tri = ((-0.5, 0.8660254037844387), (-0.5090689968211712, 0.0), (-0.5, -0.8660254037844384),
           (0.25453449841058534, -0.4408666835261938), (1.0, 0.0), (0.2545344984105857, 0.44086668352619374))
    case = Case(vertices=tri, outlet=0, point=("interior", 0, 0.0, 0.0, -1.0), velocity=(10.0, 0.0))
    rises = [check_lemma_3_3(case, k_big=k).numbers["max_increase"] for k in (200.0, 400.0)]
    assert rises[0] > 1e-4 and 0 < rises[1] < rises[0]
    res = check_lemma_3_3(case)
    assert not res.holds and res.numbers["theta0"] < 1e-12 and res.numbers["qdotT_X"] > 0


def test_integrator_exits_square_through_outlet():
    cell = PAPER.cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2)
    tr = integrate(PAPER, cell, [0.5, 0.3], np.array([0.3, 0.0]), K=10.0, t_max=20.0)
    assert tr.status == "exited" and tr.outlet_exit
    ne = np.hypot(*tr.e.T)
    # RK4 steps: exact up to 1e-4; the crossing point is interpolated linearly inside a step
    np.testing.assert_allclose(ne[:-1], 0.3 * np.exp(-10.0 * tr.t[:-1]), rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(ne[-1], 0.3 * np.exp(-10.0 * tr.t[-1]), rtol=1e-2)
    assert abs(tr.q[-1, 1] - 1.0) < 1e-9


def test_every_claim_has_statement_and_strategy():
    for c in CLAIMS.values():
        assert c.statement and callable(c.strategy) and callable(c.check)


def test_certified_variant_of_lemma_3_3_holds_and_catches_a_gain_below_K_min():
    """The corrected Lemma 3.3 on the MATH pentagon: at K = 1.01 K_min no state of Omega has
    eta_u_dot >= 0 (finite differences along the closed loop); below the certified bound the
    falsifier's worst state must break it."""
    from verify.lemmas.predicates import certified_gain, eta_fd, check_lemma_3_3_certified

    pentagon = [[0.0, 0.0], [2.5, -0.5], [4.0, 1.0], [3.0, 2.5], [0.0, 2.0]]
    rep = run_claim("lemma-3.3-certified", examples=20, seed=0, pool=[(np.array(pentagon), 3)])
    assert not rep.falsified, rep.summary()
    assert rep.examples >= 20
    cell, delta, b = certified_gain(tuple(map(tuple, pentagon)), 3, "gradient")
    # the box budget may end before the gap closes: K_min is then still a sound (looser) bound
    assert b.status in ("proven", "unknown") and np.isfinite(b.K_min) and b.K_found <= b.K_min
    assert rep.result is None
    q, qd = np.asarray(b.worst_state[0]), np.asarray(b.worst_state[1])
    # below the falsifier's value the worst state really has eta_u_dot > 0 (an independent check)
    assert eta_fd(cell, q, qd, K=0.9 * b.K_found, h=1e-4 / b.K_found, kind="gradient") > 0
    assert check_lemma_3_3_certified.__doc__




def test_lemma_3_4_falsified_near_an_exit_vertex_of_the_square():
    """Start 1e-4 L from the exit vertex (1, 1) of the unit square (outlet: the top face), on the
    bisector, with |qdot| = |X| at 1.5 rad from X (qdot^T X > 0): |X| T / L is ~1e7 there, the
    velocity error over K is ~7e4 L, and the closed loop leaves through the bottom inlet face
    at K = 200/T, at K t ~ 1e-5.  Independent check: scipy DOP853 on (q, qdot) with eq. 3 verbatim."""
    from scipy.integrate import solve_ivp

    from verify.lemmas.predicates import check_lemma_3_4

    case = Case(vertices=SQUARE, outlet=2, point=("exit_vertex", 0, 0.4, 0.5, 0.0), velocity=(1.0, 1.5))
    res = check_lemma_3_4(case)
    assert res.valid and not res.holds
    n = res.numbers
    assert n["qdotT_X"] > 0 and n["exit_face"] in (0, 1, 3)
    assert n["start_exit_vertex_distance_over_L"] == pytest.approx(1e-4, rel=1e-6)
    assert n["overshoot_e0_over_KL"] > 1e3

    cell = PAPER.cell(np.array(SQUARE), 2)
    K, q0, v0 = n["K"], np.array(n["q0"]), np.array(n["qdot0"])

    def f(t, y):
        X, DX = cell.field_and_jacobian(y[:2], kind="gradient")
        return np.r_[y[2:], K * (X - y[2:]) + DX @ y[2:]]

    def leave(t, y):
        return float(np.min(cell.distances(y[:2])))

    leave.terminal, leave.direction = True, -1
    sv = np.hypot(*v0)
    sol = solve_ivp(f, (0.0, 20 * n["T"]), np.r_[q0, v0], method="DOP853", rtol=1e-10,
                    atol=np.r_[1e-12, 1e-12, 1e-12 * sv, 1e-12 * sv], events=leave)
    q_exit = sol.y_events[0][0, :2]
    assert abs(q_exit[1]) < 1e-6 and 0 < q_exit[0] < 1  # on the bottom face, an inlet
    np.testing.assert_allclose(q_exit, n["exit_point"], atol=1e-5)


@pytest.mark.slow
def test_run_claim_finds_the_exit_vertex_counterexample_of_lemma_3_4():
    """The fuzzer, restricted to starts near the square's exit vertices (near the bisector),
    finds an inlet exit of Lemma 3.4 at K = 200/T."""
    import dataclasses

    from hypothesis import strategies as st

    from verify.lemmas.fuzz import velocity_params
    from verify.lemmas.claims import case_strategy

    near = st.tuples(st.just("exit_vertex"), st.integers(0, 1), st.floats(0.3, 0.5), st.floats(0.4, 0.6),
                     st.just(0.0))
    claim = dataclasses.replace(CLAIMS["lemma-3.4"], strategy=lambda pool: case_strategy(
        pool, point=near, velocity=velocity_params()))
    rep = run_claim(claim, examples=6, seed=0, pool=[(np.array(SQUARE), 2)], shrink=False)
    assert rep.falsified, rep.summary()
    n = rep.result.numbers
    assert n["exit_face"] != 2 and n["qdotT_X"] > 0 and n["start_exit_vertex_distance_over_L"] < 1e-3


def test_a_failed_certificate_falsifies_the_certified_variant():
    """A gain certificate contradicted by its own falsifier (status "failed") is a
    counterexample to the certified Lemma 3.3, not an inconclusive case."""
    import types

    pentagon = [[0.0, 0.0], [2.5, -0.5], [4.0, 1.0], [3.0, 2.5], [0.0, 2.0]]
    cell = PAPER.cell(np.array(pentagon), 3)
    fake = types.SimpleNamespace(status="failed", K_min=1.0, K_found=2.0, boxes=7, message="certificate wrong",
                                 worst_state=np.zeros((2, 2)))

    case = Case(vertices=tuple(map(tuple, pentagon)), outlet=3, point=("interior", 0, 0.0, 0.0, -1.0),
                extra=((("interior", 0, 0.3, 0.3, -1.0), 0.5, 0.5, 1.0),))
    res = check_lemma_3_3_certified(case, gain=lambda v, o, k: (cell, 0.1, fake))
    assert res.valid and not res.holds and res.numbers["bound_status"] == "failed"




def test_phi_diffeomorphism_at_square_centre_is_inconclusive_not_falsified():
    """At the disk map's centre the ray test has no ray (NaN): a sample the check cannot
    evaluate, which was reported as a counterexample."""
    from verify.lemmas.fuzz import place_point
    from verify.lemmas.field_claims import check_phi_diffeomorphism

    case = Case(vertices=SQUARE, outlet=2, point=("interior", 0, 0.0, 0.0, -1.0), extra=("face", 0, 0.5, 0.0, -3.0))
    centre = PAPER.cell(np.array(SQUARE), 2).diskmap.center
    np.testing.assert_allclose(place_point(np.array(SQUARE), case.point), centre, atol=1e-12)
    res = check_phi_diffeomorphism(case)
    assert not res.valid and res.holds
    assert res.numbers["reason"] == "not finite: min_ray_increment, max_ray_cross (inconclusive)"
    assert res.numbers["abs_phi"] == 0.0  # the evaluable parts are still reported
    off = check_phi_diffeomorphism(Case(vertices=SQUARE, outlet=2, point=("interior", 1, 0.3, 0.2, -1.0),
                                        extra=case.extra))
    assert off.valid and off.holds, off.numbers


def test_evaluable_keeps_finite_failures_and_passes():
    from verify.lemmas.cases import ClaimResult, evaluable

    results = {"finite": ClaimResult(holds=False, numbers={"gap": 1.0, "where": [0.0, 1.0]}),
               "nan_list": ClaimResult(holds=False, numbers={"X": [float("nan"), 0.0], "status": "exited"}),
               "inf_pass": ClaimResult(holds=True, numbers={"gap": float("inf")})}
    check = evaluable(lambda case, **kw: results[case])
    assert check("finite") is results["finite"]
    assert check("inf_pass") is results["inf_pass"]
    nan = check("nan_list")
    assert not nan.valid and nan.numbers["reason"] == "not finite: X (inconclusive)"


def test_phi_diffeomorphism_square_pool_not_falsified():
    rep = run_claim("phi-diffeomorphism", examples=20, seed=0, pool=[(np.array(SQUARE), 2)])
    assert not rep.falsified, rep.summary()
