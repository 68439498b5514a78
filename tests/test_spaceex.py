"""SpaceEx SX export and its parser (verify.spaceex)."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from helpers import DATA
from potnav import FreeSpace, deploy
from potnav.errors import FormatError, InputError
from potnav.examples import maze
from verify.automaton import build_automaton
from verify.spaceex import SPACEEX_NS, parse_spaceex, to_spaceex, write_spaceex

NS = {"sx": SPACEEX_NS}


@pytest.fixture(scope="module")
def maze_dep():
    ex = maze()
    return deploy(ex.free_space, ex.goal)


@pytest.fixture(scope="module")
def arena_dep():
    fs = FreeSpace.from_mesh(DATA / "arena.mesh")
    goal = (24.5, 24.5)
    assert bool(fs.contains(goal))
    return deploy(fs, goal)


@pytest.fixture(scope="module")
def maze_limited(maze_dep):
    return build_automaton(maze_dep, K=20.0, V_max=1.0, U_max=2.0)


@pytest.mark.parametrize("limits", [{}, {"V_max": 1.0, "U_max": 2.0}])
def test_maze_round_trip(maze_dep, limits):
    A = build_automaton(maze_dep, K=20.0, **limits)
    ex = to_spaceex(A)
    B = parse_spaceex(ex.xml, ex.cfg)
    assert B == A
    assert to_spaceex(B) == ex


@pytest.mark.parametrize("limits", [{}, {"V_max": 2.0, "U_max": 3.0}])
def test_arena_round_trip(arena_dep, limits):
    A = build_automaton(arena_dep, K=10.0, field_kind="speed", name="arena", **limits)
    ex = to_spaceex(A)
    assert parse_spaceex(ex.xml, ex.cfg) == A
    assert len(A.modes) == len(arena_dep.cells) * (3 if limits else 1)


def test_repeated_exports_are_byte_identical(maze_dep):
    a = to_spaceex(build_automaton(maze_dep, K=20.0, V_max=1.0, U_max=2.0))
    b = to_spaceex(build_automaton(maze_dep, K=20.0, V_max=1.0, U_max=2.0))
    assert a.xml.encode() == b.xml.encode() and a.cfg.encode() == b.cfg.encode()


def test_xml_structure(maze_limited):
    A = maze_limited
    root = ET.fromstring(to_spaceex(A).xml)
    assert root.tag == f"{{{SPACEEX_NS}}}sspaceex"
    comps = root.findall("sx:component", NS)
    assert [c.get("id") for c in comps] == ["potnav"]
    params = comps[0].findall("sx:param", NS)
    real = [p for p in params if p.get("type") == "real"]
    assert [p.get("name") for p in real] == ["x", "y", "vx", "vy"]
    for p in real:
        assert (p.get("local"), p.get("d1"), p.get("d2"), p.get("dynamics")) == ("false", "1", "1", "any")
    labels = {p.get("name") for p in params if p.get("type") == "label"}
    assert labels == {t.label for t in A.transitions}
    locs = comps[0].findall("sx:location", NS)
    assert [loc.get("name") for loc in locs] == [m.id.replace(".", "_") for m in A.modes]
    assert [loc.get("id") for loc in locs] == [str(k) for k in range(1, len(A.modes) + 1)]
    flow = locs[0].find("sx:flow", NS).text
    assert flow.startswith("x' == vx & y' == vy & vx' == ")
    trans = comps[0].findall("sx:transition", NS)
    assert len(trans) == len(A.transitions)
    by_id = {loc.get("id"): loc.get("name") for loc in locs}
    for el, t in zip(trans, A.transitions):
        assert by_id[el.get("source")] == t.source.replace(".", "_")
        assert by_id[el.get("target")] == t.target.replace(".", "_")
        assert el.find("sx:label", NS).text == t.label
        assert el.find("sx:assignment", NS).text == "x' == x & y' == y & vx' == vx & vy' == vy"
    outlet = next(el for el, t in zip(trans, A.transitions) if t.kind == "outlet")
    assert " == 0 & " in outlet.find("sx:guard", NS).text and " < 0" in outlet.find("sx:guard", NS).text


def test_cfg_says_flows_are_not_analysable(maze_limited):
    ex = to_spaceex(maze_limited)
    assert ex.spaceex_analysable is False
    assert ex.flow_classes == ("algebraic", "transcendental")
    assert ex.analyses == ("interval", "simulation")
    assert "not analysable by SpaceEx LGG/supp" in ex.cfg
    assert 'system = "potnav"' in ex.cfg and 'scenario = "supp"' in ex.cfg
    assert "# potnav.K = 20.0" in ex.cfg
    ph = to_spaceex(maze_limited, scenario="phaver", initially="loc(potnav) == c0_save & vx == 0")
    assert 'scenario = "phaver"' in ph.cfg and "loc(potnav) == c0_save" in ph.cfg
    assert parse_spaceex(ph.xml, ph.cfg) == maze_limited


def test_export_rejects_bad_options(maze_limited):
    with pytest.raises(InputError, match="scenario"):
        to_spaceex(maze_limited, scenario="lgg-fast")
    with pytest.raises(InputError, match="time_horizon"):
        to_spaceex(maze_limited, time_horizon=-1.0)
    with pytest.raises(InputError, match="quotes"):
        to_spaceex(maze_limited, forbidden='x >= "1"')


def test_write_files(tmp_path, maze_limited):
    x, c = write_spaceex(maze_limited, tmp_path / "maze")
    assert x.name == "maze.xml" and c.name == "maze.cfg"
    assert parse_spaceex(x.read_text(), c.read_text()) == maze_limited


def test_parser_sees_changed_numbers(maze_limited):
    """A mutated guard or flow parses to a different automaton (the round trip is not vacuous)."""
    ex = to_spaceex(maze_limited)
    t = next(t for t in maze_limited.transitions if t.kind == "outlet")
    old = t.guard[0].text()
    new = old.replace(" == 0", " == 1.0e-3")
    assert ex.xml.count(old) >= 1
    changed = parse_spaceex(ex.xml.replace(old, new, 1), ex.cfg)
    assert changed != maze_limited
    changed = parse_spaceex(ex.xml.replace("20.0*(X1", "21.0*(X1", 1), ex.cfg)
    assert changed != maze_limited
    changed = parse_spaceex(ex.xml, ex.cfg.replace("potnav.K = 20.0", "potnav.K = 21.0"))
    assert changed.K == 21.0


@pytest.mark.parametrize(
    ("xml_edit", "message"),
    [
        (lambda s: s[:-30], "not well-formed"),
        (lambda s: s.replace('name="c0_save"', 'name="zero"'), "is not a mode"),
        (lambda s: s.replace("vx' == vx &amp; vy' == vy</assignment>", "vx' == 0 &amp; vy' == vy</assignment>", 1),
         "assignment must be the identity"),
        (lambda s: s.replace("<label>c0_save__c0_nominal</label>", "<label>go</label>"), "label 'go' should be"),
        (lambda s: s.replace('<component id="potnav">', '<component id="other">'), "expected one component"),
        (lambda s: s.replace('name="vy" type="real"', 'name="vz" type="real"'), "missing real parameter 'vy'"),
        (lambda s: s.replace("x' == vx &amp; y' == vy", "x' == vx", 1), "flow must define"),
        (lambda s: s.replace("sqrt(vx^2", "eval(vx^2", 1), "unknown function 'eval'"),
        (lambda s: s.replace('source="1" target="3"', 'source="1" target="99"'), "not a location id"),
        (lambda s: s.replace('target="3"', 'target="1"', 1), "label 'c0_save__c0_nominal' should be"),
        (lambda s: s.replace('target="3"', 'target="1"', 1).replace("c0_save__c0_nominal", "c0_save__c0_save"),
         "does not go up the order"),
        (lambda s: s.replace('<param name="c0_save__c0_nominal" type="label" local="false" />', ""),
         "is not declared"),
    ],
)
def test_parser_rejects_malformed_xml(maze_limited, xml_edit, message):
    ex = to_spaceex(maze_limited)
    bad = xml_edit(ex.xml)
    assert bad != ex.xml
    with pytest.raises(FormatError, match=message) as e:
        parse_spaceex(bad, ex.cfg)
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("cfg_edit", "message"),
    [
        (lambda s: s.replace("# potnav.goal_radius = 0.01\n", ""), "missing '# potnav.goal_radius"),
        (lambda s: s.replace("# potnav.K = 20.0", "# potnav.K = nan"), "potnav.K: not finite"),
        (lambda s: s.replace("# potnav.K = 20.0", "# potnav.K = -2.0"), "K must be a positive"),
        (lambda s: s.replace("# potnav.goal = 9.0 7.0", "# potnav.goal = 9.0"), "two numbers"),
        (lambda s: s.replace("# potnav.n_cells = 11", "# potnav.n_cells = 1e1"), "non-negative integer"),
        (lambda s: s.replace('scenario = "supp"', 'scenario = "stc"'), "scenario must be one of"),
        (lambda s: s + "this is not a setting\n", "expected 'key = value'"),
    ],
)
def test_parser_rejects_malformed_cfg(maze_limited, cfg_edit, message):
    ex = to_spaceex(maze_limited)
    bad = cfg_edit(ex.cfg)
    assert bad != ex.cfg
    with pytest.raises(FormatError, match=message):
        parse_spaceex(ex.xml, bad)


def test_parsed_guards_still_evaluate(maze_dep, maze_limited):
    """Guards read back from XML decide leaving/entering like the built ones."""
    ex = to_spaceex(maze_limited)
    B = parse_spaceex(ex.xml, ex.cfg)
    rng = np.random.default_rng(5)
    for t0, t1 in zip(maze_limited.transitions, B.transitions):
        if t0.kind != "outlet":
            continue
        a, b = t1.segment()
        q = a + rng.uniform(0.1, 0.9, size=(20, 1)) * (b - a)
        s = np.concatenate([q, rng.normal(size=(20, 2))], axis=1)
        lin0 = np.all([c.holds(s, tol=1e-9) for c in t0.guard], axis=0)
        lin1 = np.all([c.holds(s, tol=1e-9) for c in t1.guard], axis=0)
        assert np.array_equal(lin0, lin1) and 0 < lin0.sum() < 20
