r"""Labels of sampled states (savable or not) by the closed form and by simulation, and the sampling bound.

Notation as in :mod:`verify.savable.estimate`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from scipy.stats import beta as beta_dist

from potnav.arrays import as_real
from potnav.save import INLET, SavePolicy, braking_outcome

__all__ = ['clopper_pearson_upper', 'label_by_simulation', 'label_closed_form', 'OnCell', 'sample_states', 'sim_deployment']


def clopper_pearson_upper(k: int, n: int, *, confidence: float = 0.99) -> float:
    r"""One-sided Clopper-Pearson upper bound on a rate from ``k`` events in ``n`` trials.

    Parameters
    ----------
    k : int
        Number of events.
    n : int
        Number of trials, ``n >= 1``.
    confidence : float, keyword-only
        One-sided confidence level, in (0, 1).

    Examples
    --------
    >>> round(clopper_pearson_upper(0, 1000, confidence=0.99), 5)   # about -ln(0.01)/n
    0.00459
    >>> clopper_pearson_upper(0, 0)
    1.0
    """
    if n <= 0:
        return 1.0
    if k >= n:
        return 1.0
    return float(beta_dist.ppf(confidence, k + 1, n - k))


def sample_states(cell, n: int, *, V_max: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    r"""``n`` states uniform in the cell times the speed disk :math:`\|\dot q\| \le V_{\max}`.

    Positions: a triangle fan on the (convex) cell, triangles chosen by area, then uniform
    barycentric coordinates.  Velocities: uniform in the disk.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The (convex) cell.
    n : int
        Number of states.
    V_max : float, keyword-only
        Radius of the speed disk, map units/s.
    rng : numpy.random.Generator, keyword-only
        Source of the samples.

    Returns
    -------
    q, qdot : ndarray (n, 2)

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q, v = sample_states(cell, 100, V_max=2.0, rng=np.random.default_rng(0))
    >>> bool(cell.contains(q).all() and (np.hypot(*v.T) <= 2.0).all())
    True
    """
    V = as_real(V_max, name="V_max", positive=True)
    v = np.asarray(cell.vertices, dtype=float)
    a, b, c = v[0], v[1:-1], v[2:]
    area = 0.5 * np.abs((b[:, 0] - a[0]) * (c[:, 1] - a[1]) - (b[:, 1] - a[1]) * (c[:, 0] - a[0]))
    k = rng.choice(len(area), size=n, p=area / area.sum())
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    q = (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b[k] + (r1 * r2)[:, None] * c[k]
    rad = V * np.sqrt(rng.random(n))
    th = 2 * np.pi * rng.random(n)
    return q, np.stack([rad * np.cos(th), rad * np.sin(th)], axis=-1)


def label_closed_form(cell, q, qdot, *, U_max: float) -> np.ndarray:
    """Exact braking labels (savable, outlet allowed), ``(...,)`` bool.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell.
    q : array_like, shape (..., 2)
        Positions, map units.
    qdot : array_like, shape (..., 2)
        Velocities, map units/s.
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> label_closed_form(cell, [[0.5, 0.5]] * 2, [[0, 5.0], [5.0, 0]], U_max=1.0).tolist()
    [True, False]
    """
    return braking_outcome(cell, q, qdot, U_max=U_max) != INLET


def sim_deployment(cell):
    """Return the cell plus a triangle glued on its outlet (on face 0 for the goal cell).

    Returns the deployment, the index of ``cell`` in it, and whether leaving into the
    triangle is allowed (the outlet).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell to simulate in.
    """
    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace

    v = np.asarray(cell.vertices, dtype=float)
    face = 0 if cell.outlet is None else int(cell.outlet)
    a, b = v[face], v[(face + 1) % len(v)]
    e = b - a
    apex = 0.5 * (a + b) + np.array([e[1], -e[0]])
    tri = np.array([b, a, apex])
    geom = shapely.union_all([shapely.Polygon(v), shapely.Polygon(tri)])
    fs = FreeSpace(geom, cells=(v, tri))
    dep = deploy(fs, tri.mean(axis=0), method="given")
    inside = v.mean(axis=0)
    ci = int(dep.locate(inside))
    return dep, ci, cell.outlet is not None


@dataclass(frozen=True, eq=False)
class OnCell:
    """Run ``policy`` with the caller's ``cell`` in place of its copy ``twin`` in the deployment."""

    policy: object
    cell: object
    twin: object

    @property
    def order(self) -> int:
        """The policy's order."""
        return self.policy.order

    def rhs(self, cell, y):
        """Right-hand side ``(m, 4)`` of the policy at states ``y`` ``(m, 4)``, ``twin`` read as ``cell``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell the simulator passes; ``twin`` is replaced by the caller's ``cell``.
        y : numpy.ndarray, shape (m, 4)
            States ``(q, qdot)``.
        """
        return self.policy.rhs(self.cell if cell is self.twin else cell, y)


def label_by_simulation(cell, q, qdot, *, U_max: float, policy=None, rest_speed: float | None = None,
                        rtol: float = 1e-9, atol: float = 1e-12, t_extra: float = 30.0) -> np.ndarray:
    r"""Savability labels by batched numerical simulation (:func:`potnav.simulation.simulate`).

    The cell is embedded in a two-cell deployment (a triangle glued on the outlet).  A
    trajectory is savable when it stays in the cell until the time limit (it stopped), or
    when its first cell change is into the triangle through the outlet (goal cell: the
    triangle is glued on face 0, an inlet face, so that is unsavable).

    Parameters
    ----------
    cell : Cell
    q, qdot : array_like (M, 2)
        States; ``q`` strictly inside the cell.
    U_max : float, keyword-only
    policy : optional, keyword-only
        Any policy object with ``order == 2`` and ``rhs(cell, y)`` that stops the robot;
        default ``SavePolicy(U_max=U_max, rest_speed=rest_speed)``.
    rest_speed : float, optional, keyword-only
        Linear zone of the braking law, default ``1e-3`` times the largest start speed:
        the right-hand side stays Lipschitz and the path lengthens by
        :math:`\varepsilon^2/(2U_{\max})` only (:class:`potnav.save.SavePolicy`).
    rtol, atol : float, keyword-only
        Integration tolerances.
    t_extra : float, keyword-only
        The time limit is the longest braking time plus ``t_extra`` relaxation times
        :math:`\varepsilon/U_{\max}` of the linear zone.

    Returns
    -------
    ndarray (M,) bool
    """
    from potnav.simulation import simulate

    U = as_real(U_max, name="U_max", positive=True)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    qdot = np.asarray(qdot, dtype=float).reshape(-1, 2)
    vmax = float(np.max(np.hypot(*qdot.T))) if len(qdot) else 0.0
    eps = (1e-3 * vmax if vmax > 0 else 1e-6) if rest_speed is None else float(rest_speed)
    if policy is None:
        policy = SavePolicy(U_max=U, rest_speed=eps)
    dep, ci, outlet_ok = sim_deployment(cell)
    policy = OnCell(policy, cell, dep.cells[ci])  # the goal cell's copy has an outlet; use the original
    t_max = 1.1 * vmax / U + t_extra * eps / U + 1e-12
    res = simulate(dep, q, velocities=qdot, policy=policy, t_max=t_max, rtol=rtol, atol=atol,
                   record=False)
    first = np.array([s[1] if len(s) > 1 else -1 for s in res.cells])
    stayed = (first < 0) & (res.status == "timed_out")
    moved_out = (first >= 0) & (first != ci)
    return stayed | (moved_out & outlet_ok)
