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

__all__ = ["Interval", "fresh_interval", "round_down", "round_up", "sin_cos", "sin_cos_any"]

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
# operands an Interval combines with; anything else (a GradInterval) gets NotImplemented, so its reflected rule runs
_OPERANDS = (int, float, np.ndarray, np.generic, list, tuple)


def fresh_interval(lo, hi) -> Interval:
    """Return an :class:`Interval` of fresh bound arrays (made read-only), without the public constructor's checks.

    Parameters
    ----------
    lo, hi : numpy.ndarray
        Bounds just computed, owned by no one else, ``lo <= hi``.
    """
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
    return fresh_interval(lo, hi)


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
        return fresh_interval(self.lo[index], self.hi[index])

    # ---------------------------------------------------------- arithmetic
    def __neg__(self) -> Interval:
        """Return the negation."""
        return fresh_interval(-self.hi, -self.lo)

    def __add__(self, other) -> Interval:
        """Return the sum with ``other``."""
        if isinstance(other, Interval):
            return _outward(self.lo + other.lo, self.hi + other.hi)
        if not isinstance(other, (Interval, *_OPERANDS)):
            return NotImplemented
        x = np.asarray(other, dtype=float)
        return _outward(self.lo + x, self.hi + x)

    __radd__ = __add__

    def __sub__(self, other) -> Interval:
        """Return the difference ``self - other``."""
        if isinstance(other, Interval):
            return _outward(self.lo - other.hi, self.hi - other.lo)
        if not isinstance(other, (Interval, *_OPERANDS)):
            return NotImplemented
        x = np.asarray(other, dtype=float)
        return _outward(self.lo - x, self.hi - x)

    def __rsub__(self, other) -> Interval:
        """Return the difference ``other - self``."""
        if not isinstance(other, (Interval, *_OPERANDS)):
            return NotImplemented
        x = np.asarray(other, dtype=float)
        return _outward(x - self.hi, x - self.lo)

    def __mul__(self, other) -> Interval:
        """Return the product with ``other``."""
        if not isinstance(other, (Interval, *_OPERANDS)):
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
        return fresh_interval(*_fix(lo, hi))

    def __truediv__(self, other) -> Interval:
        """Return the quotient ``self / other``."""
        if not isinstance(other, (Interval, *_OPERANDS)):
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
        if not isinstance(other, (Interval, *_OPERANDS)):
            return NotImplemented
        return self._coerce(other) * self.recip()

    def square(self) -> Interval:
        """``x**2`` (tight: ``[0, ...]`` when the interval meets 0)."""
        a = self.lo * self.lo
        b = self.hi * self.hi
        lo = np.where(self.lo >= 0, a, np.where(self.hi <= 0, b, 0.0))
        hi = np.maximum(a, b)
        return fresh_interval(*_fix(np.where(lo > 0, round_down(lo), lo), round_up(hi)))

    def cube(self) -> Interval:
        """``x**3`` (monotone)."""
        return self.square() * self

    def sqrt(self) -> Interval:
        """``sqrt(max(x, 0))``: callers use it only where the exact values are >= 0."""
        lo = np.maximum(self.lo, 0.0)
        hi = np.maximum(self.hi, 0.0)
        return fresh_interval(np.maximum(round_down(np.sqrt(lo)), 0.0), round_up(np.sqrt(hi)))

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
        return fresh_interval(lo, np.maximum(hi, lo, out=hi))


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


