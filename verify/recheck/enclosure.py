r"""An outward-rounded interval evaluator of an outlet cell's gradient field along a segment (MATH §2-3).

Self-contained: numpy and the standard library only (no solver, nothing of potnav or of the rest of
:mod:`verify`).  Every operation rounds to nearest and then moves each end one to two ulps outward
(``x -+ (|x| 2^-52 + 2^-1074)``), which holds the exact result of the operation on the exact inputs;
a NaN end (``0 * inf``, ``inf - inf``) means the whole line.

The field is the one of the parameters the certificate records per outlet cell (``proof.field``;
the floats the controller runs with): centre ``c``, rotation ``R``, per supporting line
``m_i = n_i / d_i(q_x)``, ``g = beta(q_x)^(1/N)``, blend radius ``epsilon``, exit points
``E_0, E_1`` (``(cos, sin)`` of the exit angles) and ``k = V_b / pi``.  With ``r = q - c``:

.. math::

    \tilde\beta = g\prod_i (1 + m_i^T r),\quad w = |r| + \tilde\beta,\quad
    \varphi = R r / w,\quad D\varphi = (R - \varphi\,\nabla w^T)/w,\quad
    \nabla w = r/|r| + \nabla\tilde\beta,

(outside the blend disk ``|r| >= epsilon``, which holds on every outlet: its distance to ``c`` is
at least ``2 epsilon``), :math:`f' = 1/(E_0 - p) - 1/(E_1 - p)`, :math:`\nabla\gamma_d =
k(\operatorname{Im} f', \operatorname{Re} f')` and :math:`X = -D\varphi^T\nabla\gamma_d(\varphi)`.

Along the segment ``q(t) = a + t (b - a)`` every quantity is carried as a *centred jet*
(:class:`Jet`): an enclosure at the piece's midpoint, one over the piece and one of its
``t``-derivative over the piece; after each operation the piece enclosure is intersected with the
mean-value form ``mid + d (T - t_m)``.  Both are enclosures of the same real quantity, so the
intersection is one; it keeps the dependency blow-up from compounding.

Examples
--------
>>> r = 6.123233995736766e-17  # the unit square, outlet the top face (1, 1) -> (0, 1): turned by pi/2
>>> F = {"center": [0.5, 0.5], "rotation": [r, -1.0, 1.0, r], "g": 0.5, "epsilon": 0.25,
...      "m": [[0.0, 2.0], [-2.0, 0.0], [0.0, -2.0], [2.0, 0.0]], "k": 0.3183098861837907,
...      "E": [[-0.7071067811865475, -0.7071067811865476], [-0.7071067811865475, 0.7071067811865476]]}
>>> X0lo, X0hi, X1lo, X1hi = segment_field(F, (1.0, 1.0), (0.0, 1.0), np.array([0.5]), np.array([0.5]))
>>> bool(-1e-13 < X0lo[0] <= X0hi[0] < 1e-13), round(float(X1lo[0]), 6)  # normal to the outlet, outward
(True, 3.073872)
"""

from __future__ import annotations

import numpy as np

__all__ = ["outlet_disk_gradient", "segment_field"]

_INF = np.inf


_EPS, _TINY = 2.0 ** -52, 5e-324


def _dn(x):
    """``x`` moved down by one to two ulps (a round-to-nearest result is at most half an ulp off).

    ``x - (|x| 2^-52 + 2^-1074)``: cheaper than ``np.nextafter``; ``+inf`` gives NaN, which every
    caller treats as the whole line.
    """
    return x - (np.abs(x) * _EPS + _TINY)


def _up(x):
    """``x`` moved up by one to two ulps (:func:`_dn`)."""
    return x + (np.abs(x) * _EPS + _TINY)


class Iv:
    """Intervals ``[lo, hi]`` (numpy arrays) with outward-rounded ``+ - *``, ``recip``, ``sqrt``, ``square``."""

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi=None):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = self.lo if hi is None else np.asarray(hi, dtype=float)

    @staticmethod
    def of(v) -> Iv:
        """``v`` as an interval (a float or array is the exact point)."""
        return v if isinstance(v, Iv) else Iv(v)

    def __add__(self, o):
        """Return the sum."""
        o = Iv.of(o)
        return Iv(_dn(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __neg__(self):
        """Return the negation."""
        return Iv(-self.hi, -self.lo)

    def __sub__(self, o):
        """Return the difference."""
        return self + (-Iv.of(o))

    def __rsub__(self, o):
        """Return the difference ``o - self``."""
        return Iv.of(o) + (-self)

    def __mul__(self, o):
        """Return the product."""
        o = Iv.of(o)
        with np.errstate(invalid="ignore"):
            a, b, c, d = self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi
            lo, hi = np.minimum(np.minimum(a, b), np.minimum(c, d)), np.maximum(np.maximum(a, b), np.maximum(c, d))
        bad = np.isnan(lo)  # 0 * inf (NaN propagates through minimum): the whole line
        return Iv(np.where(bad, -_INF, _dn(lo)), np.where(bad, _INF, _up(hi)))

    __rmul__ = __mul__

    def square(self) -> Iv:
        """``x^2`` (tighter than ``x * x`` when the interval holds 0)."""
        a, b = np.abs(self.lo), np.abs(self.hi)
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, _dn(np.minimum(a, b) ** 2))
        return Iv(lo, _up(np.maximum(a, b) ** 2))

    def recip(self) -> Iv:
        """``1/x``; the whole line if the interval holds 0."""
        zero = (self.lo <= 0) & (self.hi >= 0)
        with np.errstate(divide="ignore"):
            return Iv(np.where(zero, -_INF, _dn(1.0 / self.hi)), np.where(zero, _INF, _up(1.0 / self.lo)))

    def sqrt(self) -> Iv:
        """``sqrt(x)`` of the non-negative part."""
        return Iv(np.maximum(_dn(np.sqrt(np.maximum(self.lo, 0.0))), 0.0), _up(np.sqrt(np.maximum(self.hi, 0.0))))

    def meet(self, o: Iv) -> Iv:
        """Return the intersection with ``o`` (both enclose the same quantity)."""
        return Iv(np.maximum(self.lo, o.lo), np.minimum(self.hi, o.hi))


class Jet:
    """A quantity along ``t``: enclosures at the midpoint (``m``), over the piece (``v``) and of ``d/dt`` (``d``).

    ``off`` is the enclosure of ``T - t_m``, shared by every jet of one evaluation.
    """

    __slots__ = ("m", "v", "d", "off")

    def __init__(self, m: Iv, v: Iv, d: Iv, off: Iv):
        self.m, self.d, self.off = m, d, off
        self.v = v.meet(m + d * off)

    def _c(self, o):
        if isinstance(o, Jet):
            return o
        o = Iv.of(o)
        return Jet(o, o, Iv(np.zeros_like(self.v.lo)), self.off)

    def __add__(self, o):
        """Return the sum."""
        o = self._c(o)
        return Jet(self.m + o.m, self.v + o.v, self.d + o.d, self.off)

    __radd__ = __add__

    def __neg__(self):
        """Return the negation."""
        return Jet(-self.m, -self.v, -self.d, self.off)

    def __sub__(self, o):
        """Return the difference."""
        return self + (-self._c(o))

    def __rsub__(self, o):
        """Return the difference ``o - self``."""
        return self._c(o) + (-self)

    def __mul__(self, o):
        """Return the product."""
        o = self._c(o)
        return Jet(self.m * o.m, self.v * o.v, self.d * o.v + self.v * o.d, self.off)

    __rmul__ = __mul__

    def square(self) -> Jet:
        """``x^2``, derivative ``2 x x'``."""
        return Jet(self.m.square(), self.v.square(), self.v * self.d * 2.0, self.off)

    def recip(self) -> Jet:
        """``1/x``, derivative ``-x'/x^2``."""
        r = self.v.recip()
        return Jet(self.m.recip(), r, -(self.d * r.square()), self.off)

    def sqrt(self) -> Jet:
        """``sqrt(x)``, derivative ``x'/(2 sqrt(x))``."""
        s = self.v.sqrt()
        return Jet(self.m.sqrt(), s, self.d * (s * 2.0).recip(), self.off)


def _segment(a, b, t_lo, t_hi) -> tuple[Jet, Jet]:
    """Jets of ``x(t), y(t)`` on the pieces ``[t_lo, t_hi]`` of the segment ``a -> b``."""
    T = Iv(t_lo, t_hi)
    tm = 0.5 * T.lo + 0.5 * T.hi
    off = Iv(_dn(T.lo - tm), _up(T.hi - tm))
    out = []
    for k in range(2):
        e = Iv(float(b[k])) - float(a[k])
        out.append(Jet(e * Iv(tm) + float(a[k]), e * T + float(a[k]), e * Iv(np.ones_like(tm)), off))
    return out[0], out[1]


def segment_field(F: dict, a, b, t_lo, t_hi):
    r"""Enclosures of the gradient field ``X`` over the pieces ``P([t_lo, t_hi])`` of the segment ``a -> b``.

    Parameters
    ----------
    F : dict
        The field's parameters (module notes): ``center`` ``[x, y]``, ``rotation``
        ``[r00, r01, r10, r11]``, ``m`` ``[[m_x, m_y], ...]``, ``g``, ``epsilon``, ``E`` ``[[x, y], [x, y]]``, ``k``.
    a, b : sequence of 2 float
        The segment's ends.
    t_lo, t_hi : numpy.ndarray, shape (P,)
        The pieces, ``0 <= t_lo <= t_hi <= 1``.

    Returns
    -------
    tuple of 4 numpy.ndarray, shape (P,)
        ``X0 lo, X0 hi, X1 lo, X1 hi``: the exact-real field at every point of each real piece lies in
        the rectangle (``-inf``/``inf`` where the enclosure is not finite).
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        x, y = _segment(a, b, np.asarray(t_lo, dtype=float), np.asarray(t_hi, dtype=float))
        return tuple(v for X in _field(F, x, y) for v in _finite(X.v))


def _finite(v: Iv) -> tuple:
    bad = np.isnan(v.lo) | np.isnan(v.hi)
    return np.where(bad, -_INF, v.lo), np.where(bad, _INF, v.hi)


def _field(F: dict, x: Jet, y: Jet) -> tuple[Jet, Jet]:
    """``(X0, X1)`` as jets (module notes)."""
    (cx, cy), (r00, r01, r10, r11) = F["center"], F["rotation"]
    rx, ry = x - float(cx), y - float(cy)
    g = float(F["g"])
    f, gx, gy = None, None, None  # beta~ and its gradient, by the product rule factor by factor
    for mx, my in F["m"]:
        d = rx * float(mx) + ry * float(my) + 1.0
        if f is None:
            f, gx, gy = d * g, rx * 0.0 + g * float(mx), rx * 0.0 + g * float(my)
        else:
            f, gx, gy = f * d, gx * d + f * float(mx), gy * d + f * float(my)
    t = (rx.square() + ry.square()).sqrt()  # |r| >= epsilon on an outlet: rho(t) = t, rho'(t) / t = 1 / t
    inv_t = t.recip()
    inv_w = (t + f).recip()
    p0 = (rx * float(r00) + ry * float(r01)) * inv_w
    p1 = (rx * float(r10) + ry * float(r11)) * inv_w
    wx, wy = rx * inv_t + gx, ry * inv_t + gy
    j00, j01 = (float(r00) - p0 * wx) * inv_w, (float(r01) - p0 * wy) * inv_w
    j10, j11 = (float(r10) - p1 * wx) * inv_w, (float(r11) - p1 * wy) * inv_w
    ggx, ggy = outlet_disk_gradient(F, p0, p1)
    return -(j00 * ggx + j10 * ggy), -(j01 * ggx + j11 * ggy)


def outlet_disk_gradient(F: dict, p0, p1):
    r"""Return :math:`\nabla\gamma_d(p)` of an outlet cell on the disk, from its exit points ``E`` and ``k``.

    :math:`f'(p) = 1/(E_0 - p) - 1/(E_1 - p)` (MATH §3), so the gradient is
    :math:`k\,(\operatorname{Im}, \operatorname{Re})` of the difference; works on any enclosure type
    with ``square``, ``recip`` and the arithmetic operators (:class:`Iv`, or the series of
    :mod:`verify.recheck.series`).

    Parameters
    ----------
    F : dict
        The cell's recorded field parameters (``E``: the two exit points on the circle, ``k``).
    p0, p1 : enclosure
        The disk point's coordinates.
    """
    re, im = [], []
    for ex, ey in F["E"]:
        zx, zy = float(ex) - p0, float(ey) - p1
        mm = (zx.square() + zy.square()).recip()  # 1 / (E - p) = conj(z) / |z|^2
        re.append(zx * mm)
        im.append(-(zy * mm))
    k = float(F["k"])
    return (im[0] - im[1]) * k, (re[0] - re[1]) * k
