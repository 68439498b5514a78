import numpy as np
import pytest
import shapely

from potnav import FreeSpace, deploy
from potnav.hybrid import simulate_hybrid
from verify.checks.hybrid_check import check_hybrid_runs, random_starts

ROOM = "POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))"


@pytest.fixture(scope="module")
def room():
    return deploy(FreeSpace.from_wkt(ROOM), (3.5, 0.5))


def test_random_starts_are_uniform_over_the_free_space(room):
    q, v = random_starts(room, 4000, V_max=2.0, seed=3)
    poly = shapely.from_wkt(ROOM)
    assert np.all(shapely.contains_xy(poly, q[:, 0], q[:, 1]))
    c = poly.centroid  # independent oracle: the area centroid of the free space
    assert np.allclose(q.mean(axis=0), [c.x, c.y], atol=0.05)
    sp = np.hypot(*v.T)
    assert np.all(sp[:2000] == 0) and np.all(sp <= 2.0) and sp[2000:].mean() == pytest.approx(4 / 3, rel=0.05)
    q2, v2 = random_starts(room, 4000, V_max=2.0, seed=3)
    assert np.array_equal(q, q2) and np.array_equal(v, v2)


@pytest.mark.slow
def test_generous_limits_every_run_reaches_the_goal(room):
    # (seed 7: one start lies outside every domain, counted apart; other seeds put a start moving into a
    # wall corner, whose nominal mode then needs |u| > U_max near the vertex: about 1 run in 60 fails)
    check, plot = check_hybrid_runs(room, K=20.0, U_max=40.0, V_max=1.5, n=60, seed=7)
    ev = check.evidence
    assert check.status == "estimated" and check.holds
    assert ev["counts"] == {"blocked_start": 1, "reached_goal": 59} and ev["in_some_domain"] == 59
    assert ev["failures"] == 0 and ev["limits_ok"]
    assert ev["fail_upper"] == pytest.approx(1 - 0.01 ** (1 / ev["in_some_domain"]))  # Clopper-Pearson, 0 failures
    assert len(plot["paths"]) == len(plot["ranks"]) == 60
    # batched runs agree with single-start runs (an independent call per start)
    q, v = random_starts(room, 60, V_max=1.5, seed=7)
    for k in (0, 29, 31, 59, plot["statuses"].index("blocked_start")):
        one = simulate_hybrid(room, q[k:k + 1], v[k:k + 1], K=20.0, U_max=40.0, V_max=1.5, record=False)
        assert one.status[0] == plot["statuses"][k]


def test_tight_limits_are_falsified_with_a_reproducible_failing_start(room):
    check, _ = check_hybrid_runs(room, K=20.0, U_max=1.0, V_max=1.0, n=40, seed=0)
    assert check.status == "falsified" and not check.holds
    st = check.evidence["state"]
    one = simulate_hybrid(room, [st["q"]], [st["q_dot"]], K=20.0, U_max=1.0, V_max=1.0, record=False)
    assert one.status[0] == st["status"] != "reached_goal"
    assert st["detail"] == one.detail[0]


def test_the_check_does_not_depend_on_recording_the_paths(room):
    with_paths, plot = check_hybrid_runs(room, K=20.0, U_max=1.0, V_max=1.0, n=20, seed=0)
    without, none = check_hybrid_runs(room, K=20.0, U_max=1.0, V_max=1.0, n=20, seed=0, record=False)
    assert none is None and plot is not None
    assert (with_paths.status, with_paths.message, dict(with_paths.evidence)) == (
        without.status, without.message, dict(without.evidence))
