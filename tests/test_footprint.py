"""A disk robot's footprint: conservative erosion, components that vanish or split, provenance."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from potnav.errors import GeometryError, InputError
from potnav.footprint import erode, polygon_parts
from potnav.geometry import FreeSpace
from potnav.mapload import load_map
from potnav.occupancy import OccupancyGrid
from potnav.synthmaps import example_map
from potnav.tracing import trace_free
from tests.strategies import free_masks


def _inside_true_erosion(X, E, R) -> bool:
    """E inside X_R: E in X and every point of E at least R from X's boundary (attained on E's boundary)."""
    return bool(X.covers(E)) and float(shapely.distance(X.boundary, E.boundary)) >= R


@given(free_masks(max_side=10), st.floats(0.05, 2.0), st.sampled_from(["mitre", "round"]))
def test_erosion_lies_inside_the_true_erosion(F, R, join):
    X = trace_free(F)
    e = erode(X, R, join_style=join)
    if not e.geometry.is_empty:
        assert e.geometry.is_valid and _inside_true_erosion(X, e.geometry, R)
    # sampled points: the disk of radius R about each lies in X
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = X.bounds
    q = rng.uniform([x0, y0], [x1, y1], size=(400, 2))
    kept = q[shapely.contains_xy(e.geometry, q[:, 0], q[:, 1])] if not e.geometry.is_empty else q[:0]
    assert (shapely.distance(X.boundary, shapely.points(kept)) >= R).all()
    assert shapely.contains_xy(X, kept[:, 0], kept[:, 1]).all()


def test_erosion_is_exact_on_straight_walls():
    room = shapely.box(0, 0, 4, 3)
    e = erode(room, 0.5)
    assert e.geometry.symmetric_difference(shapely.box(0.5, 0.5, 3.5, 2.5)).area < 1e-7
    # around an obstacle's corner the mitre polygon encloses the arc: loss (1 - pi/4) R^2 per corner
    pillar = room.difference(shapely.box(1.5, 1, 2.5, 2))
    exact_area = erode(room, 0.5).geometry.area - (2 * 1 + 2 * 1) * 0.5 - 1 - np.pi * 0.25
    got = erode(pillar, 0.5).geometry.area
    assert got <= exact_area + 1e-6
    assert got == pytest.approx(exact_area - 4 * (1 - np.pi / 4) * 0.25, abs=1e-5)


def test_components_that_split_or_vanish_are_reported():
    free = np.zeros((12, 24), bool)
    free[1:11, 1:10] = True      # room A
    free[1:11, 13:23] = True     # room B
    free[5:7, 10:13] = True      # a 2-pixel corridor joins them
    free[0, 23] = True           # a 1-pixel crumb in the corner: its own component
    X = trace_free(free)
    crumb, rooms = [k for k, p in sorted(enumerate(polygon_parts(X)), key=lambda kp: kp[1].area)]
    e = erode(X, 0.5)
    assert (e.components_before, e.components_after) == (2, 1)
    assert e.vanished == (crumb,) and e.split == ()
    e = erode(X, 1.2)  # the corridor closes: room A and room B are separate
    assert e.split == ((rooms, 2),) and e.vanished == (crumb,) and e.components_after == 2
    assert f"split: {rooms} into 2" in e.summary() and f"vanished: {crumb}" in e.summary()
    assert e.to_dict()["split"] == [[rooms, 2]]


def test_load_map_records_radius_and_files(caplog):
    m = load_map(example_map(), robot_radius=0.3)
    assert m.provenance["robot_radius"] == 0.3 and m.erosion is not None
    assert [f["path"] for f in m.provenance["files"]] == ["map.yaml", "map.pgm"]
    exact = FreeSpace.from_occupancy(example_map())
    assert exact.geometry.covers(m.free_space.geometry)
    assert _inside_true_erosion(exact.geometry, m.free_space.geometry, 0.3)
    assert "robot radius 0.3" in m.free_space.source
    with pytest.raises(GeometryError, match="nothing of"):
        load_map(example_map(), robot_radius=50.0)
    with pytest.raises(InputError, match="robot radius"):
        FreeSpace.from_occupancy(OccupancyGrid(np.zeros((2, 2))), robot_radius=-1.0)


@pytest.mark.parametrize("R", [0.0, 0.1, 0.2, 0.3])
def test_shipped_map_decomposition_is_proven_for_each_radius(R, caplog):
    """The shipped map eroded by R: every cell exactly convex, an exact partition (geometry.decomposition).

    At R = 0.2 three corners of an eroded pixel staircase lie on a 45 degree line but turn right by
    a rounding (1e-16); the decomposition's merge decided that turn by its angle tolerance and
    built a cell that is not convex, which the exact check falsified.
    """
    from potnav import deploy
    from verify.checks.order import check_decomposition
    from verify.model.deployfile import DeploymentSpec

    fs = FreeSpace.from_occupancy(example_map(), robot_radius=R if R else None)
    dep = deploy(fs, (0.0, 0.0))
    res = check_decomposition(DeploymentSpec.from_deployment(dep), unreachable_cells=dep.unreachable)
    assert str(res.status) == "proven", res.summary
    comps = res.evidence["components"]
    assert sum(c["status"] == "reachable" for c in comps) == 1
    if R == 0.2:  # the room the robot no longer fits through: a second component, reported unreachable
        assert len(comps) == 2 and "split: 0 into 2" in caplog.text


def test_merge_decides_a_near_straight_turn_exactly():
    from potnav.geometry import exact_turn

    a, b, c = (3.2000084171999825, -7.999991582800017), (3.300008417199984, -8.099991582800017), \
        (3.5000084171999832, -8.299991582800017)
    ux, uy, vx, vy = b[0] - a[0], b[1] - a[1], c[0] - b[0], c[1] - b[1]
    assert abs(ux * vy - uy * vx) < 1e-15 and exact_turn(a, b, c) == -1  # straight to the eye, right in fact
    assert exact_turn((0.1, 0.1), (0.2, 0.2), (0.30000000000000004, 0.30000000000000004)) == 0
