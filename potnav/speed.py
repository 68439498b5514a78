r"""Speed profiles :math:`v(q)` for the ``speed`` field variant (MATH.md section 3).

Notation
--------
==============  ===========================================================
symbol          meaning
==============  ===========================================================
``q``           point ``(..., 2)``
``v``           speed :math:`v(q) > 0` inside the cell
``v_max``       the speed far from every corner
``radius``      length scale ``r`` of the corner slow-down
``D_j``         distance from ``q`` to corner ``j``
==============  ===========================================================

The corner slow-down (the paper's "slow down when approaching a sharp corner") is

.. math::

    v(q) = v_{\max} \prod_j f_j, \qquad f_j = \frac{D_j^2}{D_j^2 + r^2}, \qquad
    \nabla f_j = \frac{2 r^2 (q - q_j)}{(D_j^2 + r^2)^2},

and its gradient :math:`v_{\max}\sum_j \nabla f_j \prod_{k\ne j} f_k` is accumulated factor
by factor, so it is exact and finite at the corners too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from potnav.arrays import as_points, as_real
from potnav.errors import InputError
from potnav.reprs import brief_repr

__all__ = ["ConstantSpeed", "CornerSlowdown", "SpeedProfile"]


@runtime_checkable
class SpeedProfile(Protocol):
    """A scalar speed field with its exact gradient; all methods broadcast over ``(..., 2)``.

    Examples
    --------
    >>> isinstance(ConstantSpeed(), SpeedProfile)
    True
    """

    def value(self, q) -> np.ndarray:  # pragma: no cover - protocol
        """Speed, shape ``(...,)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """

    def gradient(self, q) -> np.ndarray:  # pragma: no cover - protocol
        """Gradient, shape ``(..., 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """

    def evaluate(self, q) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - protocol
        """``(value, gradient)`` in one pass.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """


class _FromEvaluate:
    """``value`` and ``gradient`` from ``evaluate``."""

    def value(self, q) -> np.ndarray:
        """Speed, shape ``(...,)``."""
        return self.evaluate(q)[0]

    def gradient(self, q) -> np.ndarray:
        """Gradient, shape ``(..., 2)``."""
        return self.evaluate(q)[1]


@dataclass(frozen=True)
class ConstantSpeed(_FromEvaluate):
    """The constant speed ``v``.

    Parameters
    ----------
    v : float
        Positive speed.

    Examples
    --------
    >>> s = ConstantSpeed(2.0)
    >>> s.value([[0.0, 0.0], [1.0, 1.0]]).tolist(), s.gradient([0.0, 0.0]).tolist()
    ([2.0, 2.0], [0.0, 0.0])
    """

    v: float = 1.0

    def __post_init__(self):
        """Validate and normalise the fields."""
        object.__setattr__(self, "v", as_real(self.v, name="v", positive=True))

    def evaluate(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Speed ``(...,)`` and gradient ``(..., 2)`` at ``q`` ``(..., 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        q = as_points(q)
        return np.full(q.shape[:-1], self.v), np.zeros(q.shape)


@dataclass(frozen=True, kw_only=True, eq=False)
class CornerSlowdown(_FromEvaluate):
    r"""Slow down near corners: :math:`v = v_{\max}\prod_j D_j^2/(D_j^2 + r^2)`.

    Parameters
    ----------
    v_max : float
        Speed far from the corners.
    radius : float
        Slow-down radius ``r`` (speed is :math:`v_{\max}/2` at distance ``r`` from an
        isolated corner).
    vertices : array_like, shape (m, 2)
        Corners.

    Examples
    --------
    >>> s = CornerSlowdown(v_max=1.0, radius=0.5, vertices=[[0.0, 0.0]])
    >>> s.value([[0.0, 0.0], [0.5, 0.0]]).tolist()
    [0.0, 0.5]
    """

    __repr__ = brief_repr

    v_max: float = 1.0
    radius: float
    vertices: np.ndarray

    def __post_init__(self):
        """Validate and normalise the fields."""
        object.__setattr__(self, "v_max", as_real(self.v_max, name="v_max", positive=True))
        object.__setattr__(self, "radius", as_real(self.radius, name="radius", positive=True))
        try:
            v = np.array(self.vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError("vertices must be a numeric array of shape (m, 2)") from exc
        if v.ndim != 2 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
            raise InputError(f"vertices must be a finite array of shape (m, 2), got shape {v.shape}")
        v.setflags(write=False)
        object.__setattr__(self, "vertices", v)

    def evaluate(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Speed ``(...,)`` and exact gradient ``(..., 2)`` at ``q`` ``(..., 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        q = as_points(q)
        x, y = q[..., 0], q[..., 1]
        r2 = self.radius**2
        val = np.full(q.shape[:-1], self.v_max)
        gx = np.zeros(q.shape[:-1])
        gy = np.zeros(q.shape[:-1])
        for vx, vy in self.vertices.tolist():
            dx, dy = x - vx, y - vy
            dist2 = dx * dx + dy * dy
            inv = 1.0 / (dist2 + r2)
            f = dist2 * inv
            df = 2.0 * r2 * inv * inv
            gx = gx * f + val * df * dx
            gy = gy * f + val * df * dy
            val = val * f
        return val, np.stack([gx, gy], axis=-1)
