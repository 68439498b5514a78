"""The claims on the paper's construction, at the CI profile's size (60 examples) for the
cheap ones and explicitly fewer for the simulation claims."""

from __future__ import annotations

import math

import numpy as np
import pytest

from verify.lemmas import CLAIMS, PAPER, Case, check_lemma_3_3, integrate, run_claim

CI = 60


@pytest.mark.parametrize("cid", ["harmonic", "no-critical-point", "phi-diffeomorphism", "boundary-orthogonal"])
def test_construction_claims_hold(cid):
    rep = run_claim(cid, examples=CI, seed=0)
    assert not rep.falsified, rep.summary()
    assert rep.examples == CI


def test_lemma_3_1_holds():
    rep = run_claim("lemma-3.1", examples=8, seed=0)
    assert not rep.falsified, rep.summary()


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
    from verify.lemmas import _certified_gain, _eta_fd, check_lemma_3_3_certified

    pentagon = [[0.0, 0.0], [2.5, -0.5], [4.0, 1.0], [3.0, 2.5], [0.0, 2.0]]
    rep = run_claim("lemma-3.3-certified", examples=20, seed=0, pool=[(np.array(pentagon), 3)])
    assert not rep.falsified, rep.summary()
    assert rep.examples >= 20
    cell, delta, b = _certified_gain(tuple(map(tuple, pentagon)), 3, "gradient")
    assert b.status == "proven" and b.K_found <= b.K_min
    q, qd = np.asarray(b.worst_state[0]), np.asarray(b.worst_state[1])
    # below the falsifier's value the worst state really has eta_u_dot > 0 (an independent check)
    assert _eta_fd(cell, q, qd, K=0.9 * b.K_found, h=1e-4 / b.K_found, kind="gradient") > 0
    assert check_lemma_3_3_certified.__doc__
