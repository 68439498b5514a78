r"""The search of the velocity-error certificate: the initial cover, splits, level samples, the falsifier.

Notation as in :mod:`verify.edecay.certificate`, whose docstring holds the table and the notes.
A box is a row ``(x_lo, x_hi, y_lo, y_hi)``.
"""

from __future__ import annotations

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from potnav.polygon import shortest_face

from verify.edecay.geometry import boxes_meet_domain, exit_vertices, in_domain
from verify.interval.bnb import LEAF, SPLIT, Problem, contradicts, decode_tree, tree_from_dict

#: Tree codes (:mod:`verify.interval.bnb`): a box without interior points of ``D_e``
#: (:func:`verify.edecay.geometry.boxes_meet_domain`), a box with ``gamma_lo`` above the top
#: level; a split in four is ``SPLIT``.
OUTSIDE, ABOVE = 1, 2

__all__ = ["cover", "split4", "decode_boxes", "OUTSIDE", "ABOVE", "LevelSamples", "LevelSearch", "local_min", "m_lo_from_leaves", "falsify_levels",
           "check_options", "verdict"]


def cover(cell, grid: int) -> np.ndarray:
    """Return the ``grid x grid`` cover ``(grid**2, 4)`` of the cell's bounding box.

    Parameters
    ----------
    cell : potnav.cell.Cell
    grid : int
    """
    lo, hi = cell.vertices.min(axis=0), cell.vertices.max(axis=0)
    gx, gy = np.linspace(lo[0], hi[0], grid + 1), np.linspace(lo[1], hi[1], grid + 1)
    I, J = (a.ravel() for a in np.meshgrid(np.arange(grid), np.arange(grid), indexing="ij"))
    return np.stack([gx[I], gx[I + 1], gy[J], gy[J + 1]], axis=-1)


def split4(boxes: np.ndarray) -> np.ndarray:
    """Return the four quarters ``(4k, 4)`` of each box ``(k, 4)`` (all first quarters first).

    Parameters
    ----------
    boxes : numpy.ndarray, shape (k, 4)
    """
    xl, xh, yl, yh = boxes.T
    xm, ym = 0.5 * (xl + xh), 0.5 * (yl + yh)
    return np.concatenate([np.stack(b, axis=-1) for b in
                           ((xl, xm, yl, ym), (xm, xh, yl, ym), (xl, xm, ym, yh), (xm, xh, ym, yh))])


class LevelSamples:
    """Best float samples per level: smallest ``|X|`` at points of ``D_e`` with ``gamma + tol <= c_j``.

    Parameters
    ----------
    levels : numpy.ndarray, shape (n,)
        Increasing levels ``c_j``.
    tol : float
        Widening of the float values of ``gamma``.
    """

    def __init__(self, levels, tol):
        self.levels, self.tol = levels, tol
        self.val = np.full(levels.size, np.inf)
        self.q = np.full((levels.size, 2), np.nan)

    def add(self, q, g, X):
        """Record points of ``D_e`` and their float values.

        Parameters
        ----------
        q : numpy.ndarray, shape (k, 2)
        g, X : numpy.ndarray, shape (k,)
            Float values of ``gamma`` and ``|X|`` at ``q``.
        """
        ok = np.isfinite(g) & np.isfinite(X)
        j = np.searchsorted(self.levels, g[ok] + self.tol, side="left")
        q, X = q[ok][j < self.levels.size], X[ok][j < self.levels.size]
        j = j[j < self.levels.size]
        if j.size == 0:
            return
        order = np.lexsort((X, j))  # per level the first is its smallest
        first = np.r_[True, j[order][1:] != j[order][:-1]]
        sel = order[first]
        better = X[sel] < self.val[j[sel]]
        self.val[j[sel][better]] = X[sel][better]
        self.q[j[sel][better]] = q[sel][better]

    def running(self):
        """Nonincreasing per-level minimum over all lower levels too, and its points."""
        idx = np.zeros(self.levels.size, dtype=int)
        best = 0
        for j in range(self.levels.size):  # n levels, not points
            if self.val[j] < self.val[best]:
                best = j
            idx[j] = best
        return self.val[idx], self.q[idx]


def local_min(cell, q0, c: float, delta_e: float, tol: float, scale: float, maxiter: int):
    r"""SLSQP: minimize :math:`|X|^2` subject to :math:`\gamma \le c - tol` and ``q`` in ``D_e``.

    The result is pushed back onto :math:`\gamma \le c - 2\,tol` (:math:`\nabla\gamma = -X`);
    the caller checks feasibility again.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell.
    q0 : numpy.ndarray, shape (2,)
        Start point.
    c, delta_e, tol : float
        Level, exit-ball radius, ``gamma`` widening.
    scale : float
        Scale of ``|X|`` (the objective is divided by its square).
    maxiter : int
        SLSQP iterations.

    Returns
    -------
    numpy.ndarray, shape (2,)
    """
    from scipy.optimize import minimize

    ex = exit_vertices(cell)
    s2 = scale * scale

    def f(z):
        X, DX = cell.field_and_jacobian(z, kind="gradient")
        return float(X @ X) / s2, 2.0 * (DX.T @ X) / s2

    cons = [
        {"type": "ineq", "fun": lambda z: np.atleast_1d(c - tol - cell.potential(z)),
         "jac": lambda z: cell.field(z, kind="gradient")[None]},
        {"type": "ineq", "fun": lambda z: cell.distances(z), "jac": lambda z: cell.normals},
        {"type": "ineq", "fun": lambda z: np.sum((z - ex) ** 2, axis=-1) - delta_e**2,
         "jac": lambda z: 2.0 * (z - ex)},
    ]
    with np.errstate(all="ignore"):
        res = minimize(f, q0, jac=True, method="SLSQP", constraints=cons, options={"maxiter": maxiter})
        z = np.asarray(res.x, dtype=float)
        for _ in range(3):  # SLSQP ends slightly infeasible: Newton steps onto gamma = c - 2 tol, along X
            over = float(cell.potential(z)) - (c - 2.0 * tol)
            if over <= 0:
                break
            X = cell.field(z, kind="gradient")
            n2 = float(X @ X)
            if not (n2 > 0 and np.isfinite(n2)):  # at a zero of X (a non-exit vertex): no step; the caller checks z
                break
            z = z + (over / n2) * X
    return z


class LevelSearch:
    """The ``m_lo`` search as the hooks of :class:`verify.interval.bnb.Problem`.

    A leaf's values are ``(gamma_lo, X_lo)``; a leaf is final when its ``|X|`` bound is within
    ``rtol`` of the best sample of its lowest level (or it is narrower than ``min_width``), and
    the leaves with the smallest bound-to-sample ratio are split first, in four.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell.
    bounds : callable
        ``bounds(cell, boxes, gamma_tol=...)`` (:func:`verify.edecay.geometry.box_bounds`).
    samples : LevelSamples
        The incumbent: updated from the anchors of every evaluated box.
    delta_e, tol, rtol, min_width : float, keyword-only
        Exit-ball radius, ``gamma`` widening, target gap, width below which a box is final.
    """

    def __init__(self, cell, bounds, samples: LevelSamples, *, delta_e, tol, rtol, min_width):
        self.cell, self.bounds, self.samples = cell, bounds, samples
        self.delta_e, self.tol, self.rtol, self.min_width = delta_e, tol, rtol, min_width
        self.c = samples.levels

    def problem(self) -> Problem:
        """Return the hooks as a :class:`verify.interval.bnb.Problem`."""
        return Problem(evaluate=self.evaluate, final=self.final, key=self.ratio, split=self.split)

    def evaluate(self, boxes):
        """Drop boxes outside ``D_e``, bound the rest, sample their anchors; drop those above the top level.

        Parameters
        ----------
        boxes : numpy.ndarray, shape (k, 4)
        """
        meet = boxes_meet_domain(self.cell, boxes, self.delta_e)
        codes = np.where(meet, LEAF, OUTSIDE).astype(np.uint8)
        boxes = boxes[meet]
        if boxes.shape[0] == 0:
            return codes, np.zeros((0, 2)), 0
        g_lo, X_lo, a, g_a, X_a = self.bounds(self.cell, boxes, gamma_tol=self.tol)
        use = in_domain(self.cell, a, self.delta_e)
        self.samples.add(a[use], g_a[use], X_a[use])
        keep = g_lo <= self.c[-1]  # above the top level: no point of any sublevel set of the grid
        codes[np.flatnonzero(meet)[~keep]] = ABOVE
        return codes, np.stack([g_lo, X_lo], axis=-1)[keep], boxes.shape[0]

    def ratio(self, boxes, values):
        """Return each leaf's ``|X|`` bound over the best sample of its lowest level (the split key).

        Parameters
        ----------
        boxes : numpy.ndarray, shape (k, 4)
        values : numpy.ndarray, shape (k, 2)
            ``(gamma_lo, X_lo)`` per box.
        """
        m_up, _ = self.samples.running()
        return values[:, 1] / m_up[np.searchsorted(self.c, values[:, 0], side="left")]

    def final(self, boxes, values):
        """Return the leaves within ``rtol`` of their samples, or too narrow to split.

        Parameters
        ----------
        boxes : numpy.ndarray, shape (k, 4)
        values : numpy.ndarray, shape (k, 2)
            ``(gamma_lo, X_lo)`` per box.
        """
        small = np.maximum(boxes[:, 1] - boxes[:, 0], boxes[:, 3] - boxes[:, 2]) < self.min_width
        return (self.ratio(boxes, values) >= 1.0 - self.rtol) | small

    def split(self, boxes, values):
        """Return the four quarters of each box.

        Parameters
        ----------
        boxes : numpy.ndarray, shape (k, 4)
        values : numpy.ndarray, shape (k, 2)
            ``(gamma_lo, X_lo)`` per box.
        """
        return split4(boxes), np.full(boxes.shape[0], SPLIT, dtype=np.uint8)


def m_lo_from_leaves(c, values) -> np.ndarray:
    """Return the sound ``m_lo(c_j)``: the smallest ``|X|`` bound of the leaves with ``gamma_lo <= c_j`` (running minimum).

    Parameters
    ----------
    c : numpy.ndarray, shape (n,)
        Increasing levels.
    values : numpy.ndarray, shape (k, 2)
        ``(gamma_lo, X_lo)`` of every leaf.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Nonincreasing; 0 at levels with no leaf at or below them.
    """
    j = np.searchsorted(c, values[:, 0], side="left")
    per = np.full(c.size, np.inf)
    np.minimum.at(per, j, values[:, 1])
    m_lo = np.minimum.accumulate(per)
    return np.where(np.isfinite(m_lo), m_lo, 0.0)  # no box at or below a level: nothing to bound, keep 0


def falsify_levels(cell, samples: LevelSamples, *, delta_e, tol, starts, maxiter) -> None:
    """Run local searches from the best samples of each level and the lower ones (distinct points); add to ``samples``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    samples : LevelSamples
    delta_e, tol : float, keyword-only
        Exit-ball radius and ``gamma`` widening.
    starts, maxiter : int, keyword-only
        Searches per level and their iterations (:func:`local_min`).
    """
    c = samples.levels
    m_s, q_s = samples.running()
    for jj in range(c.size):
        pts = q_s[jj::-1]  # the best points of this level and the lower ones (all feasible here)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if pts.shape[0] == 0:
            continue
        first = pts[np.sort(np.unique(pts, axis=0, return_index=True)[1])]
        for q0 in first[:starts]:
            z = local_min(cell, q0, float(c[jj]), delta_e, tol, max(m_s[jj], 1e-300), maxiter)
            if in_domain(cell, z, delta_e) and float(cell.potential(z)) + tol <= c[jj]:
                samples.add(z[None], np.atleast_1d(cell.potential(z)),
                            np.atleast_1d(np.hypot(*cell.field(z, kind="gradient"))))


def decode_boxes(tree: dict) -> dict:
    """Decode the bisection tree recorded in an e-decay certificate (``EDecayCertificate.to_dict()["tree"]``).

    Parameters
    ----------
    tree : dict
        :func:`verify.interval.bnb.tree_to_dict` plain data (boxes ``(x_lo, x_hi, y_lo, y_hi)``,
        split in four by :func:`split4`).

    Returns
    -------
    dict
        ``leaves`` ``(n, 4)`` (bounded: re-evaluated with
        :func:`verify.edecay.geometry.box_bounds` and :func:`m_lo_from_leaves` they give ``m_lo``),
        ``outside`` (no interior point of ``D_e``), ``above`` (``gamma_lo`` above the top level),
        ``nodes`` and ``codes`` (every box, breadth-first).

    Raises
    ------
    ValueError
        A malformed tree.
    """
    t = tree_from_dict(tree)
    if t.roots.ndim != 2 or t.roots.shape[1] != 4 or t.fanout not in (0, 4):
        raise ValueError(f"not an e-decay tree: roots {t.roots.shape}, fanout {t.fanout}")
    if not np.all(np.isin(t.codes, [LEAF, OUTSIDE, ABOVE, SPLIT])):
        raise ValueError("unknown node codes")
    nodes, codes = decode_tree(t, lambda boxes, c: split4(boxes))
    return {"leaves": nodes[codes == LEAF], "outside": nodes[codes == OUTSIDE], "above": nodes[codes == ABOVE],
            "nodes": nodes, "codes": codes}


def check_options(cell, delta_e, delta_e_frac, levels, rtol, gamma_rtol):
    """Validate the options of :func:`verify.edecay.certificate.edecay_certificate`.

    Parameters
    ----------
    cell : potnav.cell.Cell
        Must be an outlet cell.
    delta_e, delta_e_frac, levels, rtol, gamma_rtol
        As in :func:`verify.edecay.certificate.edecay_certificate`.

    Returns
    -------
    (float, float, float, numpy.ndarray)
        ``delta_e``, ``rtol``, ``gamma_rtol`` and the levels ``c_j = j V_b / (n + 1)``.

    Raises
    ------
    InputError
        A goal cell or bad options.
    """
    if getattr(cell, "is_goal", True) or cell.outlet is None:
        raise InputError("the velocity-error certificate is implemented for outlet cells only")
    if delta_e is None:
        delta_e = as_real(delta_e_frac, name="delta_e_frac", positive=True) * shortest_face(cell.vertices)
    delta_e = as_real(delta_e, name="delta_e", positive=True)
    rtol = as_real(rtol, name="rtol", positive=True)
    gamma_rtol = as_real(gamma_rtol, name="gamma_rtol", positive=True)
    if int(levels) < 1 or not 0 < rtol < 1:
        raise InputError(f"need levels >= 1 and 0 < rtol < 1, got levels={levels}, rtol={rtol}")
    V_b = float(cell.V_b)
    return delta_e, rtol, gamma_rtol, V_b * np.arange(1, int(levels) + 1) / (int(levels) + 1)


def verdict(c, m_lo, m_found, *, consistency_rtol, converged, max_boxes, n_eval):
    """Return the status and message: ``failed`` when a sample lies below the proven bound (:func:`contradicts`).

    Parameters
    ----------
    c, m_lo, m_found : numpy.ndarray, shape (n,)
        Levels, proven bounds, falsifier values.
    consistency_rtol : float, keyword-only
    converged : bool, keyword-only
    max_boxes, n_eval : int, keyword-only
        Budget and work done (for the message).

    Returns
    -------
    (str, str)
    """
    bad = contradicts(m_found, m_lo, upper=False, rtol=consistency_rtol)
    if np.any(bad):
        k = int(np.argmax(bad))
        return "failed", (f"falsifier |X| = {m_found[k]:.17g} at level {c[k]:.6g} is below the certified bound "
                          f"{m_lo[k]:.17g}: certificate wrong")
    return "proven", (f"m_lo in [{m_lo[-1]:.6g}, {m_lo[0]:.6g}] over {c.size} levels (sound), "
                      + ("every box within rtol" if converged
                         else f"budget of {max_boxes} boxes exhausted ({n_eval} evaluated): m_lo looser"))
