"""Prototype (issue 12 item 2): one closed form written once over an abstract number type.

Two representative pieces of the float/interval twins:
  * OutletPotential.derivatives (straight-line arithmetic)  vs verify.interval.field._outlet_derivatives
  * diskmap._rho_terms (a branch: the centre blend)          vs verify.interval.field._blend
written once over an `ops` object; FloatOps for numpy float64 arrays, IntervalOps for Interval.
Measures the float path (CPU time, time.process_time) against potnav's hand-written float code,
and checks bitwise equality of the float results and containment of the interval results.
"""
import math
import sys
import time

import numpy as np

from potnav.diskmap import _rho_terms
from potnav.potential import OutletPotential
from verify.interval.arithmetic import Interval, select_branches
from verify.interval.field import _blend, _outlet_derivatives, _no_tape


class FloatOps:
    """Number-type operations for numpy float arrays."""

    sq = staticmethod(lambda v: v * v)
    recip = staticmethod(lambda v: 1.0 / v)
    tape = staticmethod(lambda v: v)
    const = staticmethod(lambda c: c)

    @staticmethod
    def branch(u, e2, inner, outer):
        """Both branches evaluated where needed: np.where on the condition u < e2."""
        return tuple(np.where(u < e2, vi, vo) for vi, vo in zip(inner(u), outer(u)))


class IntervalOps:
    """Number-type operations for Interval (outward rounded)."""

    sq = staticmethod(lambda v: v.square())
    recip = staticmethod(lambda v: v.recip())
    tape = staticmethod(lambda v: v)
    const = staticmethod(Interval.point)

    @staticmethod
    def branch(u, e2, inner, outer):
        """Each branch on u restricted to its side of e2; a box meeting both takes the hull."""
        ins, outs = u.lo < e2.hi, u.hi >= e2.lo
        ui = u.intersect(Interval(np.zeros_like(u.lo), np.full_like(u.lo, e2.hi)))
        uo = u.intersect(Interval(np.full_like(u.lo, e2.lo), np.full_like(u.lo, np.inf)))
        return tuple(select_branches(ins, outs, vi, vo) for vi, vo in zip(inner(ui), outer(uo)))


def outlet_derivatives(ops, pot, x, y):
    """(g_x, g_y, h_xx, h_xy, h_yy) of OutletPotential, written once."""
    k = pot.V_b / math.pi
    inv = []
    for alpha in (pot.alpha0, pot.alpha1):
        zx = math.cos(alpha) - x
        zy = math.sin(alpha) - y
        m = ops.tape(ops.recip(ops.sq(zx) + ops.sq(zy)))
        inv.append((ops.tape(zx * m), ops.tape(-(zy * m))))
    (re0, im0), (re1, im1) = inv
    gx = ops.tape(k * (im0 - im1))
    gy = ops.tape(k * (re0 - re1))
    sq_re = (re0 - im0) * (re0 + im0) - (re1 - im1) * (re1 + im1)
    sq_im = 2.0 * (re0 * im0 - re1 * im1)
    hxx = ops.tape(k * sq_im)
    return gx, gy, hxx, ops.tape(k * sq_re), -hxx


def rho_terms(ops, u, e):
    """(rho, a, b) of the centre blend, written once (the float grouping of potnav.diskmap)."""
    def inner(v):
        return (v * (3.0 / (4.0 * e) - v / (8.0 * e**3)) + 3.0 * e / 8.0,
                3.0 / (2.0 * e) - v / (2.0 * e**3), v * 0.0 - 1.0 / e**3)

    def outer(v):
        t = v ** 0.5 if not hasattr(v, "sqrt") else v.sqrt()
        inv_t = ops.recip(t)
        return t, inv_t, -(inv_t * inv_t * inv_t)

    return ops.branch(u, ops.const(e * e), inner, outer)


def cpu(f, n):
    """CPU seconds per call of f (best of 5 batches of n calls)."""
    best = math.inf
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(n):
            f()
        best = min(best, (time.process_time() - t0) / n)
    return best


def main():
    pot = OutletPotential(0.3, 1.9)
    rng = np.random.default_rng(0)
    print("k, outlet: hand float us, generic float us, ratio | blend: hand us, generic us, ratio")
    for k in (1, 16, 4096):
        r = np.sqrt(rng.uniform(0, 0.81, k))
        th = rng.uniform(0, 2 * np.pi, k)
        x, y = r * np.cos(th), r * np.sin(th)
        a = pot.derivatives(x, y)
        b = outlet_derivatives(FloatOps, pot, x, y)
        assert all(np.array_equal(p, q) for p, q in zip(a, b)), "outlet: float bytes differ"
        u = rng.uniform(0, 0.5, k)
        e = 0.3
        with np.errstate(all="ignore"):
            ra, rb = _rho_terms(u, e), rho_terms(FloatOps, u, e)
        same_blend = all(np.array_equal(p, q) for p, q in zip(ra, rb))
        n = 2000 if k < 100 else 200
        t_hand = cpu(lambda: pot.derivatives(x, y), n)
        t_gen = cpu(lambda: outlet_derivatives(FloatOps, pot, x, y), n)
        with np.errstate(all="ignore"):
            b_hand = cpu(lambda: _rho_terms(u, e), n)
            b_gen = cpu(lambda: rho_terms(FloatOps, u, e), n)
        print(f"{k:5d}  {t_hand*1e6:8.1f} {t_gen*1e6:8.1f} {t_gen/t_hand:5.2f} | "
              f"{b_hand*1e6:8.1f} {b_gen*1e6:8.1f} {b_gen/b_hand:5.2f}  blend bytes equal: {same_blend}")
    # interval path: the generic version encloses the float values and matches the twin's widths
    k = 256
    r = np.sqrt(rng.uniform(0, 0.81, k))
    th = rng.uniform(0, 2 * np.pi, k)
    x, y = r * np.cos(th), r * np.sin(th)
    X, Y = Interval(x - 1e-6, x + 1e-6), Interval(y - 1e-6, y + 1e-6)
    gi = outlet_derivatives(IntervalOps, pot, X, Y)
    tw = _outlet_derivatives(pot, X, Y, _no_tape)
    fl = pot.derivatives(x, y)
    print("interval outlet: encloses float", all(bool(np.all(g.contains(f))) for g, f in zip(gi, fl)),
          "| width generic/twin max", max(float(np.max((g.hi - g.lo) / (t.hi - t.lo))) for g, t in zip(gi, tw)))
    t_twin = cpu(lambda: _outlet_derivatives(pot, X, Y, _no_tape), 200)
    t_geni = cpu(lambda: outlet_derivatives(IntervalOps, pot, X, Y), 200)
    print(f"interval outlet k={k}: twin {t_twin*1e6:.1f} us, generic {t_geni*1e6:.1f} us, ratio {t_geni/t_twin:.2f}")
    U = Interval(np.full(k, 0.05), np.full(k, 0.12))  # meets both branches at e = 0.3 (e^2 = 0.09)
    bi, bt = rho_terms(IntervalOps, U, 0.3), _blend(U, 0.3)
    print("interval blend: width generic/twin max",
          max(float(np.max((g.hi - g.lo) / (t.hi - t.lo))) for g, t in zip(bi, bt) if np.all(t.hi > t.lo)))


if __name__ == "__main__":
    sys.exit(main())
