"""The Controller in a sampled loop against simulate_hybrid/simulate, its mode logic, and point location."""

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from potnav import Controller, FreeSpace, InputError, deploy, simulate, simulate_hybrid
from potnav.cellindex import CellIndex
from potnav.controller import EVENTS
from potnav.examples import data_path, maze
from potnav.sampled import disk_noise, run_sampled

ELL = [[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]]
LIM = dict(K=4.0, U_max=3.0, V_max=1.5)


@pytest.fixture(scope="module")
def ell():
    return deploy(FreeSpace.from_vertices(ELL), (0.5, 2.5))


@pytest.fixture(scope="module")
def maze_dep():
    ex = maze()
    return deploy(ex.free_space, ex.goal), ex.starts


@pytest.fixture(scope="module")
def arena_dep():
    return deploy(FreeSpace.from_mesh(data_path("arena.mesh")), (1.5, 12.5))


def _deviation(run, res, m):
    """Largest distance between the sampled path (interpolated) and the simulator's recorded states."""
    tq, qq = res.t[m], res.states[m][:, :2]
    keep = tq <= run.t[-1]
    qi = np.stack([np.interp(tq[keep], run.t, run.q[:, m, j]) for j in range(2)], axis=-1)
    return float(np.max(np.hypot(*(qi - qq[keep]).T)))


def _modes(run_ctrl_modes):
    out = []
    for m in run_ctrl_modes:
        if not out or out[-1] != m:
            out.append(m)
    return out


@pytest.mark.slow
def test_mode_chain_and_handoff_match_simulate_hybrid(ell):
    q0, v0 = np.array([[2.5, 0.5], [2.5, 0.5]]), np.array([[0.0, 0.0], [-3.0, 0.0]])
    res = simulate_hybrid(ell, q0, v0, **LIM)
    ctrl = Controller(ell, **LIM)
    q, v, dt = q0.copy(), v0.copy(), 5e-3
    seen = [[], []]
    for _ in range(4000):
        u = ctrl.step(q, v)
        for m, mode in enumerate(ctrl.mode):
            if not seen[m] or seen[m][-1] != mode:
                seen[m].append(mode)
        q, v = q + dt * v + 0.5 * dt * dt * u, v + dt * u
        if np.all(np.hypot(*(q - ell.goal).T) <= ell.goal_radius):
            break
    want = [[f"c{c}.{p}" for c, p, _ in s] for s in res.switches]
    assert seen == want == [["c1.intermediate", "c1.nominal", "c0.intermediate", "c0.goal"],
                            ["c1.save", "c1.intermediate", "c1.nominal", "c0.goal"]]
    assert np.all(np.hypot(*(q - ell.goal).T) <= ell.goal_radius)
    c = ctrl.counts
    assert c[:, EVENTS.index("start")].tolist() == [1, 1] and c[:, EVENTS.index("handoff")].tolist() == [1, 1]
    assert c[:, EVENTS.index("switch_up")].tolist() == [2, 2]
    bad = [EVENTS.index(e) for e in ("left_domain", "blocked", "relocated", "outside", "nonfinite")]
    assert c[:, bad].sum() == 0


@pytest.mark.slow
def test_maze_loop_agrees_with_the_simulators(maze_dep):
    dep, starts = maze_dep
    starts = starts[3:4]
    dt = 1e-2
    cases = [(Controller(dep, K=5.0, U_max=20.0, V_max=1.5), False,
              simulate_hybrid(dep, starts, K=5.0, U_max=20.0, V_max=1.5)),
             (Controller(dep, K=5.0), False, simulate(dep, starts, dynamic=True, K=5.0)),
             (Controller(dep, K=5.0), True, simulate(dep, starts))]
    for ctrl, kin, res in cases:
        run = run_sampled(ctrl, starts, dt=dt, t_max=40.0, kinematic=kin)
        assert run.reached.all() and (res.status == "reached_goal").all()
        # arrival detected at the samples: within a few samples of the located crossing
        assert np.all(np.abs(run.arrival - res.time) <= 4 * dt)
        dev = [_deviation(run, res, m) for m in range(len(starts))]
        assert max(dev) < (5 * dt if kin else dt), dev  # first order in dt (measured: 0.62 dt, 2-4 dt)
        assert run.counts[:, EVENTS.index("left_domain")].sum() == 0


def test_step_shapes_and_reset(ell):
    ctrl = Controller(ell, K=4.0)
    u = ctrl.step([2.5, 0.5], [0.0, 0.0])
    assert u.shape == (2,) and ctrl.cell == 1 and ctrl.rank == 2 and ctrl.event == "start"
    assert ctrl.mode == "c1.nominal"
    with pytest.raises(InputError, match="batch of shape"):
        ctrl.step([[2.5, 0.5]], [[0.0, 0.0]])
    ctrl.reset()
    assert ctrl.cell is None and ctrl.event is None
    q = np.array([[[2.5, 0.5], [0.5, 2.0], [0.5, 0.5]]] * 2)
    u = ctrl.step(q, np.zeros_like(q))
    assert u.shape == (2, 3, 2) and ctrl.cell.shape == (2, 3)
    # the same command as the nominal law evaluated directly in each cell
    for ci, qq in ((1, q[0, 0]), (0, q[0, 1])):
        X, DX = ell.cells[ci].field_and_jacobian(qq, kind="unit")
        assert np.allclose(ctrl.step(q, np.zeros_like(q))[0, 0 if ci == 1 else 1], 4.0 * X)
    ctrl.reset()
    X = ctrl.velocity(q[0])
    assert X.shape == (3, 2) and np.allclose(X[0], ell.cells[1].field(q[0, 0], kind="unit"))


@pytest.mark.parametrize("kwargs, q, v, message", [
    (dict(K=1.0, U_max=1.0), [1, 1], [0, 0], "give both V_max and U_max"),
    (dict(K=1.0, kind="fast"), [1, 1], [0, 0], "kind must be one of"),
    (dict(K=-1.0), [1, 1], [0, 0], "K must be positive"),
    (dict(K=1.0), [1, 1, 1], [0, 0, 0], "shape"),
    (dict(K=1.0), [np.nan, 1], [0, 0], "finite"),
    (dict(K=1.0), [0.5, 0.5], [0, np.inf], "velocities must be finite"),
    (dict(K=1.0), [0.5, 0.5], [[0, 0]], "velocities must be finite with the positions' shape"),
])
def test_validation(ell, kwargs, q, v, message):
    with pytest.raises(InputError, match=message):
        Controller(ell, **kwargs).step(q, v)


def test_fall_backs_are_reported(ell):
    ctrl = Controller(ell, **LIM)
    ctrl.step([2.5, 0.5], [0.0, 0.0])
    assert ctrl.mode == "c1.intermediate"
    ctrl.step([2.5, 0.5], [-1.0, 0.0])  # |v| = |X| = 1: nominal domain holds -> switch up
    assert (ctrl.mode, ctrl.event) == ("c1.nominal", "switch_up")
    u = ctrl.step([2.5, 0.5], [2.9, 0.0])  # fast toward the cell's back wall: no domain holds
    assert (ctrl.mode, ctrl.event) == ("c1.save", "left_domain")
    assert np.allclose(u, [-3.0, 0.0])  # full braking
    ctrl.step([0.5, 2.0], [0.0, 0.0])  # a jump into the successor counts as the hand-off
    assert (ctrl.cell, ctrl.event) == (0, "handoff")
    ctrl.step([2.5, 0.5], [0.0, 0.0])  # a jump back across the inlet: located by the index
    assert (ctrl.cell, ctrl.event) == (1, "relocated")
    ctrl.step([5.0, 5.0], [0.0, 0.0])  # outside the free space: the cell is kept
    assert (ctrl.cell, ctrl.event) == (1, "outside")
    ctrl.reset()
    ctrl.step([2.5, 0.5], [2.9, 0.0])  # starting in no domain: braking, reported
    assert (ctrl.mode, ctrl.event) == ("c1.save", "blocked")


def test_controller_repr_and_export(ell):
    import potnav

    assert potnav.Controller is Controller
    assert repr(Controller(ell, **LIM)) == "Controller(cells=2, K=4, U_max=3, V_max=1.5, kind='unit')"


@pytest.fixture(scope="module")
def arena_index(arena_dep):
    return arena_dep, CellIndex(arena_dep.cells), shapely.polygons([c.vertices for c in arena_dep.cells])


@given(st.lists(st.tuples(st.floats(-1, 50), st.floats(-1, 50)), min_size=1, max_size=50))
def test_point_location_against_shapely(arena_index, pts):
    dep, index, polys = arena_index
    q = np.array(pts, dtype=float)
    got = index.locate(q)
    inside = shapely.contains_xy(polys[None, :], q[:, 0:1], q[:, 1:2])  # (m, C) open interiors
    on = shapely.intersects_xy(polys[None, :], q[:, 0:1], q[:, 1:2])  # closures
    first = np.where(on.any(axis=1), np.argmax(on, axis=1), -1)
    # in one cell's interior: that cell; on boundaries: a cell whose closure holds it, the smallest
    assert np.all(got[inside.any(axis=1)] == np.argmax(inside, axis=1)[inside.any(axis=1)])
    assert np.array_equal(got, first)
    assert np.array_equal(got, dep.locate(q))


def test_point_location_many_random_points(arena_index):
    dep, index, polys = arena_index
    q = np.random.default_rng(1).uniform(-1, 50, size=(20000, 2))
    assert np.array_equal(index.locate(q), dep.locate(q))
    assert index.locate(q.reshape(100, 200, 2)).shape == (100, 200)
    some = np.concatenate([q[:1500], np.concatenate([c.vertices for c in dep.cells])])  # vertices: on 2+ cells
    for tol in (0.0, 1e-3):
        assert [index.locate_point(x, y, tol=tol) for x, y in some.tolist()] == index.locate(some, tol=tol).tolist()
    cells = index.locate(some[:300])
    ok = cells >= 0
    assert [index.margin_point(x, y, c) for (x, y), c in zip(some[:300][ok].tolist(), cells[ok].tolist())] == \
        index.margin(some[:300][ok], cells[ok]).tolist()


def test_sampled_noise_is_bounded(ell):
    e = disk_noise(np.random.default_rng(3), (4, 5), 0.2)
    assert e.shape == (4, 5, 2) and np.hypot(e[..., 0], e[..., 1]).max() <= 0.2
    run = run_sampled(Controller(ell, **LIM), [[2.5, 0.5]], dt=0.02, t_max=30.0, noise_q=0.01, noise_v=0.02)
    assert run.reached.all() and run.q.shape[1:] == (1, 2) and run.cell.shape == run.t.shape + (1,)
    again = run_sampled(Controller(ell, **LIM), [[2.5, 0.5]], dt=0.02, t_max=30.0, noise_q=0.01, noise_v=0.02)
    assert np.array_equal(run.q, again.q)  # same seed, same run


def test_excursions_on_the_hold_trajectory(ell):
    from potnav.sampled import SampledRun
    from verify.bench.controller import excursions, min_ok_rate

    # kinematic hold from (2.5, 0.5) to (3.5, 0.5): half a unit past the wall x = 3 of cell 1
    q = np.array([[[2.5, 0.5]], [[3.5, 0.5]]])
    u = np.array([[[10.0, 0.0]], [[np.nan, np.nan]]])
    run = SampledRun(t=np.array([0.0, 0.1]), q=q, qdot=u, u=u, cell=np.array([[1], [1]]), reached=np.array([False]),
                     arrival=np.array([np.nan]), counts=np.zeros((1, len(EVENTS)), dtype=int), dt=0.1,
                     kinematic=True)
    e_fs, e_cell = excursions(ell, run)
    assert e_fs.tolist() == pytest.approx([0.5]) and e_cell.tolist() == pytest.approx([0.5])
    run = SampledRun(t=np.array([0.0, 0.1]), q=np.array([[[2.5, 0.5]], [[0.5, 2.0]]]), qdot=u, u=u * 0,
                     cell=np.array([[1], [0]]), reached=np.array([False]), arrival=np.array([np.nan]),
                     counts=np.zeros((1, len(EVENTS)), dtype=int), dt=0.1, kinematic=True)
    assert [e.tolist() for e in excursions(ell, run)] == [[0.0], [0.0]]
    assert min_ok_rate([{"rate_hz": 5, "success_rate": 1.0}, {"rate_hz": 10, "success_rate": 0.9}]) is None


def test_readme_controller_example():
    import doctest

    from helpers import ROOT

    text = (ROOT / "README.md").read_text()
    part = text[text.index("## A controller for your own loop"):text.index("### Sampled data and noise")]
    test = doctest.DocTestParser().get_doctest(part, {}, "README controller", "README.md", 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(test)
    assert runner.summarize(verbose=False).failed == 0 and len(test.examples) >= 8


def test_bench_latency_row_is_printed(ell):
    from verify.bench.controller import bench_latency, format_row

    row = bench_latency(ell, [2.5, 0.5], n=30, name="ell")
    assert row["median_us"] > 0 and row["p99_us"] >= row["median_us"]
    text = format_row(row)
    assert text.startswith("Controller.step latency (ell): 2 cells, median ") and "\n" not in text
