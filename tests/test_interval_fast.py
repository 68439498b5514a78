"""The fast interval paths against independent references.

* :class:`GradInterval` keeps value and gradient as one ``(3, k)`` interval: every rule must give
  the same floats as the rule written component by component with :class:`Interval` (the
  reference below), including the ``nan`` widening at ``0 * inf`` and ``inf - inf``;
* its enclosures contain float samples of value and gradient, and the exact value (mpmath, 50
  digits) at a few points;
* the gain's box bounds of many boxes at once equal the bounds of one box per call (same floats)
  and its frame enclosures contain the float frame at sampled points;
* deep rounds of :func:`verify.interval.bnb.best_first` record exactly the boxes evaluated.
"""

from __future__ import annotations

import mpmath
import numpy as np

from potnav.cell import Cell
from verify.gain.boxes import BoxSearch, halve
from verify.gain.ratio import reduced_frame
from verify.interval.arithmetic import Interval
from verify.interval.gradient import GradInterval
from verify.interval.bnb import LEAF, SPLIT, Problem, best_first, decode_tree
from helpers import PENTAGON


def _rand_interval(rng, k, special=False):
    a = rng.uniform(-3, 3, k)
    w = rng.uniform(0, 2, k)
    lo, hi = a, a + w
    if special:  # zeros, infinite ends
        lo[:3], hi[:3] = 0.0, [0.0, 1.0, np.inf]
        lo[3], hi[3] = -np.inf, 2.0
    return Interval(lo, hi)


def _rand_grad(rng, k, special=False):
    return GradInterval(_rand_interval(rng, k, special), (_rand_interval(rng, k), _rand_interval(rng, k)))


def _ref_mul(a, b):
    """The product rule component by component (b a GradInterval, an Interval or a float)."""
    if not isinstance(b, (GradInterval, Interval)):
        return a.v * b, (a.d[0] * b, a.d[1] * b)
    if isinstance(b, Interval):
        z = Interval(np.zeros_like(b.lo), np.zeros_like(b.lo))
        b = (b, (z, z))
    else:
        b = (b.v, b.d)
    return a.v * b[0], tuple(a.d[i] * b[0] + a.v * b[1][i] for i in range(2))


def _same(g, ref):
    v, d = ref
    for got, want in ((g.v, v), (g.d[0], d[0]), (g.d[1], d[1])):
        assert np.array_equal(got.lo, want.lo) and np.array_equal(got.hi, want.hi)


def test_stacked_gradient_rules_give_the_componentwise_floats():
    rng = np.random.default_rng(3)
    k = 40
    for special in (False, True):
        a, b = _rand_grad(rng, k, special), _rand_grad(rng, k)
        c = _rand_interval(rng, k, special)
        _same(a * b, _ref_mul(a, b))
        _same(a * c, _ref_mul(a, c))
        _same(a * 2.5, _ref_mul(a, 2.5))
        z = Interval(np.zeros(k), np.zeros(k))
        _same(a + b, (a.v + b.v, (a.d[0] + b.d[0], a.d[1] + b.d[1])))
        _same(a - c, (a.v - c, (a.d[0] - z, a.d[1] - z)))
        _same(1.5 - a, (Interval.point(1.5) - a.v, (z - a.d[0], z - a.d[1])))
        _same(-a, (-a.v, (-a.d[0], -a.d[1])))
        r = a.v.recip()
        r2 = -(r.square())
        _same(a.recip(), (r, (a.d[0] * r2, a.d[1] * r2)))
        tv = a.v * 2.0
        _same(a.square(), (a.v.square(), (a.d[0] * tv, a.d[1] * tv)))
        t = a.v.sqrt()
        h = (t * 2.0).recip()
        _same(a.sqrt(), (t, (a.d[0] * h, a.d[1] * h)))
        _same(a.intersect(c), (a.v.intersect(c), a.d))


def _f_float(x, y):
    u = x * y + x * x + 1.5
    return (y - 2.0) / u, ((y - 2.0) * -(y + 2 * x) / u**2, (u - (y - 2.0) * x) / u**2)


def test_gradient_encloses_samples_and_the_exact_value():
    rng = np.random.default_rng(5)
    k = 30
    xl, yl = rng.uniform(0.2, 2.0, k), rng.uniform(-1.0, 1.0, k)
    X, Y = Interval(xl, xl + 0.05), Interval(yl, yl + 0.03)
    x, y = GradInterval.variable(X, 0), GradInterval.variable(Y, 1)
    f = (y - 2.0) * (x * y + x.square() + 1.5).recip()
    for _ in range(20):
        px, py = xl + rng.uniform(0, 0.05, k), yl + rng.uniform(0, 0.03, k)
        val, (dx, dy) = _f_float(px, py)
        assert np.all(f.v.contains(val)) and np.all(f.d[0].contains(dx)) and np.all(f.d[1].contains(dy))
    mpmath.mp.dps = 50
    P = GradInterval.variable(Interval.point(xl), 0), GradInterval.variable(Interval.point(yl), 1)
    fp = (P[1] - 2.0) * (P[0] * P[1] + P[0].square() + 1.5).recip()
    for i in range(0, k, 7):  # the exact value at the box corner, in 50 digits
        mx, my = mpmath.mpf(float(xl[i])), mpmath.mpf(float(yl[i]))
        exact = (my - 2) / (mx * my + mx * mx + mpmath.mpf(1.5))
        assert mpmath.mpf(float(fp.v.lo[i])) <= exact <= mpmath.mpf(float(fp.v.hi[i]))
        assert mpmath.mpf(float(f.v.lo[i])) <= exact <= mpmath.mpf(float(f.v.hi[i]))


def _boxes(search, n, rng):
    b = search.initial(4, np.array([0.3, 1.4]))
    while b.shape[0] < 4 * n:
        b = halve(b, rng.integers(0, 3, b.shape[0]))
        b = b[search.meets_omega(b)]
    return b[rng.choice(b.shape[0], n, replace=False)]


def test_box_bounds_of_many_boxes_equal_one_box_per_call_and_contain_samples():
    rng = np.random.default_rng(7)
    cell = Cell.build(PENTAGON, outlet=3)
    search = BoxSearch(cell, "gradient", 0.5, 2.0, 0.3, 16)
    b = _boxes(search, 12, rng)
    ub, score = search.bound(*b.T)
    for i in range(b.shape[0]):
        ub1, score1 = search.bound(*b[i:i + 1].T)
        assert ub1[0] == ub[i] and np.array_equal(score1[0], score[i])
    M, _ = search.frame_enclosure(b)
    cart = b[b[:, 6] < 0]
    Mc, _ = search.frame_enclosure(cart)
    for _ in range(10):
        q = np.stack([rng.uniform(cart[:, 0], cart[:, 1]), rng.uniform(cart[:, 2], cart[:, 3])], -1)
        X, DX = cell.field_and_jacobian(q, kind="gradient")
        Mf = reduced_frame(X[:, 0], X[:, 1], DX[:, 0, 0], DX[:, 0, 1], DX[:, 1, 0], DX[:, 1, 1])
        for enc, val in zip(Mc, Mf):
            assert np.all(enc.contains(val, slack=1e-12 * (1 + np.abs(val))))
    assert len(M) == 4


def _halving_problem():
    def evaluate(b):
        codes = np.where(b[:, 0] >= 0.75, 1, LEAF).astype(np.uint8)  # [0.75, 1] "outside"
        keep = codes == LEAF
        return codes, b[keep, 1:] - b[keep, :1], int(keep.sum())

    def split(b, v):
        m = b.mean(axis=1)
        return np.concatenate([np.c_[b[:, 0], m], np.c_[m, b[:, 1]]]), np.full(len(b), SPLIT, np.uint8)

    return Problem(evaluate=evaluate, final=lambda b, v: v[:, 0] < 0.01, key=lambda b, v: -v[:, 0], split=split,
                   inherit=lambda v, c: np.concatenate([v / 2, v / 2]), prune=lambda b: b[:, 0] < 0.75)


def test_deep_rounds_record_exactly_the_boxes_evaluated():
    p = _halving_problem()
    flat = best_first(p, np.array([[0.0, 1.0]]), max_boxes=10_000, batch=8, round_boxes=0)
    deep = best_first(p, np.array([[0.0, 1.0]]), max_boxes=10_000, batch=8, round_boxes=64)
    assert flat.converged and deep.converged and deep.iterations < flat.iterations
    for s in (flat, deep):
        def halves(b, c):
            m = b.mean(axis=1)
            return np.concatenate([np.c_[b[:, 0], m], np.c_[m, b[:, 1]]])

        nodes, codes = decode_tree(s.tree, halves)
        leaves = nodes[codes == LEAF]
        outside = nodes[codes == 1]
        assert nodes.shape[0] - outside.shape[0] == s.evaluated  # every kept node counted once
        assert np.all(outside[:, 0] >= 0.75) and np.all(leaves[:, 0] < 0.75)
        cover = np.concatenate([leaves, outside])
        order = np.argsort(cover[:, 0])
        assert cover[order[0], 0] == 0.0 and cover[order[-1], 1] == 1.0
        assert np.array_equal(cover[order[1:], 0], cover[order[:-1], 1])  # a partition of [0, 1]
        assert np.array_equal(np.sort(leaves[:, 0]), np.sort(s.boxes[:, 0]))


def test_gain_bench_baseline_bounds_the_recorded_leaves_one_per_call_with_the_same_floats():
    from verify.bench.gain_bench import one_box_at_a_time
    from verify.gain.bound import gain_bound

    cell = Cell.build(PENTAGON, outlet=3)
    g = gain_bound(cell, delta=0.3, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.2), rtol=0.2, falsifier_starts=1)
    vec, loop, same = one_box_at_a_time(cell, g.to_dict(), n=6)
    assert same and vec > 0 and loop > 0
