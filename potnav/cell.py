r"""A cell's pulled-back potential and its vector fields with exact Jacobians (MATH.md sections 3-4).

Notation
--------
================  ==================================================================
symbol            meaning
================  ==================================================================
``q``             point of the cell, ``(..., 2)``
``phi``           the map cell -> disk (:class:`potnav.diskmap.DiskMap`)
``gamma_d``       disk potential: outlet step (:class:`~potnav.potential.OutletPotential`)
                  or goal Moebius potential ``F`` (:class:`~potnav.potential.GoalPotential`)
``gamma``         pullback :math:`\gamma = \gamma_d\circ\varphi`
``X``             field; ``DX[..., i, a]`` :math:`= \partial X_i/\partial q_a`
``V_b``           inlet boundary value of ``gamma_d``
``alpha``         exit angles :math:`(\alpha_0, \alpha_1)` (outlet cells)
``v``             speed profile (:mod:`potnav.speed`)
``S``             goal shaping :math:`S = D^2/(D^2 + a)`, ``D = |q - goal|``, ``a = goal_a``
================  ==================================================================

Field kinds (``kind=``; the default everywhere in potnav, as in :func:`potnav.simulate` and the
CLI, is :data:`DEFAULT_KIND` ``= "unit"``):

* ``"gradient"``: :math:`X = -D\varphi^T\nabla\gamma_d(\varphi)`, with
  :math:`DX = -(D\varphi^T\nabla^2\gamma_d D\varphi + \sum_k \partial_k\gamma_d\,\nabla^2\varphi_k)`;
* ``"unit"``: :math:`m\hat X` with :math:`\hat X = X/|X|` and ``m = 1`` (outlet cell) or
  ``m = S`` (goal cell);
* ``"speed"``: the same with ``m = v`` (outlet cell) or ``m = v S`` (goal cell).

For the last two, :math:`D(m\hat X) = \hat X\nabla m^T + m(I - \hat X\hat X^T)DX/|X|`.
Where ``X = 0`` (the goal itself; vertices other than the exit vertices) the
``unit``/``speed`` fields and their Jacobians are defined as 0.  At the goal this is the
true limit: ``S = O(D^2)`` and ``X-hat`` is bounded, so the field is ``O(D^2)`` there.

Second derivatives of the fields (:meth:`Cell.field_jet`, :meth:`Cell.field_hessian`,
``D2X[..., i, a, b]`` :math:`= \partial_{ab}X_i`), from the exact third derivatives of
:math:`\varphi` and :math:`\gamma_d` (``T`` = :math:`D^3\gamma_d`, ``H`` = :math:`D^2\gamma_d`,
``g`` = :math:`\nabla\gamma_d`, ``J`` = :math:`D\varphi`):

.. math::

    -\partial_{iab}\gamma = -\Big(T_{klm}J_{ki}J_{la}J_{mb}
        + \sum_3 H_{kl}\,\partial_{ia}\varphi_k\,J_{lb} + g_k\,\partial_{iab}\varphi_k\Big)

(the sum over the three choices of the index carried by ``J``).  For :math:`\hat X`
(:func:`unit_jet`), with :math:`n = |X|` and :math:`\nu_c = \hat X_j\,\partial_c X_j`:
:math:`\partial_c\hat X_i = (\partial_c X_i - \hat X_i\nu_c)/n` and

.. math::

    \partial_{bc}\hat X_i = \big(\partial_{bc}X_i - \partial_b\hat X_i\,\nu_c
        - \partial_c\hat X_i\,\nu_b - \hat X_i\,\partial_b\nu_c\big)/n, \qquad
    \partial_b\nu_c = \partial_b\hat X_j\,\partial_c X_j + \hat X_j\,\partial_{bc}X_j ,

and :math:`\partial_{ab}(m\hat X_i) = m_{ab}\hat X_i + m_a\partial_b\hat X_i
+ m_b\partial_a\hat X_i + m\,\partial_{ab}\hat X_i`.  With the goal shaping
:math:`\nabla S = k\,(q - q_g)`, :math:`k = 2a/(D^2+a)^2`,
:math:`\nabla^2 S = k I - 8a\,(q-q_g)(q-q_g)^T/(D^2+a)^3`.  ``phi`` is C2 but not C3 on the
blend circle (:mod:`potnav.diskmap`), so ``D2X`` is one-sided there.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_finite_points, as_points, as_real, chunked_apply
from potnav.diskmap import DiskMap, fill_symmetric3
from potnav.errors import InputError
from potnav.exitframe import ExitFrame
from potnav.potential import GoalPotential, OutletPotential
from potnav.reprs import brief, point_text
from potnav.speed import ConstantSpeed, SpeedProfile

__all__ = ["DEFAULT_KIND", "FIELD_KINDS", "JET_KINDS", "Cell", "unit_jet"]

logger = logging.getLogger(__name__)

#: The field variants accepted by ``kind=``.
FIELD_KINDS = ("gradient", "unit", "speed")
#: The default ``kind`` of every field method (and of :func:`potnav.simulate`, the policies, the CLI).
DEFAULT_KIND = "unit"
#: The field variants with a second derivative (:meth:`Cell.field_jet`); ``speed`` would
#: need the profile's Hessian, which :class:`~potnav.speed.SpeedProfile` does not provide.
JET_KINDS = ("gradient", "unit")


def unit_jet(X, DX, D2X):
    r"""Return the direction field :math:`\hat X = X/|X|` with its exact first and second derivatives.

    Formulas in the module notes; all three are 0 where ``X = 0``.

    Parameters
    ----------
    X : numpy.ndarray, shape (..., 2)
    DX : numpy.ndarray, shape (..., 2, 2)
        ``DX[..., i, a]`` :math:`= \partial_a X_i`.
    D2X : numpy.ndarray, shape (..., 2, 2, 2)
        ``D2X[..., i, a, b]`` :math:`= \partial_{ab} X_i`.

    Returns
    -------
    Xh : numpy.ndarray, shape (..., 2)
    DXh : numpy.ndarray, shape (..., 2, 2)
    D2Xh : numpy.ndarray, shape (..., 2, 2, 2)

    Examples
    --------
    >>> X = np.array([[3.0, 4.0]])  # the field X(q) = q at q = (3, 4)
    >>> Xh, DXh, D2Xh = unit_jet(X, np.eye(2)[None], np.zeros((1, 2, 2, 2)))
    >>> Xh.round(12).tolist(), bool(np.allclose(DXh[0] @ Xh[0], 0))  # radial lines are straight
    ([[0.6, 0.8]], True)
    """
    n = np.hypot(X[..., 0], X[..., 1])
    inv = np.divide(1.0, n, out=np.zeros_like(n), where=n > 0)
    Xh = X * inv[..., None]
    nu = np.einsum("...j,...jc->...c", Xh, DX)
    DXh = (DX - Xh[..., :, None] * nu[..., None, :]) * inv[..., None, None]
    dnu = np.einsum("...jb,...jc->...bc", DXh, DX) + np.einsum("...j,...jcb->...bc", Xh, D2X)
    D2Xh = (
        D2X
        - DXh[..., :, :, None] * nu[..., None, None, :]
        - DXh[..., :, None, :] * nu[..., None, :, None]
        - Xh[..., :, None, None] * dnu[..., None, :, :]
    ) * inv[..., None, None, None]
    return Xh, DXh, D2Xh


def _scaled_unit(X0, X1, J, m, mx, my):
    r"""``m X/|X|`` and its Jacobian from ``X``, ``DX`` (``J`` = (d00, d01, d10, d11)), ``m``, ``grad m``."""
    n2 = X0 * X0 + X1 * X1
    inv = np.divide(1.0, np.sqrt(n2), out=np.zeros_like(n2), where=n2 > 0)
    u0 = X0 * inv
    u1 = X1 * inv
    if J is None:
        return m * u0, m * u1, None
    d00, d01, d10, d11 = J
    c0 = u0 * d00 + u1 * d10  # (X-hat^T DX)[0]
    c1 = u0 * d01 + u1 * d11
    mi = m * inv
    return (
        m * u0,
        m * u1,
        (
            u0 * mx + mi * (d00 - u0 * c0),
            u0 * my + mi * (d01 - u0 * c1),
            u1 * mx + mi * (d10 - u1 * c0),
            u1 * my + mi * (d11 - u1 * c1),
        ),
    )


@dataclass(frozen=True, eq=False)
class Cell:
    r"""A convex cell with its map to the disk, its potential and its fields.

    Build with :meth:`build`.  Every evaluation method broadcasts over ``(..., 2)`` and raises
    :class:`~potnav.errors.InputError` on NaN, infinite or wrongly shaped points.  At the two exit
    vertices themselves (singularities: ``phi`` maps them to :math:`E_k`, where the potential's
    gradient is unbounded) the fields and their derivatives are NaN.  Cells compare (and hash) by
    identity.

    Attributes
    ----------
    vertices : numpy.ndarray, shape (n, 2)
        CCW vertices (read-only).
    outlet : int or None
        Outlet face index (face ``i`` is ``vertices[i] -> vertices[(i+1) % n]``).
    goal : numpy.ndarray, shape (2,), or None
        Goal point (goal cell only).
    V_b : float
        Inlet value of the outlet potential (unused by the goal potential).
    goal_a : float
        Shaping constant ``a`` of :math:`S = D^2/(D^2 + a)` (goal cell).
    diskmap : DiskMap
    disk_potential : OutletPotential or GoalPotential
    alpha : tuple of float or None
        Exit angles :math:`(\alpha_0, \alpha_1)`, ``None`` for the goal cell.
    speed_profile : SpeedProfile
        Used by ``kind="speed"``.
    exit_frame : ExitFrame or None
        Outlet cells: the cancellation-free evaluation of :math:`\gamma`, ``X`` and ``DX`` used
        within :attr:`ExitFrame.radius` of the exit vertices (:mod:`potnav.exitframe`).

    Examples
    --------
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> float(cell.potential([0.5, 0.5]))
    0.75
    >>> X = cell.field([0.5, 0.5])
    >>> bool(X[1] > 0 and abs(X[0]) < 1e-12)  # points at the outlet (top edge)
    True
    >>> cell
    Cell(vertices=4, outlet=2, alpha=(-2.35619, 2.35619), V_b=1)
    """

    vertices: np.ndarray
    outlet: int | None
    goal: np.ndarray | None
    V_b: float
    goal_a: float
    diskmap: DiskMap
    disk_potential: OutletPotential | GoalPotential
    alpha: tuple[float, float] | None
    speed_profile: SpeedProfile
    exit_frame: ExitFrame | None = None

    def __repr__(self) -> str:
        """Return a one-line summary."""
        n = len(self.vertices)
        if self.is_goal:
            return f"Cell(vertices={n}, goal={point_text(self.goal)}, goal_a={brief(self.goal_a)})"
        return f"Cell(vertices={n}, outlet={self.outlet}, alpha={brief(self.alpha)}, V_b={brief(self.V_b)})"

    @classmethod
    def build(
        cls,
        vertices,
        *,
        outlet: int | None = None,
        goal=None,
        V_b: float = 1.0,
        eps_frac: float = 0.5,
        goal_a: float = 0.25,
        speed_profile: SpeedProfile | None = None,
        collinear_tol: float = 1e-9,
        center_tol: float = 1e-12,
        center_max_iter: int = 100,
    ) -> Cell:
        r"""Build an outlet cell (``outlet=``) or the goal cell (``goal=``); exactly one.

        Parameters
        ----------
        vertices : array_like, shape (n, 2)
            CCW convex cell; consecutive collinear vertices allowed.
        outlet : int or None
            Outlet face index.
        goal : array_like, shape (2,), or None
            Goal strictly inside the cell.
        V_b : float
            Positive inlet value.
        eps_frac : float
            Centre blend radius as a fraction of :math:`\min_i d_i(q_x)`, in (0, 1).
        goal_a : float
            Positive shaping constant of the goal field.
        speed_profile : SpeedProfile or None
            Speed for ``kind="speed"``; default ``ConstantSpeed(1.0)``.
        collinear_tol, center_tol, center_max_iter
            Passed to :meth:`DiskMap.from_cell`.

        Returns
        -------
        Cell

        Raises
        ------
        InputError, GeometryError, NumericalError

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [2, 0], [2, 1], [0, 1]], goal=[1.5, 0.5])
        >>> cell.is_goal, cell.alpha
        (True, None)
        >>> bool(np.all(cell.field([1.5, 0.5], kind="unit") == 0))  # zero at the goal
        True
        """
        if (outlet is None) == (goal is None):
            raise InputError("give exactly one of outlet= (a face index) or goal= (a point)")
        V_b = as_real(V_b, name="V_b", positive=True)
        goal_a = as_real(goal_a, name="goal_a", positive=True)
        if speed_profile is None:
            speed_profile = ConstantSpeed()
        elif not isinstance(speed_profile, SpeedProfile):
            raise InputError("speed_profile must provide value, gradient and evaluate")
        dm = DiskMap.from_cell(
            vertices,
            outlet=outlet,
            eps_frac=eps_frac,
            collinear_tol=collinear_tol,
            center_tol=center_tol,
            center_max_iter=center_max_iter,
        )
        alpha = dm.exit_angles
        if goal is None:
            potential = OutletPotential(alpha[0], alpha[1], V_b)
            if not (alpha[0] < -math.pi / 2 and alpha[1] > math.pi / 2):
                logger.info("exit angles %s outside the paper's intervals (fine for the formula)", alpha)
        else:
            g = as_points(goal, name="goal")
            if g.shape != (2,) or not np.all(np.isfinite(g)):
                raise InputError(f"goal must be a finite point of shape (2,), got shape {g.shape}")
            if not np.all(dm.distances(g) > 0):
                raise InputError(f"goal {g.tolist()} is not strictly inside the cell")
            goal = g.copy()
            goal.setflags(write=False)
            potential = GoalPotential(dm.phi(goal))
        return cls(
            vertices=dm.vertices,
            outlet=dm.outlet,
            goal=goal,
            V_b=V_b,
            goal_a=goal_a,
            diskmap=dm,
            disk_potential=potential,
            alpha=alpha,
            speed_profile=speed_profile,
            exit_frame=None if goal is not None else ExitFrame.from_diskmap(dm, V_b=V_b),
        )

    def with_speed_profile(self, speed_profile: SpeedProfile) -> Cell:
        """Return the same cell with another speed profile for ``kind="speed"`` (nothing is rebuilt).

        Parameters
        ----------
        speed_profile : SpeedProfile
            The speed ``v`` (:mod:`potnav.speed`) of the ``kind="speed"`` field, length per unit time.

        Returns
        -------
        Cell
            A new cell sharing this one's map, potential and exit frame.

        Raises
        ------
        InputError
            ``speed_profile`` is not a :class:`~potnav.speed.SpeedProfile`.

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> fast = cell.with_speed_profile(ConstantSpeed(3.0))
        >>> round(float(np.hypot(*fast.field([0.5, 0.5], kind="speed"))), 12), fast.diskmap is cell.diskmap
        (3.0, True)
        """
        if not isinstance(speed_profile, SpeedProfile):
            raise InputError("speed_profile must provide value, gradient and evaluate")
        return dataclasses.replace(self, speed_profile=speed_profile)

    # --------------------------------------------------------- delegation
    @property
    def is_goal(self) -> bool:
        """Whether this is the goal cell."""
        return self.goal is not None

    @property
    def normals(self) -> np.ndarray:
        """Unit inward normals of the supporting lines, ``(L, 2)``."""
        return self.diskmap.normals

    @property
    def offsets(self) -> np.ndarray:
        """Line offsets, ``d_i(q) = normals[i] @ q - offsets[i]``, ``(L,)``."""
        return self.diskmap.offsets

    @property
    def face_line(self) -> np.ndarray:
        """Supporting-line index of each face, ``(n,)``."""
        return self.diskmap.face_line

    def distances(self, q) -> np.ndarray:
        """Signed distances to the supporting lines, ``(..., L)``, positive inside.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Points (finite), in the cell's length units.

        Returns
        -------
        numpy.ndarray, shape (..., L)
            ``d_i(q) = normals[i] @ q - offsets[i]``, one column per supporting line (same
            length units as ``q``).
        """
        return self.diskmap.distances(as_finite_points(q))

    def contains(self, q, *, tol: float = 0.0) -> np.ndarray:
        """Whether ``q`` ``(..., 2)`` lies in the closed cell grown by ``tol``; shape ``(...,)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Points (finite).
        tol : float, keyword-only
            Distance (length units) by which every supporting line is pushed outward: a point
            counts as inside when every signed distance is ``>= -tol``.  Default 0: the closed cell.

        Returns
        -------
        numpy.ndarray of bool, shape (...,)

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=0)
        >>> cell.contains([[0.5, 0.5], [1.0, 0.5], [1.1, 0.5]]).tolist()
        [True, True, False]
        """
        return np.all(self.distances(q) >= -tol, axis=-1)

    def phi(self, q) -> np.ndarray:
        r""":math:`\varphi(q)`, shape ``(..., 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Points to map (finite, length units of the cell's vertices).

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            Their images in the closed unit disk.
        """
        return self.diskmap.phi(as_finite_points(q))

    def phi_jacobian(self, q) -> np.ndarray:
        r""":math:`D_q\varphi`, shape ``(..., 2, 2)``, row ``k`` the gradient of :math:`\varphi_k`.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Points at which :math:`\varphi` is differentiated (finite).

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2)
            ``[..., k, a]`` :math:`= \partial\varphi_k/\partial q_a` (per unit length).
        """
        return self.diskmap.jacobian(as_finite_points(q))

    def potential(self, q) -> np.ndarray:
        r"""Pullback potential :math:`\gamma_d(\varphi(q))` (``F(phi(q))`` in the goal cell), ``(...,)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            The finite points where :math:`\gamma` is evaluated, in the length units of the vertices.

        Returns
        -------
        numpy.ndarray, shape (...,)
            :math:`\gamma(q)` (dimensionless; in ``[0, V_b]`` in an outlet cell).  Within
            :attr:`ExitFrame.radius` of an exit vertex it is evaluated by :attr:`exit_frame`.
        """
        q = as_finite_points(q)
        if self.exit_frame is None:
            return self.disk_potential.value(self.diskmap.phi(q))
        x, y = q[..., 0], q[..., 1]
        near = self.exit_frame.near(x, y) & ~self.exit_frame.at_exit_vertex(x, y)  # the composition there
        gamma = np.empty(q.shape[:-1])
        gamma[~near] = self.disk_potential.value(self.diskmap.phi(q[~near]))
        gamma[near] = self.exit_frame.evaluate(q[near][:, 0], q[near][:, 1], order=0)[0]
        return gamma[()]

    def potential_gradient(self, q) -> np.ndarray:
        r"""Gradient of the pullback potential, ``(..., 2)`` (``= -field(q, kind="gradient")``).

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Finite points; the exit vertices themselves give NaN.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            :math:`\nabla_q\gamma` (per unit length).
        """
        return -self.field(q, kind="gradient")

    # ------------------------------------------------------------- fields
    def _shaping(self, x, y):
        r"""Goal shaping ``S``, ``k`` (:math:`\nabla S = k(q - q_g)`), ``q - q_g`` and ``1/(D^2 + a)``."""
        dx = x - self.goal[0]
        dy = y - self.goal[1]
        d2 = dx * dx + dy * dy
        inv = 1.0 / (d2 + self.goal_a)
        return d2 * inv, 2.0 * self.goal_a * inv * inv, dx, dy, inv

    def _multiplier(self, x, y, kind):
        """``m`` and ``grad m`` of the ``unit``/``speed`` fields (see the module notes)."""
        if kind == "speed":
            v, gv = self.speed_profile.evaluate(np.stack([x, y], axis=-1))
            m, mx, my = v, gv[:, 0], gv[:, 1]
        else:
            m, mx, my = 1.0, 0.0, 0.0
        if not self.is_goal:
            return m, mx, my
        S, k, dx, dy, _ = self._shaping(x, y)
        return m * S, mx * S + m * k * dx, my * S + m * k * dy

    def _composition(self, x, y, order):
        r"""Gradient field ``X0, X1`` and ``(d00, d01, d10, d11)`` (or ``None``) by :math:`-D\varphi^T\nabla\gamma_d`."""
        c = self.diskmap.components(x, y, order=order)
        gx, gy, hxx, hxy, hyy = self.disk_potential.derivatives(*c.phi, order=order)
        (j00, j01), (j10, j11) = c.jac
        X0 = -(j00 * gx + j10 * gy)
        X1 = -(j01 * gx + j11 * gy)
        if order < 2:
            return X0, X1, None
        a00 = hxx * j00 + hxy * j10  # (Hess(gamma_d) Dphi)[k, a]
        a01 = hxx * j01 + hxy * j11
        a10 = hxy * j00 + hyy * j10
        a11 = hxy * j01 + hyy * j11
        (h0_00, h0_01, h0_11), (h1_00, h1_01, h1_11) = c.hess
        d00 = -(j00 * a00 + j10 * a10 + gx * h0_00 + gy * h1_00)
        d01 = -(j00 * a01 + j10 * a11 + gx * h0_01 + gy * h1_01)
        d11 = -(j01 * a01 + j11 * a11 + gx * h0_11 + gy * h1_11)
        return X0, X1, (d00, d01, d01, d11)

    def _gradient(self, x, y, order):
        """Return the gradient field: the composition, and :attr:`exit_frame` near the vertices."""
        ef = self.exit_frame
        if ef is None:
            return self._composition(x, y, order)
        singular = ef.at_exit_vertex(x, y)  # phi = E_k: no value is right, NaN (not 1/0)
        near = ef.near(x, y) & ~singular  # (an exit vertex inside a straight angle is on one line)
        if not (near.any() or singular.any()):
            return self._composition(x, y, order)
        plain = ~near & ~singular
        out = [np.full_like(x, np.nan) for _ in range(5 if order == 2 else 2)]
        for mask, parts in ((near, ef.evaluate(x[near], y[near], order=order)[1:]),
                            (plain, self._composition(x[plain], y[plain], order))):
            X0, X1, J = parts
            for arr, val in zip(out, (X0, X1) + (J[:2] + J[3:] if order == 2 else ())):
                arr[mask] = val
        return out[0], out[1], (out[2], out[3], out[3], out[4]) if order == 2 else None

    def _kernel(self, x, y, kind, order):
        """Field components ``X0, X1`` and Jacobian entries ``(d00, d01, d10, d11)`` or ``None``."""
        X0, X1, J = self._gradient(x, y, order)
        if kind == "gradient":
            return X0, X1, J
        return _scaled_unit(X0, X1, J, *self._multiplier(x, y, kind))

    def _run(self, q, kind, order):
        if kind not in FIELD_KINDS:
            raise InputError(f"kind must be one of {FIELD_KINDS}, got {kind!r}")
        q = as_finite_points(q)

        def kernel(x, y, outs):
            X0, X1, J = self._kernel(x, y, kind, order)
            outs[0][:, 0] = X0
            outs[0][:, 1] = X1
            if J is not None:
                jac = outs[1]
                jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0], jac[:, 1, 1] = J

        return chunked_apply(q, kernel, [(2,), (2, 2)][:order])

    def field(self, q, *, kind: str = DEFAULT_KIND) -> np.ndarray:
        """Return the field ``X(q)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
        kind : {"gradient", "unit", "speed"}, default "unit"

        Returns
        -------
        numpy.ndarray, shape (..., 2)

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> (cell.field([[0.5, 0.5]], kind="unit").round(12) + 0.0).tolist()
        [[0.0, 1.0]]
        """
        return self._run(q, kind, 1)[0]

    def field_and_jacobian(self, q, *, kind: str = DEFAULT_KIND) -> tuple[np.ndarray, np.ndarray]:
        """Return the field and its exact Jacobian, sharing all work (the hot path).

        Parameters
        ----------
        q : array_like, shape (..., 2)
        kind : {"gradient", "unit", "speed"}, default "unit"

        Returns
        -------
        X : numpy.ndarray, shape (..., 2)
        DX : numpy.ndarray, shape (..., 2, 2)
            ``DX[..., i, a]`` = derivative of ``X_i`` along ``q_a`` (row ``i`` = gradient of ``X_i``).

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> X, DX = cell.field_and_jacobian(np.zeros((4, 3, 2)) + 0.5)
        >>> X.shape, DX.shape
        ((4, 3, 2), (4, 3, 2, 2))
        """
        X, DX = self._run(q, kind, 2)
        return X, DX

    def _gradient_jet(self, x, y, outs):
        """Kernel: ``X``, ``DX``, ``D2X`` of the gradient field into ``outs``; NaN at the exit vertices."""
        singular = self.exit_frame.at_exit_vertex(x, y) if self.exit_frame is not None else None
        if singular is None or not singular.any():
            return self._composition_jet(x, y, outs)
        keep = ~singular
        part = [np.empty((int(keep.sum()),) + o.shape[1:]) for o in outs]
        self._composition_jet(x[keep], y[keep], part)
        for o, p in zip(outs, part):
            o[singular] = np.nan
            o[keep] = p
        return None

    def _composition_jet(self, x, y, outs):
        """``X``, ``DX``, ``D2X`` of the gradient field by the composition alone (module notes)."""
        c = self.diskmap.components(x, y, order=3)
        gx, gy, hxx, hxy, hyy = self.disk_potential.derivatives(*c.phi, order=2)
        n = x.shape[0]
        J = np.empty((n, 2, 2))
        Hp = np.empty((n, 2, 2, 2))
        Tp = np.empty((n, 2, 2, 2, 2))
        Tg = np.empty((n, 2, 2, 2))
        for k in range(2):
            J[:, k, 0], J[:, k, 1] = c.jac[k]
            h00, h01, h11 = c.hess[k]
            Hp[:, k, 0, 0], Hp[:, k, 1, 1] = h00, h11
            Hp[:, k, 0, 1] = Hp[:, k, 1, 0] = h01
            fill_symmetric3(Tp[:, k], *c.third[k])
        fill_symmetric3(Tg, *self.disk_potential.third_derivatives(*c.phi))
        g = np.stack([gx, gy], axis=-1)
        Hg = np.stack([np.stack([hxx, hxy], axis=-1), np.stack([hxy, hyy], axis=-1)], axis=-2)
        outs[0][:] = -np.einsum("nk,nki->ni", g, J)
        outs[1][:] = -(np.einsum("nkl,nki,nla->nia", Hg, J, J) + np.einsum("nk,nkia->nia", g, Hp))
        A = np.einsum("nkab,nkc->nabc", Hp, np.einsum("nkl,nlc->nkc", Hg, J))  # pair (a, b) on phi'', c on J
        outs[2][:] = -(
            np.einsum("nklm,nki,nla,nmb->niab", Tg, J, J, J, optimize=True)
            + A + A.swapaxes(2, 3) + np.moveaxis(A, 3, 1)
            + np.einsum("nk,nkiab->niab", g, Tp)
        )

    def field_jet(self, q, *, kind: str = DEFAULT_KIND):
        r"""Return the field with its exact first and second derivatives, in one pass.

        Parameters
        ----------
        q : array_like, shape (..., 2)
        kind : {"gradient", "unit"}, default "unit"
            ``speed`` is not offered (it would need the speed profile's Hessian).

        Returns
        -------
        X : numpy.ndarray, shape (..., 2)
        DX : numpy.ndarray, shape (..., 2, 2)
            ``DX[..., i, a]`` :math:`= \partial_a X_i`.
        D2X : numpy.ndarray, shape (..., 2, 2, 2)
            ``D2X[..., i, a, b]`` :math:`= \partial_{ab} X_i`, symmetric in ``a, b``.

        Raises
        ------
        InputError
            ``kind`` not in :data:`JET_KINDS`.

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> X, DX, D2X = cell.field_jet([[0.3, 0.4]])  # kind="unit"
        >>> D2X.shape, bool(np.allclose(D2X, D2X.swapaxes(-1, -2)))
        ((1, 2, 2, 2), True)
        >>> D2X = cell.field_jet([[0.3, 0.4]], kind="gradient")[2]
        >>> bool(np.allclose(D2X[0, 0], D2X[0, :, 0]))  # minus third derivatives of gamma
        True
        """
        if kind not in JET_KINDS:
            raise InputError(f"kind must be one of {JET_KINDS} for second derivatives, got {kind!r}")
        q = as_finite_points(q)
        X, DX, D2X = chunked_apply(q, self._gradient_jet, [(2,), (2, 2), (2, 2, 2)])
        if kind == "gradient":
            return X, DX, D2X
        Xh, DXh, D2Xh = unit_jet(X, DX, D2X)
        if not self.is_goal:
            return Xh, DXh, D2Xh
        S, k, dx, dy, inv = self._shaping(q[..., 0], q[..., 1])
        r = np.stack([dx, dy], axis=-1)
        gS = k[..., None] * r
        HS = k[..., None, None] * np.eye(2) - (8.0 * self.goal_a * inv**3)[..., None, None] * (
            r[..., :, None] * r[..., None, :])
        Y = S[..., None] * Xh
        DY = Xh[..., :, None] * gS[..., None, :] + S[..., None, None] * DXh
        D2Y = (
            Xh[..., :, None, None] * HS[..., None, :, :]
            + gS[..., None, :, None] * DXh[..., :, None, :]
            + gS[..., None, None, :] * DXh[..., :, :, None]
            + S[..., None, None, None] * D2Xh
        )
        return Y, DY, D2Y

    def field_hessian(self, q, *, kind: str = DEFAULT_KIND) -> np.ndarray:
        r"""Exact second derivatives of :meth:`field`, ``[..., i, a, b]`` :math:`= \partial_{ab}X_i`.

        See :meth:`field_jet`; shape ``(..., 2, 2, 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Finite points where the second derivatives are wanted.
        kind : {"gradient", "unit"}, default "unit"
            Field variant (:data:`JET_KINDS`; ``speed`` has no second derivative here).

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2, 2)
            ``D2X[..., i, a, b]``, symmetric in ``a, b``.

        Raises
        ------
        InputError
            ``kind`` not in :data:`JET_KINDS`.

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> cell.field_hessian(np.full((4, 3, 2), 0.5), kind="unit").shape
        (4, 3, 2, 2, 2)
        """
        return self.field_jet(q, kind=kind)[2]

    def field_jacobian(self, q, *, kind: str = DEFAULT_KIND) -> np.ndarray:
        """Exact Jacobian of :meth:`field`, shape ``(..., 2, 2)``, row ``i`` the gradient of ``X_i``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Finite points where the Jacobian is wanted.
        kind : {"gradient", "unit", "speed"}, default "unit"
            Field variant (:data:`FIELD_KINDS`).

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2)
            ``DX[..., i, a]`` = derivative of ``X_i`` along ``q_a``; 0 where ``X = 0`` for the
            ``unit``/``speed`` kinds, NaN at the exit vertices.

        Examples
        --------
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> DX = cell.field_jacobian([0.3, 0.4], kind="gradient")
        >>> bool(np.allclose(DX, DX.T))  # minus a Hessian: symmetric
        True
        >>> X, DXu = cell.field([0.3, 0.4]), cell.field_jacobian([0.3, 0.4])  # both kind="unit"
        >>> bool(np.abs(X @ DXu).max() < 1e-12)  # |X| = 1: its length changes along no direction
        True
        """
        return self._run(q, kind, 2)[1]
