r"""A cell rebuilt from plain data (vertices, outlet, goal, parameters), as workers do.

Workers of :mod:`verify.certify` receive only numbers and rebuild their cell here, so that the
certificate, the K-bounds figures and the e-decay comparison build the very same cell.

Notation
--------
===============  =====================================================
``vertices``     the cell's polygon, shape (n, 2)
``outlet``       index of the outlet face, or ``None`` for the goal cell
``params``       ``V_b``, ``eps_frac``, ``goal_a``, ``speed_profile`` (all optional)
===============  =====================================================
"""

from __future__ import annotations

import dataclasses

import numpy as np

from potnav.cell import Cell

__all__ = ["build_cell", "with_profile", "profile_fields"]


def with_profile(cell: Cell, profile: dict | None) -> Cell:
    """``cell`` with the :class:`potnav.envelope.EnvelopeSpeed` whose fields (all but ``cell``) are ``profile``.

    The parent process calibrates each profile once (:meth:`EnvelopeSpeed.build`); workers
    get its fields and rebuild the same object without calibrating again.  ``None``: unchanged.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell (without a profile).
    profile : dict or None
        The profile's fields but ``cell`` (:func:`profile_fields`); ``None`` leaves ``cell`` unchanged.
    """
    if profile is None:
        return cell
    from potnav.envelope import EnvelopeSpeed

    return cell.with_speed_profile(EnvelopeSpeed(cell=cell, **profile))


def profile_fields(profile) -> dict:  # noqa: D103 (one line says it)
    """Return the fields of a built profile but its cell (picklable plain values and arrays).

    Parameters
    ----------
    profile : potnav.envelope.EnvelopeSpeed
        A built (calibrated) speed profile.
    """
    return {f.name: getattr(profile, f.name) for f in dataclasses.fields(profile) if f.name != "cell"}


def build_cell(vertices, outlet, goal, params: dict) -> Cell:
    """Return the :class:`potnav.cell.Cell` of plain data, with its speed profile if ``params`` has one.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
    outlet : int or None
        Outlet face; ``None`` builds the goal cell around ``goal``.
    goal : array_like, shape (2,)
    params : dict
        ``V_b``, ``eps_frac``, ``goal_a`` (goal cell), ``speed_profile`` (fields of an
        :class:`potnav.envelope.EnvelopeSpeed` but its cell), each optional.

    Examples
    --------
    >>> c = build_cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 0.5], {"V_b": 2.0})
    >>> c.outlet, c.is_goal
    (2, False)
    """
    v = np.asarray(vertices, dtype=float)
    kw = {k: params[k] for k in ("V_b", "eps_frac") if k in params}
    if outlet is None:
        cell = Cell.build(v, goal=np.asarray(goal, dtype=float), goal_a=params.get("goal_a", 0.25), **kw)
    else:
        cell = Cell.build(v, outlet=int(outlet), **kw)
    return with_profile(cell, params.get("speed_profile"))
