"""The SpaceEx export read by another verifier: HyST (v1.6) parses, prints and simulates it.

HyST is an external client located beside the repository (see ``hystrun``); without Java or
HyST these tests skip, saying which is absent.  HyST calls are batched per model (one JVM).
"""

import collections
import os
import re
import shutil

import numpy as np
import pytest

from hystrun import PysimModel, hyst_job, hyst_missing, run_hyst
from potnav import FreeSpace, deploy
from potnav.examples import data_path, maze
from potnav.hybrid import domain_margins, simulate_hybrid
from potnav.policies import GoalPolicy, NominalPolicy
from potnav.save import IntermediatePolicy, SavePolicy
from verify.model.automaton import build_automaton
from verify.model.spaceex import SpaceExModel, compare_models, parse_spaceex, write_spaceex

pytestmark = pytest.mark.skipif(hyst_missing() is not None, reason=f"HyST cannot run: {hyst_missing()}")
#: The whole printer matrix (maze and arena-merged, with and without limits: ~230 MB of HyST output, 10-20 min
#: on 2 cores) runs on request; the suite keeps the small export through every printer.
full_matrix = pytest.mark.skipif(os.environ.get("POTNAV_HYST_FULL") != "1",
                                 reason="the full HyST matrix (10-20 min) runs with POTNAV_HYST_FULL=1")

PRINTERS = ("flowstar", "dreach", "hycreate", "hycomp", "spaceex", "pysim")
#: HyST's dReach and HyComp printers take one initial mode: those get the one-start export,
#: of which HyST keeps the locations reachable from the start (its RemoveDiscreteUnreachable pass).
SINGLE_START = ("dreach", "hycomp")
K = 5.0
LIMITS = {"V_max": 1.5, "U_max": 20.0}


# ----------------------------------------------------------------- reading HyST's outputs back
def _pairs(pairs, names):
    return collections.Counter((a, b) for a, b in pairs if a in names and b in names)


def printed(printer: str, path) -> tuple[set, collections.Counter]:
    """Location names and transitions (source, target) in a HyST output (its error mode left out)."""
    text = path.read_text()
    if printer == "pysim":
        var = dict(re.findall(r"(\w+) = ha\.new_mode\('(\w+)'\)", text))
        names = set(var.values())
        pairs = [(var[a], var[b]) for a, b in re.findall(r"= ha\.new_transition\((\w+), (\w+)\)", text)]
    elif printer == "spaceex":
        m = parse_spaceex(text, path.with_name(path.name + ".cfg").read_text())
        names, pairs = {loc.name for loc in m.locations}, [(t.source, t.target) for t in m.transitions]
    elif printer == "flowstar":
        modes, jumps = text.split("\n    jumps\n")
        names = set(re.findall(r"^ {8}(c\w+)\n {8}\{", modes, re.M))
        pairs = re.findall(r"^ {8}(c\w+) -> (c\w+)$", jumps, re.M)
    elif printer == "dreach":
        names = set(re.findall(r"^// (c\w+)\n\{", text, re.M))
        pairs = re.findall(r"^ +// (c\w+) -> (c\w+) \(", text, re.M)
    elif printer == "hycomp":
        names = set(re.search(r"location: \{([^}]*)\}", text).group(1).replace(" ", "").split(",")) - {"_error"}
        pairs = re.findall(r"^ +-- (c\w+) -> (c\w+) \(", text, re.M)
    else:  # hycreate
        names = set(re.findall(r'<void method="put">\s*<string>(c\w+)</string>\s*<object class="[\w.]*ModeData"',
                               text))
        pairs = list(zip(re.findall(r'<void property="from">\s*<string>(\w+)</string>', text),
                         re.findall(r'<void property="to">\s*<string>(\w+)</string>', text)))
    return names, _pairs(pairs, names)


def reachable(model: SpaceExModel, start: str) -> tuple[set, collections.Counter]:
    """Locations reachable from ``start`` along transitions, and the transitions among them."""
    seen, todo = {start}, [start]
    while todo:
        a = todo.pop()
        for t in model.transitions:
            if t.source == a and t.target not in seen:
                seen.add(t.target)
                todo.append(t.target)
    return seen, _pairs(((t.source, t.target) for t in model.transitions), seen)


# ----------------------------------------------------------------- potnav's side
def sample(cell, piece, n, rng, *, outlet=None):
    """States in a cell piece; with ``outlet`` (its segment), positions in a band across it."""
    c, e = np.asarray(cell.diskmap.center), cell.diskmap.epsilon
    if outlet is not None:
        a, b = outlet
        nrm = np.array([a[1] - b[1], b[0] - a[0]]) / np.linalg.norm(b - a)
        q = a + rng.uniform(-0.1, 1.1, (n, 1)) * (b - a) + rng.uniform(-0.05, 0.05, (n, 1)) * nrm
    elif piece == "centre":
        ang, rad = rng.uniform(0, 2 * np.pi, n), e * np.sqrt(rng.uniform(0, 1, n))
        q = c + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
    else:
        q = rng.dirichlet(np.ones(len(cell.vertices)), 3 * n) @ np.asarray(cell.vertices)
        if piece == "outer":
            q = q[np.hypot(*(q - c).T) >= e]
        q = q[:n]
    return np.concatenate([q, rng.normal(scale=1.5, size=q.shape)], axis=1)


def reference_flow(A, cell, policy, s):
    q, v = s[:, :2], s[:, 2:]
    if policy == "save":
        u = SavePolicy(U_max=A.U_max).control(cell, q, v)
    elif policy == "intermediate":
        u = IntermediatePolicy(U_max=A.U_max, kind=A.field_kind, e_small=1e-300).control(cell, q, v)
    else:
        u = (GoalPolicy if policy == "goal" else NominalPolicy)(K=A.K, kind=A.field_kind).control(cell, q, v)
    return np.concatenate([v, u], axis=1)


def in_piece(cell, piece, q):
    r = np.hypot(*(q - np.asarray(cell.diskmap.center)).T)
    return np.ones(len(q), bool) if piece is None else (r >= cell.diskmap.epsilon if piece == "outer"
                                                          else r <= cell.diskmap.epsilon)


def in_domain(A, cell, rank, s, *, urgent):
    """potnav's domain of a rank (and, for an invariant, not yet the next: urgency); its margin."""
    if A.U_max is None:
        return np.ones(len(s), bool), np.full(len(s), np.inf)
    m = domain_margins(cell, s[:, :2], s[:, 2:], K=A.K, kind=A.field_kind, U_max=A.U_max, V_max=A.V_max)
    ok, marg = m[:, rank] >= 0, np.abs(m[:, rank])
    if urgent and rank < 2:
        ok &= m[:, rank + 1] <= 0
        marg = np.minimum(marg, np.abs(m[:, rank + 1]))
    return ok, marg


def reference_invariant(A, dep, name, s):
    mode_id, piece = SpaceExModel.mode_of(name)
    mode = A.mode(mode_id)
    cell = dep.cells[mode.cell]
    ok, marg = in_domain(A, cell, mode.rank, s, urgent=True)
    return ok & cell.contains(s[:, :2]) & in_piece(cell, piece, s[:, :2]), marg


def reference_guard(A, dep, src, dst, s):
    (sid, _), (did, dpiece) = SpaceExModel.mode_of(src), SpaceExModel.mode_of(dst)
    smode, dmode = A.mode(sid), A.mode(did)
    cell = dep.cells[dmode.cell]
    ok, marg = in_domain(A, cell, dmode.rank, s, urgent=False)
    ok &= in_piece(cell, dpiece, s[:, :2])
    if smode.cell != dmode.cell:
        a, b = dep.outlet_segment(smode.cell)
        scell = dep.cells[smode.cell]
        line = int(scell.face_line[scell.outlet])
        n, o = np.asarray(scell.normals[line]), float(scell.offsets[line])
        t = (b - a) / np.linalg.norm(b - a)
        d, along = s[:, :2] @ n - o, (s[:, :2] - a) @ t
        ok &= (d <= 0) & (along >= 0) & (along <= np.linalg.norm(b - a)) & (s[:, 2:] @ n <= 0)
        marg = np.minimum(marg, np.min(np.abs([d, along, along - np.linalg.norm(b - a), s[:, 2:] @ n]), axis=0))
    return ok, marg


# ----------------------------------------------------------------- fixtures
#: HyST's HyCreate printer expands every nonlinear invariant into min/max points: on the maze
#: with limits it writes 228 MB from 15 MB, and on arena-merged with limits (75 MB) it runs out
#: of the JVM's default heap (java.lang.OutOfMemoryError), so that one print is not asked for.
TOO_BIG = {("arena", "limits", "hycreate")}


def _models(tmp, name, dep, starts):
    """Exports (box and one-start) with and without limits, printed by every printer in one batch."""
    jobs, out = [], {}
    for tag, lim in (("free", {}), ("limits", LIMITS)):
        A = build_automaton(dep, K=K, **lim)
        box = write_spaceex(A, dep, tmp / f"{name}_{tag}")
        one = write_spaceex(A, dep, tmp / f"{name}_{tag}_start", starts=starts[:1],
                            forbidden_modes=[f"c{dep.goal_cell}.goal"])
        for p in PRINTERS:
            if (name, tag, p) in TOO_BIG:
                continue
            xml, cfg = one if p in SINGLE_START else box
            jobs.append(hyst_job(xml, cfg, tmp / f"{name}_{tag}.{p}", p))
        out[tag] = (A, box, one)
    codes = run_hyst(jobs, tmp)
    return out, dict(zip([j[4] for j in jobs], codes))


@pytest.fixture(scope="module")
def maze_hyst(tmp_path_factory):
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    tmp = tmp_path_factory.mktemp("hyst_maze")
    models, codes = _models(tmp, "maze", dep, ex.starts)
    return dep, tmp, models, codes


@pytest.fixture(scope="module")
def arena_hyst(tmp_path_factory):
    src = data_path("arena-merged.mesh")
    tmp = tmp_path_factory.mktemp("hyst_arena")
    shutil.copy(src, tmp / "arena-merged.mesh")
    dep = deploy(FreeSpace.from_mesh(tmp / "arena-merged.mesh"), (24.5, 24.5))
    models, codes = _models(tmp, "arena", dep, np.array([[40.5, 40.5]]))
    return dep, tmp, models, codes


def _check_printed(tmp, name, models, codes):
    for tag, (A, (bx, bc), (ox, oc)) in models.items():
        box = parse_spaceex(bx.read_text(), bc.read_text())
        one = parse_spaceex(ox.read_text(), oc.read_text())
        start = re.match(r"loc\(\w+\) == (\w+)", one.setting("initially")).group(1)
        for p in PRINTERS:
            if (name, tag, p) in TOO_BIG:
                continue
            out = tmp / f"{name}_{tag}.{p}"
            assert codes[str(out)] == 0, (p, tag, (tmp / "hyst.log").read_text()[-3000:])
            want = reachable(one, start) if p in SINGLE_START else (
                {loc.name for loc in box.locations}, _pairs(((t.source, t.target) for t in box.transitions),
                                                            {loc.name for loc in box.locations}))
            got = printed(p, out)
            assert got[0] == want[0], (p, tag, sorted(got[0] ^ want[0])[:5])
            assert got[1] == want[1], (p, tag, sorted((got[1] - want[1]) + (want[1] - got[1]))[:5])
        assert len(box.locations) == sum(1 if m.policy == "save" else 2 for m in A.modes)


@pytest.mark.slow
@full_matrix
def test_hyst_prints_the_maze_with_every_location_and_transition(maze_hyst):
    _, tmp, models, codes = maze_hyst
    _check_printed(tmp, "maze", models, codes)


@pytest.mark.slow
@full_matrix
def test_hyst_prints_the_arena_with_every_location_and_transition(arena_hyst):
    _, tmp, models, codes = arena_hyst
    _check_printed(tmp, "arena", models, codes)


@pytest.mark.slow
@full_matrix
@pytest.mark.parametrize("tag", ["free", "limits"])
def test_pysim_evaluates_every_expression_like_potnav(maze_hyst, tag):
    """HyST's pysim code, run by Python, against potnav's field and policies: 1000 states per location."""
    dep, tmp, models, _ = maze_hyst
    A = models[tag][0]
    pm = PysimModel(tmp / f"maze_{tag}.pysim")
    rng = np.random.default_rng(11)
    names = {}
    for name, der in pm.der.items():
        mode_id, piece = SpaceExModel.mode_of(name)
        mode = A.mode(mode_id)
        cell = dep.cells[mode.cell]
        s = np.concatenate([sample(cell, p, 500, rng) for p in ("outer", "centre")]) if piece is None else \
            sample(cell, piece, 1000, rng)
        assert len(s) >= 1000
        names[name] = s
        want = reference_flow(A, cell, mode.policy, s)
        got = der(s)
        err = np.linalg.norm(got - want, axis=-1) / np.linalg.norm(want, axis=-1)
        assert np.max(err) <= 1e-9, (name, float(np.max(err)))
        ok, marg = reference_invariant(A, dep, name, s)
        bad = (pm.inv[name](s) != ok) & (marg > 1e-9)
        assert not np.any(bad), (name, int(bad.sum()))
    for src, dst, guard in pm.guards:
        s = names[src]
        mode = A.mode(SpaceExModel.mode_of(src)[0])
        if mode.cell != A.mode(SpaceExModel.mode_of(dst)[0]).cell:
            s = sample(dep.cells[mode.cell], None, 1000, rng, outlet=dep.outlet_segment(mode.cell))
        ok, marg = reference_guard(A, dep, src, dst, s)
        got = guard(s)
        assert not np.any((got != ok) & (marg > 1e-9)), (src, dst)
        assert mode.cell == A.mode(SpaceExModel.mode_of(dst)[0]).cell or 0 < got.sum(), (src, dst)


@pytest.mark.slow
@full_matrix
@pytest.mark.parametrize("tag", ["free", "limits"])
def test_hyst_reprint_reads_back_equal_in_meaning(maze_hyst, tag):
    """HyST's SpaceEx re-print (renamed components, no labels, rewritten numbers) means our model."""
    dep, tmp, models, _ = maze_hyst
    A, (bx, bc), _ = models[tag]
    ours = parse_spaceex(bx.read_text(), bc.read_text())
    out = tmp / f"maze_{tag}.spaceex"
    theirs = parse_spaceex(out.read_text(), out.with_name(out.name + ".cfg").read_text())
    assert theirs.component != ours.component and theirs.meta == ()
    rng = np.random.default_rng(12)
    states = {}
    for loc in ours.locations:
        mode = A.mode(SpaceExModel.mode_of(loc.name)[0])
        cell = dep.cells[mode.cell]
        parts = [sample(cell, None, 150, rng)]
        if cell.outlet is not None:
            parts.append(sample(cell, None, 150, rng, outlet=dep.outlet_segment(mode.cell)))
        states[loc.name] = np.concatenate(parts)
    assert compare_models(ours, theirs, states) == ()
    assert compare_models(theirs, ours, states) == ()


def _pysim_run(pm, mode_name, state, t_end):
    """Mode names and entry times of one pysim run (centre pieces merged into their mode)."""
    ha = pm.module.define_ha()
    res = pm.module.sim.simulate_one((ha.modes[mode_name], list(state)), t_end, max_jumps=200,
                                     max_step=0.01)
    seq = []
    for tr in res["traces"]:
        mode = SpaceExModel.mode_of(tr.mode_name)[0]
        if not seq or seq[-1][0] != mode:
            seq.append((mode, float(tr.times[0])))
    return seq


@pytest.mark.slow
@full_matrix
def test_pysim_follows_the_same_cells_as_simulate_hybrid(tmp_path):
    """HyST's pysim model of the maze from three starts: same modes, hand-off times equal to 1e-3."""
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    A = build_automaton(dep, K=K, **LIMITS)
    starts = np.array([[4.5, 1.0], [8.5, 2.0], [7.5, 5.0]])  # Save first, at rest, Save first
    vel = np.array([[2.0, 0.0], [0.0, 0.0], [0.0, 2.0]])
    x, c = write_spaceex(A, dep, tmp_path / "maze3", starts=starts, start_velocities=vel)
    assert run_hyst([hyst_job(x, c, tmp_path / "maze3.py", "pysim")], tmp_path) == [0]
    pm = PysimModel(tmp_path / "maze3.py")
    ref = simulate_hybrid(dep, starts, vel, K=K, **LIMITS, record=False)
    assert list(ref.status) == ["reached_goal"] * 3
    inits = re.findall(r"loc\(potnav\) == (\w+) & x == (\S+) & y == (\S+) & vx == (\S+) & vy == (\S+?)(?: \||$)",
                       parse_spaceex(x.read_text(), c.read_text()).setting("initially"))
    assert len(inits) == 3
    for k, (loc, *state) in enumerate(inits):
        want = [(f"c{ci}.{pol}", t) for ci, pol, t in ref.switches[k]]
        got = _pysim_run(pm, loc, [float(v.strip("()")) for v in state], float(ref.time[k]))
        assert [m for m, _ in got] == [m for m, _ in want], k
        for (_, tg), (_, tw) in zip(got[1:], want[1:]):
            assert abs(tg - tw) <= 1e-3 * tw, (k, tg, tw)


def test_hyst_reads_a_small_export(tmp_path):
    """Fast: HyST parses a two-cell export and its pysim flows equal potnav's at 1000 states."""
    dep = deploy(FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]]), (0.5, 2.5))
    A = build_automaton(dep, K=K)
    x, c = write_spaceex(A, dep, tmp_path / "ell", time_horizon=10.0)
    assert run_hyst([hyst_job(x, c, tmp_path / "ell.py", "pysim"),
                     hyst_job(x, c, tmp_path / "ell.spaceex", "spaceex")], tmp_path) == [0, 0]
    pm = PysimModel(tmp_path / "ell.py")
    assert sorted(pm.der) == sorted(loc.name for loc in parse_spaceex(x.read_text(), c.read_text()).locations)
    rng = np.random.default_rng(2)
    for name, der in pm.der.items():
        mode_id, piece = SpaceExModel.mode_of(name)
        mode = A.mode(mode_id)
        s = sample(dep.cells[mode.cell], piece, 1000, rng)
        want = reference_flow(A, dep.cells[mode.cell], mode.policy, s)
        assert np.max(np.linalg.norm(der(s) - want, axis=-1) / np.linalg.norm(want, axis=-1)) <= 1e-9
    out = tmp_path / "ell.spaceex"
    theirs = parse_spaceex(out.read_text(), out.with_name("ell.spaceex.cfg").read_text())
    assert compare_models(parse_spaceex(x.read_text(), c.read_text()), theirs,
                          sample(dep.cells[0], None, 300, rng)) == ()
