"""The batched hybrid simulator against the automaton, closed forms and a solve_ivp reference."""

import numpy as np
import pytest
import shapely
from scipy.integrate import solve_ivp

from potnav.deployment import deploy
from potnav.errors import InputError
from potnav.examples import maze
from potnav.geometry import FreeSpace
from potnav.hybrid import HYBRID_STATUSES, domain_margins, highest_mode, simulate_hybrid
from potnav.save import SavePolicy, SteeringSavePolicy, braking_stop
from potnav.simulation import simulate
from verify.model.automaton import build_automaton, cell_functions

LIM = dict(K=5.0, U_max=20.0, V_max=1.5)  # maze: limits under which most rest starts arrive


@pytest.fixture(scope="module")
def maze_dep():
    ex = maze()
    return deploy(ex.free_space, ex.goal)


@pytest.fixture(scope="module")
def ell_dep():
    """L-shaped room: cell 1 (quadrilateral, outlet the diagonal) into the goal cell 0."""
    fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    return deploy(fs, (0.5, 2.5))


def _free_points(fs, n, rng):
    x0, y0, x1, y1 = fs.geometry.bounds
    p = rng.uniform([x0, y0], [x1, y1], size=(8 * n, 2))
    return p[fs.contains(p)][:n]


# ------------------------------------------------------------------ domains = the automaton's
def test_domains_agree_with_the_automaton_expressions(maze_dep):
    """Each mode's invariant and domain, parsed and evaluated by verify.model.automaton, equals potnav.hybrid's."""
    K, U, V = 5.0, 12.0, 1.5
    A = build_automaton(maze_dep, K=K, V_max=V, U_max=U, field_kind="unit")
    rng = np.random.default_rng(11)
    seen = np.zeros((3, 2), dtype=int)
    for i, cell in enumerate(maze_dep.cells):
        v = cell.vertices
        lo, hi = v.min(axis=0), v.max(axis=0)
        q = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), size=(400, 2))
        qdot = rng.normal(size=(400, 2)) * rng.uniform(0.0, 2.5, size=(400, 1))
        qdot[:100] = cell.field(q[:100], kind="unit") * rng.uniform(0.5, 1.2, size=(100, 1))  # near nominal
        state = np.concatenate([q, qdot], axis=1)
        m = domain_margins(cell, q, qdot, K=K, U_max=U, V_max=V)
        inside = cell.contains(q)
        fns = cell_functions(cell, kind="unit")
        clear = np.abs(m).min(axis=1) > 1e-9  # away from every boundary (rounding)
        modes = A.modes_of(i)
        assert [mm.rank for mm in modes] == [0, 1, 2]
        for mm in modes:
            ref = mm.holds(state, functions=fns)
            ours = inside & (m[:, mm.rank] >= 0)
            assert np.array_equal(ref[clear], ours[clear]), (mm.id, np.flatnonzero(ref[clear] != ours[clear])[:5])
            seen[mm.rank] += [np.sum(ours & clear), np.sum(~ours & clear)]
        # the start rule: the highest mode whose domain holds the state
        top = highest_mode(cell, q, qdot, K=K, U_max=U, V_max=V)
        ref_top = np.max([np.where(mm.holds(state, functions=fns), mm.rank, -1) for mm in modes], axis=0)
        assert np.array_equal(np.where(inside, top, -1)[clear], ref_top[clear])
    assert np.all(seen >= 200), seen  # every domain both holds and fails on many states


# ------------------------------------------------------------------ the maze, end to end
@pytest.mark.slow
def test_maze_from_rest_reaches_the_goal_within_the_limits(maze_dep):
    rng = np.random.default_rng(5)
    ex = maze()
    rest = _free_points(ex.free_space, 20, rng)
    moving = _free_points(ex.free_space, 6, rng)
    q0 = np.vstack([rest, moving])
    qdot0 = np.vstack([np.zeros_like(rest), rng.normal(size=(6, 2)) * 1.5])
    res = simulate_hybrid(maze_dep, q0, qdot0, **LIM)
    assert set(res.status) <= set(HYBRID_STATUSES) and "timed_out" not in res.status
    assert np.mean(res.status[:20] == "reached_goal") >= 0.85, res.counts()
    U = LIM["U_max"]
    assert res.u_max.max() > 0.5 * U  # the limit is not idle: sharp corners need most of it
    A = build_automaton(maze_dep, K=LIM["K"], V_max=LIM["V_max"], U_max=U, field_kind="unit")
    fns = [cell_functions(c, kind="unit") for c in maze_dep.cells]
    for k in range(len(q0)):
        sw = res.switches[k]
        if res.status[k] == "blocked_start":
            assert sw == () and res.t[k].size == 0
            continue
        for (c0, p0, t0), (c1, p1, t1) in zip(sw[:-1], sw[1:]):
            assert t1 >= t0
            rank = {"save": 0, "intermediate": 1, "nominal": 2, "goal": 2}
            if c1 == c0:
                assert rank[p1] > rank[p0], sw  # only up the chain inside a cell
            else:
                assert c1 == maze_dep.successor[c0], sw  # hand-offs follow the order
        # applied u within the limit at every recorded step; u_max is their maximum
        un = np.hypot(*res.u[k].T)
        assert np.all(un <= U * (1 + 1e-9)), (k, un.max())
        assert res.u_max[k] == pytest.approx(un.max(), rel=1e-12) and res.limits_ok[k]
        # the recorded (state, mode) pairs lie in the automaton mode's invariant and domain
        cells, ranks, states = res.cells[k], res.ranks[k], res.states[k]
        for c in np.unique(cells):
            for r in np.unique(ranks[cells == c]):
                sel = (cells == c) & (ranks == r)
                mode = A.modes_of(int(c))[int(r)]
                ok = mode.holds(states[sel], functions=fns[c], tol=1e-6)
                assert ok.all(), (k, mode.id, states[sel][~ok][:2])
        if res.status[k] == "reached_goal":
            assert np.hypot(*(res.final[k, :2] - maze_dep.goal)) <= maze_dep.goal_radius * (1 + 1e-9)
            assert sw[-1][0] == maze_dep.goal_cell
        if res.status[k] == "left_domain":
            c, r = int(cells[-1]), int(ranks[-1])
            mode = A.modes_of(c)[r]
            assert mode.id in res.detail[k]
            assert not mode.holds(res.final[k], functions=fns[c])  # the end state really is outside
    # same run without records: same outcome
    again = simulate_hybrid(maze_dep, q0[:4], qdot0[:4], record=False, **LIM)
    assert again.t is None and np.array_equal(again.status, res.status[:4])
    assert np.allclose(again.time, res.time[:4], rtol=1e-12)


# ------------------------------------------------------------------ closed forms and references
def test_braking_keeps_the_closed_form_stopping_point(ell_dep):
    """In the Save mode the path is straight and the stopping point q + |v| v / (2U) never moves."""
    U, V = 2.0, 1.2
    q0 = np.array([[2.6, 0.5], [2.0, 0.3]])
    v0 = np.array([[-2.4, 0.3], [-1.5, 1.1]])
    res = simulate_hybrid(ell_dep, q0, v0, K=1.5, U_max=U, V_max=V, rtol=1e-10, atol=1e-13)
    s0 = braking_stop(q0, v0, U_max=U)
    for k in range(2):
        assert res.switches[k][0][1] == "save" and res.switches[k][1][1] in ("intermediate", "nominal")
        t_sw = res.switches[k][1][2]
        sp = np.hypot(*v0[k])
        assert t_sw == pytest.approx((sp - V) / U, rel=1e-9)  # speed falls at the rate U
        save = res.ranks[k] == 0
        y = res.states[k][save]
        w = v0[k] / sp
        assert np.max(np.abs((y[:, :2] - q0[k]) @ [-w[1], w[0]])) < 1e-10  # straight
        assert np.allclose(braking_stop(y[:, :2], y[:, 2:], U_max=U), s0[k], atol=1e-9)
        # at the switch |v| = V and the position is the closed form
        y_sw = y[-1]
        assert np.hypot(*y_sw[2:]) == pytest.approx(V, rel=1e-9)
        assert np.allclose(y_sw[:2], q0[k] + w * (sp**2 - V**2) / (2 * U), atol=1e-9)
        assert np.allclose(res.u[k][save], -U * y[:, 2:] / np.hypot(*y[:, 2:].T)[:, None], atol=1e-12)
        assert res.v_max[k] == pytest.approx(sp, rel=1e-12)  # the start is the fastest state


def _raw_margins(cell, y, *, K, U, V):
    """The three domain functions written out (raw units), without potnav.hybrid or potnav.save."""
    q, v = y[:2], y[2:]
    lines = sorted({int(cell.face_line[f]) for f in range(len(cell.vertices)) if f != cell.outlet})
    N, O = cell.normals[lines], cell.offsets[lines]
    sp = np.hypot(*v)
    S = float(np.min(N @ q - O + sp * (N @ v) / (2 * U)))
    X, DX = cell.field_and_jacobian(q, kind="unit")
    u = K * (X - v) + DX @ v
    m1 = min(S, V * V - v @ v)
    return np.array([S, m1, min(m1, U * U - u @ u)]), X, u


def _reference(dep, q0, v0, *, K, U, V, t_max=30.0):
    """One trajectory of the automaton with solve_ivp (DOP853) and terminal events, mode by mode."""
    cell_i = int(dep.locate(q0))
    y = np.r_[q0, v0]
    m, *_ = _raw_margins(dep.cells[cell_i], y, K=K, U=U, V=V)
    rank = int(np.sum(m >= 0)) - 1
    t, seq = 0.0, [(cell_i, rank, 0.0)]
    while True:
        cell = dep.cells[cell_i]

        def f(_, yy, cell=cell, rank=rank):
            m_, X, u_nom = _raw_margins(cell, yy, K=K, U=U, V=V)
            v = yy[2:]
            if rank == 0:
                u = -U * v / np.hypot(*v)
            else:
                u = U * (X - v) / np.hypot(*(X - v)) if rank == 1 else u_nom
            return np.r_[v, u]

        evs = []
        for face in range(len(cell.vertices)):
            line = int(cell.face_line[face])
            evs.append(lambda _, yy, n=cell.normals[line], o=cell.offsets[line]: n @ yy[:2] - o)
        evs.append(lambda _, yy, cell=cell, rank=rank: _raw_margins(cell, yy, K=K, U=U, V=V)[0][rank])
        up = (lambda _, yy, cell=cell, rank=rank: _raw_margins(cell, yy, K=K, U=U, V=V)[0][rank + 1])
        evs.append(up if rank < 2 else (lambda _, yy: -1.0))
        evs.append(lambda _, yy: np.hypot(*(yy[:2] - dep.goal)) - dep.goal_radius if cell.is_goal else 1.0)
        for e in evs:
            e.terminal = True
            e.direction = -1
        evs[-2].direction = 1
        sol = solve_ivp(f, (t, t_max), y, method="DOP853", rtol=1e-10, atol=1e-12, events=evs)
        fired = [(te[0], j) for j, te in enumerate(sol.t_events) if len(te)]
        assert fired, "reference timed out"
        t, j = min(fired)
        y = sol.y_events[j][0]
        nf = len(cell.vertices)
        if j == nf + 2:
            return "reached_goal", seq
        if j == nf:
            return "left_domain", seq
        if j == nf + 1:
            m, *_ = _raw_margins(cell, y, K=K, U=U, V=V)
            rank = int(np.sum(m >= -1e-12)) - 1
        else:
            assert j == cell.outlet, f"crossed face {j}"
            cell_i = int(dep.successor[cell_i])
            m, *_ = _raw_margins(dep.cells[cell_i], y, K=K, U=U, V=V)
            rank = int(np.sum(m >= 0)) - 1
            if rank < 0:
                return "blocked_handoff", seq
        seq.append((cell_i, rank, t))


def test_switch_times_agree_with_a_solve_ivp_reference(ell_dep):
    K, U, V = 4.0, 3.0, 1.5
    q0 = np.array([[2.5, 0.5], [2.5, 0.5], [2.0, 0.8]])
    v0 = np.array([[0.0, 0.0], [-3.0, 0.0], [0.5, -2.0]])
    res = simulate_hybrid(ell_dep, q0, v0, K=K, U_max=U, V_max=V, e_small=1e-9, rtol=1e-9, atol=1e-11)
    names = {0: "save", 1: "intermediate", 2: "nominal"}
    kinds = set()
    for k in range(len(q0)):
        status, seq = _reference(ell_dep, q0[k], v0[k], K=K, U=U, V=V)
        assert res.status[k] == status
        got = res.switches[k]
        assert len(got) == len(seq), (got, seq)
        for (c, p, t), (c_ref, r_ref, t_ref) in zip(got, seq):
            want = "goal" if (r_ref == 2 and ell_dep.cells[c_ref].is_goal) else names[r_ref]
            assert (c, p) == (c_ref, want)
            assert t == pytest.approx(t_ref, abs=1e-7)
            kinds.add(p)
    assert kinds == {"save", "intermediate", "nominal", "goal"}
    assert res.limits_ok.all() and np.allclose(res.u_max, U, rtol=1e-9)  # full acceleration was used


def test_without_binding_limits_it_is_the_nominal_simulation(ell_dep):
    """Limits that never bind: one nominal/goal mode per cell, the same run as potnav.simulation."""
    q0 = np.array([[2.5, 0.5], [1.8, 0.2], [0.5, 1.5]])
    res = simulate_hybrid(ell_dep, q0, None, K=3.0, U_max=1e3, V_max=1e3, rtol=1e-8, atol=1e-11)
    ref = simulate(ell_dep, q0, dynamic=True, K=3.0, rtol=1e-8, atol=1e-11)
    assert res.status.tolist() == ref.status.tolist() == ["reached_goal"] * 3
    assert np.allclose(res.time, ref.time, rtol=1e-7)
    assert [tuple(c for c, *_ in s) for s in res.switches] == list(ref.cells)
    assert all(p in ("nominal", "goal") for s in res.switches for _, p, _ in s)


# ------------------------------------------------------------------ statuses that end a run
def test_blocked_start_blocked_handoff_left_domain_and_unreachable(ell_dep):
    K, U, V = 2.0, 3.0, 1.0
    q0 = np.array([[2.0, 0.5], [2.0, 0.5], [2.5, 0.5]])
    v0 = np.array([[0.0, -3.0], [-10.0, 0.0], [0.0, 0.0]])  # into the wall; fast through the outlet
    res = simulate_hybrid(ell_dep, q0, v0, K=K, U_max=U, V_max=V)
    assert res.status[0] == "blocked_start" and res.switches[0] == () and "no domain" in res.detail[0]
    assert res.status[1] == "blocked_handoff"
    assert res.end_face[1] == ell_dep.cells[1].outlet and "into cell 0" in res.detail[1]
    # the hand-off state is on the outlet face and outside the goal cell's braking set
    a, b = ell_dep.outlet_segment(1)
    assert shapely.distance(shapely.Point(res.final[1, :2]), shapely.LineString([a, b])) < 1e-8
    assert highest_mode(ell_dep.cells[0], res.final[1, :2], res.final[1, 2:], K=K, U_max=U, V_max=V) == -1
    assert res.status[2] == "reached_goal"
    # a triangulated corridor whose goal-cell field bends too fast for U_max = 5: the nominal leaves its domain
    fs = FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]])
    tri = deploy(fs, (3.5, 0.5), method="triangles")
    out = simulate_hybrid(tri, [[0.3, 0.5]], None, K=2.0, U_max=5.0, V_max=1.5)
    assert out.status[0] == "left_domain" and "|u_nom| <= U_max fails" in out.detail[0]
    assert out.end_mode[0] in out.detail[0] and out.limits_ok[0]
    c = out.cells[0][-1]
    m = domain_margins(tri.cells[c], out.final[0, :2], out.final[0, 2:], K=2.0, U_max=5.0, V_max=1.5)
    assert m[2] < -1e-9 <= m[1]
    geom = shapely.union_all([shapely.box(0, 0, 4, 1), shapely.box(5, 0, 6, 1)])
    two = deploy(FreeSpace(geom), (3.5, 0.5))
    far = simulate_hybrid(two, [[5.5, 0.5]], None, K=1.0, U_max=5.0, V_max=1.0)
    assert far.status.tolist() == ["unreachable"] and far.end_mode.tolist() == [""]


def test_steering_save_is_applied_within_the_limit(ell_dep):
    U = 6.0
    q0, v0 = np.array([[2.5, 0.5], [2.0, 0.4]]), np.array([[-3.0, 0.6], [-2.2, 0.5]])
    res = simulate_hybrid(ell_dep, q0, v0, K=2.0, U_max=U, V_max=1.5, save="steering")
    brk = simulate_hybrid(ell_dep, q0, v0, K=2.0, U_max=U, V_max=1.5, save="braking")
    assert res.save == "steering" and res.status.tolist() == brk.status.tolist() == ["reached_goal"] * 2
    law = SteeringSavePolicy(U_max=U)
    for k in range(2):
        assert res.switches[k][0][1] == "save"
        assert np.all(np.hypot(*res.u[k].T) <= U * (1 + 1e-12))
        save = res.ranks[k] == 0
        y = res.states[k][save]
        assert np.allclose(res.u[k][save], law.control(ell_dep.cells[1], y[:, :2], y[:, 2:]), atol=1e-12)
        # it steers: the Save phase is not the braking one
        assert res.switches[k][1][2] != pytest.approx(brk.switches[k][1][2], abs=1e-6)


def test_bad_inputs(ell_dep):
    good = dict(K=1.0, U_max=2.0, V_max=1.0)
    with pytest.raises(InputError):
        simulate_hybrid(ell_dep, [[2.0, 0.5]], None, save="coast", **good)
    with pytest.raises(InputError, match="U_max"):
        simulate_hybrid(ell_dep, [[2.0, 0.5]], None, save=SavePolicy(U_max=3.0), **good)
    with pytest.raises(InputError):
        simulate_hybrid(ell_dep, [[2.0, 0.5]], [[0.0, 0.0, 0.0]], **good)
    with pytest.raises(InputError):
        simulate_hybrid(ell_dep, [[2.0, 0.5]], None, kind="curly", **good)
    with pytest.raises(InputError):
        simulate_hybrid(ell_dep, [[2.0, 0.5]], None, K=1.0, U_max=-2.0, V_max=1.0)
