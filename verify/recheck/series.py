r"""Interval Taylor series in ``(x, y)`` and the frame of a cell's field over boxes (MATH §2-4, §6).

Self-contained: numpy and :class:`verify.recheck.enclosure.Iv` only.  A :class:`Ser` holds, per box,
the Taylor coefficients :math:`\partial^\alpha f/\alpha!` (``|alpha| <= n <= 3``) twice: at the box's
midpoint (row ``m``) and enclosing them over the whole box (row ``b``).  Sums and products are the
truncated series arithmetic; ``1/u`` and ``sqrt(u)`` compose the series with the function's Taylor
polynomial at the value (over the box: its derivatives over the value's enclosure, so the result
holds the exact coefficients at every point of the box).  After every operation each box
coefficient below the top order is intersected with its mean-value form
:math:`c_\alpha(\mathrm{mid}) + \sum_k (\alpha_k + 1)\,c_{\alpha + e_k}(\mathrm{box})\,(q_k - \mathrm{mid}_k)`:
both enclose the same real quantity, and the intersection keeps the dependency blow-up of plain
interval arithmetic from compounding.

:func:`frame` runs the cell's field through it: :math:`\varphi = R r/(\rho_\epsilon(|r|) + \tilde\beta)`
to order 3, :math:`X = -D\varphi^T\nabla\gamma_d(\varphi)` to order 2 (outlet step potential, or the
goal Moebius potential :math:`\nabla F = (1 - |c|^2)(p - c)(1 - \bar cp)/|1 - \bar cp|^4`), and the
frame entries :math:`M_{ee}, M_{ep}, M_{pe}, M_{pp}` of the ``gradient`` field or of the ``unit``
field :math:`m\hat X` (``m = 1``, or the goal shaping ``S``) to order 1, whose box rows are the
enclosures.  The blend :math:`\rho_\epsilon` is C2, not C3, on its circle: a box that meets the
circle takes the hull of both branches (each a valid enclosure of its own points).

Examples
--------
>>> F = {"center": [0.5, 0.5], "rotation": [6.123233995736766e-17, -1.0, 1.0, 6.123233995736766e-17],
...      "g": 0.5, "epsilon": 0.25, "m": [[0.0, 2.0], [-2.0, 0.0], [0.0, -2.0], [2.0, 0.0]],
...      "k": 0.3183098861837907, "E": [[-0.7071067811865475, -0.7071067811865476],
...                                     [-0.7071067811865475, 0.7071067811865476]]}
>>> M = frame(F, np.array([[0.3, 0.31, 0.4, 0.41]]), "unit")
>>> [bool(m.lo[0] <= m.hi[0]) for m in M], float(M[0].hi[0])
([True, True, True, True], 0.0)
"""

from __future__ import annotations

import numpy as np

from verify.recheck.enclosure import Iv, outlet_disk_gradient

__all__ = ["Ser", "frame"]

IDX = [(i, k - i) for k in range(4) for i in range(k, -1, -1)]
_POS = {a: j for j, a in enumerate(IDX)}
_NC = (1, 3, 6, 10)
_PAIRS = [[[(_POS[a], _POS[(g[0] - a[0], g[1] - a[1])]) for a in IDX if a[0] <= g[0] and a[1] <= g[1]]
           for g in IDX[:_NC[n]]] for n in range(4)]


def _sum(terms):
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


class Ser:
    """Taylor coefficients (module notes) at the midpoint (``m``) and over the box (``b``), order ``n``.

    Parameters
    ----------
    m, b : list of Iv
        The coefficients (in the order of ``IDX``) at the midpoint and over the box.
    n : int
        The order.
    off : tuple of 2 Iv
        ``(x - x_mid, y - y_mid)`` over the box, shared by the series of one evaluation.
    """

    __slots__ = ("m", "b", "n", "off")

    def __init__(self, m: list, b: list, n: int, off):
        self.m, self.b, self.n, self.off = m, b, n, off
        for j, (i, k) in enumerate(IDX[:_NC[n - 1]] if n else ()):
            mv = m[j] + b[_POS[(i + 1, k)]] * off[0] * float(i + 1) + b[_POS[(i, k + 1)]] * off[1] * float(k + 1)
            b[j] = b[j].meet(mv)

    @staticmethod
    def variables(lo, hi, n: int = 3):
        """Return the series of ``x`` and ``y`` over the boxes ``lo <= (x, y) <= hi``.

        Parameters
        ----------
        lo, hi : numpy.ndarray, shape (N, 2)
            The boxes' corners.
        n : int
            The order.
        """
        mid = np.clip(0.5 * lo + 0.5 * hi, lo, hi)
        z, one = Iv(np.zeros(lo.shape[0])), Iv(np.ones(lo.shape[0]))
        off = tuple(Iv(np.nextafter(lo[:, a] - mid[:, a], -np.inf), np.nextafter(hi[:, a] - mid[:, a], np.inf))
                    for a in range(2))
        out = []
        for a in range(2):
            rest = [one if j == 1 + a else z for j in range(1, _NC[n])]
            out.append(Ser([Iv(mid[:, a])] + rest, [Iv(lo[:, a], hi[:, a])] + rest, n, off))
        return out

    def _map(self, fn, n=None) -> Ser:
        n = self.n if n is None else n
        return Ser([fn(c) for c in self.m[:_NC[n]]], [fn(c) for c in self.b[:_NC[n]]], n, self.off)

    def _const(self, fm, fb) -> Ser:
        return Ser([fm(self.m[0])] + self.m[1:], [fb(self.b[0])] + self.b[1:], self.n, self.off)

    def __add__(self, o) -> Ser:
        """Return the sum (a series, a float or an ``Iv`` of shape ``(N,)``)."""
        if not isinstance(o, Ser):
            return self._const(lambda c: c + o, lambda c: c + o)
        n = min(self.n, o.n)
        return Ser([a + b for a, b in zip(self.m[:_NC[n]], o.m)], [a + b for a, b in zip(self.b[:_NC[n]], o.b)], n,
                   self.off)

    __radd__ = __add__

    def __neg__(self) -> Ser:
        """Return the negation."""
        return self._map(lambda c: -c)

    def __sub__(self, o) -> Ser:
        """Return the difference."""
        return self + (-o)

    def __rsub__(self, o) -> Ser:
        """Return ``o - self``."""
        return (-self) + o

    def __mul__(self, o) -> Ser:
        """Return the product (truncated to the lower order)."""
        if not isinstance(o, Ser):
            return self._map(lambda c: c * o)
        n = min(self.n, o.n)
        rows = [[_sum([A[i] * B[j] for i, j in pairs]) for pairs in _PAIRS[n]] for A, B in ((self.m, o.m),
                                                                                          (self.b, o.b))]
        return Ser(rows[0], rows[1], n, self.off)

    __rmul__ = __mul__

    def square(self) -> Ser:
        """Return ``self * self`` with the value's square taken as an interval square (tighter)."""
        s = self * self
        s.m[0], s.b[0] = self.m[0].square().meet(s.m[0]), self.b[0].square().meet(s.b[0])
        return Ser(s.m, s.b, s.n, self.off)

    def truncate(self, n: int) -> Ser:
        """Return the series to order ``n``.

        Parameters
        ----------
        n : int
            At most the series' order.
        """
        return self._map(lambda c: c, n)

    def d(self, a: int) -> Ser:
        """Return the series of the derivative along ``a``, one order lower.

        Parameters
        ----------
        a : int
            0: ``x``, 1: ``y``.
        """
        n = self.n - 1
        ix = [_POS[(i + 1 - a, k + a)] for i, k in IDX[:_NC[n]]]
        w = [float((i + 1) if a == 0 else (k + 1)) for i, k in IDX[:_NC[n]]]
        return Ser([self.m[j] * c for j, c in zip(ix, w)], [self.b[j] * c for j, c in zip(ix, w)], n, self.off)

    def _compose(self, coeffs) -> Ser:
        """``f(self)`` from ``coeffs(value) -> [f(v), f'(v), f''(v)/2, f'''(v)/6]`` (Horner in ``self - value``)."""
        fm, fb = coeffs(self.m[0]), coeffs(self.b[0])
        z = Iv(np.zeros_like(self.m[0].lo))
        h = Ser([z] + self.m[1:], [z] + self.b[1:], self.n, self.off)
        out = Ser([fm[self.n]] + [z] * (_NC[self.n] - 1), [fb[self.n]] + [z] * (_NC[self.n] - 1), self.n, self.off)
        for k in range(self.n - 1, -1, -1):
            out = (out * h)._const(lambda c, k=k: c + fm[k], lambda c, k=k: c + fb[k])
        return out

    def recip(self) -> Ser:
        """Return ``1/self``."""
        def co(v):
            r = v.recip()
            r2 = r.square()
            return [r, -r2, r2 * r, -r2.square()]
        return self._compose(co)

    def sqrt(self) -> Ser:
        """Return ``sqrt(self)`` (of the non-negative part)."""
        def co(v):
            s = v.sqrt()
            r = s.recip()
            r3 = r * r.square()
            return [s, r * 0.5, -(r3 * 0.125), r3 * r.square() * 0.0625]
        return self._compose(co)


def _rho(u: Ser, e: float) -> Ser:
    r"""Return the blend :math:`\rho_\epsilon` of ``t = sqrt(u)`` (MATH §2): ``t`` outside ``epsilon``, a quartic inside."""
    E = Iv(e)
    e3 = E * E * E
    inner = u * ((-(u * (e3 * 8.0).recip())) + Iv(3.0) * (E * 4.0).recip()) + Iv(3.0) * E * 0.125
    outer = u.sqrt()
    e2 = E * E
    sides = [(v.hi < e2.lo, v.lo >= e2.hi) for v in (u.m[0], u.b[0])]  # surely inside, surely outside
    return _blend(inner, outer, sides)


def _blend(inner: Ser, outer: Ser, sides) -> Ser:
    """Per box and row: ``inner`` where surely inside, ``outer`` where surely outside, else the hull."""
    def pick(a, b, si, so):
        lo = np.where(si, a.lo, np.where(so, b.lo, np.minimum(a.lo, b.lo)))
        return Iv(lo, np.where(si, a.hi, np.where(so, b.hi, np.maximum(a.hi, b.hi))))
    rows = [[pick(a, b, *s) for a, b in zip(A, B)] for A, B, s in ((inner.m, outer.m, sides[0]),
                                                                   (inner.b, outer.b, sides[1]))]
    return Ser(rows[0], rows[1], inner.n, inner.off)


def _cmul(a, b):
    """Complex product of ``(re, im)`` pairs."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def _disk_gradient(F: dict, p0: Ser, p1: Ser):
    r"""Series of :math:`\nabla\gamma_d(p)`: the outlet step's (``E``, ``k``) or the goal's (``c``)."""
    if "c" in F:
        cx, cy = (float(v) for v in F["c"])
        den = (1.0 - (p0 * cx + p1 * cy), -(p1 * cx - p0 * cy))  # 1 - conj(c) p
        inv2 = (den[0].square() + den[1].square()).recip()
        num = _cmul((p0 - cx, p1 - cy), den)
        kc = 1.0 - (Iv(cx).square() + Iv(cy).square())
        w = inv2.square() * kc
        return num[0] * w, num[1] * w
    return outlet_disk_gradient(F, p0, p1)


def gradient_field(F: dict, x: Ser, y: Ser):
    r"""Series (order ``x.n - 1``) of the gradient field :math:`X = -D\varphi^T\nabla\gamma_d(\varphi)`."""
    (cx, cy), (r00, r01, r10, r11) = F["center"], F["rotation"]
    rx, ry = x - float(cx), y - float(cy)
    bt = None
    for mx, my in F["m"]:
        d = rx * float(mx) + ry * float(my) + 1.0
        bt = d * float(F["g"]) if bt is None else bt * d
    inv_w = (_rho(rx.square() + ry.square(), float(F["epsilon"])) + bt).recip()
    p0 = (rx * float(r00) + ry * float(r01)) * inv_w
    p1 = (rx * float(r10) + ry * float(r11)) * inv_w
    g0, g1 = _disk_gradient(F, p0.truncate(p0.n - 1), p1.truncate(p1.n - 1))
    return tuple(-(p0.d(a) * g0 + p1.d(a) * g1) for a in range(2))


def frame(F: dict, boxes, kind: str, local=None):
    r"""Enclosures ``(M_ee, M_ep, M_pe, M_pp)`` (``Iv``, shape ``(N,)``) over Cartesian boxes ``(N, 4)``.

    Parameters
    ----------
    F : dict
        The field's parameters (:func:`verify.recheck.enclosure.segment_field`; the goal cell's have
        ``c``, ``goal`` and ``goal_a`` instead of ``E`` and ``k``).
    boxes : numpy.ndarray, shape (N, 4)
        ``x_lo, x_hi, y_lo, y_hi``.
    kind : {"gradient", "unit"}
        The field variant (``unit``: :math:`m\hat X`, ``m`` the goal shaping in the goal cell, else 1).
    local : tuple or None
        ``(O, c, s)``: the boxes are in coordinates ``(u, v)`` with ``q = O + R (u, v)``, ``O`` ``(N, 2)``,
        ``R = [[c, -s], [s, c]]`` (``Iv``, enclosing an exact rotation); the frame entries do not
        depend on the (orthonormal) coordinates.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        x, y = Ser.variables(boxes[:, [0, 2]], boxes[:, [1, 3]])
        if local is not None:
            O, c, sn = local
            x, y = x * c - y * sn + O[:, 0], x * sn + y * c + O[:, 1]
        X0, X1 = gradient_field(F, x, y)
        D = [[X.d(a) for a in range(2)] for X in (X0, X1)]
        X0, X1 = X0.truncate(1), X1.truncate(1)
        inv_n = (X0.square() + X1.square()).sqrt().recip()
        e0, e1 = X0 * inv_n, X1 * inv_n
        De = (D[0][0] * e0 + D[0][1] * e1, D[1][0] * e0 + D[1][1] * e1)
        Dp = (D[0][1] * e0 - D[0][0] * e1, D[1][1] * e0 - D[1][0] * e1)
        M_pe, M_pp = De[1] * e0 - De[0] * e1, Dp[1] * e0 - Dp[0] * e1
        if kind == "gradient":
            M = (e0 * De[0] + e1 * De[1], e0 * Dp[0] + e1 * Dp[1], M_pe, M_pp)
        elif "goal" in F:
            (gx, gy), a = F["goal"], float(F["goal_a"])
            d2 = (x - float(gx)).square() + (y - float(gy)).square()
            S = d2 * (d2 + a).recip()
            Sx, Sy = S.d(0), S.d(1)
            f = S.truncate(1) * inv_n
            M = (Sx * e0 + Sy * e1, Sy * e0 - Sx * e1, M_pe * f, M_pp * f)
        else:
            return (Iv(np.zeros(len(boxes))),) * 2 + tuple(_finite(m.b[0] * 1.0) for m in (M_pe * inv_n,
                                                                                            M_pp * inv_n))
        return tuple(_finite(m.b[0]) for m in M)


def _finite(v: Iv) -> Iv:
    bad = np.isnan(v.lo) | np.isnan(v.hi)
    return Iv(np.where(bad, -np.inf, v.lo), np.where(bad, np.inf, v.hi))
