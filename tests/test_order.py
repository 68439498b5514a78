"""One broken deployment per failure kind, each caught with the right message."""

import numpy as np
import pytest
import shapely

from potnav import deploy
from potnav.examples import maze
from verify.model.deployfile import DeploymentSpec
from verify.checks.order import run_order_checks
from potnav.errors import FormatError

# three unit squares in a row: 0 | 1 | 2, goal in 2
SQ = [
    [[0, 0], [1, 0], [1, 1], [0, 1]],
    [[1, 0], [2, 0], [2, 1], [1, 1]],
    [[2, 0], [3, 0], [3, 1], [2, 1]],
]


def spec(cells=SQ, successor=(1, 2, None), outlet=(1, 1, None), goal=(2.5, 0.5), goal_cell=2, free_space=None):
    return DeploymentSpec.from_parts(cells, successor=list(successor), outlet=list(outlet), goal=goal,
                                     goal_cell=goal_cell, free_space=free_space)


def by_name(results):
    return {r.name: r for r in results}


def test_good_deployment_passes_every_check():
    res = by_name(run_order_checks(spec()))
    assert all(r.status == "proven" for r in res.values()), {k: r.message for k, r in res.items()}


def test_maze_deployment_passes_every_check():
    ex = maze()
    res = run_order_checks(DeploymentSpec.from_deployment(deploy(ex.free_space, ex.goal)))
    assert [r.status for r in res] == ["proven"] * 5


def test_cycle_is_reported_with_its_cells():
    r = by_name(run_order_checks(spec(successor=(1, 0, None), outlet=(1, 3, None))))["order.in_tree"]
    assert r.status == "falsified" and "cycle" in r.message
    assert sorted(r.evidence["cycle"]) == [0, 1]


def test_missing_cell_leaves_a_gap():
    fs = shapely.box(0, 0, 3, 1)
    r = by_name(run_order_checks(spec(cells=SQ[1:], successor=(1, None), outlet=(1, None), goal_cell=1,
                                      free_space=fs)))["geometry.decomposition"]
    assert r.status == "falsified" and r.evidence["missing_area"] == 1.0 and r.cells == (0,)


def test_stranded_cell_is_listed():
    r = by_name(run_order_checks(spec(successor=(None, 2, None), outlet=(None, 1, None))))
    assert r["order.in_tree"].status == "falsified" and "without a successor" in r["order.in_tree"].message


def test_outlet_not_shared_with_target():
    # cell 0's outlet is its bottom face, not the face shared with cell 1
    r = by_name(run_order_checks(spec(outlet=(0, 1, None))))["order.outlets"]
    assert r.status == "falsified" and "not the shared segment" in r.message and r.cells == (0,)
    # target not adjacent at all
    r = by_name(run_order_checks(spec(successor=(2, 2, None), outlet=(1, 1, None))))["order.outlets"]
    assert r.status == "falsified" and r.evidence["bad"][0]["shared_length"] == 0


def test_non_convex_cell():
    ell = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
    top = [[1, 1], [2, 1], [2, 2], [1, 2]]
    r = by_name(run_order_checks(spec(cells=[ell, top], successor=(1, None), outlet=(2, None), goal=(1.5, 1.5),
                                      goal_cell=1)))["geometry.decomposition"]
    assert r.status == "falsified" and r.evidence["nonconvex"] == [0]


def test_overlapping_cells():
    cells = [SQ[0], [[0.5, 0], [2, 0], [2, 1], [0.5, 1]], SQ[2]]
    r = by_name(run_order_checks(spec(cells=cells)))["geometry.decomposition"]
    assert r.status == "falsified" and [0, 1] in r.evidence["overlaps"]


def test_goal_outside():
    r = by_name(run_order_checks(spec(goal=(5.0, 0.5))))["geometry.goal"]
    assert r.status == "falsified" and "outside" in r.message
    r = by_name(run_order_checks(spec(goal=(0.5, 0.5))))["geometry.goal"]
    assert r.status == "falsified" and "not in its goal cell" in r.message


def test_other_component_is_reported_not_failed():
    cells = SQ + [[[5, 0], [6, 0], [6, 1], [5, 1]]]
    r = by_name(run_order_checks(spec(cells=cells, successor=(1, 2, None, None), outlet=(1, 1, None, None))))
    assert r["order.in_tree"].status == "falsified"  # cell 3 has no successor
    assert r["order.complete"].evidence["other_component"] == [3]


def test_deployment_file_round_trip_and_errors(tmp_path):
    s = spec()
    text = s.to_json()
    assert DeploymentSpec.from_json(text).to_json() == text
    p = tmp_path / "d.json"
    p.write_text(text)
    assert DeploymentSpec.load(p).to_json() == text
    bad = [
        ("{", "not valid JSON"),
        ('{"format": "x"}', "format"),
        (text.replace('"goal_cell": 2', '"goal_cell": 7'), "out of range"),
        (text.replace('"outlet": 1', '"outlet": "a"', 1), "integer or null"),
        (text.replace('"version": 1', '"version": 9'), "version"),
    ]
    for t, msg in bad:
        with pytest.raises(FormatError, match=msg):
            DeploymentSpec.from_json(t)
    with pytest.raises(FormatError, match="finite"):
        DeploymentSpec.from_parts(SQ, successor=[1, 2, None], outlet=[1, 1, None], goal=(np.nan, 0), goal_cell=2)


def test_spec_to_deployment_keeps_the_given_order():
    # an outlet must be a whole shared segment: the file splits the big cell's top edge itself
    big = [[0, 0], [2, 0], [2, 1], [1, 1], [0, 1]]
    a = [[0, 1], [1, 1], [1, 2], [0, 2]]
    b = [[1, 1], [2, 1], [2, 2], [1, 2]]
    s = DeploymentSpec.from_parts([big, a, b], successor=[2, 2, None], outlet=[2, 1, None], goal=(1.5, 1.5),
                                  goal_cell=2)
    assert all(r.status == "proven" for r in run_order_checks(s)), [r.message for r in run_order_checks(s)]
    dep = s.to_deployment()
    assert dep.successor == (2, 2, None)
    # Dijkstra would send cell 0 to either neighbour; the given order is kept
    assert np.allclose(dep.outlet_segment(0), [[2, 1], [1, 1]])
    unsplit = DeploymentSpec.from_parts([[[0, 0], [2, 0], [2, 1], [0, 1]], a, b], successor=[2, 2, None],
                                        outlet=[2, 1, None], goal=(1.5, 1.5), goal_cell=2)
    r = {x.name: x for x in run_order_checks(unsplit)}["order.outlets"]
    assert r.status == "falsified" and r.cells == (0,)
