"""Property tests of verify.interval.arithmetic: outward rounding and enclosures contain sampled values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from potnav.cell import Cell
from potnav.errors import InputError
from potnav.speed import ConstantSpeed, CornerSlowdown
from tests.strategies import outlet_cells
from verify.interval.arithmetic import Interval, round_down, round_up, sin_cos, sin_cos_any
from verify.interval.gradient import GradInterval
from verify.interval.field import field_enclosure, field_pipeline, speed_pipeline
from helpers import PENTAGON

finite = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)


@given(x=st.lists(finite, min_size=1, max_size=50))
def test_rounding_is_outward_by_at_least_one_ulp(x):
    x = np.array(x)
    assert np.all(round_down(x) <= np.nextafter(x, -np.inf))
    assert np.all(round_up(x) >= np.nextafter(x, np.inf))


def _interval(draw, k):
    a = np.array(draw(st.lists(st.floats(-1e3, 1e3), min_size=k, max_size=k)))
    w = np.array(draw(st.lists(st.floats(0, 10), min_size=k, max_size=k)))
    return Interval.of(a, a + w)


@settings(max_examples=60)
@given(data=st.data())
def test_arithmetic_encloses_samples(data):
    k = 8
    a, b = _interval(data.draw, k), _interval(data.draw, k)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = a.lo + rng.uniform(0, 1, k) * a.width
        y = b.lo + rng.uniform(0, 1, k) * b.width
        for enc, val in (
            (a + b, x + y), (a - b, x - y), (a * b, x * y), (a * 2.5, 2.5 * x), (a * -3.0, -3.0 * x),
            (a.square(), x * x), (a.cube(), x**3), (-a, -x), (3.0 - a, 3.0 - x),
        ):
            assert np.all(enc.contains(val)), enc
        pos = np.abs(x) + 0.5
        P = Interval.of(np.full(k, 0.5), np.maximum(np.abs(a.lo), np.abs(a.hi)) + 0.5)  # holds |x| + 0.5
        assert np.all(P.contains(pos))
        assert np.all(P.recip().contains(1.0 / pos)) and np.all(P.sqrt().contains(np.sqrt(pos)))
        assert np.all((b / P).contains(y / pos))


@given(lo=st.floats(0, np.pi / 2), w=st.floats(0, 1))
def test_sin_cos_enclose(lo, w):
    hi = min(lo + w, np.pi / 2)
    s, c = sin_cos(Interval.of([lo], [hi]))
    for t in np.linspace(lo, hi, 7):
        assert s.contains(np.sin(t))[0] and c.contains(np.cos(t))[0]


def _boxes_in(cell, rng, rel):
    """Up to 40 random box centres in the cell and boxes of half-widths ``rel * L * U(0.1, 1)`` around them."""
    v = cell.vertices
    L = float(np.ptp(v, axis=0).max())
    c = rng.uniform(v.min(axis=0), v.max(axis=0), (200, 2))
    c = c[cell.contains(c)][:40]
    w = rel * L * rng.uniform(0.1, 1.0, (len(c), 2))
    return c, Interval.of(c[:, 0] - w[:, 0], c[:, 0] + w[:, 0]), Interval.of(c[:, 1] - w[:, 1], c[:, 1] + w[:, 1])


@settings(max_examples=25)
@given(cv=outlet_cells(max_vertices=6, collinear=True), kind=st.sampled_from(["gradient", "unit"]),
       seed=st.integers(0, 2**16), rel=st.sampled_from([1e-3, 1e-2, 0.1]))
def test_field_enclosure_contains_sampled_field(cv, kind, seed, rel):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    rng = np.random.default_rng(seed)
    c, x, y = _boxes_in(cell, rng, rel)
    if len(c) == 0:
        return
    enc = field_enclosure(cell, x, y, kind=kind)
    # the GradInterval derivatives of X enclose the exact Jacobian
    Xg, _ = field_pipeline(cell, GradInterval.variable(x, 0), GradInterval.variable(y, 1))
    for _ in range(5):
        q = np.stack([x.lo + rng.uniform(0, 1, len(c)) * x.width, y.lo + rng.uniform(0, 1, len(c)) * y.width], -1)
        X, DX = cell.field_and_jacobian(q, kind=kind)
        Xgrad, DXgrad = cell.field_and_jacobian(q, kind="gradient")
        scale = np.abs(X).max() + 1.0
        for i in range(2):
            assert np.all(enc.X[i].contains(X[:, i], slack=1e-12 * scale))
            for a in range(2):
                sl = 1e-12 * (np.abs(DX).max() + 1.0)
                assert np.all(enc.DX[i][a].contains(DX[:, i, a], slack=sl))
                sl = 1e-12 * (np.abs(DXgrad).max() + 1.0)
                assert np.all(Xg[i].d[a].contains(DXgrad[:, i, a], slack=sl))


def test_enclosure_tightens_with_box_size():
    cell = Cell.build([[0, 0], [2.5, -0.5], [4, 1], [3, 2.5], [0, 2]], outlet=2)
    widths = []
    for h in (1e-2, 1e-3):
        x, y = Interval.of([1.5], [1.5 + h]), Interval.of([1.0], [1.0 + h])
        widths.append(field_enclosure(cell, x, y).DX[0][0].width[0])
    assert widths[1] < 0.2 * widths[0]




@settings(max_examples=20)
@given(cv=outlet_cells(max_vertices=6, collinear=True), kind=st.sampled_from(["gradient", "unit", "speed"]),
       seed=st.integers(0, 2**16), rel=st.sampled_from([1e-3, 1e-2, 0.1]), goal=st.booleans())
def test_goal_and_speed_enclosures_contain_sampled_field(cv, kind, seed, rel, goal):
    """Goal cell (Moebius potential, shaping S) and the speed field (CornerSlowdown) on random boxes."""
    vertices, outlet = cv
    L = float(np.ptp(vertices, axis=0).max())
    prof = CornerSlowdown(v_max=1.7, radius=0.3 * L, vertices=vertices)
    rng = np.random.default_rng(seed)
    if goal:
        w = rng.dirichlet(np.ones(len(vertices)))
        cell = Cell.build(vertices, goal=w @ vertices, speed_profile=prof, goal_a=0.25 * L * L)
    else:
        cell = Cell.build(vertices, outlet=outlet, speed_profile=prof)
    c, x, y = _boxes_in(cell, rng, rel)
    if len(c) == 0:
        return
    enc = field_enclosure(cell, x, y, kind=kind)
    for _ in range(5):
        q = np.stack([x.lo + rng.uniform(0, 1, len(c)) * x.width, y.lo + rng.uniform(0, 1, len(c)) * y.width], -1)
        X, DX = cell.field_and_jacobian(q, kind=kind)
        for i in range(2):
            assert np.all(enc.X[i].contains(X[:, i], slack=1e-12 * (np.abs(X).max() + 1.0)))
            for a in range(2):
                assert np.all(enc.DX[i][a].contains(DX[:, i, a], slack=1e-12 * (np.abs(DX).max() + 1.0)))


def test_goal_enclosure_tightens_with_box_size():
    """Widths of the goal field's enclosures shrink at least linearly with the box (mean-value form)."""
    cell = Cell.build(PENTAGON, goal=[2.0, 1.0], speed_profile=CornerSlowdown(v_max=1.0, radius=0.5, vertices=PENTAGON))
    for kind in ("gradient", "unit", "speed"):
        widths = []
        for h in (1e-2, 1e-3, 1e-4):
            x, y = Interval.of([1.2], [1.2 + h]), Interval.of([0.7], [0.7 + h])
            enc = field_enclosure(cell, x, y, kind=kind)
            widths.append(max(enc.X[0].width[0], enc.DX[0][1].width[0], enc.DX[1][1].width[0]))
        assert widths[1] < 0.2 * widths[0] and widths[2] < 0.2 * widths[1], (kind, widths)
        # and at h = 1e-4 the enclosure is within a few times the true variation (finite differences)
        q = np.array([[1.2, 0.7], [1.2 + 1e-4, 0.7], [1.2, 0.7 + 1e-4], [1.2 + 1e-4, 0.7 + 1e-4]])
        X = cell.field(q, kind=kind)
        assert widths[2] < 50 * (np.ptp(X[:, 0]) + 1e-12), (kind, widths[2], np.ptp(X[:, 0]))


def test_speed_pipeline_closed_forms_and_unknown_profile():
    prof = CornerSlowdown(v_max=2.0, radius=0.7, vertices=[[0.0, 0.0], [1.0, 0.5]])
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 2, (300, 2))
    v, gv = prof.evaluate(q)
    V, Vx, Vy = speed_pipeline(prof, Interval.point(q[:, 0]), Interval.point(q[:, 1]))
    assert np.all(V.contains(v, slack=1e-14)) and np.all(Vx.contains(gv[:, 0], slack=1e-14))
    assert np.all(Vy.contains(gv[:, 1], slack=1e-14))
    # the gradient enclosure (forward mode) matches central differences of v
    Vg = speed_pipeline(prof, GradInterval.variable(Interval.point(q[:, 0]), 0),
                        GradInterval.variable(Interval.point(q[:, 1]), 1))[0]
    e = 1e-6
    fd = (prof.value(q + [e, 0]) - prof.value(q - [e, 0])) / (2 * e)
    assert np.all(Vg.d[0].contains(fd, slack=1e-6))
    assert speed_pipeline(ConstantSpeed(3.0), Interval.point([0.0]), Interval.point([0.0])) == (3.0, None, None)

    class Other:
        def evaluate(self, q):
            return np.ones(np.shape(q)[:-1]), np.zeros(np.shape(q))

    with pytest.raises(InputError, match="no interval version"):
        speed_pipeline(Other(), Interval.point([0.0]), Interval.point([0.0]))


@given(lo=st.floats(-7, 7), w=st.floats(0, 7))
def test_sin_cos_any_enclose(lo, w):
    s, c = sin_cos_any(Interval.of([lo], [lo + w]))
    t = np.linspace(lo, lo + w, 201)
    assert np.all(s.contains(np.sin(t))) and np.all(c.contains(np.cos(t)))
    assert s.lo[0] >= -1 and s.hi[0] <= 1
