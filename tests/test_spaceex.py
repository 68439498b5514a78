"""SpaceEx SX export (closed form, verify.model.spaceex / verify.model.closed_form) and its reader."""

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from potnav import FreeSpace, deploy
from potnav.errors import FormatError, InputError
from potnav.hybrid import domain_margins
from potnav.policies import velocity_reference
from potnav.speed import CornerSlowdown
from verify.model.automaton import build_automaton, cell_functions
from verify.model.expressions import evaluate_condition, evaluate_expression
from verify.model.closed_form import cell_forms
from verify.model.spaceex import (
    SPACEEX_NS,
    SpaceExModel,
    compare_models,
    parse_spaceex,
    spaceex_refusal,
    to_spaceex,
    write_spaceex,
)

NS = {"sx": SPACEEX_NS}


@pytest.fixture(scope="module")
def ell():
    fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    return deploy(fs, (0.5, 2.5))


@pytest.fixture(scope="module")
def ell_limited(ell):
    A = build_automaton(ell, K=5.0, V_max=1.5, U_max=8.0)
    return A, to_spaceex(A, ell, starts=[[2.5, 0.5]])


def sample_piece(cell, piece, n, rng):
    """States in a cell piece (positions inside, velocities normal)."""
    c, e = np.asarray(cell.diskmap.center), cell.diskmap.epsilon
    if piece == "centre":
        ang, rad = rng.uniform(0, 2 * np.pi, n), e * np.sqrt(rng.uniform(0, 1, n))
        q = c + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
    else:
        q = rng.dirichlet(np.ones(len(cell.vertices)), 4 * n) @ np.asarray(cell.vertices)
        q = q[np.hypot(*(q - c).T) >= e][:n]
    return np.concatenate([q, rng.normal(scale=1.5, size=q.shape)], axis=1)


def test_texts_are_self_contained(ell_limited):
    A, ex = ell_limited
    root = ET.fromstring(ex.xml)
    texts = [el.text for el in root.iter() if el.tag.split("}")[1] in ("flow", "invariant", "guard", "assignment")]
    assert texts and not any(re.search(r"\b(X1|X2|DX\d\d)\(", t) for t in texts)
    for t in texts:
        rest = re.sub(r"sqrt|vx|vy", "", t.replace("'", ""))
        assert set(rest) <= set("0123456789.eE+-*/^() &<>=xy\n"), set(rest) - set("0123456789.eE+-*/^() &<>=xy\n")
        assert " < " not in t and " > " not in t  # non-strict only
    guards = [el.find("sx:guard", NS).text for el in root.iter(f"{{{SPACEEX_NS}}}transition")]
    assert not any(" == " in g for g in guards)  # no measure-zero equalities


@pytest.mark.parametrize("kind", ["unit", "gradient", "speed"])
def test_closed_forms_match_the_field_and_policies(ell, kind):
    """Our evaluator on the printed text against potnav's field, Jacobian and the policies."""
    rng = np.random.default_rng(3)
    for ci, cell in enumerate(ell.cells):
        if kind == "speed":
            cell = cell.with_speed_profile(CornerSlowdown(v_max=1.2, radius=0.4, vertices=cell.vertices[:2]))
        for piece in ("outer", "centre"):
            f = cell_forms(cell, piece=piece, kind=kind, K=5.0, U_max=20.0)
            s = sample_piece(cell, piece, 200, rng)
            q, v = s[:, :2], s[:, 2:]
            X, DX = cell.field_and_jacobian(q, kind=kind)
            u = velocity_reference(X, DX, v, K=5.0)
            d = X - v
            ui = 20.0 * d / np.hypot(*d.T)[:, None]
            DXv = np.einsum("nij,nj->ni", DX, v)
            for texts, want in ((f.X, X), (f.u_nominal, u), (f.u_intermediate, ui), (f.DXv, DXv)):
                got = np.stack([evaluate_expression(t, s) for t in texts], axis=-1)
                err = np.linalg.norm(got - want, axis=-1) / np.linalg.norm(want, axis=-1)
                assert np.max(err) <= 1e-9, (ci, piece, kind, float(np.max(err)))
            n2 = evaluate_expression(f.u_nominal_norm2, s)
            assert np.max(np.abs(n2 - np.sum(u * u, axis=-1)) / np.sum(u * u, axis=-1)) <= 1e-9
            assert np.all(evaluate_condition(f.condition, s))


def test_invariants_and_guards_are_the_automatons(ell, ell_limited):
    """Invariant = cell, piece, domain (potnav's margins) and urgency; guards use the target's field."""
    A, ex = ell_limited
    m = parse_spaceex(ex.xml, ex.cfg)
    rng = np.random.default_rng(4)
    for loc in m.locations:
        mode_id, piece = SpaceExModel.mode_of(loc.name)
        mode = A.mode(mode_id)
        cell = ell.cells[mode.cell]
        s = sample_piece(cell, piece or "outer", 300, rng) if piece else np.concatenate(
            [sample_piece(cell, p, 150, rng) for p in ("outer", "centre")])
        marg = domain_margins(cell, s[:, :2], s[:, 2:], K=A.K, U_max=A.U_max, V_max=A.V_max)
        want = marg[:, mode.rank] >= 0
        if mode.rank < 2:
            want &= marg[:, mode.rank + 1] < 0  # urgency: not yet in the next domain
        got = evaluate_condition(loc.invariant, s)
        assert 20 < want.sum() and np.mean(got == want) >= 0.995, loc.name
        flow_auto = np.stack([evaluate_expression(e, s, functions=cell_functions(cell, kind=A.field_kind))
                              for e in mode.flow], axis=-1)
        flow = np.stack([evaluate_expression(e, s) for e in loc.flow], axis=-1)
        ok = np.all(np.isfinite(flow_auto), axis=-1)
        assert np.max(np.linalg.norm(flow - flow_auto, axis=-1)[ok] / np.linalg.norm(flow_auto, axis=-1)[ok]) <= 1e-9
    outlet = [t for t in m.transitions if t.source.split("_")[0] != t.target.split("_")[0]]
    assert outlet and all("<= 0" in t.guard for t in outlet)
    for t in outlet:  # the guard's domain is the target cell's (its u_nom), not the source's
        tgt = A.mode(SpaceExModel.mode_of(t.target)[0])
        assert tgt.cell == ell.goal_cell


def test_network_initially_forbidden_horizon(ell_limited):
    A, ex = ell_limited
    root = ET.fromstring(ex.xml)
    comps = root.findall("sx:component", NS)
    assert [c.get("id") for c in comps] == ["potnav", "potnav_sys"]
    bind = comps[1].find("sx:bind", NS)
    assert (bind.get("component"), bind.get("as")) == ("potnav", "potnav")
    assert 'system = "potnav_sys"' in ex.cfg
    m = parse_spaceex(ex.xml, ex.cfg)
    assert m.instance == "potnav"
    init = m.setting("initially")
    assert init.startswith("loc(potnav) == c1_") and "x == 2.5 & y == 0.5 & vx == 0.0 & vy == 0.0" in init
    names = {loc.name for loc in m.locations}
    forb = m.setting("forbidden").split(" | ")
    assert forb and all(re.match(r"loc\(potnav\) == (\w+) & ", f).group(1) in names for f in forb)
    assert 2.0 < ex.time_horizon < 60.0 and "worst simulated arrival" in ex.cfg
    assert "urgency" in ex.cfg and "urgency" in comps[0].find("sx:note", NS).text


def test_default_initial_and_dreach_form(ell):
    A = build_automaton(ell, K=5.0)
    ex = to_spaceex(A, ell, forbidden_modes=["c0.goal"], time_horizon=7.0)
    m = parse_spaceex(ex.xml, ex.cfg)
    init = m.setting("initially").split(" | ")
    assert len(init) == len(m.locations) and all("x >= " in p and "vx == 0.0" in p for p in init)
    forbidden = m.setting("forbidden").split(" | ")
    assert {re.match(r"loc\(potnav\) == (\w+)", f).group(1) for f in forbidden} == {"c0_goal"}
    assert "time-horizon = 7.0" in ex.cfg


def test_starts_are_validated(ell):
    A = build_automaton(ell, K=5.0, V_max=1.5, U_max=20.0)
    with pytest.raises(InputError, match="not in a cell"):
        to_spaceex(A, ell, starts=[[2.5, 2.5]])
    with pytest.raises(InputError, match="lies in no domain"):
        to_spaceex(A, ell, starts=[[2.5, 0.5]], start_velocities=[[0.0, -40.0]])
    with pytest.raises(InputError, match="finite"):
        to_spaceex(A, ell, starts=[[np.nan, 0.5]])
    with pytest.raises(InputError, match="scenario"):
        to_spaceex(A, ell, scenario="lgg-fast")
    with pytest.raises(InputError, match="time_horizon"):
        to_spaceex(A, ell, time_horizon=-1.0)
    with pytest.raises(InputError, match="no mode"):
        to_spaceex(A, ell, forbidden_modes=["c9.goal"])


def test_envelope_profile_is_refused(ell):
    from potnav.envelope import EnvelopeSpeed

    cells = tuple(c.with_speed_profile(EnvelopeSpeed.build(c, U_max=20.0, V_max=1.5, seed=1)) for c in ell.cells)
    import dataclasses

    dep = dataclasses.replace(ell, cells=cells)
    A = build_automaton(dep, K=5.0, V_max=1.5, U_max=20.0, field_kind="speed")
    why = spaceex_refusal(A, dep)
    assert why.startswith("cell 0: the speed field with the speed profile EnvelopeSpeed has no closed form")
    with pytest.raises(InputError, match="EnvelopeSpeed has no closed form") as e:
        to_spaceex(A, dep, time_horizon=5.0)
    assert "\n" not in str(e.value)


def test_export_is_deterministic_and_written(tmp_path, ell):
    A = build_automaton(ell, K=5.0, V_max=1.5, U_max=20.0)
    a = to_spaceex(A, ell, time_horizon=5.0)
    b = to_spaceex(A, ell, time_horizon=5.0)
    assert a.xml.encode() == b.xml.encode() and a.cfg.encode() == b.cfg.encode()
    x, c = write_spaceex(A, ell, tmp_path / "m", time_horizon=5.0)
    assert x.read_text() == a.xml and c.read_text() == a.cfg
    assert a.n_locations == 2 * 5 and a.spaceex_analysable is False


def test_compare_models_sees_changes(ell_limited, ell):
    A, ex = ell_limited
    m = parse_spaceex(ex.xml, ex.cfg)
    rng = np.random.default_rng(7)
    first = m.locations[0].name
    states = {first: np.concatenate([sample_piece(ell.cells[0], p, 100, rng) for p in ("outer", "centre")])}
    assert compare_models(m, m, states) == ()
    k = ex.xml.index("8.0*vx", ex.xml.index("<flow>"))
    changed = parse_spaceex(ex.xml[:k] + "8.000001" + ex.xml[k + 3:], ex.cfg)
    assert any("differs" in d for d in compare_models(m, changed, states))
    inv = ex.xml.index(" &gt;= 0", ex.xml.index("<invariant>"))
    assert any("invariant" in d for d in compare_models(m, parse_spaceex(ex.xml[:inv] + " &gt;= 0.5" + ex.xml[inv + 8:],
                                                                        ex.cfg), states))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s[:-30], "not well-formed"),
        (lambda s: s.replace("vx' == vx &amp; vy' == vy</assignment>", "vx' == 0 &amp; vy' == vy</assignment>", 1),
         "assignment must be the identity"),
        (lambda s: s.replace('name="vy" type="real"', 'name="vz" type="real"', 1), "missing real parameter 'vy'"),
        (lambda s: s.replace("x' == vx &amp; y' == vy", "x' == vx", 1), "flow must define"),
        (lambda s: s.replace("sqrt(", "eval(", 1), "unknown function 'eval'"),
        (lambda s: s.replace("x' == vx &amp;", "x' == X1(x, y) &amp;", 1), "calls X1, which SpaceEx does not define"),
        (lambda s: s.replace('source="1"', 'source="99"', 1), "not a location id"),
        (lambda s: s.replace('name="c0_goal"', 'name="c0_goal_centre"', 1), "duplicate or missing"),
    ],
)
def test_reader_rejects_malformed_xml(ell_limited, edit, message):
    _, ex = ell_limited
    bad = edit(ex.xml)
    assert bad != ex.xml
    with pytest.raises(FormatError, match=message) as e:
        parse_spaceex(bad, ex.cfg)
    assert "\n" not in str(e.value)


def test_reader_takes_foreign_forms(ell_limited):
    """Renamed components, no cfg quotes, reordered and omitted identity assignments, other numbers."""
    _, ex = ell_limited
    xml = ex.xml.replace('id="potnav"', 'id="ha"')
    xml = xml.replace('component="potnav" as="potnav"', 'component="ha" as="robot"')
    xml = xml.replace("x' == x &amp; y' == y &amp; vx' == vx &amp; vy' == vy", "vy' == vy &amp; x' == x", 1)
    cfg = ex.cfg.replace('system = "potnav_sys"', "system = potnav_sys")
    cfg = "\n".join(line for line in cfg.splitlines() if not line.startswith("#"))
    m = parse_spaceex(xml, cfg)
    assert (m.component, m.instance, m.meta) == ("ha", "robot", ())
    assert compare_models(m, parse_spaceex(ex.xml, ex.cfg), np.zeros((1, 4)) + [2.5, 0.5, 0.1, 0.0]) == ()
    with pytest.raises(FormatError, match="scenario must be one of"):
        parse_spaceex(ex.xml, ex.cfg.replace('scenario = "supp"', 'scenario = "stc"'))
    with pytest.raises(FormatError, match="expected 'key = value'"):
        parse_spaceex(ex.xml, ex.cfg + "this is not a setting\n")


def test_cells_with_many_face_lines_are_refused_in_one_line():
    import math

    from potnav.cell import Cell
    from verify.model.closed_form import MAX_FACE_LINES, closed_form_refusal

    def ngon(n):
        return [[math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)] for k in range(n)]

    assert closed_form_refusal(Cell.build(ngon(MAX_FACE_LINES), outlet=0), "unit") is None
    why = closed_form_refusal(Cell.build(ngon(MAX_FACE_LINES + 1), outlet=0), "unit")
    assert why == f"{MAX_FACE_LINES + 1} face lines: the closed-form field is written for cells of at most 16"


@pytest.mark.parametrize("limits", [{}, {"V_max": 1.5, "U_max": 20.0}])
def test_exports_carry_no_python_reprs(ell, limits):
    """Issue 14: no ``None``/``True``/``nan``/``array(`` in the XML or cfg (the goal cell and absent limits included)."""
    A = build_automaton(ell, K=5.0, **limits)
    ex = to_spaceex(A, ell, time_horizon=5.0)
    for text in (ex.xml, ex.cfg):
        found = re.findall(r"\b(None|True|False|nan|inf|array)\b", text)
        assert found == [], found
    meta = dict(parse_spaceex(ex.xml, ex.cfg).meta)
    assert meta["goal_cell"] == str(ell.goal_cell)
    assert ("V_max" in meta) == bool(limits) and ("U_max" in meta) == bool(limits)
    if not limits:
        assert "# not set: potnav.V_max, potnav.U_max" in ex.cfg


def test_text_algebra_writes_what_it_means():
    """verify.model.sxtext: signs, precedence and nested forms, evaluated by our parser against floats."""
    from verify.model import sxtext as T

    x, y = T.Text("x"), T.Text("y")
    a, b = T.combine([(-2.5, x), (1.0, y)], -0.75), T.combine([(1.0, T.number(-3.0))])
    cases = [
        (T.mul(b, a, x), lambda x, y: -3.0 * (-2.5 * x + y - 0.75) * x),
        (T.combine([(1.0, T.number(-1.5)), (-1.0, T.mul(b, y))], 2.0), lambda x, y: -1.5 + 3.0 * y + 2.0),
        (T.div(a, T.combine([(1.0, T.power(a, 2))], 4.0)), lambda x, y: (-2.5 * x + y - 0.75) / ((-2.5 * x + y - 0.75) ** 2 + 4)),
        (T.power(T.combine([(-1.0, x)]), 3), lambda x, y: (-x) ** 3),
        (T.sqrt(T.combine([(1.0, T.power(x, 2)), (1.0, T.power(y, 2))])), lambda x, y: (x * x + y * y) ** 0.5),
        (T.poly_text({(0, 0): -1.0, (2, 1): 3.0, (0, 3): -0.5, (1, 0): 1.0}, a, y),
         lambda x, y: -1.0 + 3.0 * (-2.5 * x + y - 0.75) ** 2 * y - 0.5 * y**3 + (-2.5 * x + y - 0.75)),
        (T.horner({0: T.number(-2.0), 3: x}, a), lambda x, y: -2.0 + x * (-2.5 * x + y - 0.75) ** 3),
    ]
    rng = np.random.default_rng(5)
    s = np.concatenate([rng.normal(size=(50, 2)), np.zeros((50, 2))], axis=1)
    for text, want in cases:
        assert "--" not in text.text and "+ -" not in text.text and "*-" not in text.text, text.text
        got = evaluate_expression(text.text, s)
        assert np.allclose(got, want(s[:, 0], s[:, 1]), rtol=1e-13, atol=1e-13), text.text
