r"""Component control policies of the paper (§III-B, §III-C).

Notation
--------
=========  ====================================================
``q``      position ``(..., 2)``
``qdot``   velocity ``(..., 2)`` (:math:`\dot q`)
``X``      the cell's field, ``DX`` its Jacobian (row i = grad X_i)
``K``      velocity-regulation gain, ``K > 0``
``u``      commanded acceleration, :math:`\ddot q = u`
=========  ====================================================

Kinematic (Lemma 3.1): :math:`\dot q = X(q)`.
Nominal dynamic (paper eq. 3): :math:`u = K(X(q) - \dot q) + D_qX\,\dot q`.
Goal policy: the same velocity-reference law on the goal cell's field.
With :math:`e = \dot q - X`, the closed loop gives :math:`\dot e = -K e` exactly.

Each policy also exposes ``rhs(cell, y)``, the right-hand side of the
first-order system used by :mod:`potnav.simulation`: ``y = q`` (shape ``(m, 2)``)
for the kinematic policy and ``y = (q, qdot)`` (shape ``(m, 4)``) for the
dynamic ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from potnav.errors import InputError

__all__ = ["FIELD_KINDS", "KinematicPolicy", "NominalPolicy", "GoalPolicy", "velocity_reference"]

FIELD_KINDS = ("gradient", "unit", "speed")


def _check_kind(kind: str) -> None:
    if kind not in FIELD_KINDS:
        raise InputError(f"field kind must be one of {FIELD_KINDS}, got {kind!r}")


def velocity_reference(X, DX, qdot, *, K: float) -> np.ndarray:
    r"""Return the velocity-reference law :math:`u = K(X - \dot q) + D_qX\,\dot q`.

    Parameters
    ----------
    X : ndarray (..., 2)
    DX : ndarray (..., 2, 2)
        Row i is the gradient of :math:`X_i`.
    qdot : ndarray (..., 2)
    K : float, keyword-only

    Returns
    -------
    ndarray (..., 2)

    Examples
    --------
    >>> velocity_reference(np.array([1.0, 0]), np.zeros((2, 2)), np.zeros(2), K=2.0)
    array([2., 0.])
    """
    ff0 = DX[..., 0, 0] * qdot[..., 0] + DX[..., 0, 1] * qdot[..., 1]
    ff1 = DX[..., 1, 0] * qdot[..., 0] + DX[..., 1, 1] * qdot[..., 1]
    return K * (X - qdot) + np.stack([ff0, ff1], axis=-1)


@dataclass(frozen=True)
class KinematicPolicy:
    r"""Kinematic policy :math:`\dot q = X(q)` (paper Lemma 3.1).

    Parameters
    ----------
    kind : {"gradient", "unit", "speed"}
        Field variant (see :meth:`potnav.cell.Cell.field`).

    Examples
    --------
    >>> KinematicPolicy(kind="unit").order
    1
    """

    kind: str = "unit"
    order: ClassVar[int] = 1

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        _check_kind(self.kind)

    def velocity(self, cell, q) -> np.ndarray:
        """Commanded velocity ``(..., 2)`` at positions ``q`` ``(..., 2)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell whose field is used.
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        return cell.field(q, kind=self.kind)

    def rhs(self, cell, y) -> np.ndarray:
        """Right-hand side ``(m, 2)`` for states ``y`` ``(m, 2)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell whose field is used.
        y : numpy.ndarray, shape (m, 2)
            Positions ``q``, map units (the kinematic state).
        """
        return self.velocity(cell, y)


@dataclass(frozen=True)
class NominalPolicy:
    r"""Nominal dynamic policy (paper eq. 3) with gain ``K``.

    Parameters
    ----------
    K : float
        Velocity-regulation gain, positive and finite.
    kind : {"gradient", "unit", "speed"}

    Examples
    --------
    >>> NominalPolicy(K=20.0).order
    2
    >>> NominalPolicy(K=-1.0)
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: K must be positive and finite, got -1.0
    """

    K: float = 20.0
    kind: str = "unit"
    order: ClassVar[int] = 2

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        _check_kind(self.kind)
        if not (np.isfinite(self.K) and self.K > 0):
            raise InputError(f"K must be positive and finite, got {self.K}")

    def control(self, cell, q, qdot) -> np.ndarray:
        r"""Acceleration ``u`` ``(..., 2)`` at states ``(q, qdot)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell whose field is used.
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        qdot : array_like, shape (..., 2)
            Velocities, map units/s (broadcast against ``q``).
        """
        X, DX = cell.field_and_jacobian(q, kind=self.kind)
        return velocity_reference(X, DX, np.asarray(qdot, dtype=float), K=self.K)

    def rhs(self, cell, y) -> np.ndarray:
        """Right-hand side ``(m, 4)`` for states ``y = (q, qdot)`` ``(m, 4)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell whose field is used.
        y : numpy.ndarray, shape (m, 4)
            States ``(q, qdot)``: positions, map units, and velocities, map units/s.
        """
        q, v = y[..., :2], y[..., 2:]
        return np.concatenate([v, self.control(cell, q, v)], axis=-1)


@dataclass(frozen=True)
class GoalPolicy(NominalPolicy):
    r"""The converging policy of the goal cell: eq. 3 on the goal field (MATH §4).

    Examples
    --------
    >>> GoalPolicy(K=5.0).K
    5.0
    """

    def control(self, cell, q, qdot) -> np.ndarray:
        """Acceleration ``u`` ``(..., 2)`` at states ``(q, qdot)``; the goal cell only, else :class:`InputError`.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The goal cell.
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        qdot : array_like, shape (..., 2)
            Velocities, map units/s (broadcast against ``q``).
        """
        if not cell.is_goal:
            raise InputError("GoalPolicy applies only to the goal cell")
        return super().control(cell, q, qdot)
