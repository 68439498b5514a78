"""The hybrid automaton of a deployment (MATH §5) and its JSON export (verify.model.automaton)."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from potnav import deploy
from potnav.errors import FormatError, InputError
from potnav.examples import maze
from potnav.policies import NominalPolicy
from verify.model.automaton import Linear, build_automaton, cell_functions, linear_from_text
from verify.model.automaton_json import AUTOMATON_SCHEMA
from verify.model.automaton_json import automaton_from_json, automaton_to_json, schema_json, write_schema
from verify.model.expressions import evaluate_condition, evaluate_expression, parse_condition
from verify.model.schema import validate

K, V, U = 20.0, 1.0, 2.0


@pytest.fixture(scope="module")
def dep():
    ex = maze()
    return deploy(ex.free_space, ex.goal)


@pytest.fixture(scope="module")
def limited(dep):
    return build_automaton(dep, K=K, V_max=V, U_max=U)


@pytest.fixture(scope="module")
def free(dep):
    return build_automaton(dep, K=K)


def _states(rng, cell, m, *, speed=2.0):
    """Random states ``(m, 4)`` with positions in the cell (rejection) and velocities in a disk."""
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    q = rng.uniform(lo, hi, size=(20 * m, 2))
    q = q[cell.contains(q)][:m]
    v = rng.uniform(-speed, speed, size=(len(q), 2))
    return np.concatenate([q, v], axis=1)


# ------------------------------------------------------------------ structure
def test_mode_counts_per_cell(dep, limited, free):
    N = len(dep.cells)
    assert limited.n_cells == free.n_cells == N
    for i in range(N):
        top = "goal" if i == dep.goal_cell else "nominal"
        assert [m.policy for m in limited.modes_of(i)] == ["save", "intermediate", top]
        assert [m.policy for m in free.modes_of(i)] == [top]
        assert [m.id for m in limited.modes_of(i)] == [f"c{i}.save", f"c{i}.intermediate", f"c{i}.{top}"]
    assert len(limited.modes) == 3 * N and len(free.modes) == N
    assert sum(m.policy == "goal" for m in limited.modes) == 1


def test_ranks_increase_up_the_chain(dep, limited, free):
    for i in range(len(dep.cells)):
        ranks = {m.policy: m.rank for m in limited.modes_of(i)}
        top = "goal" if i == dep.goal_cell else "nominal"
        assert ranks["save"] < ranks["intermediate"] < ranks[top]
        assert sorted(ranks.values()) == [0, 1, 2]
        assert [m.rank for m in free.modes_of(i)] == [0]


def test_flow_classes_say_nonlinear(limited):
    for m in limited.modes:
        assert m.flow[:2] == ("vx", "vy")
        assert m.flow_class == ("algebraic" if m.policy == "save" else "transcendental")
        assert "spaceex-supp" not in m.analyses and "simulation" in m.analyses
    assert limited.analyses == ("interval", "simulation")


def test_every_guard_leads_to_an_existing_mode(dep, limited, free):
    for A in (limited, free):
        ids = {m.id for m in A.modes}
        assert A.transitions
        for t in A.transitions:
            assert t.source in ids and t.target in ids
            assert t.reset == "identity"
            src, dst = A.mode(t.source), A.mode(t.target)
            if t.kind == "outlet":
                assert dst.cell == dep.successor[src.cell]
            else:
                assert dst.cell == src.cell and dst.rank > src.rank
                assert t.guard == ()
                assert t.guard_domain == dst.domain


def test_transition_counts_and_priority_order(dep, limited, free):
    N = len(dep.cells)
    out = [t for t in limited.transitions if t.kind == "outlet"]
    sw = [t for t in limited.transitions if t.kind == "switch"]
    assert len(out) == 9 * (N - 1)  # 3 source modes x 3 target modes per outlet
    assert len(sw) == 3 * N  # save->inter, save->nominal, inter->nominal
    assert len(free.transitions) == N - 1
    for m in limited.modes:
        ts = limited.transitions_from(m.id)
        outs = [limited.mode(t.target).rank for t in ts if t.kind == "outlet"]
        ups = [limited.mode(t.target).rank for t in ts if t.kind == "switch"]
        assert outs == sorted(outs, reverse=True)  # highest target mode first
        assert ups == sorted(ups, reverse=True)
        assert ups == list(range(2, m.rank, -1))
    assert limited.transitions_from(f"c{dep.goal_cell}.goal") == ()


def test_invariant_is_the_cell_closure(dep, limited):
    rng = np.random.default_rng(0)
    for i, cell in enumerate(dep.cells):
        m = limited.modes_of(i)[-1]
        lo, hi = cell.vertices.min(axis=0) - 0.5, cell.vertices.max(axis=0) + 0.5
        q = rng.uniform(lo, hi, size=(400, 2))
        s = np.concatenate([q, np.zeros_like(q)], axis=1)
        inv = np.all([c.holds(s) for c in m.invariant], axis=0)
        assert np.array_equal(inv, cell.contains(q))


# ------------------------------------------------------------------ outlet guards
def test_outlet_guard_segment_is_the_deployment_outlet(dep, limited):
    for i in range(len(dep.cells)):
        if i == dep.goal_cell:
            continue
        seg = dep.outlet_segment(i)
        for t in limited.transitions_from(f"c{i}.nominal"):
            if t.kind == "outlet":
                np.testing.assert_allclose(t.segment(), seg, atol=1e-12)
                s = np.concatenate([seg, np.zeros((2, 2))], axis=1)
                assert all(c.holds(s, tol=1e-9).all() for c in t.guard if c.coeffs[2:] == (0.0, 0.0))


def test_outlet_guard_position_bounds(dep, free):
    """Points on the outlet line but beyond the segment's ends fail the guard."""
    for t in free.transitions:
        a, b = t.segment()
        for p, ok in ((0.5 * (a + b), True), (a + 0.1 * (a - b), False), (b + 0.1 * (b - a), False)):
            s = np.r_[p, 0.0, 0.0]
            pos = [c for c in t.guard if c.coeffs[2:] == (0.0, 0.0)]
            assert bool(np.all([c.holds(s, tol=1e-9) for c in pos])) is ok


def test_outward_velocity_condition_on_samples(dep, free):
    rng = np.random.default_rng(1)
    n_leave = n_enter = 0
    for t in free.transitions:
        cell = dep.cells[free.mode(t.source).cell]
        a, b = t.segment()
        lam = rng.uniform(0.05, 0.95, size=200)
        q = a + lam[:, None] * (b - a)
        v = rng.normal(size=(200, 2))
        tangent = (b - a) / np.linalg.norm(b - a)
        normal_part = np.abs(v @ np.array([-tangent[1], tangent[0]]))
        keep = normal_part > 0.05  # avoid grazing velocities
        q, v = q[keep], v[keep]
        leaving = ~cell.contains(q + 1e-6 * v)
        s = np.concatenate([q, v], axis=1)
        guard = t.holds(s, tol=1e-9)
        assert np.array_equal(guard, leaving)
        n_leave += int(leaving.sum())
        n_enter += int((~leaving).sum())
    assert n_leave > 100 and n_enter > 100


def test_outlet_targets_the_target_cell_modes_with_their_domains(dep, limited):
    for i in range(len(dep.cells)):
        if i == dep.goal_cell:
            continue
        j = dep.successor[i]
        outs = [t for t in limited.transitions_from(f"c{i}.save") if t.kind == "outlet"]
        assert [t.target for t in outs] == [m.id for m in reversed(limited.modes_of(j))]
        assert [t.guard_domain for t in outs] == [m.domain for m in reversed(limited.modes_of(j))]


# ------------------------------------------------------------------ domains and flows
def test_save_domain_is_the_braking_savable_set(dep, limited):
    rng = np.random.default_rng(2)
    for i, cell in enumerate(dep.cells):
        s = _states(rng, cell, 300)
        q, v = s[:, :2], s[:, 2:]
        stop = q + v * np.linalg.norm(v, axis=1, keepdims=True) / (2 * U)
        d = stop @ cell.normals.T - cell.offsets
        faces = [f for f in range(len(cell.vertices)) if f != cell.outlet]
        lines = sorted({int(cell.face_line[f]) for f in faces})
        expected = np.all(d[:, lines] >= 0, axis=1)
        got = evaluate_condition(limited.mode(f"c{i}.save").domain, s)
        assert np.array_equal(got, expected)
        assert 0 < expected.sum() < len(expected)


def test_domains_nest(dep, limited):
    rng = np.random.default_rng(3)
    for i, cell in enumerate(dep.cells):
        fns = cell_functions(cell, kind=limited.field_kind)
        s = _states(rng, cell, 300, speed=1.2)
        save, inter, top = (evaluate_condition(m.domain, s, functions=fns) for m in limited.modes_of(i))
        assert np.all(~top | inter) and np.all(~inter | save)
        assert inter.sum() < save.sum() or save.sum() == 0


def test_flows_match_the_policies(dep, limited):
    rng = np.random.default_rng(4)
    for i, cell in enumerate(dep.cells):
        fns = cell_functions(cell, kind="unit")
        s = _states(rng, cell, 50)
        save, inter, top = limited.modes_of(i)
        nom = NominalPolicy(K=K, kind="unit").rhs(cell, s)
        got = np.stack([evaluate_expression(e, s, functions=fns) for e in top.flow], axis=-1)
        np.testing.assert_allclose(got, nom, rtol=1e-12, atol=1e-12)
        v = s[:, 2:]
        brake = -U * v / np.linalg.norm(v, axis=1, keepdims=True)
        got = np.stack([evaluate_expression(e, s) for e in save.flow[2:]], axis=-1)
        np.testing.assert_allclose(got, brake, rtol=1e-14)
        X = cell.field(s[:, :2], kind="unit")
        acc = U * (X - v) / np.linalg.norm(X - v, axis=1, keepdims=True)
        got = np.stack([evaluate_expression(e, s, functions=fns) for e in inter.flow[2:]], axis=-1)
        np.testing.assert_allclose(got, acc, rtol=1e-12, atol=1e-12)
        nominal_ok = np.linalg.norm(nom[:, 2:], axis=1) <= U
        inter_ok = evaluate_condition(inter.domain, s)
        assert np.array_equal(evaluate_condition(top.domain, s, functions=fns), nominal_ok & inter_ok)


def test_no_limits_means_true_domains(free):
    assert all(m.domain == "true" for m in free.modes)
    assert all(t.guard_domain == "true" for t in free.transitions)
    assert free.V_max is None and free.U_max is None


def test_build_rejects_bad_input(dep):
    with pytest.raises(InputError, match="K must be"):
        build_automaton(dep, K=-1.0)
    with pytest.raises(InputError, match="together"):
        build_automaton(dep, K=1.0, U_max=2.0)
    with pytest.raises(InputError, match="V_max must be"):
        build_automaton(dep, K=1.0, V_max=float("inf"), U_max=1.0)
    with pytest.raises(InputError, match="field_kind"):
        build_automaton(dep, K=1.0, field_kind="curl")
    with pytest.raises(InputError, match="V_b"):
        build_automaton(dep, K=1.0, V_b=2.5)
    with pytest.raises(InputError, match="identifier"):
        build_automaton(dep, K=1.0, name="my model")
    assert build_automaton(dep, K=1.0, V_b=1.0).V_b == 1.0


def test_build_is_keyword_only(dep):
    with pytest.raises(TypeError):
        build_automaton(dep, 20.0)


# ------------------------------------------------------------------ JSON
def test_json_round_trip(limited, free):
    for A in (limited, free):
        text = automaton_to_json(A)
        B = automaton_from_json(text)
        assert B == A
        assert automaton_to_json(B) == text


def test_json_is_byte_identical_across_builds(dep):
    a = automaton_to_json(build_automaton(dep, K=K, V_max=V, U_max=U))
    b = automaton_to_json(build_automaton(dep, K=K, V_max=V, U_max=U))
    assert a.encode() == b.encode()
    assert a.endswith("\n")
    assert json.loads(a)["K"] == K


def test_json_document_matches_schema(limited):
    doc = json.loads(automaton_to_json(limited))
    validate(doc, AUTOMATON_SCHEMA)
    assert set(doc) == set(AUTOMATON_SCHEMA["required"])
    assert doc["modes"][0]["invariant"][0]["rel"] == ">="


def _doc(A):
    return json.loads(automaton_to_json(A))


def _load(doc):
    return automaton_from_json(json.dumps(doc))


def _one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def _rejection(A, edit) -> str:
    """The one-line FormatError message for the document of ``A`` after ``edit(doc)``."""
    doc = _doc(A)
    edit(doc)
    with pytest.raises(FormatError) as e:
        _load(doc)
    return _one_line(e)


def test_schema_rejects_missing_key(free):
    msg = _rejection(free, lambda d: d["modes"][1].pop("flow"))
    assert msg == "automaton.json: $.modes[1]: missing required key 'flow'"


def test_schema_rejects_wrong_type(free):
    msg = _rejection(free, lambda d: d["modes"][0].update(rank="0"))
    assert msg == "automaton.json: $.modes[0].rank: expected integer, got string"
    msg = _rejection(free, lambda d: d.update(goal=[1.0, True]))
    assert msg == "automaton.json: $.goal[1]: expected number, got boolean"


def test_schema_rejects_negative_gain(free):
    assert _rejection(free, lambda d: d.update(K=-1.0)) == "automaton.json: $.K: -1.0 is not > 0"


def test_schema_rejects_bad_mode_reference(free):
    msg = _rejection(free, lambda d: d["transitions"][0].update(target="c99.nominal"))
    assert msg == "automaton.json: transitions[0]: target 'c99.nominal' is not a mode"
    msg = _rejection(free, lambda d: d["transitions"][0].update(source="cell3"))
    assert msg.startswith("automaton.json: $.transitions[0].source: 'cell3' does not match")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(extra=1), "unexpected key 'extra'"),
        (lambda d: d.update(version=2), r"\$\.version: must be 1"),
        (lambda d: d.update(field_kind="curl"), r"\$\.field_kind: 'curl' is not one of"),
        (lambda d: d["modes"][0]["invariant"][0].update(rel="=<"), r"rel: '=<' is not one of"),
        (lambda d: d["modes"][0]["invariant"][0].update(coeffs=[1.0, 2.0]), "at least 4 items"),
        (lambda d: d["modes"][0].update(domain="x >= eval(1)"), "unknown function 'eval'"),
        (lambda d: d["modes"][0]["flow"].__setitem__(2, "__import__('os')"), "unexpected character"),
        (lambda d: d["modes"][0].update(id="c0.save"), "does not match cell 0 and policy"),
        (lambda d: d.update(goal_cell=99), "goal_cell 99 is not a cell index"),
        (lambda d: d["modes"].append(dict(d["modes"][0])), "duplicate mode id"),
        (lambda d: d.update(V_max=1.0), "both be numbers or both be null"),
        (lambda d: d["transitions"][0].update(reset="zero"), r"reset: must be 'identity'"),
    ],
)
def test_loader_rejects_malformed_documents(free, edit, message):
    doc = _doc(free)
    edit(doc)
    with pytest.raises(FormatError, match=message) as e:
        _load(doc)
    _one_line(e)


def test_loader_rejects_non_json():
    with pytest.raises(FormatError, match="automaton.json: not valid JSON"):
        automaton_from_json("{modes: [")
    with pytest.raises(FormatError, match=r"\$: expected object, got array"):
        automaton_from_json("[]")


def test_schema_text_and_file(tmp_path):
    p = write_schema(tmp_path / "automaton.schema.json")
    doc = json.loads(p.read_text())
    assert doc == json.loads(json.dumps(AUTOMATON_SCHEMA))
    assert doc["$schema"].endswith("2020-12/schema")
    assert schema_json() == p.read_text()


# ------------------------------------------------------------------ grammar
_coef = st.one_of(st.just(0.0), st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False))


@given(st.tuples(_coef, _coef, _coef, _coef), _coef, st.sampled_from([">=", ">", "==", "<=", "<"]))
def test_linear_text_round_trips_exactly(coeffs, const, rel):
    c = Linear(coeffs, const, rel)
    back = linear_from_text(c.text())
    assert back == c
    assert back.coeffs == c.coeffs and back.const == c.const


def test_nonlinear_conjuncts_are_not_linear():
    for text in ("vx^2 <= 1.0", "sqrt(vx^2 + vy^2)*(1.0*vx) >= 0", "x*y >= 0", "X1(x, y) - vx <= 1.0"):
        assert linear_from_text(text) is None
    assert linear_from_text("2.0*x - 1.0 >= 3.0*y").coeffs == (2.0, -3.0, 0.0, 0.0)


def test_grammar_rejects_text_outside_it():
    for bad in ("x >= ", "x >= 0 &", "foo(x) >= 0", "x >= 0 | y >= 0", "x ** 2 >= 0", "X1(x) >= 0"):
        with pytest.raises(FormatError):
            parse_condition(bad)


def test_evaluate_precedence():
    s = np.array([2.0, 3.0, 0.0, 0.0])
    assert float(evaluate_expression("-x^2", s)) == -4.0
    assert float(evaluate_expression("x^3^0", s)) == 2.0  # right associative
    assert float(evaluate_expression("1.0 - x - y", s)) == -4.0
    assert float(evaluate_expression("y/x*2.0", s)) == 3.0
    with pytest.raises(InputError, match="functions="):
        evaluate_expression("X1(x, y)", s)
