r"""Vectorized interval arithmetic with outward rounding, and enclosures of a cell's field.

An :class:`Interval` holds ``lo`` and ``hi`` arrays of one shape (many boxes at once).
Every operation rounds outward: after each IEEE operation (correctly rounded to nearest
for ``+ - * /`` and ``sqrt``, error at most half an ulp) the lower bound moves down by
:math:`|x|2^{-52} + 2^{-1074}` (at least one ulp, and the smallest subnormal for
underflow) and the upper bound up, rounding to nearest; after the libm ``sin``/``cos``
(not guaranteed correctly rounded) by two such steps.  So an enclosure holds the exact
real value of the formula for every point of its input boxes.  ``nan`` bounds
(``0 * inf``, ``inf - inf``) widen to the whole line.

:func:`field_pipeline` evaluates the closed-form field of a cell (outlet potential or the
goal cell's Moebius potential, the goal shaping ``S`` and the speed profiles
:class:`~potnav.speed.ConstantSpeed`, :class:`~potnav.speed.CornerSlowdown`;
:mod:`potnav.diskmap`, :mod:`potnav.potential`, :mod:`potnav.cell`) on boxes of points;
:func:`field_pipeline_pair` runs it at box midpoints and, with forward-mode derivative
enclosures (:class:`GradInterval`), over the boxes, re-enclosing every intermediate
quantity in mean-value form; :func:`field_enclosure` returns the final enclosures.

Notation
--------
==============  ===========================================================================
symbol          meaning
==============  ===========================================================================
``[lo, hi]``    an interval; arrays of shape ``(k,)`` for ``k`` boxes
``q``           point of the cell; a box is ``[xlo, xhi] x [ylo, yhi]``
``X, DX``       field and Jacobian, ``DX[i][a]`` encloses :math:`\partial X_i/\partial q_a`
``eta_u``       :math:`\sin^2\vartheta` (see :mod:`verify.gain.symbolic`), not used here
``theta``       orientation error, enclosed by :func:`sin_cos` on ``[0, pi/2]``
``A, B``        :math:`\dot\eta_u = A - KB` (see :mod:`verify.gain.symbolic`)
``K_min``       the certified gain (see :mod:`verify.gain.bound`)
``Omega``       certificate domain (see :mod:`verify.gain.bound`)
``delta``       vertex-neighbourhood radius (see :mod:`verify.gain.bound`)
``c, M``        goal cell: :math:`c = \varphi(q_{goal})`, :math:`M(p) = (p-c)/(1-\bar cp)`,
                potential :math:`F = \tfrac12|M|^2`
``S``           goal shaping :math:`S = D^2/(D^2+a)`, ``D = |q - q_goal|``
``v``           speed profile (``speed`` kind); ``m`` the multiplier of :math:`m\hat X`
==============  ===========================================================================

What the field enclosure covers: the exact-real value of the closed-form field whose
parameters are the cell's stored floats (centre, rotation entries, ``m_i = n_i/d_i(q_x)``,
``g = beta(q_x)^{1/L}``, ``epsilon``, ``E_k = (cos alpha_k, sin alpha_k)`` as computed by
libm, ``V_b/pi``; in the goal cell ``c`` as stored, with :math:`1-|c|^2` enclosed from it, the
goal point and ``a``; the speed profile's ``v``, ``v_max``, ``radius`` and corners).  That field is the exact gradient of a potential with those
parameters, and ``DX`` its exact Jacobian; ``Cell.field`` evaluates it in floating point.

Examples
--------
>>> a = Interval.of([1.0], [2.0])
>>> b = a * a - a  # dependency: wider than the true range [0, 2]
>>> bool(b.lo[0] <= 0.0 and b.hi[0] >= 2.0)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.errors import InputError

__all__ = ["GradInterval", "Interval", "box_offsets", "mean_value", "mean_value_offsets", "round_down", "round_up",
           "select_branches", "sin_cos",
           "sin_cos_any"]

_INF = np.inf


_EPS = 2.0**-52  # |x| * _EPS >= one ulp of x
_TINY = 2.0**-1074  # smallest subnormal: covers underflow


def round_down(x):
    """Return a float strictly below ``x`` by at least one ulp (``nan`` at ``+inf``; see :func:`_fix`).

    Parameters
    ----------
    x : array_like of float
        Values, any shape (``+inf`` gives ``nan``, which interval bounds widen to the whole line).
    """
    t = np.abs(x)
    t *= _EPS
    t += _TINY
    return x - t


def round_up(x):
    """Return a float strictly above ``x`` by at least one ulp.

    Parameters
    ----------
    x : array_like of float
        Values, any shape (``-inf`` gives ``nan``, which interval bounds widen to the whole line).
    """
    t = np.abs(x)
    t *= _EPS
    t += _TINY
    return x + t


def _fix(lo, hi):
    bad = np.isnan(lo) | np.isnan(hi)
    if np.any(bad):
        lo = np.where(bad, -_INF, lo)
        hi = np.where(bad, _INF, hi)
    return lo, hi


_new = object.__new__
_MAX = np.maximum.reduce
_setattr = object.__setattr__


def _iv(lo, hi) -> Interval:
    """Return an :class:`Interval` of fresh bound arrays, without the public constructor's checks."""
    if type(lo) is not np.ndarray or type(hi) is not np.ndarray:
        return Interval(lo, hi)
    lo.setflags(write=False)
    hi.setflags(write=False)
    obj = _new(Interval)
    _setattr(obj, "lo", lo)
    _setattr(obj, "hi", hi)
    return obj


def _outward(lo, hi) -> Interval:
    """Interval ``[round_down(lo), round_up(hi)]`` of freshly computed bounds (rounded in place), ``nan`` widened.

    The same floats as ``Interval(*_fix(round_down(lo), round_up(hi)))``; ``nan`` is looked
    for through the largest rounding step of each bound (``nan`` exactly where a bound is:
    a maximum propagates ``nan``, and a comparison pays no subnormal penalty).
    """
    if type(lo) is not np.ndarray or type(hi) is not np.ndarray or lo.ndim == 0:
        return Interval(*_fix(round_down(lo), round_up(hi)))
    t = np.abs(lo)
    t *= _EPS
    t += _TINY
    lo -= t
    bad = _MAX(t, axis=None)
    t = np.abs(hi, out=t)
    t *= _EPS
    t += _TINY
    hi += t
    if bad != bad or np.isnan(_MAX(t, axis=None)):
        lo, hi = _fix(lo, hi)
    return _iv(lo, hi)


@dataclass(frozen=True)
class Interval:
    r"""Intervals ``[lo, hi]`` elementwise over arrays of one shape (read-only).

    Supports ``+ - *`` with intervals and floats, ``/`` (an interval divisor containing 0
    gives the whole line), unary minus, :meth:`square`, :meth:`sqrt`, :meth:`recip`,
    :meth:`intersect`, :meth:`cube`.  Any shape (broadcast elementwise): a
    :class:`GradInterval` keeps its value and gradient as one interval of shape ``(3, ...)``.

    Attributes
    ----------
    lo, hi : numpy.ndarray, shape (k,)
        Lower and upper bounds, ``lo <= hi``.

    Examples
    --------
    >>> x = Interval.of([-1.0], [2.0])
    >>> float(x.square().lo[0]), float(x.square().hi[0])
    (0.0, 4.000000000000001)
    >>> bool((1.0 / x).lo[0] == -np.inf)
    True
    """

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self):
        """Validate and normalise the fields."""
        for name in ("lo", "hi"):
            a = getattr(self, name)
            if not isinstance(a, np.ndarray):
                a = np.asarray(a, dtype=float)
                object.__setattr__(self, name, a)
            a.setflags(write=False)

    # ----------------------------------------------------------- builders
    @classmethod
    def of(cls, lo, hi) -> Interval:
        """Interval from bounds (copied; ``lo <= hi`` checked).

        Parameters
        ----------
        lo, hi : array_like
            Lower and upper bounds, same shape.

        Raises
        ------
        InputError
            Shapes differ or ``lo > hi`` somewhere.
        """
        lo = np.array(lo, dtype=float)
        hi = np.array(hi, dtype=float)
        if lo.shape != hi.shape or np.any(lo > hi):
            raise InputError("interval bounds must have one shape and lo <= hi")
        return cls(lo, hi)

    @classmethod
    def point(cls, x) -> Interval:
        """Degenerate interval ``[x, x]`` (exact).

        Parameters
        ----------
        x : array_like
            The exact values (floats are exact: no rounding).
        """
        x = np.array(x, dtype=float)
        return cls(x, x.copy())

    # ------------------------------------------------------------ helpers
    @staticmethod
    def _coerce(other):
        if isinstance(other, Interval):
            return other

        x = np.asarray(other, dtype=float)
        return Interval(x, x)

    @property
    def mid(self) -> np.ndarray:
        """Midpoints, shape (k,)."""
        return 0.5 * self.lo + 0.5 * self.hi

    @property
    def width(self) -> np.ndarray:
        """``hi - lo``, shape (k,)."""
        return self.hi - self.lo

    def contains(self, x, *, slack: float = 0.0) -> np.ndarray:
        """Whether ``lo - slack <= x <= hi + slack`` elementwise.

        Parameters
        ----------
        x : array_like
            Values (broadcast against the bounds).
        slack : float, keyword-only
            Absolute widening of both ends.
        """
        x = np.asarray(x, dtype=float)
        return (self.lo - slack <= x) & (x <= self.hi + slack)

    def take(self, index) -> Interval:
        """Sub-array of boxes, ``Interval(lo[index], hi[index])``.

        Parameters
        ----------
        index : int, slice or array_like
            NumPy index of the boxes to keep.
        """
        return _iv(self.lo[index], self.hi[index])

    # ---------------------------------------------------------- arithmetic
    def __neg__(self) -> Interval:
        """Return the negation."""
        return _iv(-self.hi, -self.lo)

    def __add__(self, other) -> Interval:
        """Return the sum with ``other``."""
        if isinstance(other, Interval):
            return _outward(self.lo + other.lo, self.hi + other.hi)
        if isinstance(other, GradInterval):
            return NotImplemented
        x = np.asarray(other, dtype=float)
        return _outward(self.lo + x, self.hi + x)

    __radd__ = __add__

    def __sub__(self, other) -> Interval:
        """Return the difference ``self - other``."""
        if isinstance(other, Interval):
            return _outward(self.lo - other.hi, self.hi - other.lo)
        if isinstance(other, GradInterval):
            return NotImplemented
        x = np.asarray(other, dtype=float)
        return _outward(self.lo - x, self.hi - x)

    def __rsub__(self, other) -> Interval:
        """Return the difference ``other - self``."""
        if isinstance(other, GradInterval):
            return NotImplemented
        x = np.asarray(other, dtype=float)
        return _outward(x - self.hi, x - self.lo)

    def __mul__(self, other) -> Interval:
        """Return the product with ``other``."""
        if isinstance(other, GradInterval):
            return NotImplemented
        if not isinstance(other, Interval):
            if np.ndim(other) == 0:
                c = float(other)
                if c >= 0:
                    return _outward(self.lo * c, self.hi * c)
                return _outward(self.hi * c, self.lo * c)
            other = self._coerce(other)
        with np.errstate(invalid="ignore", over="ignore"):
            p1 = self.lo * other.lo
            p2 = self.lo * other.hi
            p3 = self.hi * other.lo
            p4 = self.hi * other.hi
        if type(p1) is not np.ndarray or p1.ndim == 0:
            lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
            hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
            return _outward(lo, hi)
        # min and max are exact: any association gives the same floats (and nan if any is nan)
        lo = np.minimum(p1, p2)
        hi = np.maximum(p1, p2, out=p1)
        np.minimum(lo, p3, out=lo)
        np.maximum(hi, p3, out=hi)
        np.minimum(lo, p4, out=lo)
        np.maximum(hi, p4, out=hi)
        return _outward(lo, hi)

    __rmul__ = __mul__

    def recip(self) -> Interval:
        """``1/x``; the whole line where the interval meets 0."""
        ok = (self.lo > 0) | (self.hi < 0)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            lo = np.where(ok, round_down(1.0 / self.hi), -_INF)
            hi = np.where(ok, round_up(1.0 / self.lo), _INF)
        return _iv(*_fix(lo, hi))

    def __truediv__(self, other) -> Interval:
        """Return the quotient ``self / other``."""
        if isinstance(other, GradInterval):
            return NotImplemented
        if not isinstance(other, Interval) and np.ndim(other) == 0:
            c = float(other)
            if c == 0:
                raise InputError("division of an interval by zero")
            if c > 0:
                return _outward(self.lo / c, self.hi / c)
            return _outward(self.hi / c, self.lo / c)
        return self * self._coerce(other).recip()

    def __rtruediv__(self, other) -> Interval:
        """Return the quotient ``other / self``."""
        if isinstance(other, GradInterval):
            return NotImplemented
        return self._coerce(other) * self.recip()

    def square(self) -> Interval:
        """``x**2`` (tight: ``[0, ...]`` when the interval meets 0)."""
        a = self.lo * self.lo
        b = self.hi * self.hi
        lo = np.where(self.lo >= 0, a, np.where(self.hi <= 0, b, 0.0))
        hi = np.maximum(a, b)
        return _iv(*_fix(np.where(lo > 0, round_down(lo), lo), round_up(hi)))

    def cube(self) -> Interval:
        """``x**3`` (monotone)."""
        return self.square() * self

    def sqrt(self) -> Interval:
        """``sqrt(max(x, 0))``: callers use it only where the exact values are >= 0."""
        lo = np.maximum(self.lo, 0.0)
        hi = np.maximum(self.hi, 0.0)
        return _iv(np.maximum(round_down(np.sqrt(lo)), 0.0), round_up(np.sqrt(hi)))

    def intersect(self, other) -> Interval:
        """Intersection; callers guarantee it is non-empty where it is used.

        Parameters
        ----------
        other : Interval
            The other enclosure (same shape).
        """
        o = self._coerce(other)
        lo = np.maximum(self.lo, o.lo)
        hi = np.minimum(self.hi, o.hi)
        return _iv(lo, np.maximum(hi, lo, out=hi))


def _const_like(v: Interval, c) -> Interval:
    c = np.broadcast_to(np.asarray(c, dtype=float), np.broadcast_shapes(np.shape(v.lo), np.shape(c)))
    return Interval(c, c)


def _stack3(v: Interval, d0: Interval, d1: Interval, shape=None):
    """``(lo, hi)`` arrays of shape ``(3,) + shape`` holding ``v, d0, d1`` (broadcast)."""
    if shape is None:
        shape = np.broadcast_shapes(np.shape(v.lo), np.shape(d0.lo), np.shape(d1.lo))
    lo = np.empty((3,) + tuple(shape))
    hi = np.empty((3,) + tuple(shape))
    for k, part in enumerate((v, d0, d1)):
        lo[k] = part.lo
        hi[k] = part.hi
    return lo, hi


def _grad(g: Interval) -> GradInterval:
    obj = _new(GradInterval)
    _setattr(obj, "g", g)
    return obj


def _join(v: Interval, d: Interval) -> GradInterval:
    """Return the :class:`GradInterval` of a value ``(...)`` and a gradient ``(2, ...)`` (fresh arrays)."""
    return _grad(_iv(np.concatenate((v.lo[None], d.lo)), np.concatenate((v.hi[None], d.hi))))


class GradInterval:
    r"""An :class:`Interval` value with interval enclosures of its gradient in ``(x, y)``.

    Forward-mode differentiation over boxes: ``v`` encloses :math:`f` and ``d[a]``
    encloses :math:`\partial f/\partial q_a` over the whole box.  With the value
    :math:`f(m)` at the box midpoint, the mean-value form
    :math:`f(\text{box}) \subset f(m) + \sum_a d_a\,([q_a] - m_a)` is much tighter than
    ``v`` on small boxes (see :func:`mean_value`).  Works for piecewise-C1 continuous
    functions whose pieces are all enclosed (the hull of their derivatives is used).
    Value and gradient are stored as one interval ``g`` of shape ``(3, ...)``, so that each
    rule (sum, product, quotient, chain) is a few interval operations on all three at once,
    with the same floats as operating on each.

    Parameters
    ----------
    v : Interval
        Enclosure of the value.
    d : tuple of 2 Interval
        Enclosures of the two partial derivatives (broadcast against ``v``).

    Attributes
    ----------
    v : Interval
    d : tuple of 2 Interval
    g : Interval, shape (3, ...)
        ``v, d[0], d[1]`` stacked.

    Examples
    --------
    >>> x = GradInterval.variable(Interval.of([1.0], [2.0]), 0)
    >>> f = x * x - x
    >>> lo, hi = float(f.d[0].lo[0]), float(f.d[0].hi[0])  # encloses 2x - 1 over [1, 2]
    >>> bool(lo <= 1.0 and hi >= 3.0), round(lo, 9), round(hi, 9)
    (True, 1.0, 3.0)
    """

    __slots__ = ("g",)

    def __init__(self, v: Interval, d: tuple):
        object.__setattr__(self, "g", _iv(*_stack3(v, d[0], d[1])))

    def __setattr__(self, name, value):
        """Refuse: the enclosures are read-only."""
        raise AttributeError("GradInterval is read-only")

    @property
    def v(self) -> Interval:
        """Enclosure of the value."""
        return _iv(self.g.lo[0], self.g.hi[0])

    @property
    def d(self) -> tuple:
        """Enclosures of the two partial derivatives."""
        g = self.g
        return _iv(g.lo[1], g.hi[1]), _iv(g.lo[2], g.hi[2])

    @property
    def dd(self) -> Interval:
        """The gradient as one interval of shape ``(2, ...)``."""
        return _iv(self.g.lo[1:], self.g.hi[1:])

    @classmethod
    def variable(cls, box: Interval, axis: int) -> GradInterval:
        """Coordinate ``axis`` (0 or 1) over ``box``: derivative 1 along it, 0 along the other.

        Parameters
        ----------
        box : Interval, shape (k,)
            The coordinate's range on each box.
        axis : int
            0 for ``x``, 1 for ``y``.
        """
        one = _const_like(box, 1.0)
        zero = _const_like(box, 0.0)
        return cls(box, (one, zero) if axis == 0 else (zero, one))

    def with_value(self, v: Interval) -> GradInterval:
        """Return the same gradient with another value enclosure ``v`` (same shape).

        Parameters
        ----------
        v : Interval
            The new enclosure of the value.
        """
        lo, hi = self.g.lo.copy(), self.g.hi.copy()
        lo[0], hi[0] = v.lo, v.hi
        return _grad(_iv(lo, hi))

    def _c(self, other) -> GradInterval:
        """``other`` as a :class:`GradInterval` (zero gradient) of this one's shape."""
        if isinstance(other, GradInterval):
            return other
        v = other if isinstance(other, Interval) else Interval.point(other)
        shape = np.broadcast_shapes(self.g.lo.shape[1:], np.shape(v.lo))
        z = Interval.point(0.0)
        return _grad(_iv(*_stack3(v, z, z, shape)))

    def __neg__(self):
        """Return the negation."""
        return _grad(-self.g)

    def __add__(self, other):
        """Return the sum with ``other``."""
        return _grad(self.g + self._c(other).g)

    __radd__ = __add__

    def __sub__(self, other):
        """Return the difference ``self - other``."""
        return _grad(self.g - self._c(other).g)

    def __rsub__(self, other):
        """Return the difference ``other - self``."""
        return _grad(self._c(other).g - self.g)

    def __mul__(self, other):
        """Return the product with ``other``."""
        if not isinstance(other, (GradInterval, Interval)) and np.ndim(other) == 0:
            return _grad(self.g * other)
        o = self._c(other)
        ov = o.v
        w = self.g * ov  # v * o.v, d * o.v
        dd = _iv(w.lo[1:], w.hi[1:]) + self.v * o.dd
        return _join(_iv(w.lo[0], w.hi[0]), dd)

    __rmul__ = __mul__

    def recip(self):
        """``1/f``, derivative :math:`-f'/f^2`."""
        r = self.v.recip()
        r2 = -(r.square())
        return _join(r, self.dd * r2)

    def __truediv__(self, other):
        """Return the quotient ``self / other``."""
        if not isinstance(other, (GradInterval, Interval)) and np.ndim(other) == 0:
            return _grad(self.g / other)
        return self * self._c(other).recip()

    def __rtruediv__(self, other):
        """Return the quotient ``other / self``."""
        return self._c(other) * self.recip()

    def square(self):
        """``f**2``, derivative :math:`2ff'`."""
        v = self.v
        two_v = v * 2.0
        return _join(v.square(), self.dd * two_v)

    def cube(self):
        """``f**3``."""
        return self.square() * self

    def sqrt(self):
        r"""``sqrt(f)`` for ``f > 0`` on the box, derivative :math:`f'/(2\sqrt f)`."""
        t = self.v.sqrt()
        h = (t * 2.0).recip()
        return _join(t, self.dd * h)

    def intersect(self, other):
        """Restrict the value (the derivative enclosure stays valid on any sub-domain).

        Parameters
        ----------
        other : Interval
            Enclosure of the value to intersect with (same shape).
        """
        return self.with_value(self.v.intersect(other))


def select_branches(inner, outer, vi, vo):
    """Hull of two branch enclosures where both branches occur, else the one that does.

    Parameters
    ----------
    inner, outer : numpy.ndarray of bool, shape (k,)
        Where each branch occurs on the box.
    vi, vo : Interval or GradInterval, shape (k,)
        The inner and outer branch's enclosures.
    """

    def pick(a: Interval, b: Interval) -> Interval:
        lo = np.where(inner & outer, np.minimum(a.lo, b.lo), np.where(inner, a.lo, b.lo))
        hi = np.where(inner & outer, np.maximum(a.hi, b.hi), np.where(inner, a.hi, b.hi))
        return _iv(lo, hi)

    if isinstance(vi, GradInterval):
        return _grad(pick(vi.g, vo.g))
    return pick(vi, vo)


def mean_value(f_mid: Interval, f_box: GradInterval, x: Interval, y: Interval, xm, ym) -> Interval:
    r"""Mean-value enclosure :math:`f(m) + f_x([x]-x_m) + f_y([y]-y_m)`, intersected with ``f_box.v``.

    Parameters
    ----------
    f_mid : Interval, shape (k,)
        Enclosure of ``f`` at the midpoints ``(xm, ym)`` (also over any other parameter box).
    f_box : GradInterval, shape (k,)
        Enclosure of ``f`` and its gradient over the boxes.
    x, y : Interval, shape (k,)
        The boxes.
    xm, ym : numpy.ndarray, shape (k,)
        Points inside the boxes where ``f_mid`` was evaluated.

    Returns
    -------
    Interval, shape (k,)

    Examples
    --------
    >>> x = Interval.of([1.0], [1.1]); y = Interval.of([0.0], [0.0])
    >>> fb = GradInterval.variable(x, 0).square()
    >>> fm = Interval.point([1.05]).square()
    >>> e = mean_value(fm, fb, x, y, np.array([1.05]), np.array([0.0]))
    >>> bool(e.lo[0] <= 1.0 and e.hi[0] >= 1.21 and e.width[0] < fb.v.width[0] + 1e-12)
    True
    """
    return mean_value_offsets(f_mid, f_box, box_offsets(x, y, xm, ym))


def box_offsets(x: Interval, y: Interval, xm, ym) -> Interval:
    """Enclosures of ``[x] - x_m`` and ``[y] - y_m`` as one interval of shape ``(2, k)`` (for :func:`mean_value_offsets`).

    Parameters
    ----------
    x, y : Interval, shape (k,)
        The boxes.
    xm, ym : numpy.ndarray, shape (k,)
        Points inside the boxes.

    Returns
    -------
    Interval, shape (2, k)
    """
    shape = np.shape(x.lo)
    lo, hi = np.empty((2,) + shape), np.empty((2,) + shape)
    np.subtract(x.lo, xm, out=lo[0])
    np.subtract(y.lo, ym, out=lo[1])
    np.subtract(x.hi, xm, out=hi[0])
    np.subtract(y.hi, ym, out=hi[1])
    return _outward(lo, hi)


def mean_value_offsets(f_mid: Interval, f_box: GradInterval, offsets: Interval) -> Interval:
    """:func:`mean_value` with the box offsets of :func:`box_offsets` computed once (the same floats).

    Parameters
    ----------
    f_mid : Interval, shape (k,)
        Enclosure of ``f`` at the points.
    f_box : GradInterval, shape (k,)
        Enclosure of ``f`` and its gradient over the boxes.
    offsets : Interval, shape (2, k)
        :func:`box_offsets` of the boxes and the points.

    Returns
    -------
    Interval, shape (k,)
    """
    a = f_box.dd * offsets
    mv = f_mid + _iv(a.lo[0], a.hi[0]) + _iv(a.lo[1], a.hi[1])
    v = f_box.v
    lo = np.maximum(mv.lo, v.lo)
    hi = np.minimum(mv.hi, v.hi)
    return _iv(lo, np.maximum(hi, lo, out=hi))


def sin_cos(theta: Interval) -> tuple[Interval, Interval]:
    r"""Enclosures of :math:`\sin` and :math:`\cos` on sub-intervals of ``[0, pi/2]``.

    Both are monotone there; libm results are widened by two ulps and clipped to [0, 1].

    Parameters
    ----------
    theta : Interval, shape (k,)
        Angles in ``[0, pi/2]`` (``pi/2`` as the float ``np.pi / 2``).

    Returns
    -------
    (Interval, Interval)

    Raises
    ------
    InputError
        Angles outside ``[0, pi/2]``.

    Examples
    --------
    >>> s, c = sin_cos(Interval.of([0.5], [0.6]))
    >>> bool(s.lo[0] <= math.sin(0.55) <= s.hi[0] and c.lo[0] <= math.cos(0.55) <= c.hi[0])
    True
    """
    if np.any(theta.lo < 0) or np.any(theta.hi > np.pi / 2):
        raise InputError("sin_cos needs angles in [0, pi/2]")

    def widen(lo, hi):
        return np.clip(round_down(round_down(lo)), 0.0, 1.0), np.clip(round_up(round_up(hi)), 0.0, 1.0)

    s = Interval(*widen(np.sin(theta.lo), np.sin(theta.hi)))
    c = Interval(*widen(np.cos(theta.hi), np.cos(theta.lo)))
    return s, c


def sin_cos_any(theta: Interval) -> tuple[Interval, Interval]:
    r"""Enclosures of :math:`\sin` and :math:`\cos` on any intervals of moderate size (``|theta| <= 8``).

    Endpoint values widened by two ulps; where the interval holds (conservatively, within
    1e-9) a point where the function has an extremum, the bound is extended to +-1.

    Parameters
    ----------
    theta : Interval, shape (k,)

    Returns
    -------
    (Interval, Interval)

    Examples
    --------
    >>> s, c = sin_cos_any(Interval.of([-0.5], [3.5]))
    >>> float(s.hi[0]), float(c.lo[0])
    (1.0, -1.0)
    """
    lo, hi = theta.lo, theta.hi
    tol = 1e-9
    two_pi = 2.0 * math.pi

    def hits(offset):  # whether offset + 2 k pi lies in [lo - tol, hi + tol] for some k
        k = np.ceil((lo - tol - offset) / two_pi)
        return k * two_pi + offset <= hi + tol

    out = []
    for fn, top, bottom in ((np.sin, 0.5 * math.pi, -0.5 * math.pi), (np.cos, 0.0, math.pi)):
        a, b = fn(lo), fn(hi)
        flo = np.where(hits(bottom), -1.0, np.minimum(a, b))
        fhi = np.where(hits(top), 1.0, np.maximum(a, b))
        out.append(Interval(np.clip(round_down(round_down(flo)), -1.0, 1.0), np.clip(round_up(round_up(fhi)), -1.0, 1.0)))
    return out[0], out[1]


