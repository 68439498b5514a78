"""SOS machinery: monomials, Gram map, recheck, and the standard sanity checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from potnav.errors import InputError
from verify.savable.levels import lyapunov_level
from verify.savable.sos import (
    gram_map,
    monomial_values,
    monomials,
    poly_product,
    poly_vector,
    recheck_gram,
    sos_feasible,
)

MOTZKIN = {(4, 2): 1.0, (2, 4): 1.0, (2, 2): -3.0, (0, 0): 1.0}


def test_monomials_and_values():
    for n, d in [(1, 3), (2, 4), (4, 4), (4, 6)]:
        E = monomials(n, d)
        assert len(E) == math.comb(n + d, d)
        assert len({tuple(e) for e in E.tolist()}) == len(E)
        assert np.all(np.diff(E.sum(axis=1)) >= 0)
    x = np.random.default_rng(0).normal(size=(7, 3))
    E = monomials(3, 3)
    vals = monomial_values(E, x)
    k = [i for i, e in enumerate(E.tolist()) if e == [1, 2, 0]][0]
    assert np.allclose(vals[:, k], x[:, 0] * x[:, 1] ** 2)
    with pytest.raises(InputError):
        monomials(0, 2)


def test_gram_map_reproduces_products():
    rng = np.random.default_rng(1)
    z = monomials(2, 2)
    E = monomials(2, 4)
    A = gram_map(z, E)
    M = rng.normal(size=(len(z), len(z)))
    Q = M @ M.T
    x = rng.normal(size=(20, 2))
    zx = monomial_values(z, x)
    direct = np.einsum("ki,ij,kj->k", zx, Q, zx)
    assert np.allclose(monomial_values(E, x) @ (A @ Q.reshape(-1)), direct)
    me, res = recheck_gram(Q, A @ Q.reshape(-1), A)
    assert me > 0 and res < 1e-12
    assert recheck_gram(np.full((2, 2), np.nan), np.zeros(3), gram_map(monomials(1, 1), monomials(1, 2))) == (
        -math.inf, math.inf)


def test_poly_helpers():
    p = poly_product({(1, 0): 1.0, (0, 1): 1.0}, {(1, 0): 1.0, (0, 1): -1.0})
    assert poly_vector(p, monomials(2, 2)).tolist() == [0, 0, 0, 1, 0, -1]
    with pytest.raises(InputError):
        poly_vector({(3, 0): 1.0}, monomials(2, 2))


def test_motzkin_is_not_sos():
    """Nonnegative (AM-GM) but not a sum of squares: the solver must report infeasible."""
    res = sos_feasible(MOTZKIN, nvars=2)
    assert res.status == "infeasible" and not res.certified
    x = np.random.default_rng(2).normal(size=(10000, 2))
    assert np.all(monomial_values(monomials(2, 6), x) @ poly_vector(MOTZKIN, monomials(2, 6)) >= -1e-12)


def test_motzkin_scs_never_certified():
    res = sos_feasible(MOTZKIN, nvars=2, solver="SCS")
    assert not res.certified


def test_sos_examples():
    r = sos_feasible({(4, 0): 1.0, (2, 2): 2.0, (0, 4): 1.0}, nvars=2)
    assert r.certified and r.min_eig >= -r.eig_tol and r.residual <= r.res_tol
    assert not r.gram.flags.writeable
    assert sos_feasible({(2, 0): 1.0, (1, 1): -2.0, (0, 2): 1.0, (0, 0): 1.0}, nvars=2).certified
    assert sos_feasible({(0, 0): -1.0, (2, 0): -1.0}, nvars=2).status == "infeasible"
    assert sos_feasible({(3, 0): 1.0}, nvars=2).status == "infeasible"  # odd degree
    # Motzkin times (x^2 + y^2 + 1) is SOS (a classical certificate of its nonnegativity)
    mult = poly_product(MOTZKIN, {(2, 0): 1.0, (0, 2): 1.0, (0, 0): 1.0})
    assert sos_feasible(mult, nvars=2).certified


def test_sos_tolerance_failure_is_uncertified():
    r = sos_feasible({(4, 0): 1.0, (2, 2): 2.0, (0, 4): 1.0}, nvars=2, eig_tol=-1.0)
    assert r.status == "uncertified" and r.solver_status == "optimal"


def test_region_of_attraction_of_cubic():
    r"""xdot = -x + x^3: ROA (-1, 1); the SOS level of V = x^2 recovers gamma close to 1."""
    r = lyapunov_level({(2,): 1.0}, {(2,): -2.0, (4,): 2.0}, nvars=1, gamma_max=4.0, gamma_tol=1e-3,
                       eps=1e-3)
    assert 0.99 < r.gamma <= 1.0 < r.gamma_upper + 1e-3
    assert r.gamma_upper - r.gamma <= 1e-3
    # the closed-form solution x(t)^2 = 1 / (1 + (1/x0^2 - 1) e^{2t}) converges inside, blows up outside
    for x0, conv in [(math.sqrt(r.gamma) * 0.999, True), (1.01, False)]:
        t = 10.0
        den = 1 + (1 / x0**2 - 1) * math.exp(2 * t)
        assert (0 < den and 1 / den < 1e-3) == conv


def test_region_of_attraction_2d():
    r"""Decoupled x' = -x + x^3, y' = -y with V = x^2 + y^2: the level is close to 1."""
    V = {(2, 0): 1.0, (0, 2): 1.0}
    Vdot = {(2, 0): -2.0, (4, 0): 2.0, (0, 2): -2.0}
    r = lyapunov_level(V, Vdot, nvars=2, gamma_max=4.0, gamma_tol=1e-2)
    assert 0.95 < r.gamma <= 1.0


def test_solver_comparison_certifies_only_what_the_exact_recheck_confirms():
    """Every solver setting on one small savable-set program: certified => optimal and exactly rechecked.

    SCS at its default accuracy (1e-4) cannot meet the Gram residual tolerance (1e-6), so its
    "optimal" must stay uncertified; at tightened accuracy it agrees with Clarabel's objective.
    """
    from potnav.cell import Cell
    from verify.bench.savable_bench import compare_solvers, format_solver_table

    cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    rows = compare_solvers(cell, U_max=1.0, V_max=1.0, degree=2, n_train=80)
    assert [r["label"] for r in rows] == ["CLARABEL", "SCS", "SCS eps 1e-7"]
    for r in rows:
        assert (r["status"] == "certified") == (r["recheck"] == "confirmed"), r
        assert r["status"] != "certified" or r["solver_status"] == "optimal"
    certified = [r["objective"] for r in rows if r["status"] == "certified"]
    assert rows[0]["status"] == "certified" and len(certified) >= 2
    assert max(certified) - min(certified) <= 1e-5 * max(1.0, abs(certified[0]))
    assert rows[0]["ratio"] == 1.0
    assert format_solver_table([dict(r, program="square") for r in rows]).count("| square |") == 3
