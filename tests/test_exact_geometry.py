"""Exact geometry checks: the counterexamples that a relative tolerance certified, random exact
partitions (proven) and their one-ulp mutations (falsified), evidence that agrees with the status,
and free spaces of several components (the goal's certified, the others listed as unreachable)."""

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import given
from hypothesis import strategies as st

from potnav import deploy
from potnav.examples import maze
from potnav.geometry import FreeSpace
from reports.certificate import render_html, render_markdown
from verify.certify.driver import certify
from verify.model.deployfile import DeploymentSpec
from verify.checks.exact_geometry import (
    convexity_defects_exact,
    exact_ints,
    orient_sign,
    point_location,
    twice_area_exact,
)
from verify.checks.exact_partition import face_contacts, partition_residual
from verify.checks.order import check_decomposition, check_goal, check_outlets, run_order_checks

SQ = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]], [[2, 0], [3, 0], [3, 1], [2, 1]]]


def row_spec(cells, free_space=None, goal=(2.5, 0.5)):
    """Cells in a row, each targeting the next, the last holding the goal."""
    n = len(cells)
    return DeploymentSpec.from_parts(cells, successor=list(range(1, n)) + [None], outlet=[1] * (n - 1) + [None],
                                     goal=goal, goal_cell=n - 1, free_space=free_space)


def with_free_space(spec, fs):
    return DeploymentSpec.from_parts(spec.cells, successor=list(spec.successor), outlet=list(spec.outlet),
                                     goal=spec.goal, goal_cell=spec.goal_cell, free_space=fs,
                                     parameters=spec.parameters)


def notch(fs, side: float):
    """``fs`` with a ``side x side`` square added outside the middle of its first exterior edge."""
    ring = np.asarray(fs.exterior.coords)
    a, b = ring[0], ring[1]
    d = (b - a) / np.hypot(*(b - a))
    n = np.array([d[1], -d[0]]) * (1 if fs.exterior.is_ccw else -1)  # points out of a CCW shell
    m = 0.5 * (a + b)
    return shapely.union(fs, shapely.Polygon([m, m + side * d, m + side * (d + n), m + side * n]))


def flags_agree(r) -> None:
    """The decomposition evidence never contradicts the status."""
    ev = r.evidence
    if r.status == "proven":
        assert ev["convex"] and ev["nonconvex"] == [] and ev["partition"] in ("exact", "within_atol")
        if ev["partition"] == "exact":
            assert ev["edges_pair_up"] and ev["unmatched_pieces"] == 0 and ev["areas_equal"]
            assert ev["overlaps"] == [] and ev["missing_area"] == 0
        else:
            assert ev["atol"] > 0 and ev["defect_inradius"] <= ev["atol"]
    else:
        assert r.status == "falsified" and r.cells
        assert not ev["convex"] or ev["partition"] == "no"
        if ev["partition"] == "no":
            assert not (ev["edges_pair_up"] and ev["areas_equal"])
    assert ev["convex"] == (ev["nonconvex"] == [])


@pytest.fixture(scope="module")
def maze_spec():
    ex = maze()
    return DeploymentSpec.from_deployment(deploy(ex.free_space, ex.goal))


# ------------------------------------------------------------------ the counterexamples


def test_uncovered_square_on_a_maze_wall_is_caught(maze_spec):
    r = check_decomposition(maze_spec)
    assert r.status == "proven" and r.evidence["partition"] == "exact"
    bad = check_decomposition(with_free_space(maze_spec, notch(maze_spec.free_space, 2.5e-4)))
    assert bad.status == "falsified" and bad.cells and bad.evidence["missing_area"] > 0
    assert "matched neither" in bad.message
    flags_agree(r), flags_agree(bad)


def test_uncovered_square_on_a_1000_wide_map_is_caught():
    fs = shapely.box(0, 0, 1000, 500)
    cells = [[[0, 0], [500, 0], [500, 500], [0, 500]], [[500, 0], [1000, 0], [1000, 500], [500, 500]]]
    spec = row_spec(cells, free_space=notch(fs, 0.03), goal=(700, 200))
    r = check_decomposition(spec)
    assert r.status == "falsified" and r.cells == (1,)  # the notch is on the right wall, cell 1's edge
    assert r.evidence["missing_area"] == pytest.approx(0.03 ** 2)
    assert check_decomposition(row_spec(cells, free_space=fs, goal=(700, 200))).status == "proven"


def test_overlap_of_1e9_is_caught_and_named():
    cells = [SQ[0], [[1 - 1e-9, 0], [2, 0], [2, 1], [1 - 1e-9, 1]], SQ[2]]
    r = check_decomposition(row_spec(cells, free_space=shapely.box(0, 0, 3, 1)))
    assert r.status == "falsified" and r.evidence["overlaps"] == [[0, 1]] and set(r.cells) == {0, 1}
    assert "overlap" in r.message
    flags_agree(r)


def test_gap_of_1e9_is_caught_and_named():
    cells = [SQ[0], [[1 + 1e-9, 0], [2, 0], [2, 1], [1 + 1e-9, 1]], SQ[2]]
    r = check_decomposition(row_spec(cells, free_space=shapely.box(0, 0, 3, 1)))
    assert r.status == "falsified" and set(r.cells) == {0, 1} and r.evidence["overlaps"] == []
    assert r.evidence["missing_area"] == pytest.approx(1e-9, rel=1e-6)
    flags_agree(r)
    # a local tolerance in map units accepts it, and says so; a larger gap is still caught
    ok = check_decomposition(row_spec(cells, free_space=shapely.box(0, 0, 3, 1)), atol=1e-6)
    assert ok.status == "proven" and ok.evidence["partition"] == "within_atol" and "not exact" in ok.message
    flags_agree(ok)
    wide = [SQ[0], [[1 + 1e-3, 0], [2, 0], [2, 1], [1 + 1e-3, 1]], SQ[2]]
    assert check_decomposition(row_spec(wide, free_space=shapely.box(0, 0, 3, 1)), atol=1e-6).status == "falsified"


def test_reflex_vertex_of_180_plus_1e9_degrees_is_caught():
    dip = 0.5 * np.tan(np.radians(0.5e-9))  # the top edge bends down at (0.5, 1 - dip): 180 + 1e-9 deg inside
    assert dip > 0
    low = [[0, 0], [1, 0], [1, 1], [0.5, 1 - dip], [0, 1]]
    top = [[0, 1], [0.5, 1 - dip], [1, 1], [1, 2], [0, 2]]
    spec = DeploymentSpec.from_parts([low, top], successor=[1, None], outlet=[2, None], goal=(0.5, 1.5),
                                     goal_cell=1, free_space=shapely.box(0, 0, 1, 2))
    r = check_decomposition(spec)
    assert r.status == "falsified" and r.evidence["nonconvex"] == [0] and r.cells == (0,)
    assert r.evidence["nonconvex_detail"][0]["vertex"] == 3 and "reflex" in r.message
    assert r.evidence["edges_pair_up"]  # it is a partition; only convexity fails
    flags_agree(r)


def test_clockwise_doubly_wound_and_spiky_cells_are_not_convex():
    sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    star = [[np.cos(t), np.sin(t)] for t in 4 * np.pi * np.arange(5) / 5]  # turns left, winds twice
    spike = [[0, 0], [1, 0], [2, 0], [1, 0]]  # collinear, reversing at (2, 0) and (0, 0)
    got = {d["cell"]: d["reason"] for d in convexity_defects_exact([sq, sq[::-1], star, spike])}
    assert sorted(got) == [1, 2, 3]
    assert "2 times" in got[2] and "spike" in got[3]


# ------------------------------------------------------------------ predicates


def test_orientation_is_exact_where_floats_round():
    # the float determinant of these is 0.0; the rationals turn left
    assert orient_sign([0.1, 0.3], [0.39, 1.17], [0.2, 0.6]) == 1
    a = np.array([0.1, 0.3])
    for t in (0.7, 1.1, 1.3, 3.3, 0.9):
        b, c = np.array([0.3 * t, 0.9 * t]), np.array([0.2, 0.6])
        A, B, C = (np.array([Fraction(x) for x in p]) for p in (a, b, c))
        det = (A[0] - C[0]) * (B[1] - C[1]) - (A[1] - C[1]) * (B[0] - C[0])
        assert orient_sign(a, b, c) == (det > 0) - (det < 0)
    assert orient_sign([0, 0], [1e-200, 0], [0, 1e-200]) == 1  # products underflow: decided exactly
    assert [x.tolist() for x in exact_ints(([0.75, -2.0],))] == [[3, -8]]


def test_exact_area_and_point_location():
    tri = [[0, 0], [0.1, 0], [0.1, 0.1]]
    assert twice_area_exact([tri])[0] == Fraction(0.1) * Fraction(0.1)
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    hole = np.array([[0.25, 0.25], [0.25, 0.75], [0.75, 0.75], [0.75, 0.25]])  # clockwise
    assert point_location([0.5, 0.5], [sq, hole]) == "outside"
    assert point_location([0.1, 0.5], [sq, hole]) == "inside"
    assert point_location([0.25, 0.5], [sq, hole]) == "boundary"


def test_goal_on_the_free_space_boundary_or_a_cell_face():
    spec = row_spec(SQ, goal=(3.0, 0.5))
    assert check_goal(spec).status == "falsified"
    on_face = row_spec(SQ, goal=(2.0, 0.5))  # on the face between cells 1 and 2: in the closed goal cell
    assert check_goal(on_face).status == "proven"


def test_outlet_is_exactly_the_shared_segment():
    tiny = [SQ[0], [[1, 0], [2, 0], [2, 1], [1, 1 - 2 ** -40], [1, 1]], SQ[2]]  # cell 1 splits its left face
    spec = DeploymentSpec.from_parts(tiny, successor=[1, 2, None], outlet=[1, 1, None], goal=(2.5, 0.5),
                                     goal_cell=2, free_space=shapely.box(0, 0, 3, 1))
    r = check_outlets(spec)
    assert r.status == "proven"
    # cell 0 -> 1: the left face of 1 is split, yet cell 0's outlet is wholly shared; 1's outlet (face 1) too
    half = DeploymentSpec.from_parts([[[0, 0], [1, 0], [1, 2], [0, 2]], [[1, 0], [2, 0], [2, 1], [1, 1]],
                                      [[1, 1], [2, 1], [2, 2], [1, 2]]], successor=[1, None, 1], outlet=[1, None, 0],
                                     goal=(1.5, 0.5), goal_cell=1, free_space=shapely.box(0, 0, 2, 2))
    bad = check_outlets(half)
    assert bad.status == "falsified" and bad.cells == (0,) and "only part" in bad.message
    assert bad.evidence["bad"][0]["shared_length"] == 1.0


# ------------------------------------------------------------------ random exact partitions


@st.composite
def partitions(draw):
    """A rectangle cut into columns, each column into rows (T-junctions between columns), some
    rectangles into two triangles; dyadic cuts, then a dyadic translation and a power-of-two scale."""
    den = 2 ** draw(st.integers(1, 12))
    ncol = draw(st.integers(1, 4))
    xs = sorted(draw(st.sets(st.integers(1, 4 * den - 1), min_size=ncol - 1, max_size=ncol - 1)))
    xs = [0] + xs + [4 * den]
    cells = []
    for x0, x1 in zip(xs[:-1], xs[1:]):
        nrow = draw(st.integers(1, 4))
        ys = [0] + sorted(draw(st.sets(st.integers(1, 4 * den - 1), min_size=nrow - 1, max_size=nrow - 1))) + [4 * den]
        for y0, y1 in zip(ys[:-1], ys[1:]):
            if draw(st.booleans()):
                cells += [[[x0, y0], [x1, y0], [x1, y1]], [[x0, y0], [x1, y1], [x0, y1]]]
            else:
                cells.append([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    off = np.array([draw(st.integers(-2 ** 20, 2 ** 20)), draw(st.integers(-2 ** 20, 2 ** 20))]) / 2 ** 10
    scale = 2.0 ** draw(st.integers(-30, 30))
    cells = [(np.array(c, float) / den + off) * scale for c in cells]
    fs = shapely.box(*((off * scale).tolist()), *(((off + 4) * scale).tolist()))
    return cells, fs


def partition_spec(cells, fs):
    goal = cells[0].mean(axis=0)
    n = len(cells)
    return DeploymentSpec.from_parts(cells, successor=[None] * n, outlet=[None] * n, goal=goal, goal_cell=0,
                                     free_space=fs)


@given(partitions(), st.data())
def test_random_exact_partitions_are_proven_and_their_mutations_caught(part, data):
    cells, fs = part
    spec = partition_spec(cells, fs)
    r = check_decomposition(spec)
    assert r.status == "proven" and r.evidence["partition"] == "exact", r.message
    flags_agree(r)
    assert check_goal(spec).status == "proven"
    # move one corner of one cell by one ulp: no longer a partition (or not convex), and the cell is named
    k = data.draw(st.integers(0, len(cells) - 1))
    v = data.draw(st.integers(0, len(cells[k]) - 1))
    axis, up = data.draw(st.integers(0, 1)), data.draw(st.booleans())
    moved = [c.copy() for c in cells]
    moved[k][v, axis] = np.nextafter(moved[k][v, axis], np.inf if up else -np.inf)
    bad = check_decomposition(partition_spec(moved, fs))
    assert bad.status == "falsified" and k in bad.cells, bad.message
    flags_agree(bad)


@given(partitions())
def test_face_contacts_match_a_shapely_oracle(part):
    cells, _ = part
    pairs, length = face_contacts(cells)
    polys = [shapely.Polygon(c) for c in cells]
    expect = {}
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            L = polys[i].boundary.intersection(polys[j].boundary).length
            if L > 0:
                expect[(i, j)] = L
    assert sorted(map(tuple, pairs.tolist())) == sorted(expect)
    for (i, j), L in zip(pairs.tolist(), length.tolist()):
        assert L == pytest.approx(expect[(i, j)], rel=1e-12)


def test_partition_residual_of_a_hole():
    outer = np.array([[0, 0], [3, 0], [3, 3], [0, 3]], float)
    hole = np.array([[1, 1], [1, 2], [2, 2], [2, 1]], float)  # clockwise
    ring = [[[0, 0], [3, 0], [3, 1], [0, 1]], [[0, 2], [3, 2], [3, 3], [0, 3]],
            [[0, 1], [1, 1], [1, 2], [0, 2]], [[2, 1], [3, 1], [3, 2], [2, 2]]]
    assert partition_residual(ring, [outer, hole]) == ([], 0)
    pieces, n = partition_residual(ring, [outer])  # without the hole: its square is uncovered
    assert n == 4 and all(p.on_boundary is False for p in pieces)


# ------------------------------------------------------------------ several components

TOUCHING = "MULTIPOLYGON (((0 0, 2 0, 2 2, 0 2, 0 0)), ((2 2, 4 2, 4 4, 2 4, 2 2)))"
APART = "MULTIPOLYGON (((0 0, 2 0, 2 2, 0 2, 0 0)), ((5 0, 7 0, 7 1, 6 2, 5 2, 5 0)))"


@pytest.mark.parametrize("wkt, area", [(TOUCHING, 4.0), (APART, 3.5)])
def test_other_components_are_unreachable_not_a_failure(wkt, area):
    dep = deploy(FreeSpace.from_wkt(wkt), (1, 1))
    spec = DeploymentSpec.from_deployment(dep)
    res = {r.name: r for r in run_order_checks(spec, unreachable_cells=dep.unreachable)}
    assert all(r.holds for r in res.values()), {k: r.message for k, r in res.items()}
    r = res["geometry.decomposition"]
    comps = r.evidence["components"]
    assert [c["status"] for c in comps] == ["reachable", "unreachable"]
    n = len(spec.cells)
    assert comps[1]["area"] == area and comps[1]["cells"] == []
    assert comps[1]["unreachable_cells"] == list(range(n, n + len(dep.unreachable)))
    assert "unreachable" in r.message and f"area {area:g}" in r.message
    flags_agree(r)
    # without the other component's cells it is still listed (with its area), still not a failure
    alone = check_decomposition(spec)
    assert alone.status == "proven" and alone.evidence["components"][1]["unreachable_cells"] == []


def test_certify_lists_the_unreachable_component(tmp_path):
    p = tmp_path / "two.wkt"
    p.write_text(APART)
    doc = certify(p, goal=(1, 1), executor=ThreadPoolExecutor(1), out=tmp_path / "out")
    assert doc["summary"]["holds"]
    far = doc["summary"]["unreachable"]
    assert far["components"] == [1] and far["area"] == 3.5 and far["cells"]
    assert [c["id"] for c in doc["unreachable_cells"]] == far["cells"]
    assert all(c["component"] == 1 for c in doc["unreachable_cells"])
    assert "unreachable" in doc["summary"]["message"]
    for text in (render_markdown(doc), render_html(doc)):
        assert "unreachable" in text and "3.5" in text and "Components" in text


def test_cli_certify_of_two_components_exits_0_and_lists_the_unreachable_one(tmp_path):
    p = tmp_path / "touch.wkt"
    p.write_text(TOUCHING)
    out = tmp_path / "out"
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-m", "verify.cli", "certify", str(p), "--goal", "1,1", "--out", str(out),
                           "--jobs", "1"], capture_output=True, text=True, cwd=root,
                          env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}, timeout=600)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "certificate.json").read_text())
    assert [c["status"] for c in doc["components"]] == ["reachable", "unreachable"]
    assert doc["components"][1]["area"] == 4.0 and doc["summary"]["unreachable"]["components"] == [1]
    assert "unreachable" in (out / "report.md").read_text()
