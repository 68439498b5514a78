"""Property tests of verify.interval: outward rounding and enclosures contain sampled values."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from potnav.cell import Cell
from tests.strategies import outlet_cells
from verify.interval import GradInterval, Interval, _dn, _up, field_enclosure, field_pipeline, sin_cos

finite = st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False)


@given(x=st.lists(finite, min_size=1, max_size=50))
def test_rounding_is_outward_by_at_least_one_ulp(x):
    x = np.array(x)
    assert np.all(_dn(x) <= np.nextafter(x, -np.inf))
    assert np.all(_up(x) >= np.nextafter(x, np.inf))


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


@settings(max_examples=25)
@given(cv=outlet_cells(max_vertices=6, collinear=True), kind=st.sampled_from(["gradient", "unit"]),
       seed=st.integers(0, 2**16), rel=st.sampled_from([1e-3, 1e-2, 0.1]))
def test_field_enclosure_contains_sampled_field(cv, kind, seed, rel):
    vertices, outlet = cv
    cell = Cell.build(vertices, outlet=outlet)
    rng = np.random.default_rng(seed)
    L = float(np.ptp(vertices, axis=0).max())
    lo_v, hi_v = vertices.min(axis=0), vertices.max(axis=0)
    c = rng.uniform(lo_v, hi_v, (200, 2))
    c = c[cell.contains(c)][:40]
    if len(c) == 0:
        return
    w = rel * L * rng.uniform(0.1, 1.0, (len(c), 2))
    x, y = Interval.of(c[:, 0] - w[:, 0], c[:, 0] + w[:, 0]), Interval.of(c[:, 1] - w[:, 1], c[:, 1] + w[:, 1])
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
