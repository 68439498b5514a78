r"""Geometry and box bounds of the velocity-error certificate: inlet distances, the domain D_e, enclosures on boxes.

Notation as in :mod:`verify.edecay.certificate`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import numpy as np

from potnav.arrays import as_points, as_real
from potnav.errors import InputError
from verify.interval.arithmetic import Interval
from verify.interval.field import enclose

__all__ = ['box_bounds', 'boxes_meet_domain', 'closest_in_cell', 'exit_vertices', 'in_domain', 'inlet_distance', 'segment_feet', 'unit_exit_certified', 'UP_FACTOR']


UP_FACTOR = 1.0 + 2.0**-50  # a few ulps: round a positive float result up


# ------------------------------------------------------------------ geometry
def segment_feet(p, a, e) -> np.ndarray:
    """Nearest points to ``p`` ``(..., 2)`` on the segments ``a + t e``, ``t`` in ``[0, 1]`` (``(m, 2)`` each): ``(..., m, 2)``.

    Parameters
    ----------
    p : numpy.ndarray (..., 2)
        Query points (float array, not validated).
    a : numpy.ndarray (m, 2)
        Start point of each segment.
    e : numpy.ndarray (m, 2)
        Direction of each segment (end minus start); nonzero, or the foot is NaN.

    Returns
    -------
    numpy.ndarray (..., m, 2)
        For each point and each segment, the point of the segment nearest to it.
    """
    t = np.einsum("...mi,mi->...m", p[..., None, :] - a, e) / np.einsum("mi,mi->m", e, e)
    return a + np.clip(t, 0.0, 1.0)[..., None] * e


def inlet_distance(cell, q) -> np.ndarray:
    """Distance from ``q`` ``(..., 2)`` to the union of the inlet faces (every face but the outlet), ``(...,)``.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell (``cell.outlet`` names the face that is left out).
    q : numpy.ndarray (..., 2)
        Points, as floats (not validated here).

    Returns
    -------
    numpy.ndarray (...,)
        Euclidean distance to the nearest inlet face, float (not rounded up).
    """
    v = np.asarray(cell.vertices, dtype=float)
    keep = np.arange(len(v)) != cell.outlet
    foot = segment_feet(q, v[keep], (np.roll(v, -1, axis=0) - v)[keep])
    return np.min(np.linalg.norm(foot - q[..., None, :], axis=-1), axis=-1)


def unit_exit_certified(cell, q, qdot, *, K: float, rel_margin: float = 1e-9) -> np.ndarray:
    r"""Claim (a) for the ``unit`` field: the trajectory leaves the cell only through the outlet face.

    Closed loop :math:`\ddot q = K(\hat X - \dot q) + D\hat X\,\dot q`, so with
    :math:`e = \dot q - \hat X`, :math:`|e(t)| = |e_0|e^{-Kt}`, and
    :math:`\dot\gamma = \nabla\gamma^T\dot q = -|X|(1 + \hat X^Te)` (:math:`\nabla\gamma = -X`).
    *Proof.*  Let :math:`t_1 = \max(0, \ln|e_0|/K)`.  For :math:`t > t_1`, :math:`|e| < 1`, so
    :math:`\dot\gamma < 0` wherever :math:`X \ne 0` (every point of the open cell).  On
    :math:`[0, t_1]`, :math:`|\dot q| \le 1 + |e_0|e^{-Kt}`, so the path stays within distance

    .. math::

        r = \int_0^{t_1} (1 + |e_0|e^{-Kt})\,dt = rac{\ln|e_0| + |e_0| - 1}{K}
        \quad (r = 0 	ext{ if } |e_0| \le 1)

    of :math:`q_0`.  If every inlet face is farther than ``r`` from :math:`q_0`, the path meets
    no inlet face on :math:`[0, t_1]` (it may leave through the outlet: allowed); at
    :math:`t_1` it is in the open cell, where :math:`\gamma < V_b` (strong maximum principle
    for :math:`\gamma_d` on the open disk), and :math:`\gamma` decreases afterwards, while it
    tends to :math:`V_b` at every inlet-face point other than the exit vertices (closed
    outlet face).  So the path cannot reach an inlet face.  No bound on :math:`|X|` is used.

    Certified: ``q`` in the open cell and :math:`d_{inlet}(q) > r(1 + 	ext{rel\_margin})` (the
    margin covers float rounding of :math:`\hat X`, ``r`` and the distance: :math:`\hat X` is
    accurate to ~1e-14 relative up to the exit vertices, :mod:`potnav.exitframe`).

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell.
    q, qdot : array_like (..., 2)
    K : float, keyword-only
        Positive gain.
    rel_margin : float, keyword-only

    Returns
    -------
    numpy.ndarray (...,) bool

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> unit_exit_certified(cell, [[0.5, 0.5]] * 2, [[0, 1], [0, -3]], K=10.0).tolist()  # r = 0, 0.44
    [True, True]
    >>> unit_exit_certified(cell, [[0.5, 0.2]], [[0, -3]], K=10.0).tolist()  # bottom face within r
    [False]
    """
    if cell.is_goal:
        raise InputError("the exit claim needs an outlet cell")
    K = as_real(K, name="K", positive=True)
    q, qdot = np.broadcast_arrays(as_points(q, name="q"), as_points(qdot, name="qdot"))
    with np.errstate(all="ignore"):
        e0 = np.hypot(*np.moveaxis(qdot - cell.field(q, kind="unit"), -1, 0)) * UP_FACTOR
        r = np.where(e0 > 1.0, (np.log(np.maximum(e0, 1.0)) + e0 - 1.0) / K, 0.0) * UP_FACTOR
    inside = cell.contains(q) & (np.min(cell.distances(q), axis=-1) > 0)
    return inside & np.isfinite(e0) & (inlet_distance(cell, q) > r * (1.0 + rel_margin))


def exit_vertices(cell) -> np.ndarray:
    """Return the two endpoints of the outlet face, ``(2, 2)``.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell: face ``cell.outlet`` runs from vertex ``outlet`` to vertex ``outlet + 1``.

    Returns
    -------
    numpy.ndarray (2, 2)
        The vertices ``outlet`` and ``outlet + 1`` (cyclically), in that order.
    """
    n = len(cell.vertices)
    return cell.vertices[[cell.outlet, (cell.outlet + 1) % n]]


def in_domain(cell, q, delta_e: float) -> np.ndarray:
    """``q`` in the closed cell and at least ``delta_e`` from both exit vertices, ``(...,)``.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The outlet cell whose domain :math:`D_e` is tested.
    q : numpy.ndarray (..., 2)
        Points to test, floats.
    delta_e : float
        Radius (length units of the cell) of the balls around the two exit vertices that
        :math:`D_e` leaves out; distance exactly ``delta_e`` counts as in.

    Returns
    -------
    numpy.ndarray (...,) bool
        True where ``q`` lies in :math:`D_e` (float test, not rounded outward).
    """
    ex = exit_vertices(cell)
    d2 = np.sum((q[..., None, :] - ex) ** 2, axis=-1)
    return cell.contains(q) & np.all(d2 >= delta_e * delta_e, axis=-1)


def boxes_meet_domain(cell, boxes: np.ndarray, delta_e: float) -> np.ndarray:
    r"""Return False only for boxes ``(k, 4)`` without interior points of the cell, or inside an exit ball.

    A box whose enclosure of some :math:`d_i` has ``hi <= 0`` has no interior point; every
    point of the closed cell lies in a box of the cover that has interior points, so the
    kept boxes still cover :math:`D_e` (the tests round outward).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The outlet cell (its face normals, offsets and exit vertices are used).
    boxes : numpy.ndarray (k, 4)
        Axis-aligned boxes as rows ``(x_lo, x_hi, y_lo, y_hi)``.
    delta_e : float
        Radius of the excluded balls around the exit vertices, as in :func:`in_domain`.

    Returns
    -------
    numpy.ndarray (k,) bool
        False for a box proven to miss the cell interior or to lie inside an exit ball;
        True otherwise (kept: it may meet :math:`D_e`).
    """
    x, y = Interval(boxes[:, 0], boxes[:, 1]), Interval(boxes[:, 2], boxes[:, 3])
    keep = np.ones(boxes.shape[0], dtype=bool)
    for (nx, ny), off in zip(cell.normals.tolist(), cell.offsets.tolist()):
        keep &= (x * nx + y * ny - off).hi > 0
    r2 = np.nextafter(delta_e * delta_e, -np.inf)
    for vx, vy in exit_vertices(cell).tolist():
        keep &= ((x - vx).square() + (y - vy).square()).hi >= r2
    return keep


def closest_in_cell(cell, p: np.ndarray) -> np.ndarray:
    """Return the point of the closed cell nearest to each ``p`` ``(k, 2)`` (``p`` itself inside), ``(k, 2)``.

    Parameters
    ----------
    cell : potnav.cell.Cell
        A convex cell (goal or outlet).
    p : numpy.ndarray (k, 2)
        Points, floats; a flat batch (the leading axis is indexed).

    Returns
    -------
    numpy.ndarray (k, 2)
        ``p`` where it lies in the closed cell, else its nearest point on the boundary.
    """
    v = cell.vertices
    foot = segment_feet(p, v, np.roll(v, -1, axis=0) - v)  # (k, n, 2)
    d2 = np.sum((foot - p[:, None, :]) ** 2, axis=-1)
    near = foot[np.arange(p.shape[0]), np.argmin(d2, axis=1)]
    inside = np.all(cell.distances(p) >= 0.0, axis=-1)
    return np.where(inside[:, None], p, near)


# ------------------------------------------------------------------ box bounds
def box_bounds(cell, boxes: np.ndarray, *, gamma_tol: float):
    r"""Per box ``(k, 4)``: sound :math:`\gamma_{lo}`, sound :math:`|X|` lower bound, anchor data.

    The anchor ``a`` is the point of the closed cell nearest to the box centre; the
    enclosures are taken over the box grown to hold ``a`` (the centre itself for boxes
    around an interior centre), so the segment from ``a`` to any point of the box in the
    cell lies in the grown box and in the cell.  Returns ``(gamma_lo, X_lo, a, gamma_a,
    X_a)``; the last two are float values of :math:`\gamma` and :math:`|X|` at ``a``.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The outlet cell whose potential :math:`\gamma` and gradient :math:`X` are bounded.
    boxes : numpy.ndarray (k, 4)
        Boxes as rows ``(x_lo, x_hi, y_lo, y_hi)``.
    gamma_tol : float, keyword-only
        Nonnegative allowance added on both sides of the float value of :math:`\gamma` at the
        anchor, to cover its rounding error (same units as :math:`\gamma`).

    Returns
    -------
    gamma_lo : numpy.ndarray (k,)
        Lower bound of :math:`\gamma` over the box part in the cell, clipped at 0 (0 when unknown).
    X_lo : numpy.ndarray (k,)
        Lower bound of :math:`|X|` over the grown box (0 when it cannot be bounded away from 0).
    a : numpy.ndarray (k, 2)
        The anchor points.
    gamma_a, X_a : numpy.ndarray (k,)
        Float (not sound) values of :math:`\gamma` and :math:`|X|` at ``a``.
    """
    a = closest_in_cell(cell, np.stack([0.5 * (boxes[:, 0] + boxes[:, 1]), 0.5 * (boxes[:, 2] + boxes[:, 3])], -1))
    x = Interval(np.minimum(boxes[:, 0], a[:, 0]), np.maximum(boxes[:, 1], a[:, 0]))
    y = Interval(np.minimum(boxes[:, 2], a[:, 1]), np.maximum(boxes[:, 3], a[:, 1]))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        X0, X1 = enclose(cell, x, y, kind="gradient", post=lambda X, DX: X)
        mig = [np.where(v.lo > 0, v.lo, np.where(v.hi < 0, -v.hi, 0.0)) for v in (X0, X1)]
        X_lo = (Interval.point(mig[0]).square() + Interval.point(mig[1]).square()).sqrt().lo
        X_lo = np.where(np.isfinite(X_lo), X_lo, 0.0)
        g_a = cell.potential(a)
        X_a = np.hypot(*cell.field(a, kind="gradient").T)
        ga = np.where(np.isfinite(g_a), g_a, 0.0)
        widen = Interval(np.full_like(ga, -gamma_tol), np.full_like(ga, gamma_tol))
        g = Interval.point(ga) + widen - X0 * (x - a[:, 0]) - X1 * (y - a[:, 1])
        g_lo = np.where(np.isfinite(g_a) & np.isfinite(g.lo), np.maximum(g.lo, 0.0), 0.0)
    return g_lo, X_lo, a, g_a, X_a
