"""Mutation tests: deliberately broken constructions must come out FALSIFIED, and the
``potnav fuzz`` command (reports, determinism, exit codes)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, Verbosity, find, given, settings
from hypothesis import strategies as st

from potnav.errors import InputError
from potnav.policies import velocity_reference
from verify.lemmas import fuzz_cli
from verify.lemmas.fuzz import cell_length, cells, exit_position_params, place_point
from verify.lemmas.cases import Case
from verify.lemmas.claims import CLAIMS, targeted_case_strategy, case_strategy
from verify.lemmas.construction import MUTANTS, PAPER
from verify.lemmas.predicates import check_lemma_3_3_K
from verify.lemmas.runner import run_claim

SLIVER = ((-0.4999999999999998, 0.017320508075688773), (-0.5000000137034909, 1.7349869889913858e-18),
          (-0.5000000000000004, -0.01732050807568877), (0.25000000685174517, -0.008660847416401518),
          (1.0, -4.898587196589413e-18), (0.2500000068517455, 0.008660847416401517))


@pytest.mark.slow
def test_no_feedforward_falsifies_lemma_3_2():
    rep = run_claim("lemma-3.2", examples=6, seed=0, construction=MUTANTS["no-feedforward"], shrink=False)
    assert rep.falsified
    r = rep.result.numbers
    assert abs(r["worst_error"] - r["expected_error"]) > 1e-3 * r["expected_error"]


def test_wrong_outlet_angle_falsifies_orthogonality():
    rep = run_claim("boundary-orthogonal", examples=40, seed=0, construction=MUTANTS["wrong-outlet-angle"],
                    shrink_calls=20)
    assert rep.falsified
    assert rep.result.numbers["error"] > 1.0  # X points the wrong way through a face


def test_folded_phi_falsifies_diffeomorphism():
    rep = run_claim("phi-diffeomorphism", examples=40, seed=0, construction=MUTANTS["folded-phi"], shrink_calls=20)
    assert rep.falsified
    n = rep.result.numbers
    assert n["min_ray_increment"] < 0 or n["det_Dphi"] <= 0


def test_gain_below_a_working_one_falsifies_lemma_3_3_K():
    base = Case(vertices=SLIVER, outlet=0, point=("interior", 0, 0.0, 0.0, -6.0), velocity=(0.5, 0.3), k=200.0)
    good = check_lemma_3_3_K(base, max_steps=1000)
    assert good.valid and good.holds
    bad = check_lemma_3_3_K(dataclasses.replace(base, k=0.01), max_steps=1000)
    assert bad.valid and not bad.holds and bad.numbers["max_increase"] > 0.1
    # and the fuzzer finds a failure when every drawn gain is tiny
    tiny = dataclasses.replace(
        CLAIMS["lemma-3.3-K"],
        strategy=lambda pool: case_strategy(pool, point=st.just(("interior", 0, 0.3, 0.3, -1.0)),
                                            velocity=st.tuples(st.just(0.5), st.floats(0.2, 1.2)),
                                            gain=st.just(0.01)))
    rep = run_claim(tiny, examples=10, seed=0, shrink=False)
    assert rep.falsified


def test_paper_error_rate_matches_eq_3():
    """The (q, e) coordinates of the integrator: e' = u - DX qdot = -K e for eq. 3."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        X, DX, v = rng.normal(size=2), rng.normal(size=(2, 2)), rng.normal(size=2)
        u = velocity_reference(X, DX, v, K=3.0)
        np.testing.assert_allclose(PAPER.error_rate(X, DX, v - X, K=3.0), u - DX @ v, atol=1e-12)
        np.testing.assert_allclose(MUTANTS["no-feedforward"].error_rate(X, DX, v - X, K=3.0),
                                   3.0 * (X - v) - DX @ v, atol=1e-12)


def _args(*argv):
    import argparse

    p = argparse.ArgumentParser(prog="potnav")
    sub = p.add_subparsers(dest="command")
    fuzz_cli.add_parser(sub)
    return p.parse_args(["fuzz", *argv])


@pytest.mark.slow
def test_cli_reports_deterministic(tmp_path, capsys):
    # ~3% of random cells violate the intervals: 400 examples miss them with probability ~1e-6
    argv = ["--lemma", "alpha-intervals", "--lemma", "harmonic", "--examples", "400", "--seed", "3", "--quiet"]
    assert fuzz_cli.run(_args(*argv, "--out", str(tmp_path / "a"))) == 1  # alpha-intervals falsified
    out = capsys.readouterr().out
    assert "alpha-intervals: FALSIFIED" in out and "harmonic: no counterexample in 400 examples" in out
    assert fuzz_cli.run(_args(*argv, "--out", str(tmp_path / "b"))) == 1
    for name in ("fuzz.json", "fuzz.md", "fuzz-alpha-intervals.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    data = json.loads((tmp_path / "a" / "fuzz.json").read_text())
    e = {c["id"]: c for c in data["claims"]}
    a0, a1 = e["alpha-intervals"]["numbers"]["alpha0"], e["alpha-intervals"]["numbers"]["alpha1"]
    assert not (-math.pi < a0 < -math.pi / 2 and math.pi / 2 < a1 < math.pi)
    assert e["harmonic"]["falsified"] is False


def test_cli_expected_variant_exit_0_and_bad_input(capsys):
    assert fuzz_cli.run(_args("--lemma", "no-critical-point", "--examples", "5", "--quiet")) == 0
    assert fuzz_cli.run(_args("--lemma", "nope", "--quiet")) == 2
    assert fuzz_cli.run(_args("--mutant", "nope", "--quiet")) == 2
    assert "unknown" in capsys.readouterr().err


def test_cli_cell_from_map(tmp_path, capsys):
    m = tmp_path / "room.txt"
    m.write_text("0 0\n4 0\n4 1\n2 1\n2 3\n0 3\n")
    assert fuzz_cli.run(_args("--lemma", "boundary-orthogonal", "--examples", "15", "--cell-from", str(m),
                              "--quiet")) == 0
    assert fuzz_cli.run(_args("--cell-from", str(tmp_path / "missing.txt"), "--quiet")) == 2


# ----------------------------------------------------------------------------- targeted search, determinism
@given(v=cells(max_vertices=8), o=st.integers(0, 100), p=exit_position_params())
@settings(suppress_health_check=[HealthCheck.too_slow])
def test_exit_points_lie_inside_near_an_exit_vertex(v, o, p):
    """Exit-targeted points are strictly inside, within 0.1 L (+ the offset) of the chosen exit
    vertex and, for ``exit_inlet``, within 0.1 L of the inlet face next to it."""
    o = o % len(v)
    q = place_point(v, p, outlet=o)
    e = np.roll(v, -1, axis=0) - v
    n_in = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(*e.T)[:, None]
    d = np.einsum("fk,fk->f", q - v, n_in)
    L = cell_length(v)
    assert np.all(d > -1e-12 * L)
    V = v[(o + p[1]) % len(v)]
    rho = float(np.hypot(*(q - V)))
    assert rho <= 0.15 * L
    if p[0] == "exit_inlet":
        face = (o - 1) % len(v) if p[1] == 0 else (o + 1) % len(v)
        assert d[face] <= 0.1 * L * (1 + 1e-9)


def test_exit_points_shrink_to_the_exit_vertex():
    """Hypothesis's simplest targeted start is 1e-6 L from the exit vertex and its inlet face."""
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    p = find(targeted_case_strategy(), lambda p: p[0].startswith("exit"), settings=settings(database=None))
    assert p[0] == "exit_inlet" and p[2:4] == (0.0, 0.0)
    q = place_point(sq, p, outlet=2)
    np.testing.assert_allclose(q, [1.0 - 1e-6, 1.0 - 1e-6], rtol=0, atol=1e-15)
    with pytest.raises(InputError):
        place_point(sq, p)


def _same(a, b):
    assert (a.falsified, a.examples, a.inconclusive, a.counterexample) == \
        (b.falsified, b.examples, b.inconclusive, b.counterexample)
    assert (a.result is None) == (b.result is None)
    if a.result is not None:
        assert json.dumps(a.result.numbers, sort_keys=True) == json.dumps(b.result.numbers, sort_keys=True)


@pytest.fixture
def restore_profile():
    yield
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def test_run_claim_ignores_the_loaded_profile(restore_profile):
    settings.register_profile("fuzz-test-a", max_examples=5, derandomize=True, deadline=None,
                              verbosity=Verbosity.quiet, phases=[Phase.generate])
    settings.register_profile("fuzz-test-b", max_examples=1000, derandomize=False, deadline=1.0,
                              verbosity=Verbosity.verbose, stateful_step_count=3, print_blob=True)
    reps = []
    for name in ("fuzz-test-a", "fuzz-test-b"):
        settings.load_profile(name)
        reps.append(run_claim("alpha-intervals", examples=400, seed=3, shrink_calls=10))
    _same(*reps)
    assert reps[0].falsified and reps[0].examples < 400


@pytest.mark.slow
def test_cli_json_equals_run_claim_in_another_process(tmp_path):
    """The ``potnav`` script (a fresh process with other modules imported) and run_claim
    inside pytest (ci profile, every test module imported) give the same report."""
    exe = Path(sys.executable).parent / "potnav"
    argv = [str(exe), "fuzz", "--lemma", "alpha-intervals", "--lemma", "no-critical-point", "--examples", "200",
            "--seed", "3", "--shrink-calls", "10", "--out", str(tmp_path), "--quiet"]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    data = {e["id"]: e for e in json.loads((tmp_path / "fuzz.json").read_text())["claims"]}
    assert data["alpha-intervals"]["falsified"] and not data["no-critical-point"]["falsified"]
    for cid in ("alpha-intervals", "no-critical-point"):
        rep = run_claim(cid, examples=200, seed=3, shrink_calls=10)
        e = data[cid]
        assert (e["falsified"], e["examples"], e["inconclusive"]) == (rep.falsified, rep.examples, rep.inconclusive)
        assert e["counterexample"] == json.loads(json.dumps(rep.counterexample))
        assert e["numbers"] == (None if rep.result is None else json.loads(json.dumps(rep.result.numbers)))


def test_hypothesis_hook_is_available():
    """The private names of verify.lemmas.hypothesis_hook exist in the installed Hypothesis.

    Fails on a Hypothesis that renamed or dropped them: the fuzz searches would then draw
    differently in the test suite and the CLI (see the module's docstring).
    """
    import hypothesis
    from hypothesis.internal.conjecture import providers

    from verify.lemmas.hypothesis_hook import PRIVATE_NAMES, TESTED_VERSIONS, hook_available

    missing = [n for n in PRIVATE_NAMES if not hasattr(providers, n)]
    assert not missing, f"Hypothesis {hypothesis.__version__} lacks {missing} (hook tested with {TESTED_VERSIONS})"
    assert hook_available()
