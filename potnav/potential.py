r"""Potentials on the unit disk: the outlet step (MATH.md section 3) and the goal (section 4).

Notation
--------
=============  ===============================================================
symbol         meaning
=============  ===============================================================
``p``          disk point ``(..., 2)``, also the complex number ``x + iy``
``alpha0/1``   exit angles, the outlet arc is the complement of [alpha0, alpha1]
``V_b``        boundary value on the inlet arc [alpha0, alpha1]
``E_k``        :math:`e^{i\alpha_k}`
``gamma_d``    harmonic outlet potential (Poisson integral of the step)
``c``          image of the goal in the disk
``M``          Moebius map :math:`M(p) = (p - c)/(1 - \bar c p)`
``F``          goal potential :math:`\tfrac12 |M(p)|^2`
=============  ===============================================================

Both potentials expose ``value``, ``gradient``, ``hessian``, ``evaluate`` on point arrays
and ``derivatives(x, y, order=...)`` on component arrays (the hot path of
:class:`potnav.cell.Cell`), which returns ``(g_x, g_y, h_xx, h_xy, h_yy)``; the exact third
derivatives are ``third_derivatives(x, y)`` ``(t_xxx, t_xxy, t_xyy, t_yyy)`` and
``third(p)`` ``(..., 2, 2, 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from potnav.arrays import as_points, as_real
from potnav.diskmap import fill_symmetric3
from potnav.errors import InputError
from potnav.reprs import brief_repr

__all__ = ["DiskPotential", "GoalPotential", "OutletPotential"]


@runtime_checkable
class DiskPotential(Protocol):
    """What :class:`potnav.cell.Cell` needs from a disk potential.

    Examples
    --------
    >>> isinstance(GoalPotential([0.0, 0.0]), DiskPotential)
    True
    """

    def value(self, p) -> np.ndarray:  # pragma: no cover - protocol
        """Potential at ``p`` ``(..., 2)``, shape ``(...,)``.

        Parameters
        ----------
        p : array_like, shape (..., 2)
            Disk points.

        Returns
        -------
        numpy.ndarray, shape (...)
            The potential.
        """

    def derivatives(self, x: np.ndarray, y: np.ndarray, *, order: int = 2) -> tuple:  # pragma: no cover
        """``(g_x, g_y, h_xx, h_xy, h_yy)`` on component arrays (Hessian ``None`` if order 1).

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            Disk points' components.
        order : {1, 2}, keyword-only, optional
            1: the gradient only; 2: also the Hessian (default 2).

        Returns
        -------
        tuple of numpy.ndarray
            ``(g_x, g_y, h_xx, h_xy, h_yy)``, each of shape (k,).
        """


class _PointMethods:
    """``gradient``, ``hessian`` and ``evaluate`` on point arrays, from ``derivatives``."""

    def evaluate(self, p, *, order: int = 2):
        """Value, gradient and Hessian in one pass.

        Parameters
        ----------
        p : array_like, shape (..., 2)
            Disk points.
        order : {0, 1, 2}
            Highest derivative; the others are ``None``.

        Returns
        -------
        value : numpy.ndarray, shape (...,)
        gradient : numpy.ndarray, shape (..., 2) or None
        hessian : numpy.ndarray, shape (..., 2, 2) or None
        """
        if order not in (0, 1, 2):
            raise InputError(f"order must be 0, 1 or 2, got {order!r}")
        p = as_points(p, name="p")
        value = self.value(p)
        if order == 0:
            return value, None, None
        gx, gy, hxx, hxy, hyy = self.derivatives(p[..., 0], p[..., 1], order=order)
        grad = np.stack([gx, gy], axis=-1)
        if order == 1:
            return value, grad, None
        hess = np.stack([np.stack([hxx, hxy], axis=-1), np.stack([hxy, hyy], axis=-1)], axis=-2)
        return value, grad, hess

    def gradient(self, p) -> np.ndarray:
        """Gradient, shape ``(..., 2)``."""
        return self.evaluate(p, order=1)[1]

    def hessian(self, p) -> np.ndarray:
        """Hessian, shape ``(..., 2, 2)``."""
        return self.evaluate(p, order=2)[2]

    def third(self, p) -> np.ndarray:
        """Third derivatives ``[..., a, b, c]``, shape ``(..., 2, 2, 2)``, symmetric."""
        p = as_points(p, name="p")
        out = np.empty(p.shape[:-1] + (2, 2, 2))
        fill_symmetric3(out, *self.third_derivatives(p[..., 0], p[..., 1]))
        return out


@dataclass(frozen=True)
class OutletPotential(_PointMethods):
    r"""Harmonic potential on the disk with boundary value ``V_b`` on :math:`[\alpha_0, \alpha_1]`.

    .. math::

        \gamma_d(r,\theta) = \frac{V_b(\alpha_1-\alpha_0)}{2\pi}
        + \frac{V_b}{\pi}\Big[\operatorname{atan2}(r\sin(\alpha_1-\theta), 1-r\cos(\alpha_1-\theta))
        - \operatorname{atan2}(r\sin(\alpha_0-\theta), 1-r\cos(\alpha_0-\theta))\Big]

    With :math:`f'(p) = 1/(E_0-p) - 1/(E_1-p)` and :math:`f'' = 1/(E_0-p)^2 - 1/(E_1-p)^2`:
    :math:`\nabla\gamma_d = (V_b/\pi)(\operatorname{Im} f', \operatorname{Re} f')` and
    :math:`\nabla^2\gamma_d = (V_b/\pi)\,[[\operatorname{Im} f'', \operatorname{Re} f''],
    [\operatorname{Re} f'', -\operatorname{Im} f'']]`.  So :math:`\gamma_d` is
    :math:`(V_b/\pi)\operatorname{Im} f` up to a constant, and with
    :math:`f''' = 2/(E_0-p)^3 - 2/(E_1-p)^3` (each :math:`\partial_y` multiplies by ``i``):
    :math:`(\gamma_{xxx}, \gamma_{xxy}, \gamma_{xyy}, \gamma_{yyy}) = (V_b/\pi)
    (\operatorname{Im} f''', \operatorname{Re} f''', -\operatorname{Im} f''', -\operatorname{Re} f''')`.

    Parameters
    ----------
    alpha0, alpha1 : float
        Exit angles, :math:`-\pi < \alpha_0 < \alpha_1 < \pi` (the paper's narrower
        intervals are not required).
    V_b : float
        Positive inlet value.

    Examples
    --------
    >>> g = OutletPotential(-3 * np.pi / 4, 3 * np.pi / 4)
    >>> float(g.value([0.0, 0.0]))
    0.75
    >>> g.gradient([0.0, 0.0]).round(6).tolist()
    [0.450158, 0.0]
    """

    alpha0: float
    alpha1: float
    V_b: float = 1.0

    def __post_init__(self):
        """Validate and normalise the fields."""
        a0 = as_real(self.alpha0, name="alpha0")
        a1 = as_real(self.alpha1, name="alpha1")
        vb = as_real(self.V_b, name="V_b", positive=True)
        if not -math.pi < a0 < a1 < math.pi:
            raise InputError(f"need -pi < alpha0 < alpha1 < pi, got alpha0={a0}, alpha1={a1}")
        for k, val in (("alpha0", a0), ("alpha1", a1), ("V_b", vb)):
            object.__setattr__(self, k, val)

    def value(self, p) -> np.ndarray:
        r"""Potential :math:`\gamma_d(p)`, shape ``(...,)``.

        Parameters
        ----------
        p : array_like, shape (..., 2)
            Points of the open unit disk.
        """
        p = as_points(p, name="p")
        x, y = p[..., 0], p[..., 1]
        total = self.V_b * (self.alpha1 - self.alpha0) / (2.0 * math.pi)
        for sign, alpha in ((1.0, self.alpha1), (-1.0, self.alpha0)):
            ca, sa = math.cos(alpha), math.sin(alpha)
            # r sin(alpha - theta) = x sin(alpha) - y cos(alpha); r cos(alpha - theta) = x cos + y sin
            total = total + sign * (self.V_b / math.pi) * np.arctan2(x * sa - y * ca, 1.0 - x * ca - y * sa)
        return total

    def derivatives(self, x: np.ndarray, y: np.ndarray, *, order: int = 2) -> tuple:
        """Gradient and Hessian components at disk points given as component arrays.

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
        order : {1, 2}

        Returns
        -------
        tuple
            ``(g_x, g_y, h_xx, h_xy, h_yy)``, each shape ``(k,)``; the Hessian entries
            are ``None`` when ``order == 1``.
        """
        k = self.V_b / math.pi
        inv = []
        for alpha in (self.alpha0, self.alpha1):
            zx = math.cos(alpha) - x
            zy = math.sin(alpha) - y
            m = 1.0 / (zx * zx + zy * zy)
            inv.append((zx * m, -zy * m))  # 1/(E - p) = conj(z)/|z|^2
        (re0, im0), (re1, im1) = inv
        gx = k * (im0 - im1)
        gy = k * (re0 - re1)
        if order < 2:
            return gx, gy, None, None, None
        # (re + i im)^2 = re^2 - im^2 + 2 i re im
        sq_re = (re0 - im0) * (re0 + im0) - (re1 - im1) * (re1 + im1)
        sq_im = 2.0 * (re0 * im0 - re1 * im1)
        hxx = k * sq_im
        return gx, gy, hxx, k * sq_re, -hxx

    def point_derivatives(self, x: float, y: float) -> tuple:
        """:meth:`derivatives` (order 2) at one disk point in plain floats: ``(g_x, g_y, h_xx, h_xy, h_yy)``.

        The same operations in the same order (the controller's scalar path, :mod:`potnav.pointfield`).

        Parameters
        ----------
        x, y : float
            A point of the open unit disk.

        Examples
        --------
        >>> g = OutletPotential(-3 * np.pi / 4, 3 * np.pi / 4)
        >>> g.point_derivatives(0.1, 0.2) == tuple(float(d[0]) for d in g.derivatives(np.array([0.1]), np.array([0.2])))
        True
        """
        k = self.V_b / math.pi
        zx = math.cos(self.alpha0) - x
        zy = math.sin(self.alpha0) - y
        m = 1.0 / (zx * zx + zy * zy)
        re0, im0 = zx * m, -zy * m
        zx = math.cos(self.alpha1) - x
        zy = math.sin(self.alpha1) - y
        m = 1.0 / (zx * zx + zy * zy)
        re1, im1 = zx * m, -zy * m
        sq_re = (re0 - im0) * (re0 + im0) - (re1 - im1) * (re1 + im1)
        hxx = k * (2.0 * (re0 * im0 - re1 * im1))
        return k * (im0 - im1), k * (re0 - re1), hxx, k * sq_re, -hxx

    def third_derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple:
        r"""Exact :math:`(\gamma_{xxx}, \gamma_{xxy}, \gamma_{xyy}, \gamma_{yyy})`, from :math:`f'''`.

        ``x, y`` are the disk points' component arrays ``(k,)``; each entry has shape ``(k,)``.
        Harmonic: :math:`\gamma_{xxx} + \gamma_{xyy} = 0 = \gamma_{xxy} + \gamma_{yyy}`.

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            Disk points' components.

        Returns
        -------
        tuple of numpy.ndarray
            The four third derivatives, each of shape (k,).

        Examples
        --------
        >>> g = OutletPotential(-np.pi / 2, np.pi / 2)  # even in y; f'''(0) = -4i
        >>> [round(float(t[0]) * np.pi, 9) + 0.0 for t in g.third_derivatives(np.zeros(1), np.zeros(1))]
        [-4.0, 0.0, 4.0, 0.0]
        """
        f3 = 0.0
        for sign, alpha in ((2.0, self.alpha0), (-2.0, self.alpha1)):
            z = (math.cos(alpha) - x) + 1j * (math.sin(alpha) - y)
            f3 = f3 + sign / (z * z * z)
        k = self.V_b / math.pi
        return k * f3.imag, k * f3.real, -k * f3.imag, -k * f3.real


@dataclass(frozen=True, eq=False)
class GoalPotential(_PointMethods):
    r"""Goal potential :math:`F(p) = \tfrac12|M(p)|^2`, :math:`M(p) = (p-c)/(1-\bar c p)`.

    ``M`` is the disk automorphism sending ``c`` to 0, so ``F`` has its unique critical
    point (a minimum, ``F = 0``) at ``c`` and equals 1/2 on the circle.  With
    :math:`M' = (1-|c|^2)/(1-\bar c p)^2` and :math:`M'' = 2\bar c(1-|c|^2)/(1-\bar c p)^3`:
    :math:`\partial_x F + i\partial_y F = M\,\overline{M'}`,
    :math:`F_{xx} = |M'|^2 + \operatorname{Re}(\bar M M'')`,
    :math:`F_{yy} = |M'|^2 - \operatorname{Re}(\bar M M'')`,
    :math:`F_{xy} = -\operatorname{Im}(\bar M M'')`.  Third derivatives
    (:meth:`third_derivatives`), with the Wirtinger derivatives
    :math:`A = F_{zzz} = \tfrac12\bar M M'''`, :math:`B = F_{zz\bar z} = \tfrac12 M''\overline{M'}`
    and :math:`M''' = 6\bar c^2(1-|c|^2)/(1-\bar c p)^4`:
    :math:`F_{xxx} = 2\operatorname{Re}(A + 3B)`, :math:`F_{xxy} = -2\operatorname{Im}(A + B)`,
    :math:`F_{xyy} = -2\operatorname{Re}(A - B)`, :math:`F_{yyy} = 2\operatorname{Im}(A - 3B)`.

    Parameters
    ----------
    c : array_like, shape (2,)
        Minimum, strictly inside the unit disk.

    Examples
    --------
    >>> F = GoalPotential([0.3, -0.2])
    >>> float(F.value([0.3, -0.2])), round(float(F.value([1.0, 0.0])), 12)
    (0.0, 0.5)
    """

    __repr__ = brief_repr

    c: np.ndarray

    def __post_init__(self):
        """Validate and normalise the fields."""
        try:
            c = np.array(self.c, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError("c must be a point of shape (2,)") from exc
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise InputError(f"c must be a finite point of shape (2,), got {c!r}")
        if float(c @ c) >= 1.0:
            raise InputError(f"c must lie inside the unit disk, got {c.tolist()}")
        c.setflags(write=False)
        object.__setattr__(self, "c", c)

    def _moebius(self, x, y):
        c = complex(self.c[0], self.c[1])
        p = x + 1j * y
        den = 1.0 - c.conjugate() * p
        return (p - c) / den, den, c

    def value(self, p) -> np.ndarray:
        """Potential :math:`F(p)`, shape ``(...,)``.

        Parameters
        ----------
        p : array_like, shape (..., 2)
            Points of the unit disk.
        """
        p = as_points(p, name="p")
        M = self._moebius(p[..., 0], p[..., 1])[0]
        return 0.5 * (M.real**2 + M.imag**2)

    def derivatives(self, x: np.ndarray, y: np.ndarray, *, order: int = 2) -> tuple:
        """Gradient and Hessian components at disk points given as component arrays.

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
        order : {1, 2}

        Returns
        -------
        tuple
            ``(g_x, g_y, h_xx, h_xy, h_yy)``, each shape ``(k,)``; the Hessian entries
            are ``None`` when ``order == 1``.
        """
        M, den, c = self._moebius(x, y)
        k = 1.0 - abs(c) ** 2
        inv = 1.0 / den
        dM = k * inv * inv
        grad = M * dM.conjugate()
        if order < 2:
            return grad.real, grad.imag, None, None, None
        B = M.conjugate() * (2.0 * c.conjugate()) * dM * inv
        A = dM.real**2 + dM.imag**2
        return grad.real, grad.imag, A + B.real, -B.imag, A - B.real

    def point_derivatives(self, x: float, y: float) -> tuple:
        """:meth:`derivatives` (order 2) at one disk point in plain floats: ``(g_x, g_y, h_xx, h_xy, h_yy)``.

        The same operations in the same order in Python's complex arithmetic (the controller's
        scalar path, :mod:`potnav.pointfield`); they agree with :meth:`derivatives` to round-off,
        not bit for bit (numpy's complex products are fused multiply-adds, its divisions scaled
        by a reciprocal).

        Parameters
        ----------
        x, y : float
            Real and imaginary parts of the disk point ``p``, ``|p| < 1``.

        Examples
        --------
        >>> F = GoalPotential([0.3, -0.2])
        >>> ref = [float(d[0]) for d in F.derivatives(np.array([0.1]), np.array([0.2]))]
        >>> bool(np.allclose(F.point_derivatives(0.1, 0.2), ref, rtol=1e-14, atol=0))
        True
        """
        c = complex(self.c[0], self.c[1])
        cb = c.conjugate()
        p = complex(x, y)
        den = 1.0 - cb * p
        M = (p - c) / den
        inv = 1.0 / den
        dM = (1.0 - abs(c) ** 2) * inv * inv
        grad = M * dM.conjugate()
        B = M.conjugate() * (2.0 * cb) * dM * inv
        A = dM.real**2 + dM.imag**2
        return grad.real, grad.imag, A + B.real, -B.imag, A - B.real

    def third_derivatives(self, x: np.ndarray, y: np.ndarray) -> tuple:
        r"""Exact :math:`(F_{xxx}, F_{xxy}, F_{xyy}, F_{yyy})` from the Wirtinger derivatives ``A, B``.

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            Disk points as component arrays; each returned entry has shape ``(k,)``.

        Examples
        --------
        >>> F = GoalPotential([0.0, 0.0])  # F = |p|^2 / 2 has no third derivative
        >>> [abs(float(t[0])) for t in F.third_derivatives(np.full(1, 0.3), np.full(1, -0.2))]
        [0.0, 0.0, 0.0, 0.0]
        """
        M, den, c = self._moebius(x, y)
        inv = 1.0 / den
        cb = c.conjugate()
        dM = (1.0 - abs(c) ** 2) * inv * inv
        A = 3.0 * cb * cb * dM * inv * inv * M.conjugate()  # F_zzz = M''' conj(M) / 2
        B = cb * dM * inv * dM.conjugate()  # F_zz zbar = M'' conj(M') / 2
        return 2.0 * (A + 3.0 * B).real, -2.0 * (A + B).imag, -2.0 * (A - B).real, 2.0 * (A - 3.0 * B).imag
