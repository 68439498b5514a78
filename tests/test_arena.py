"""The polyanya arena mesh with its MovingAI scenarios (MIT licence, Cui & Harabor 2017)."""

import numpy as np
import pytest

from potnav import FreeSpace, deploy, simulate
from helpers import DATA, scenarios


@pytest.fixture(scope="module")
def arena():
    return FreeSpace.from_mesh(DATA / "arena.mesh")


@pytest.mark.slow
def test_every_scenario_reaches_its_goal_kinematically(arena):
    pairs = scenarios(DATA / "arena.scen")
    assert len(pairs) == 160
    comps = arena.components()
    by_goal: dict[tuple, list] = {}
    for s, g in pairs:
        by_goal.setdefault(tuple(g), []).append(s)
    failures = []
    n_same = n_diff = 0
    for g, starts in by_goal.items():
        dep = deploy(arena, g)
        starts = np.array(starts)
        res = simulate(dep, starts, kind="unit", record=False)
        same = np.array([any(c.contains(_pt(s)) for c in comps if c.contains(_pt(g))) for s in starts])
        n_same += int(same.sum())
        n_diff += int((~same).sum())
        # same component: reaches the goal; other component: reported unreachable
        expect = np.where(same, "reached_goal", "unreachable")
        bad = np.flatnonzero(res.status != expect)
        failures += [(g, tuple(starts[k]), res.status[k]) for k in bad]
    assert failures == []
    assert n_same == 160 and n_diff == 0  # the arena is one connected component


def _pt(p):
    import shapely

    return shapely.Point(*p)


def test_arena_merged_mesh_deploys(arena):
    merged = FreeSpace.from_mesh(DATA / "arena-merged.mesh")
    assert merged.area == pytest.approx(arena.area)
    s, g = scenarios(DATA / "arena.scen")[-1]
    dep = deploy(merged, g)
    res = simulate(dep, [s], kind="unit")
    assert res.status[0] == "reached_goal"
