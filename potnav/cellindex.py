r"""Point location over a deployment's convex cells: a uniform grid of bins.

Every cell is listed in the bins its bounding box meets; a query point looks only at the cells
of its own bin, and tests them by their face lines.  About four bins per cell: a query costs
``O(k F)`` for ``k`` cells in a bin of ``F`` faces at most, independent of the map's size.

Notation
--------
=========  ==============================================================
``q``      query points ``(..., 2)``
``N, O``   unit inward face normals ``(C, F, 2)`` and offsets ``(C, F)``, padded with
           ``N = 0, O = -inf`` (a face every point satisfies)
``d_f``    signed distance to face line ``f``, :math:`d_f(q) = N_f^T q - O_f`
``tol``    slack on every face line (length): a point is taken to be in a cell when
           :math:`\min_f d_f(q) \ge -\mathrm{tol}`
=========  ==============================================================
"""

from __future__ import annotations

import math

import numpy as np

from potnav.arrays import as_finite_points
from potnav.polygon import face_frame

__all__ = ["CellIndex"]


class CellIndex:
    """A uniform-grid point locator over convex cells.

    Parameters
    ----------
    cells : sequence of Cell
        Convex cells (anything with ``vertices`` ``(n, 2)`` counter-clockwise).
    bins_per_cell : float, keyword-only
        Number of grid bins per cell (about).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cells = [Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1),
    ...          Cell.build([[1, 0], [2, 0], [2, 1], [1, 1]], outlet=None, goal=(1.5, 0.5))]
    >>> idx = CellIndex(cells)
    >>> idx.locate([[0.5, 0.5], [1.0, 0.2], [1.5, 0.9], [3.0, 0.0]]).tolist()
    [0, 0, 1, -1]
    """

    def __init__(self, cells, *, bins_per_cell: float = 4.0) -> None:
        frames = [face_frame(np.asarray(c.vertices, dtype=float)) for c in cells]
        C = len(frames)
        F = max(len(f[1]) for f in frames)
        self.normals = np.zeros((C, F, 2))
        self.offsets = np.full((C, F), -np.inf)
        for i, (n, o, *_) in enumerate(frames):
            self.normals[i, : len(o)] = n
            self.offsets[i, : len(o)] = o
        lo = np.array([np.min(c.vertices, axis=0) for c in cells])
        hi = np.array([np.max(c.vertices, axis=0) for c in cells])
        self.origin = lo.min(axis=0)
        span = np.maximum(hi.max(axis=0) - self.origin, 1e-300)
        n_bins = max(1.0, bins_per_cell * C)
        size = float(np.sqrt(span[0] * span[1] / n_bins)) or float(span.max())
        self.size = size
        self.shape = np.maximum(np.ceil(span / size).astype(np.int64), 1)
        i0 = self._bin_xy(lo)
        i1 = self._bin_xy(hi)
        nx = i1[:, 0] - i0[:, 0] + 1
        ny = i1[:, 1] - i0[:, 1] + 1
        count = nx * ny
        owner = np.repeat(np.arange(C), count)
        k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        bx = i0[owner, 0] + k % nx[owner]
        by = i0[owner, 1] + k // nx[owner]
        flat = bx * self.shape[1] + by
        order = np.lexsort((owner, flat))
        flat, owner = flat[order], owner[order]
        per_bin = np.bincount(flat, minlength=int(np.prod(self.shape)))
        start = np.cumsum(per_bin) - per_bin
        width = max(int(per_bin.max()), 1)
        self.table = np.full((len(per_bin), width), -1, dtype=np.int64)
        self.table[flat, np.arange(len(flat)) - start[flat]] = owner
        # plain-float copies for one point at a time (margin_point, locate_point)
        self._faces = [list(zip(n[:, 0].tolist(), n[:, 1].tolist(), o.tolist())) for n, o, *_ in frames]
        self._bins = [[c for c in row if c >= 0] for row in self.table.tolist()]
        self._grid = (*self.origin.tolist(), size, int(self.shape[0]) - 1, int(self.shape[1]) - 1, int(self.shape[1]))

    def _bin_xy(self, q: np.ndarray) -> np.ndarray:
        b = np.floor((q - self.origin) / self.size).astype(np.int64)
        return np.clip(b, 0, self.shape - 1)

    def margin(self, q, cells) -> np.ndarray:
        r""":math:`\min_f d_f(q)` of each point in its given cell, ``(m,)``; ``q`` ``(m, 2)``, ``cells`` ``(m,)``.

        Parameters
        ----------
        q : numpy.ndarray, shape (m, 2)
            Points.
        cells : numpy.ndarray of int, shape (m,)
            The cell of each point.

        Returns
        -------
        numpy.ndarray, shape (m,)
            The smallest face-line distance, negative outside the cell.

        Examples
        --------
        >>> from potnav.cell import Cell
        >>> idx = CellIndex([Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1)])
        >>> idx.margin(np.array([[0.25, 0.5], [1.5, 0.5]]), np.array([0, 0])).tolist()
        [0.25, -0.5]
        """
        n = self.normals[cells]
        return np.min(n[..., 0] * q[:, None, 0] + n[..., 1] * q[:, None, 1] - self.offsets[cells], axis=-1)

    def margin_point(self, x: float, y: float, cell: int) -> float:
        r""":math:`\min_f d_f(q)` of one point ``(x, y)`` in cell ``cell``, in plain floats (as :meth:`margin`).

        Parameters
        ----------
        x, y : float
            The point.
        cell : int
            Cell index.

        Examples
        --------
        >>> from potnav.cell import Cell
        >>> idx = CellIndex([Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1)])
        >>> idx.margin_point(0.25, 0.5, 0), idx.margin_point(1.5, 0.5, 0)
        (0.25, -0.5)
        """
        return min(nx * x + ny * y - o for nx, ny, o in self._faces[cell])

    def locate_point(self, x: float, y: float, *, tol: float = 0.0) -> int:
        """:meth:`locate` of one finite point ``(x, y)``, in plain floats: the smallest cell index, or -1.

        Parameters
        ----------
        x, y : float
            The point, finite.
        tol : float, keyword-only
            Slack on every face line (length).

        Examples
        --------
        >>> from potnav.cell import Cell
        >>> cells = [Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1),
        ...          Cell.build([[1, 0], [2, 0], [2, 1], [1, 1]], outlet=None, goal=(1.5, 0.5))]
        >>> [CellIndex(cells).locate_point(x, y) for x, y in [(0.5, 0.5), (1.0, 0.2), (1.5, 0.9), (3.0, 0.0)]]
        [0, 0, 1, -1]
        """
        ox, oy, size, ix, iy, ny = self._grid
        bx = min(max(math.floor((x - ox) / size), 0), ix)
        by = min(max(math.floor((y - oy) / size), 0), iy)
        for c in self._bins[bx * ny + by]:
            if self.margin_point(x, y, c) >= -tol:
                return c
        return -1

    def locate(self, q, *, tol: float = 0.0) -> np.ndarray:
        """Smallest index of a cell holding each point (within ``tol`` of every face line), or -1.

        Parameters
        ----------
        q : array_like (..., 2)
            Finite points.
        tol : float, keyword-only
            Slack on every face line (length); ``0`` is the closed cell.

        Returns
        -------
        ndarray (...,) int
        """
        q = as_finite_points(q)
        flat = q.reshape(-1, 2)
        b = self._bin_xy(flat)
        cand = self.table[b[:, 0] * self.shape[1] + b[:, 1]]  # (m, k), ascending, -1 padded
        safe = np.maximum(cand, 0)
        n = self.normals[safe]  # (m, k, F, 2)
        d = np.min(n[..., 0] * flat[:, None, None, 0] + n[..., 1] * flat[:, None, None, 1]
                   - self.offsets[safe], axis=-1)
        hit = (cand >= 0) & (d >= -tol)
        first = np.argmax(hit, axis=1)
        out = np.where(hit[np.arange(len(flat)), first], cand[np.arange(len(flat)), first], -1)
        return out.reshape(q.shape[:-1])

    def deepest(self, q) -> np.ndarray:
        r"""Return the cell of largest :math:`\min_f d_f(q)` for each point ``(m, 2)`` (any cell, a full scan), ``(m,)``.

        For points outside every cell (e.g. a noisy measurement): the cell they are closest
        to entering, by face-line distance.

        Parameters
        ----------
        q : array_like, shape (m, 2)
            Points.

        Returns
        -------
        numpy.ndarray of int, shape (m,)
            The cell of each point.
        """
        q = np.asarray(q, dtype=float)
        n = self.normals[None]
        d = np.min(n[..., 0] * q[:, None, None, 0] + n[..., 1] * q[:, None, None, 1] - self.offsets[None], axis=-1)
        return np.argmax(d, axis=1)
