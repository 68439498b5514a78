import subprocess
import sys

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from potnav import FreeSpace, deploy
from potnav.errors import InputError, OutsideFreeSpaceError
from potnav.examples import maze
from potnav.simulation import simulate  # the function even if the submodule was imported first
from strategies import interior_points, outlet_cells
from helpers import two_cell_free_space
from verify.bench.bench import solve_ivp_trajectory


@st.composite
def cell_and_starts(draw, margin=0.02):
    v, f = draw(outlet_cells(collinear=True, max_vertices=7, scale_exponents=(-1.0, 2.0)))
    q = draw(interior_points(v, min_size=1, max_size=6, margin=margin))
    return v, f, q


def _outlet_distance(v, f, q):
    a, b = v[f], v[(f + 1) % len(v)]
    return shapely.distance(shapely.points(q), shapely.LineString([a, b]))


@pytest.mark.slow
@given(cell_and_starts(), st.sampled_from(["unit", "gradient"]))
def test_kinematic_flow_leaves_through_the_outlet(data, kind):
    """Lemma 3.1 on random cells: every interior start crosses the outlet face, never an inlet."""
    v, f, q = data
    fs, goal = two_cell_free_space(v, f)
    dep = deploy(fs, goal, method="given")
    res = simulate(dep, q, kind=kind, rtol=1e-7, atol=1e-12)
    assert res.status.tolist() == ["reached_goal"] * len(q), res.status
    L = np.sqrt(shapely.Polygon(v).area)
    for k in range(len(q)):
        assert res.cells[k] == (0, 1)
        # the recorded switch state lies on the outlet face (located crossing, not step luck)
        states = res.states[k]
        inside0 = dep.cells[0].contains(states, tol=1e-9 * L)
        first_out = int(np.argmin(inside0))
        assert first_out > 0 and not inside0[first_out]
        # the last state in the cell is the switch state, on the outlet face
        assert _outlet_distance(v, f, states[first_out - 1])[()] < 1e-7 * L


@pytest.mark.slow
@settings(max_examples=25)
@given(cell_and_starts(margin=0.05), st.floats(2.0, 30.0), st.floats(0.0, 2 * np.pi), st.floats(0.1, 2.0))
def test_velocity_error_decays_exponentially(data, K, angle, speed):
    """e = qdot - X obeys e(t) = e(0) exp(-K t) along simulated trajectories (MATH §5)."""
    v, f, q = data
    fs, goal = two_cell_free_space(v, f)
    dep = deploy(fs, goal, method="given")
    L = np.sqrt(shapely.Polygon(v).area)
    vel = speed * np.tile([np.cos(angle), np.sin(angle)], (len(q), 1))
    res = simulate(dep, q, velocities=vel, dynamic=True, K=K, kind="unit", rtol=1e-9, atol=1e-13 * L,
                   t_max=3.0 / K)
    c = dep.cells[0]
    for k in range(len(q)):
        t, y = res.t[k], res.states[k]
        inside = np.cumprod(c.contains(y[:, :2]) & (np.min(c.distances(y[:, :2]), axis=-1) > 1e-6 * L)).astype(bool)
        t, y = t[inside], y[inside]
        e = y[:, 2:] - c.field(y[:, :2], kind="unit")
        pred = e[0] * np.exp(-K * t)[:, None]
        err = np.linalg.norm(e - pred, axis=1)
        assert np.all(err <= 1e-5 * np.linalg.norm(e[0]) + 1e-7), err.max()


@pytest.mark.slow
def test_batched_arrival_times_match_solve_ivp():
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    starts = ex.starts
    res = simulate(dep, starts, kind="unit", rtol=1e-9, atol=1e-12)
    for k, s in enumerate(starts):
        st_ref, t_ref = solve_ivp_trajectory(dep, s, kind="unit", rtol=1e-9, atol=1e-12, t_max=1e3)
        assert st_ref == res.status[k] == "reached_goal"
        assert res.time[k] == pytest.approx(t_ref, rel=1e-5)


def test_statuses_left_free_space_timed_out_unreachable():
    geom = shapely.union_all([shapely.box(0, 0, 4, 1), shapely.box(5, 0, 6, 1)])
    dep = deploy(FreeSpace(geom), (3.5, 0.5))
    # a fast start heading out through the bottom wall leaves the free space
    res = simulate(dep, [[1.0, 0.5], [1.0, 0.5], [5.5, 0.5]], velocities=[[0, -50.0], [0, 0], [0, 0]],
                   dynamic=True, K=1.0, t_max=50.0)
    assert res.status.tolist() == ["left_free_space", "reached_goal", "unreachable"]
    assert res.cells[2] == ()
    # the exit point is on the wall y = 0
    assert abs(res.final[0, 1]) < 1e-8
    short = simulate(dep, [[0.2, 0.5]], t_max=0.5)
    assert short.status.tolist() == ["timed_out"]
    assert short.time[0] == pytest.approx(0.5)


def test_bad_starts():
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    with pytest.raises(OutsideFreeSpaceError):
        simulate(dep, [[-1.0, 0.0]])
    with pytest.raises(OutsideFreeSpaceError, match="hole"):
        simulate(dep, [[1.5, 3.0]])
    with pytest.raises(InputError):
        simulate(dep, [[np.nan, 1.0]])
    with pytest.raises(InputError):
        simulate(dep, np.zeros((2, 3)))
    with pytest.raises(InputError):
        simulate(dep, [[0.5, 0.5]], velocities=[[1.0, 0.0]])  # kinematic takes no velocity


def test_same_inputs_same_results():
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    a = simulate(dep, ex.starts[:2], dynamic=True, K=20.0, t_max=5.0)
    b = simulate(dep, ex.starts[:2], dynamic=True, K=20.0, t_max=5.0)
    assert np.array_equal(a.time, b.time) and np.array_equal(a.final, b.final)


def test_first_event_locates_the_first_root_of_each_row():
    """The event machinery shared with potnav.hybrid: first sign change, negative at the located state."""
    from potnav.simulation import first_event

    rng = np.random.default_rng(2)
    m = 64
    r1 = rng.uniform(0.01, 0.99, m)
    r2 = np.where(rng.random(m) < 0.5, rng.uniform(0.01, 0.99, m), 2.0)  # a second condition
    has = rng.random(m) < 0.8
    r1 = np.where(has, r1, 3.0)
    first = np.minimum(r1, r2)
    has = first < 1
    y0, y1 = np.zeros((m, 1)), np.ones((m, 1))  # the Hermite interpolant with slopes 1 is y = theta
    calls = []

    def ev(y, idx):
        calls.append(len(y))
        return np.minimum(r1[idx] - y[:, 0], r2[idx] - y[:, 0])

    theta, y_ev, hit = first_event(y0, y1, y1, y1, np.ones(m), np.arange(m), ev)
    assert np.array_equal(hit, has)
    assert np.all(np.abs(theta[has] - first[has]) <= 1e-14)
    assert np.all(theta[~has] == 1.0) and np.array_equal(y_ev[~has], y1[~has])
    assert np.all(ev(y_ev[has], np.flatnonzero(has)) < 0)  # past the event, never before it
    assert len(calls) <= 16  # one call per grid and per narrowing round, whatever m


def test_dormand_prince_step_is_fifth_order():
    from potnav.simulation import dormand_prince_step

    def f(y, idx):
        return np.stack([y[:, 1], -y[:, 0]], axis=1)  # harmonic oscillator

    y0 = np.array([[1.0, 0.0]])
    errs = []
    for h in (0.2, 0.1):
        y1, f1, _ = dormand_prince_step(f, y0, f(y0, None), np.array([h]), None, rtol=1e-6, atol=1e-9)
        errs.append(np.abs(y1[0] - [np.cos(h), -np.sin(h)]).max())
        assert np.allclose(f1, f(y1, None))
    assert 40 < errs[0] / errs[1] < 90  # local error O(h^6)


@pytest.mark.slow
def test_a_stiff_trajectory_ends_stalled_and_the_batch_goes_on(caplog):
    """A dynamic start driven into a vertex of a thin cell: its step size underflows (found by hypothesis)."""
    v = np.array([[-0.08268763950381014, 0.0260791232062851], [-0.031203625001153885, -0.09278090869278469],
                  [0.07600325615399811, -0.03938602478948731], [0.08462468786051833, -0.004053783848127532],
                  [0.09092083796981115, 0.021749017848516784], [0.06216099682706646, 0.07833269096274835]])
    fs, goal = two_cell_free_space(v, 1)
    dep = deploy(fs, goal, method="given")
    q = np.array([[0.03330308571773834, -0.001676647552141551], [0.0554313404962406, 0.007320043087123439]])
    vel = np.tile([0.13509427604275182, 1.9050211189379829], (2, 1))
    K = 7.863656557944442
    L = np.sqrt(shapely.Polygon(v).area)
    with caplog.at_level("WARNING", logger="potnav.simulation"):
        res = simulate(dep, q, velocities=vel, dynamic=True, K=K, kind="unit", rtol=1e-9, atol=1e-13 * L,
                       t_max=3.0 / K)
    assert res.status.tolist() == ["left_free_space", "stalled"]
    assert res.counts()["stalled"] == 1
    assert any("step size underflow for trajectory 1" in r.getMessage() for r in caplog.records)
    assert res.time[1] < 3.0 / K and np.all(np.isfinite(res.final[1]))


def test_public_functions_keep_their_names_after_their_modules_load():
    """``potnav.simulation``/``potnav.decomposition`` are functions even once the same-named submodules are imported."""
    code = ("import potnav.simulation, potnav.decomposition, importlib\n"
            "from potnav import simulate, decompose\n"
            "assert simulate.__name__ == 'simulate' and callable(simulate), simulate\n"
            "assert decompose.__name__ == 'decompose' and callable(decompose), decompose\n"
            "assert importlib.import_module('potnav.simulation').simulate is simulate\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
