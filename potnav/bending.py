r"""How much the integral curves of a cell's field bend, with exact gradients (MATH.md section 3).

Speed profiles (:class:`potnav.save.CurvatureSpeed`, :class:`potnav.envelope.EnvelopeSpeed`)
slow the robot down where the direction field :math:`\hat X = X/|X|` of the gradient field
turns quickly.  This module gives the bending indicators :math:`\iota(q)` and their exact
gradients, from the exact second derivatives of the field
(:meth:`potnav.cell.Cell.field_jet`); no finite differences.

Notation
--------
===============  ===================================================================
symbol           meaning
===============  ===================================================================
``q``            point of the cell ``(..., 2)``
``Xh, DXh``      :math:`\hat X`, :math:`D\hat X` (``DXh[..., i, a]`` :math:`=\partial_a\hat X_i`)
``D2Xh``         :math:`\partial_{ab}\hat X_i`, ``(..., 2, 2, 2)``
``k``            curvature vector :math:`k = D\hat X\,\hat X` (normal to :math:`\hat X`)
``kappa``        curvature of the integral curves :math:`\kappa = |k|`
``F``            Frobenius norm :math:`|D\hat X|_F \ge \kappa`
``kappa0``       floor of the smoothed curvature :math:`\sqrt{\kappa^2 + \kappa_0^2}`
``iota``         the indicator in use (one of the three)
===============  ===================================================================

Formulas: :math:`\partial_c k_i = \partial_{kc}\hat X_i\,\hat X_k + \partial_k\hat X_i\,\partial_c\hat X_k`,
:math:`\nabla\kappa = (\nabla k)^T k/\kappa`, :math:`\partial_c F = \partial_k\hat X_i\,\partial_{kc}\hat X_i/F`
(summation over repeated indices), and
:math:`\nabla\sqrt{\kappa^2+\kappa_0^2} = (\nabla k)^T k/\sqrt{\kappa^2+\kappa_0^2}`.

:math:`\kappa` is the norm of a vector field that vanishes on curves (the inflection lines
of the integral curves), so it is only Lipschitz there: its gradient jumps across them
(it is defined as 0 on them).  The smoothed curvature and :math:`F` (whose zeros are
isolated, where :math:`D\hat X = 0`) are smooth wherever :math:`X \ne 0` and, for ``F``,
:math:`D\hat X \ne 0`.  Where ``X = 0`` (the goal, vertices other than the exit vertices)
the direction is undefined and every indicator is ``inf``.
"""

from __future__ import annotations

import numpy as np

from potnav.arrays import as_points, as_real
from potnav.cell import unit_jet
from potnav.errors import InputError

__all__ = ["INDICATORS", "bending", "direction_jet"]

#: The bending indicators :func:`bending` computes.
INDICATORS = ("curvature", "smoothed", "frobenius")


def direction_jet(cell, q):
    r"""Return the direction :math:`\hat X` of the cell's gradient field with its exact derivatives.

    Parameters
    ----------
    cell : potnav.cell.Cell
    q : array_like, shape (..., 2)

    Returns
    -------
    Xh : numpy.ndarray, shape (..., 2)
    DXh : numpy.ndarray, shape (..., 2, 2)
    D2Xh : numpy.ndarray, shape (..., 2, 2, 2)
        All three are 0 where ``X = 0``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> Xh, DXh, D2Xh = direction_jet(cell, [[0.5, 0.5]])
    >>> (Xh.round(12) + 0.0).tolist(), D2Xh.shape
    ([[0.0, 1.0]], (1, 2, 2, 2))
    """
    return unit_jet(*cell.field_jet(q, kind="gradient"))


def bending(cell, q, *, indicator: str = "frobenius", kappa0: float = 0.0):
    r"""Return a bending indicator :math:`\iota(q)` of the cell's integral curves and its exact gradient.

    Parameters
    ----------
    cell : potnav.cell.Cell
    q : array_like, shape (..., 2)
    indicator : {"curvature", "smoothed", "frobenius"}
        :math:`\kappa = |D\hat X\hat X|`, :math:`\sqrt{\kappa^2+\kappa_0^2}` or
        :math:`|D\hat X|_F` (module notes).
    kappa0 : float
        Floor of ``"smoothed"`` (an inverse length, ``> 0`` for that indicator; unused by
        the others).

    Returns
    -------
    iota : numpy.ndarray, shape (...,)
        ``inf`` where ``X = 0``.
    grad : numpy.ndarray, shape (..., 2)
        :math:`\nabla\iota`; ``0`` where ``X = 0`` and where the indicator is 0.

    Raises
    ------
    InputError
        Unknown indicator, or ``kappa0 <= 0`` for ``"smoothed"``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> k, gk = bending(cell, [[0.5, 0.5]], indicator="curvature")  # straight symmetry axis
    >>> bool(k[0] < 1e-12), bool(bending(cell, [[0.5, 0.5]])[0][0] > 0)  # the curves fan out
    (True, True)
    """
    if indicator not in INDICATORS:
        raise InputError(f"indicator must be one of {INDICATORS}, got {indicator!r}")
    kappa0 = as_real(kappa0, name="kappa0")
    if indicator == "smoothed" and kappa0 <= 0:
        raise InputError(f"the smoothed curvature needs kappa0 > 0, got {kappa0}")
    Xh, DXh, D2Xh = direction_jet(cell, as_points(q))
    defined = (Xh[..., 0] != 0) | (Xh[..., 1] != 0)
    if indicator == "frobenius":
        val = np.sqrt(np.einsum("...ik,...ik->...", DXh, DXh))
        num = np.einsum("...ik,...ikc->...c", DXh, D2Xh)
    else:
        k = np.einsum("...ik,...k->...i", DXh, Xh)
        dk = np.einsum("...ikc,...k->...ic", D2Xh, Xh) + DXh @ DXh
        num = np.einsum("...i,...ic->...c", k, dk)
        val = np.hypot(k[..., 0], k[..., 1])
        if indicator == "smoothed":
            val = np.hypot(val, kappa0)
    inv = np.divide(1.0, val, out=np.zeros_like(val), where=val > 0)
    grad = np.where(defined[..., None], num * inv[..., None], 0.0)
    return np.where(defined, val, np.inf), grad
