r"""The domain Omega of the gain certificate: membership, validation, and its sectors.

Notation as in :mod:`verify.gain.bound`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from verify.interval.arithmetic import Interval
from verify.interval.field import speed_pipeline

__all__ = ['check_domain', 'domain_dict', 'domain_sectors', 'empty_domain_error', 'no_interval_reason', 'omega_contains']


# ------------------------------------------------------------------- the domain
def omega_contains(cell, q, *, delta: float, goal_delta: float | None = None) -> np.ndarray:
    r"""Test membership of ``q`` in the domain :math:`\Omega`.

    Whether ``q`` lies in the closed cell, at least ``delta`` from every vertex and, in the
    goal cell, at least ``goal_delta`` from the goal.

    Parameters
    ----------
    cell : potnav.cell.Cell
    q : array_like, shape (..., 2)
    delta : float
    goal_delta : float or None
        Radius of the excluded ball around the goal (goal cell only; ``None``: ``delta``).

    Returns
    -------
    numpy.ndarray of bool, shape (...,)

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> omega_contains(cell, [[0.5, 0.5], [0.01, 0.01], [0.5, 1.0]], delta=0.1).tolist()
    [True, False, True]
    >>> goal = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], goal=[0.5, 0.5])
    >>> omega_contains(goal, [[0.5, 0.55], [0.5, 0.7]], delta=0.1, goal_delta=0.1).tolist()
    [False, True]
    """
    q = np.asarray(q, dtype=float)
    inside = cell.contains(q)
    d2 = np.sum((q[..., None, :] - cell.vertices) ** 2, axis=-1)
    ok = inside & np.all(d2 >= delta * delta, axis=-1)
    if cell.is_goal:
        r = delta if goal_delta is None else goal_delta
        ok &= np.sum((q - cell.goal) ** 2, axis=-1) >= r * r
    return ok


def check_domain(cell, delta, theta_lo, theta_hi, speed_ratio, kind, goal_delta=None):
    r"""Validate the domain parameters.

    The validated ``(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta)``; ``goal_delta`` is ``None``
    for outlet cells and defaults to ``delta`` in the goal cell.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell the domain belongs to (only ``is_goal`` is read).
    delta : float
        Radius of the balls excluded around the vertices, positive (length).
    theta_lo, theta_hi : float
        Range of the orientation error :math:`\vartheta` in radians; need
        ``0 < theta_lo <= theta_hi <= pi/2``.
    speed_ratio : pair of float
        ``(s_lo, s_hi)``, the range of :math:`|\dot q|/|X|`, with ``0 < s_lo <= s_hi < inf``.
    kind : str
        The field, ``'gradient'``, ``'unit'`` or ``'speed'``.
    goal_delta : float or None, optional
        Radius of the ball excluded around the goal; goal cell only (``None``: ``delta``).

    Returns
    -------
    tuple
        ``(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta)`` as floats (``goal_delta``
        ``None`` in an outlet cell).

    Raises
    ------
    potnav.errors.InputError
        On any invalid value.
    """
    if kind not in ("gradient", "unit", "speed"):
        raise InputError(f"kind must be 'gradient', 'unit' or 'speed', got {kind!r}")
    delta = as_real(delta, name="delta", positive=True)
    if cell.is_goal:
        goal_delta = delta if goal_delta is None else as_real(goal_delta, name="goal_delta", positive=True)
    elif goal_delta is not None:
        raise InputError("goal_delta applies to the goal cell only")
    theta_lo = as_real(theta_lo, name="theta_lo", positive=True)
    theta_hi = as_real(theta_hi, name="theta_hi")
    if not theta_lo <= theta_hi <= np.pi / 2:
        raise InputError(f"need 0 < theta_lo <= theta_hi <= pi/2, got [{theta_lo}, {theta_hi}]")
    try:
        s_lo, s_hi = (float(v) for v in speed_ratio)
    except (TypeError, ValueError) as exc:
        raise InputError("speed_ratio must be a pair (lo, hi)") from exc
    if not (0 < s_lo <= s_hi < np.inf):
        raise InputError(f"need 0 < speed_ratio lo <= hi < inf, got {speed_ratio!r}")
    return delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta


def empty_domain_error(delta, goal_delta) -> InputError:
    """Return the error for a domain ``Omega`` that is empty: the excluded discs cover the cell.

    Parameters
    ----------
    delta : float
        The vertex-ball radius, quoted in the message.
    goal_delta : float or None
        The goal-ball radius, quoted when not ``None``.

    Returns
    -------
    potnav.errors.InputError
        The error to raise (not raised here).
    """
    goal = "" if goal_delta is None else f" and goal_delta={goal_delta:g} around the goal"
    return InputError(f"the domain Omega is empty: the discs of radius delta={delta:g} around the vertices{goal} "
                      "cover the whole cell; use a smaller delta")


def no_interval_reason(cell, kind) -> str:
    """Why the field of ``kind`` has no interval version ('' if it has one).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell; for ``kind='speed'`` its ``speed_profile`` is tried on a point interval
        unless it carries an ``interval_pipeline``.
    kind : str
        ``'gradient'``, ``'unit'`` or ``'speed'``; only ``'speed'`` can lack one.

    Returns
    -------
    str
        The message of the failure, or ``''`` when an interval version exists.
    """
    if kind != "speed" or getattr(cell, "interval_pipeline", None) is not None:
        return ""
    try:
        speed_pipeline(cell.speed_profile, Interval.point([0.0]), Interval.point([0.0]))
    except InputError as exc:
        return str(exc)
    return ""


def domain_dict(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta) -> dict:
    """Return the validated domain parameters as plain data (``goal_delta`` only when given).

    Parameters
    ----------
    delta : float
        Distance kept from every vertex.
    theta_lo, theta_hi : float
        Range of the velocity angle fraction.
    s_lo, s_hi : float
        Range of the speed ratio.
    goal_delta : float or None
        Distance kept from the goal in the goal cell.
    """
    d = {"delta": delta, "theta_lo": theta_lo, "theta_hi": theta_hi, "speed_ratio": [s_lo, s_hi]}
    if goal_delta is not None:
        d["goal_delta"] = goal_delta
    return d


def domain_sectors(cell, delta, goal_delta, polar_factor):
    r"""Polar sectors ``(k, 6)``: centre ``(cx, cy)``, radii ``[r_in, R]``, angles ``[phi0, phi1]``.

    One per vertex (the cell's interior wedge there, widened by 1e-9 rad; ``r_in = delta``)
    and, in the goal cell, one around the goal (all angles: ``[-pi, pi]`` widened by 1e-9, as the float
    ``pi`` is below pi; ``r_in = goal_delta``), with
    ``R = polar_factor * r_in``.  The cell is convex, so its part within ``R`` of a vertex
    lies in the wedge: the sectors cover ``Omega`` within ``R`` of every centre, and
    Cartesian boxes within ``R`` of a centre are dropped.

    Parameters
    ----------
    cell : potnav.cell.Cell
        A convex cell, goal or outlet.
    delta : float
        Inner radius ``r_in`` of the vertex sectors.
    goal_delta : float or None
        Inner radius of the goal sector (used only in the goal cell).
    polar_factor : float
        Ratio ``R / r_in`` of outer to inner radius, ``> 1``.

    Returns
    -------
    numpy.ndarray (k, 6)
        Rows ``(cx, cy, r_in, R, phi0, phi1)``, angles in radians; ``k`` is the number of
        vertices, plus one in the goal cell.
    """
    v = cell.vertices
    n = len(v)
    rows = []
    for j in range(n):
        a = v[(j + 1) % n] - v[j]
        b = v[j - 1] - v[j]
        phi0 = math.atan2(a[1], a[0])
        psi = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
        if psi <= 0:  # a collinear vertex whose cross product rounded below 0
            psi += 2.0 * math.pi
        rows.append((v[j, 0], v[j, 1], delta, polar_factor * delta, phi0 - 1e-9, phi0 + psi + 1e-9))
    if cell.is_goal:
        rows.append((cell.goal[0], cell.goal[1], goal_delta, polar_factor * goal_delta, -math.pi - 1e-9, math.pi + 1e-9))
    return np.array(rows, dtype=float).reshape(-1, 6)
