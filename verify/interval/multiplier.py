r"""Outward-rounded enclosures of the speed multiplier m and of the scaled unit field m X/|X| over boxes.

The interval twins of :mod:`potnav.speed` (``ConstantSpeed``, ``CornerSlowdown``) and of the
unit field of :class:`potnav.cell.Cell`, for :mod:`verify.interval.field`'s pipeline, on
:class:`~verify.interval.arithmetic.Interval` and :class:`~verify.interval.gradient.GradInterval`.

Notation
--------
=========  ==========================================================
``m``      the speed multiplier (1, or the speed profile's value)
``X``      the cell's field, a pair of enclosures; ``DX`` its Jacobian
``T``      a checkpoint (tape) applied to intermediate enclosures, or :func:`no_tape`
=========  ==========================================================
"""

from __future__ import annotations

from potnav.errors import InputError
from verify.interval.arithmetic import Interval

__all__ = ["multiplier_pipeline", "no_tape", "scaled_unit", "speed_pipeline"]


def no_tape(v):
    """Return ``v`` unchanged: the checkpoint of a pipeline run without a tape.

    Parameters
    ----------
    v : Interval or GradInterval
        An intermediate enclosure.
    """
    return v


def speed_pipeline(profile, x, y, *, _tape=None):
    r"""``(v, v_x, v_y)`` of a speed profile on a generic interval type (``v_x = v_y = None``: constant).

    Interval versions exist for :class:`~potnav.speed.ConstantSpeed` and
    :class:`~potnav.speed.CornerSlowdown` (``f_j = 1 - r^2/(D_j^2 + r^2)``, gradient
    accumulated factor by factor as in ``CornerSlowdown.evaluate``).

    Parameters
    ----------
    profile : potnav.speed.SpeedProfile
    x, y : Interval or GradInterval, shape (k,)

    Returns
    -------
    tuple

    Raises
    ------
    InputError
        Any other profile (it has no interval version).

    Examples
    --------
    >>> from potnav.speed import CornerSlowdown
    >>> s = CornerSlowdown(v_max=1.0, radius=0.5, vertices=[[0.0, 0.0]])
    >>> v, vx, vy = speed_pipeline(s, Interval.of([0.5], [0.5]), Interval.of([0.0], [0.0]))
    >>> bool(v.contains(0.5)[0] and vx.contains(1.0)[0] and vy.contains(0.0)[0])
    True
    """
    from potnav.speed import ConstantSpeed, CornerSlowdown

    T = _tape if _tape is not None else no_tape
    if type(profile) is ConstantSpeed:
        return float(profile.v), None, None
    if type(profile) is not CornerSlowdown:
        raise InputError(f"speed profile {type(profile).__name__} has no interval version "
                         "(only ConstantSpeed and CornerSlowdown)")
    r2 = Interval.point(float(profile.radius)).square()
    val = x * 0.0 + float(profile.v_max)
    gx = gy = x * 0.0
    for vx, vy in profile.vertices.tolist():
        dx, dy = x - vx, y - vy
        inv = (dx.square() + dy.square() + r2).recip()
        f = 1.0 - inv * r2
        df = inv.square() * (r2 * 2.0)
        gx = T(gx * f + val * df * dx)
        gy = T(gy * f + val * df * dy)
        val = T(val * f)
    return val, gx, gy


def multiplier_pipeline(cell, x, y, *, kind: str, _tape=None):
    r"""Return the multiplier ``m`` of the ``unit``/``speed`` fields :math:`m\hat X` and its gradient.

    ``m = 1`` (``unit``) or ``v`` (``speed``) in an outlet cell; times
    :math:`S = D^2/(D^2+a) = 1 - a/(D^2+a)`, :math:`\nabla S = 2a(q - q_{goal})/(D^2+a)^2`
    in the goal cell (as ``Cell._multiplier``).

    Parameters
    ----------
    cell : potnav.cell.Cell
    x, y : Interval or GradInterval, shape (k,)
    kind : {"gradient", "unit", "speed"}, keyword-only

    Returns
    -------
    tuple or None
        ``(m, m_x, m_y)`` (``m_x = m_y = None`` when ``m`` is a constant float); ``None``
        for ``"gradient"``.

    Raises
    ------
    InputError
        A speed profile without interval version.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [2, 0], [2, 1], [0, 1]], goal=[1.5, 0.5])
    >>> m, mx, my = multiplier_pipeline(cell, Interval.of([1.0], [1.0]), Interval.of([0.5], [0.5]), kind="unit")
    >>> bool(m.contains(0.5)[0] and mx.contains(-1.0)[0])  # S = 0.25/0.5, dS/dx = 2 a dx/(D^2+a)^2
    True
    """
    T = _tape if _tape is not None else no_tape
    if kind == "gradient":
        return None
    m, mx, my = speed_pipeline(cell.speed_profile, x, y, _tape=_tape) if kind == "speed" else (1.0, None, None)
    if not cell.is_goal:
        return m, mx, my
    dx = x - float(cell.goal[0])
    dy = y - float(cell.goal[1])
    a = float(cell.goal_a)
    inv = T((dx.square() + dy.square() + a).recip())
    S = T(1.0 - inv * a)
    k = T(inv.square() * (2.0 * a))
    if mx is None:
        return S * m, k * dx * m, k * dy * m
    return m * S, mx * S + m * k * dx, my * S + m * k * dy


def scaled_unit(X, DX, mult):
    r""":math:`m\hat X` and :math:`D(m\hat X) = \hat X\nabla m^T + m(I - \hat X\hat X^T)DX/|X|` (as ``Cell``).

    Parameters
    ----------
    X : tuple of 2
    DX : tuple of 2 tuples of 2
    mult : tuple
        ``(m, m_x, m_y)`` from :func:`multiplier_pipeline`.

    Returns
    -------
    (X, DX) of the scaled unit field, same types.
    """
    (X0, X1), ((d00, d01), (d10, d11)) = X, DX
    m, mx, my = mult
    inv_n = (X0.square() + X1.square()).sqrt().recip()
    u0 = X0 * inv_n
    u1 = X1 * inv_n
    c0 = u0 * d00 + u1 * d10
    c1 = u0 * d01 + u1 * d11
    mi = inv_n * m
    J = [[(d00 - u0 * c0) * mi, (d01 - u0 * c1) * mi], [(d10 - u1 * c0) * mi, (d11 - u1 * c1) * mi]]
    if mx is not None:
        J = [[J[0][0] + u0 * mx, J[0][1] + u0 * my], [J[1][0] + u1 * mx, J[1][1] + u1 * my]]
    return (u0 * m, u1 * m), (tuple(J[0]), tuple(J[1]))
