"""The SpaceEx export read by another verifier: HyST (v1.6) parses, prints and simulates it.

HyST is an external client located beside the repository (see ``hystrun``); without Java or
HyST these tests skip, saying which is absent.  HyST calls are batched (each model parsed once; ``hystrun.run_hyst``).
"""

import collections
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hystrun import PysimModel, hyst_dir, hyst_job, hyst_missing, run_hyst

from potnav import FreeSpace, deploy
from potnav.examples import data_path, maze
from potnav.hybrid import domain_margins, simulate_hybrid
from potnav.policies import GoalPolicy, NominalPolicy
from potnav.save import IntermediatePolicy, SavePolicy
from verify.model.automaton import build_automaton
from verify.model.spaceex import SpaceExModel, compare_models, parse_spaceex, write_spaceex

pytestmark = pytest.mark.skipif(hyst_missing() is not None, reason=f"HyST cannot run: {hyst_missing()}")
#: The whole matrix runs in the suite: the L-shaped map with and without limits, the maze with and
#: without limits and arena-merged with and without limits through every printer (three HyST batches,
#: each model parsed once; 7-32 MB exports for the maze with limits and the arena, about 5 minutes of
#: wall on 2 cores), the pysim comparisons and re-print read-backs, and the pysim runs from three
#: starts (README, "Handing the automaton to other verifiers").  conftest.py starts this file first.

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
        names, pairs = outline(text)
    elif printer == "flowstar":
        modes, jumps = text.split("\n    jumps\n")
        names = set(re.findall(r"^ {8}(c\w+)\n {8}\{", modes, re.MULTILINE))
        pairs = re.findall(r"^ {8}(c\w+) -> (c\w+)$", jumps, re.MULTILINE)
    elif printer == "dreach":
        names = set(re.findall(r"^// (c\w+)\n\{", text, re.MULTILINE))
        pairs = re.findall(r"^ +// (c\w+) -> (c\w+) \(", text, re.MULTILINE)
    elif printer == "hycomp":
        names = set(re.search(r"location: \{([^}]*)\}", text).group(1).replace(" ", "").split(",")) - {"_error"}
        pairs = re.findall(r"^ +-- (c\w+) -> (c\w+) \(", text, re.MULTILINE)
    else:  # hycreate
        names = set(re.findall(r'<void method="put">\s*<string>(c\w+)</string>\s*<object class="[\w.]*ModeData"',
                               text))
        pairs = list(zip(re.findall(r'<void property="from">\s*<string>(\w+)</string>', text),
                         re.findall(r'<void property="to">\s*<string>(\w+)</string>', text)))
    return names, _pairs(pairs, names)


def outline(xml_text: str) -> tuple[set, list]:
    """Location names and transitions (source, target) of an SX model, read with ElementTree alone.

    For counting: :func:`parse_spaceex` also parses every expression (24 s of CPU for a 32 MB model),
    which the re-print tests exercise.
    """
    names, pairs = {}, []
    for comp in ET.fromstring(xml_text):
        ids = {el.get("id"): el.get("name") for el in comp if el.tag.endswith("location")}
        names.update(ids)
        pairs += [(ids[el.get("source")], ids[el.get("target")]) for el in comp if el.tag.endswith("transition")]
    return set(names.values()), pairs


def reachable(pairs: list, start: str) -> tuple[set, collections.Counter]:
    """Locations reachable from ``start`` along transitions ``(source, target)``, and the transitions among them."""
    seen, todo = {start}, [start]
    while todo:
        a = todo.pop()
        for src, dst in pairs:
            if src == a and dst not in seen:
                seen.add(dst)
                todo.append(dst)
    return seen, _pairs(pairs, seen)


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
#: Prints not asked for (none): HyST's HyCreate printer writes every nonlinear invariant and guard once per
#: min/max corner (16 times); with the 72 MB export of arena-merged with limits it ran out of memory, with
#: today's 32 MB one it prints it (524 MB, 85-99 s thread CPU, within hystrun.HEAP = 10 GiB), every
#: location and transition preserved.
TOO_BIG: set = set()
ELL = [[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]]


def _exports(tmp, name, dep, starts, tags):
    """Exports (box and one-start) per tag (its limits), and the HyST jobs printing them with every printer."""
    jobs, out = [], {}
    for tag, lim in tags.items():
        A = build_automaton(dep, K=K, **lim)
        box = write_spaceex(A, dep, tmp / f"{name}_{tag}")
        one = write_spaceex(A, dep, tmp / f"{name}_{tag}_start", starts=starts[:1],
                            forbidden_modes=[f"c{dep.goal_cell}.goal"])
        for p in PRINTERS:
            if (name, tag, p) not in TOO_BIG:
                xml, cfg = one if p in SINGLE_START else box
                jobs.append(hyst_job(xml, cfg, tmp / f"{name}_{tag}.{p}", p))
        out[(name, tag)] = (dep, A, box, one)
    return out, jobs


#: Starts and start velocities of the pysim runs per map (with limits): Save first, at rest, Save first.
RUNS = {"maze": (np.array([[4.5, 1.0], [8.5, 2.0], [7.5, 5.0]]), np.array([[2.0, 0.0], [0.0, 0.0], [0.0, 2.0]])),
        "ell": (np.array([[2.5, 0.5], [2.0, 0.6], [2.7, 0.4]]), np.array([[-2.0, 0.0], [0.0, 0.0], [0.0, 1.6]]))}


def _runs(tmp, name, models):
    """The export with the runs' starts (its ``initially`` names each start's location)."""
    dep, A, _, _ = models[(name, "limits")]
    return {name: (dep, A, write_spaceex(A, dep, tmp / f"{name}3", starts=RUNS[name][0],
                                         start_velocities=RUNS[name][1]))}


@pytest.fixture(scope="session")
def hyst_suite(tmp_path_factory):
    """What runs in the suite, in one HyST batch: the maze without limits and the L-shaped map with and
    without limits through every printer (and the L-shape's runs from three starts)."""
    tmp = tmp_path_factory.mktemp("hyst_suite")
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    models, jobs = _exports(tmp, "maze", dep, ex.starts, {"free": {}})
    ell = deploy(FreeSpace.from_vertices(ELL), (0.5, 2.5))
    more, more_jobs = _exports(tmp, "ell", ell, np.array([[2.5, 0.5]]), {"free": {}, "limits": LIMITS})
    models.update(more)
    codes = run_hyst(jobs + more_jobs, tmp)
    return tmp, models, dict(zip([j[4] for j in jobs + more_jobs], codes)), _runs(tmp, "ell", models)


@pytest.fixture(scope="session")
def hyst_full(tmp_path_factory):
    """The maze with limits through every printer, and the export of its runs."""
    tmp = tmp_path_factory.mktemp("hyst_full")
    ex = maze()
    models, jobs = _exports(tmp, "maze", deploy(ex.free_space, ex.goal), ex.starts, {"limits": LIMITS})
    codes = run_hyst(jobs, tmp)
    return tmp, models, dict(zip([j[4] for j in jobs], codes)), _runs(tmp, "maze", models)


@pytest.fixture(scope="session")
def hyst_arena(tmp_path_factory):
    """arena-merged with and without limits through every printer (its own batch)."""
    tmp = tmp_path_factory.mktemp("hyst_arena")
    shutil.copy(data_path("arena-merged.mesh"), tmp / "arena-merged.mesh")
    arena = deploy(FreeSpace.from_mesh(tmp / "arena-merged.mesh"), (24.5, 24.5))
    models, jobs = _exports(tmp, "arena", arena, np.array([[40.5, 40.5]]), {"free": {}, "limits": LIMITS})
    codes = run_hyst(jobs, tmp)
    return tmp, models, dict(zip([j[4] for j in jobs], codes)), {}


#: (map, limits tag, fixture): the first batch and the larger models' batches.
MATRIX = [("maze", "free", "hyst_suite"), ("ell", "free", "hyst_suite"), ("ell", "limits", "hyst_suite"),
          ("maze", "limits", "hyst_full"), ("arena", "free", "hyst_arena"),
          ("arena", "limits", "hyst_arena")]


@pytest.mark.slow
@pytest.mark.parametrize("name, tag, fixture", MATRIX)
def test_hyst_prints_every_location_and_transition(request, name, tag, fixture):
    """Every printer: HyST exits 0 and its output has our locations and transitions (counted)."""
    tmp, models, codes, _ = request.getfixturevalue(fixture)
    _, A, (bx, _), (ox, oc) = models[(name, tag)]
    box, one = outline(bx.read_text()), outline(ox.read_text())
    start = re.search(r'^initially = "loc\(\w+\) == (\w+)', oc.read_text(), re.MULTILINE).group(1)
    for p in PRINTERS:
        if (name, tag, p) in TOO_BIG:
            continue
        out = tmp / f"{name}_{tag}.{p}"
        assert codes[str(out)] == 0, (p, tag, (tmp / "hyst.log").read_text()[-3000:])
        want = reachable(one[1], start) if p in SINGLE_START else (box[0], _pairs(box[1], box[0]))
        got = printed(p, out)
        assert got[0] == want[0], (p, tag, sorted(got[0] ^ want[0])[:5])
        assert got[1] == want[1], (p, tag, sorted((got[1] - want[1]) + (want[1] - got[1]))[:5])
    assert len(box[0]) == sum(1 if m.policy == "save" else 2 for m in A.modes)
    assert sum(_pairs(box[1], box[0]).values()) == len(box[1]) > 0


FAITHFUL = [("maze", "free", "hyst_suite"), ("ell", "limits", "hyst_suite"), ("maze", "limits", "hyst_full")]


@pytest.mark.slow
@pytest.mark.parametrize("name, tag, fixture", FAITHFUL)
def test_pysim_evaluates_every_expression_like_potnav(request, name, tag, fixture):
    """HyST's pysim code, run by Python, against potnav's field and policies: 1000 states per location."""
    tmp, models, _, _ = request.getfixturevalue(fixture)
    dep, A, _, _ = models[(name, tag)]
    pm = PysimModel(tmp / f"{name}_{tag}.pysim")
    rng = np.random.default_rng(11)
    names = {}
    for name_, der in pm.der.items():
        mode_id, piece = SpaceExModel.mode_of(name_)
        mode = A.mode(mode_id)
        cell = dep.cells[mode.cell]
        s = np.concatenate([sample(cell, p, 500, rng) for p in ("outer", "centre")]) if piece is None else \
            sample(cell, piece, 1000, rng)
        assert len(s) >= 1000
        names[name_] = s
        want = reference_flow(A, cell, mode.policy, s)
        got = der(s)
        err = np.linalg.norm(got - want, axis=-1) / np.linalg.norm(want, axis=-1)
        assert np.max(err) <= 1e-9, (name_, float(np.max(err)))
        ok, marg = reference_invariant(A, dep, name_, s)
        bad = (pm.inv[name_](s) != ok) & (marg > 1e-9)
        assert not np.any(bad), (name_, int(bad.sum()))
    assert sorted(names) == sorted(f"{m.id.replace('.', '_')}{suffix}" for m in A.modes
                                   for suffix in (("",) if m.policy == "save" else ("", "_centre")))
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
@pytest.mark.parametrize("name, tag, fixture", FAITHFUL)
def test_hyst_reprint_reads_back_equal_in_meaning(request, name, tag, fixture):
    """HyST's SpaceEx re-print (renamed components, no labels, rewritten numbers) means our model."""
    tmp, models, _, _ = request.getfixturevalue(fixture)
    dep, A, (bx, bc), _ = models[(name, tag)]
    ours = parse_spaceex(bx.read_text(), bc.read_text())
    out = tmp / f"{name}_{tag}.spaceex"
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
@pytest.mark.parametrize("name, fixture", [("ell", "hyst_suite"), ("maze", "hyst_full")])
def test_pysim_follows_the_same_cells_as_simulate_hybrid(request, name, fixture):
    """HyST's pysim model from three starts: same modes as simulate_hybrid, hand-off times equal to 1e-3.

    Each run goes to just past its last hand-off (the rest is the goal cell's convergence)."""
    tmp, _, codes, runs = request.getfixturevalue(fixture)
    dep, _, (x, c) = runs[name]
    assert codes[str(tmp / f"{name}_limits.pysim")] == 0
    pm = PysimModel(tmp / f"{name}_limits.pysim")
    starts, vel = RUNS[name]
    ref = simulate_hybrid(dep, starts, vel, K=K, **LIMITS, record=False)
    assert list(ref.status) == ["reached_goal"] * 3
    inits = re.findall(r"loc\(potnav\) == (\w+) & x == (\S+) & y == (\S+) & vx == (\S+) & vy == (\S+?)(?: \||$)",
                       parse_spaceex(x.read_text(), c.read_text()).setting("initially"))
    assert len(inits) == 3
    for k, (loc, *state) in enumerate(inits):
        want = [(f"c{ci}.{pol}", t) for ci, pol, t in ref.switches[k]]
        got = _pysim_run(pm, loc, [float(v.strip("()")) for v in state], want[-1][1] + 0.5)
        assert [m for m, _ in got] == [m for m, _ in want], k
        for (_, tg), (_, tw) in zip(got[1:], want[1:]):
            assert abs(tg - tw) <= 1e-3 * tw, (k, tg, tw)


@pytest.mark.slow
def test_the_batch_client_prints_what_hyst_prints(hyst_suite):
    """The client parsing once (hystrun) writes HyST's own bytes: ``java -jar Hyst.jar`` on the same job."""
    tmp, models, codes, _ = hyst_suite
    ours = tmp / "ell_free.pysim"
    assert codes[str(ours)] == 0
    theirs = tmp / "jar" / ours.name
    theirs.parent.mkdir()
    _, _, (xml, cfg), _ = models[("ell", "free")]
    job = hyst_job(xml, cfg, theirs, "pysim")
    done = subprocess.run(["java", "-jar", str(hyst_dir() / "Hyst.jar"), *job], capture_output=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:]
    assert theirs.read_bytes() == ours.read_bytes().replace(str(ours).encode(), str(theirs).encode())
    assert b"Command Line arguments: -i " in theirs.read_bytes()
