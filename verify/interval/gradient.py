r"""Forward-mode derivative enclosures over boxes (:class:`GradInterval`) and mean-value forms.

A :class:`GradInterval` keeps the enclosures of a value and of its gradient in ``(x, y)`` as one
:class:`verify.interval.arithmetic.Interval` of shape ``(3, ...)``, so that each rule is a few
outward-rounded interval operations on all three at once (the same floats as operating on each).
Notation as in :mod:`verify.interval.arithmetic`.
"""

from __future__ import annotations

import numpy as np

from verify.interval.arithmetic import Interval, fresh_interval

__all__ = ["GradInterval", "box_offsets", "mean_value", "mean_value_offsets", "select_branches"]

_new = object.__new__
_setattr = object.__setattr__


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
    return _grad(fresh_interval(np.concatenate((v.lo[None], d.lo)), np.concatenate((v.hi[None], d.hi))))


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
        object.__setattr__(self, "g", fresh_interval(*_stack3(v, d[0], d[1])))

    def __setattr__(self, name, value):
        """Refuse: the enclosures are read-only."""
        raise AttributeError("GradInterval is read-only")

    @property
    def v(self) -> Interval:
        """Enclosure of the value."""
        return fresh_interval(self.g.lo[0], self.g.hi[0])

    @property
    def d(self) -> tuple:
        """Enclosures of the two partial derivatives."""
        g = self.g
        return fresh_interval(g.lo[1], g.hi[1]), fresh_interval(g.lo[2], g.hi[2])

    @property
    def dd(self) -> Interval:
        """The gradient as one interval of shape ``(2, ...)``."""
        return fresh_interval(self.g.lo[1:], self.g.hi[1:])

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
        return _grad(fresh_interval(lo, hi))

    def _c(self, other) -> GradInterval:
        """``other`` as a :class:`GradInterval` (zero gradient) of this one's shape."""
        if isinstance(other, GradInterval):
            return other
        v = other if isinstance(other, Interval) else Interval.point(other)
        shape = np.broadcast_shapes(self.g.lo.shape[1:], np.shape(v.lo))
        z = Interval.point(0.0)
        return _grad(fresh_interval(*_stack3(v, z, z, shape)))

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
        dd = fresh_interval(w.lo[1:], w.hi[1:]) + self.v * o.dd
        return _join(fresh_interval(w.lo[0], w.hi[0]), dd)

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
        return fresh_interval(lo, hi)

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
    dx, dy = x - xm, y - ym
    return fresh_interval(np.stack((dx.lo, dy.lo)), np.stack((dx.hi, dy.hi)))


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
    mv = f_mid + fresh_interval(a.lo[0], a.hi[0]) + fresh_interval(a.lo[1], a.hi[1])
    v = f_box.v
    lo = np.maximum(mv.lo, v.lo)
    hi = np.minimum(mv.hi, v.hi)
    return fresh_interval(lo, np.maximum(hi, lo, out=hi))
