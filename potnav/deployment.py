r"""Adjacency, order and outlets: from convex cells to a control-policy deployment.

A *deployment* (paper §II-A) assigns to every cell of the goal's connected
component a target cell (its successor toward the goal) and an outlet face
(the segment it shares with that target). The goal cell gets the converging
policy of MATH §4 instead.

Notation
--------
==============  ==========================================================
``P_i``         cell ``i``, open convex polygon, CCW vertices ``(n_i, 2)``
face ``f``      segment ``vertices[f] -> vertices[(f + 1) % n_i]``
``succ(i)``     target cell of ``i`` (``None`` for the goal cell)
outlet          face of ``P_i`` shared with ``P_succ(i)``
``q_goal``      the goal; ``q*`` the attractor used by the goal cell
==============  ==========================================================

T-junctions (a vertex of one cell lying inside an edge of another) are split
first, so that afterwards every contact between two cells is one whole face of
each. Collinear pieces of one edge keep one supporting line (one factor in
:math:`\beta`); see :mod:`potnav.diskmap`.
"""

from __future__ import annotations

import heapq
import logging
from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from potnav.arrays import as_finite_points, as_real, readonly
from potnav.cell import Cell
from potnav.decomposition import decompose
from potnav.errors import DeploymentError, GeometryError, InputError, NumericalError, OutsideFreeSpaceError
from potnav.geometry import FreeSpace
from potnav.polygon import face_frame
from potnav.reprs import point_text

__all__ = [
    "Deployment",
    "deploy",
    "split_t_junctions",
    "face_adjacency",
    "order_toward",
    "build_cells",
    "connect_cells",
]

log = logging.getLogger(__name__)

_WEIGHTS = ("midpoint", "centroid")


def _flat(polys: list[np.ndarray]):
    """Give the vertices and faces of the polygons one flat numbering.

    All vertices ``(V, 2)``, each vertex's polygon ``(V,)``, the next vertex of its polygon and
    each polygon's first vertex ``(N,)``; face ``k`` of the flat numbering runs from vertex ``k``
    to vertex ``nxt[k]``.
    """
    sizes = np.array([len(p) for p in polys], dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    owner = np.repeat(np.arange(len(polys)), sizes)
    local = np.arange(int(sizes.sum())) - first[owner]
    nxt = first[owner] + (local + 1) % sizes[owner]
    return np.concatenate(polys), owner, nxt, first


def _shapely_polygons(polys) -> np.ndarray:
    """One shapely polygon per vertex array, built in one vectorized call."""
    allv, owner, _, _ = _flat([np.asarray(p, dtype=float) for p in polys])
    return shapely.polygons(shapely.linearrings(allv, indices=owner))


def split_t_junctions(polygons, *, tol: float = 1e-9) -> tuple[np.ndarray, ...]:
    r"""Insert into each polygon's edges the vertices of other polygons lying on them.

    One STRtree query of all vertices against all edges, then vectorized tests:
    :math:`O(V \log V)` for ``V`` vertices in all.

    Parameters
    ----------
    polygons : sequence of array_like, each (n_i, 2)
        CCW convex polygons.
    tol : float, keyword-only
        Absolute distance below which a vertex counts as lying on an edge,
        relative to the extent of the whole set (``tol * extent``).

    Returns
    -------
    tuple of ndarray (m_i, 2)
        The polygons with the extra (collinear) vertices, still CCW.

    Examples
    --------
    >>> big = [[0, 0], [2, 0], [2, 1], [0, 1]]
    >>> a = [[0, 1], [1, 1], [1, 2], [0, 2]]
    >>> b = [[1, 1], [2, 1], [2, 2], [1, 2]]
    >>> out = split_t_junctions([big, a, b])
    >>> out[0].tolist()
    [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [0.0, 1.0]]
    """
    polys = [np.asarray(p, dtype=float) for p in polygons]
    if not polys:
        return ()
    allv, owner, nxt, first = _flat(polys)
    extent = float(np.ptp(allv, axis=0).max()) or 1.0
    atol = tol * extent
    a, b = allv, allv[nxt]
    tree = shapely.STRtree(shapely.linestrings(np.stack([a, b], axis=1)))
    point, face = tree.query(shapely.points(allv), predicate="dwithin", distance=atol)
    other = owner[point] != owner[face]
    point, face = point[other], face[other]
    e = (b - a)[face]
    L2 = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]
    r = allv[point] - a[face]
    s = (r[:, 0] * e[:, 0] + r[:, 1] * e[:, 1]) / L2
    L = np.sqrt(L2)
    dist = np.abs(e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0]) / L
    on = (dist <= atol) & (s * L > atol) & ((1 - s) * L > atol)
    point, face, s, L = point[on], face[on], s[on], L[on]
    # one inserted vertex per (face, rounded position): the first polygon's, as listed
    key = np.round(s * L / atol).astype(np.int64) if atol > 0 else np.zeros(len(s), dtype=np.int64)
    order = np.lexsort((point, key, face))
    point, face, s, key = point[order], face[order], s[order], key[order]
    keep = np.r_[True, (face[1:] != face[:-1]) | (key[1:] != key[:-1])] if len(face) else np.zeros(0, bool)
    point, face, s = point[keep], face[keep], s[keep]
    # each polygon's vertices in order: a face's start vertex, then its inserted vertices by s
    rows_face = np.concatenate([np.arange(len(allv)), face])
    rows_s = np.concatenate([np.full(len(allv), -1.0), s])
    rows_xy = np.concatenate([allv, allv[point]])
    order = np.lexsort((rows_s, rows_face))
    counts = np.bincount(owner[rows_face], minlength=len(polys))
    pieces = np.split(rows_xy[order], np.cumsum(counts)[:-1])
    return tuple(readonly(p) for p in pieces)


def _vertex_ids(polys, atol: float) -> list[np.ndarray]:
    """Give vertices closer than ``atol`` one shared integer id: the smallest index in its cluster."""
    allv = np.concatenate(polys)
    pairs = cKDTree(allv).query_pairs(atol, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(allv), len(allv)))
    _, label = connected_components(graph, directed=False)
    smallest = np.full(label.max() + 1, len(allv), dtype=np.int64)
    np.minimum.at(smallest, label, np.arange(len(allv)))
    ids = smallest[label]
    splits = np.cumsum([len(p) for p in polys])[:-1]
    return np.split(ids, splits)


def face_adjacency(polygons, *, tol: float = 1e-9):
    r"""Match whole faces shared by two polygons.

    Vertices are merged (KD-tree pairs within the tolerance) and faces matched by sorting
    their vertex-id pairs: :math:`O(V \log V)`.

    Parameters
    ----------
    polygons : sequence of ndarray (n_i, 2)
        CCW polygons whose T-junctions are already split.
    tol : float, keyword-only
        Vertex-merge distance relative to the extent of the set.

    Returns
    -------
    neighbor : tuple of ndarray (n_i,) int
        ``neighbor[i][f]`` is the cell across face ``f`` of cell ``i``, or -1.
    across : tuple of ndarray (n_i,) int
        The index of the same face in the neighbouring cell, or -1.

    Raises
    ------
    DeploymentError
        If a face is claimed by more than two cells (overlapping cells).

    Examples
    --------
    >>> sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    >>> nb, ac = face_adjacency([np.array(p, float) for p in sq])
    >>> nb[0].tolist(), ac[0].tolist()
    ([-1, 1, -1, -1], [-1, 3, -1, -1])
    """
    polys = [np.asarray(p, dtype=float) for p in polygons]
    allv, owner, nxt, first = _flat(polys)
    extent = float(np.ptp(allv, axis=0).max()) or 1.0
    vid = np.concatenate(_vertex_ids(polys, tol * extent))
    lo, hi = np.minimum(vid, vid[nxt]), np.maximum(vid, vid[nxt])
    order = np.lexsort((np.arange(len(vid)), hi, lo))  # faces grouped by (lo, hi), in face order
    lo_s, hi_s = lo[order], hi[order]
    start = np.flatnonzero(np.r_[True, (lo_s[1:] != lo_s[:-1]) | (hi_s[1:] != hi_s[:-1])])
    count = np.diff(np.r_[start, len(order)])
    crowded = start[count > 2]
    if len(crowded):
        k = int(crowded[np.argmin(order[crowded])])
        users = order[k: k + int(count[start == k][0])]
        raise DeploymentError(f"face {(int(lo_s[k]), int(hi_s[k]))} is shared by more than two cells "
                              f"{sorted(set(owner[users].tolist()))}: cells overlap")
    pair = start[count == 2]
    f1, f2 = order[pair], order[pair + 1]
    same = owner[f1] == owner[f2]
    if same.any():
        raise DeploymentError(f"cell {int(owner[f1][same].min())} has a repeated face; it is degenerate")
    neighbor = np.full(len(vid), -1, dtype=np.int64)
    across = np.full(len(vid), -1, dtype=np.int64)
    neighbor[f1], neighbor[f2] = owner[f2], owner[f1]
    across[f1], across[f2] = f2 - first[owner[f2]], f1 - first[owner[f1]]
    splits = np.cumsum([len(p) for p in polys])[:-1]
    nb = tuple(readonly(x) for x in np.split(neighbor, splits))
    ac = tuple(readonly(x) for x in np.split(across, splits))
    return nb, ac


def order_toward(goal_cell: int, neighbor, centroids, midpoints, *, weights: str = "midpoint"):
    r"""Dijkstra toward the goal cell on the face-adjacency graph.

    Parameters
    ----------
    goal_cell : int
    neighbor : sequence of ndarray (n_i,) int
        From :func:`face_adjacency`.
    centroids : ndarray (N, 2)
    midpoints : sequence of ndarray (n_i, 2)
        Face midpoints per cell.
    weights : {"midpoint", "centroid"}, keyword-only
        Edge weight ``|c_i - m_ij| + |m_ij - c_j|`` or ``|c_i - c_j|``.

    Returns
    -------
    dist : ndarray (N,)
        Path length to the goal cell (``inf`` if unreachable).
    successor : list of int or None
        Next cell on a shortest path (ties broken by the smallest index).
    outlet : list of int or None
        Face of cell ``i`` shared with its successor.

    Examples
    --------
    >>> nb = [np.array([-1, 1, -1, -1]), np.array([-1, -1, -1, 0])]
    >>> c = np.array([[0.5, 0.5], [1.5, 0.5]])
    >>> m = [np.array([[.5, 0], [1, .5], [.5, 1], [0, .5]])] * 2
    >>> d, s, o = order_toward(0, nb, c, m)
    >>> s, o
    ([None, 0], [None, 3])
    """
    if weights not in _WEIGHTS:
        raise InputError(f"weights must be one of {_WEIGHTS}, got {weights!r}")
    N = len(neighbor)
    dist = np.full(N, np.inf)
    succ: list[int | None] = [None] * N
    outlet: list[int | None] = [None] * N
    dist[goal_cell] = 0.0
    heap = [(0.0, goal_cell)]
    done = np.zeros(N, bool)
    while heap:
        dj, j = heapq.heappop(heap)
        if done[j]:
            continue
        done[j] = True
        for g, i in enumerate(neighbor[j].tolist()):
            if i < 0 or done[i]:
                continue
            if weights == "midpoint":
                m = midpoints[j][g]
                w = float(np.hypot(*(centroids[i] - m)) + np.hypot(*(m - centroids[j])))
            else:
                w = float(np.hypot(*(centroids[i] - centroids[j])))
            nd = dj + w
            if nd < dist[i] * (1.0 - 1e-15) or (  # relative: the order does not depend on the unit
                np.isclose(nd, dist[i], rtol=1e-12, atol=0) and succ[i] is not None and j < succ[i]
            ):
                dist[i] = nd
                succ[i] = j
                heapq.heappush(heap, (nd, i))
    for i in range(N):
        if succ[i] is not None:
            outlet[i] = int(np.flatnonzero(np.asarray(neighbor[i]) == succ[i])[0])
    return dist, succ, outlet


def _centroids(polys) -> np.ndarray:
    return shapely.get_coordinates(shapely.centroid(_shapely_polygons(polys)))


def _tolerance(tol) -> float:
    """Return a finite, non-negative distance tolerance, or :class:`InputError`."""
    tol = as_real(tol, name="tol")
    if tol < 0:
        raise InputError(f"tol must be non-negative, got {tol}")
    return tol


def _goal_attractor(poly: np.ndarray, goal: np.ndarray, *, margin: float, max_move: float) -> np.ndarray:
    """``goal`` if it is at least ``margin`` inside ``poly``; else a point moved toward the centroid.

    The move is at most ``max_move`` long and ends strictly inside the cell.
    """
    n, o, _, _ = face_frame(poly)
    d = n @ goal - o
    if d.min() >= margin:
        return goal
    c = np.asarray(shapely.Polygon(poly).centroid.coords[0])
    dc = n @ c - o
    # Along g + t (c - g), d(t) = (1 - t) d + t dc is linear in t; take the smallest t giving
    # every face `margin`, capped so that the move stays within `max_move`.
    low = d < margin
    t_need = float(np.max((margin - d[low]) / np.maximum(dc[low] - d[low], 1e-300)))
    t_cap = max_move / max(float(np.hypot(*(c - goal))), 1e-300)
    t = min(t_need, t_cap, 1.0)
    att = goal + t * (c - goal)
    if (n @ att - o).min() <= 0:
        raise DeploymentError("the goal is too close to a vertex of its cell for the goal radius; "
                              "increase goal_radius or move the goal")
    return att


@dataclass(frozen=True, eq=False)
class Deployment:
    r"""A control-policy deployment over the goal's connected component.

    Attributes
    ----------
    free_space : FreeSpace
    goal : ndarray (2,)
        The goal the user asked for.
    attractor : ndarray (2,)
        The point the goal cell's policy converges to: ``goal`` itself, or a
        point within ``goal_radius / 2`` of it when the goal lies on (or too
        near) a face of its cell.
    goal_radius : float
        Radius of the goal ball; reaching it counts as reaching the goal.
    cells : tuple of Cell
        The cells of the goal's component, T-junctions split.
    successor : tuple of (int or None)
        Target of each cell; the goal cell's is ``None``.
    goal_cell : int
    neighbor, across : tuple of ndarray (n_i,) int
        Cell across each face (-1 on the free-space boundary) and the face
        index on the other side.
    distance : ndarray (N,)
        Dijkstra path length to the goal cell.
    unreachable : tuple of ndarray (m, 2)
        Cells of the free space that are not connected to the goal cell.
    method : str
        How the cells were obtained ("hm", "optimal", "triangles", "given").
    parameters : dict
        Field parameters (V_b, eps_frac, goal_a, weights, tol).

    Examples
    --------
    >>> fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    >>> dep = deploy(fs, (0.5, 2.5))
    >>> dep.successor[dep.goal_cell] is None
    True
    >>> sorted(s is None for s in dep.successor).count(True)
    1
    >>> dep
    Deployment(cells=2, goal=(0.5, 2.5), goal_cell=0, method='hm', unreachable=0)
    """

    free_space: FreeSpace
    goal: np.ndarray
    attractor: np.ndarray
    goal_radius: float
    cells: tuple
    successor: tuple
    goal_cell: int
    neighbor: tuple
    across: tuple
    distance: np.ndarray
    unreachable: tuple
    method: str
    parameters: dict = field(default_factory=dict)

    @property
    def outlets(self) -> tuple:
        """Outlet face index of every cell (``None`` for the goal cell)."""
        return tuple(c.outlet for c in self.cells)

    def __len__(self) -> int:
        """Return the number of entries, ``len(self.cells)``."""
        return len(self.cells)

    def __repr__(self) -> str:
        """Return a one-line summary."""
        return (f"Deployment(cells={len(self.cells)}, goal={point_text(self.goal)}, goal_cell={self.goal_cell}, "
                f"method={self.method!r}, unreachable={len(self.unreachable)})")

    def _index(self, i) -> int:
        """``i`` as a cell index, or :class:`InputError`."""
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise InputError(f"a cell index must be an integer, got {i!r}")
        if not 0 <= i < len(self.cells):
            raise InputError(f"cell index {int(i)} is out of range: the deployment has {len(self.cells)} cells")
        return int(i)

    def outlet_segment(self, i: int) -> np.ndarray:
        """Endpoints ``(2, 2)`` of cell ``i``'s outlet face.

        Parameters
        ----------
        i : int
            Index of a non-goal cell.

        Examples
        --------
        >>> dep = deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1.5, 0.5), method="triangles")
        >>> dep.outlet_segment(1 - dep.goal_cell).shape
        (2, 2)
        >>> dep.outlet_segment(7)
        Traceback (most recent call last):
        ...
        potnav.errors.InputError: cell index 7 is out of range: the deployment has 2 cells
        """
        i = self._index(i)
        c = self.cells[i]
        if c.outlet is None:
            raise InputError(f"cell {i} is the goal cell and has no outlet")
        v = c.vertices
        return np.stack([v[c.outlet], v[(c.outlet + 1) % len(v)]])

    def locate(self, q, *, tol: float = 0.0) -> np.ndarray:
        """Index of a cell whose closure (grown by ``tol``) holds each point, or -1.

        Parameters
        ----------
        q : array_like (..., 2)
        tol : float, keyword-only
            Growth of each closed cell (map units, ``>= 0``).

        Returns
        -------
        ndarray (...,) int
            The smallest such index; -1 outside every deployed cell.
        """
        q = as_finite_points(q)
        tol = _tolerance(tol)
        flat = q.reshape(-1, 2)
        out = np.full(len(flat), -1, dtype=np.int64)
        tree = self._tree
        pts = shapely.points(flat)
        idx_p, idx_c = tree.query(pts, predicate="dwithin", distance=max(tol, 0.0)) if tol > 0 else tree.query(
            pts, predicate="intersects"
        )
        if len(idx_p):
            order = np.lexsort((idx_c, idx_p))
            idx_p, idx_c = idx_p[order], idx_c[order]
            first = np.r_[True, idx_p[1:] != idx_p[:-1]]
            out[idx_p[first]] = idx_c[first]
        return out.reshape(q.shape[:-1])

    def candidates(self, q, *, tol: float = 0.0) -> np.ndarray:
        """Sorted indices of the cells whose closure is within ``tol`` of one point ``q`` (2,).

        Parameters
        ----------
        q : array_like, shape (2,)
            One point, map units.
        tol : float, keyword-only
            Distance, map units, within which a cell's closure counts.
        """
        q = as_finite_points(q)
        if q.shape != (2,):
            raise InputError(f"candidates takes one point (x, y), got shape {q.shape}")
        tol = _tolerance(tol)
        p = shapely.Point(*q)
        if tol > 0:
            return np.sort(self._tree.query(p, predicate="dwithin", distance=tol))
        return np.sort(self._tree.query(p, predicate="intersects"))

    @property
    def _tree(self) -> shapely.STRtree:
        t = self.__dict__.get("_strtree")
        if t is None:
            t = shapely.STRtree(_shapely_polygons([c.vertices for c in self.cells]))
            object.__setattr__(self, "_strtree", t)
        return t


def build_cells(polys, successor, outlet, goal_cell, attractor, *, V_b, eps_frac, goal_a, collinear_tol,
                progress=None):
    """Build the :class:`~potnav.cell.Cell` objects of a deployment.

    A numerical or geometric failure of one cell is raised again with the cell's index
    and first vertex in front of the message (same exception type).  ``progress``, when
    given, is called as ``progress(done, total)`` after every 1000 cells and at the end.

    Parameters
    ----------
    polys : sequence of array_like, shape (n_i, 2)
        The cells' vertices, counter-clockwise.
    successor : sequence of int
        Each cell's target cell (``-1`` for the goal cell).
    outlet : sequence of int
        Each cell's outlet face index (ignored for the goal cell).
    goal_cell : int
        Index of the cell that holds the goal.
    attractor : array_like, shape (2,)
        The goal point, map units.
    V_b : float, keyword-only
        Inlet boundary potential of every cell.
    eps_frac : float, keyword-only
        Centre-blend radius as a fraction, in (0, 1), of the centre's distance to the boundary.
    goal_a : float, keyword-only
        Parameter of the goal cell's potential (:meth:`potnav.cell.Cell.build`).
    collinear_tol : float, keyword-only
        Tolerance under which consecutive faces count as collinear.
    progress : callable ``(done, total)``, optional, keyword-only
        Called after every 1000 cells and at the end.
    """
    cells = []
    for i, p in enumerate(polys):
        try:
            if i == goal_cell:
                cells.append(Cell.build(p, goal=attractor, V_b=V_b, eps_frac=eps_frac, goal_a=goal_a,
                                        collinear_tol=collinear_tol))
            else:
                cells.append(Cell.build(p, outlet=outlet[i], V_b=V_b, eps_frac=eps_frac,
                                        collinear_tol=collinear_tol))
        except (NumericalError, GeometryError) as exc:
            raise type(exc)(f"cell {i} (vertex 0 at {np.asarray(p[0]).tolist()}): {exc}") from exc
        if progress is not None and ((i + 1) % 1000 == 0 or i + 1 == len(polys)):
            progress(i + 1, len(polys))
    return tuple(cells)


def _raw_cells(free_space: FreeSpace, method: str) -> tuple[str, list]:
    """Return the method ``"auto"`` stands for and the cells it gives (given or decomposed)."""
    if method == "auto":
        method = "given" if free_space.cells is not None else "hm"
    if method == "given":
        if free_space.cells is None:
            raise InputError("method 'given' needs a free space with cells (a mesh)")
        raw = free_space.cells
    else:
        raw = decompose(free_space.geometry, method=method)
    if not raw:
        raise DeploymentError("the decomposition produced no cells")
    return method, raw


def _goal_radius(goal_radius: float | None, extent: float) -> float:
    """Return ``goal_radius`` (default 1e-3 of ``extent``), checked positive and finite."""
    if goal_radius is None:
        goal_radius = 1e-3 * extent
    if not (np.isfinite(goal_radius) and goal_radius > 0):
        raise InputError(f"goal_radius must be positive and finite, got {goal_radius}")
    return goal_radius


def _given_goal_cell(goal_cell: int | None, first: int, hits: np.ndarray, n: int) -> int:
    """Return the given goal cell (it must hold the goal), else ``first``, the first cell holding it."""
    if goal_cell is None:
        return first
    if not 0 <= goal_cell < n or goal_cell not in hits.tolist():
        raise DeploymentError(f"goal cell {goal_cell} does not hold the goal")
    return int(goal_cell)


def deploy(
    free_space: FreeSpace,
    goal,
    *,
    method: str = "auto",
    V_b: float = 1.0,
    eps_frac: float = 0.5,
    goal_a: float | None = None,
    goal_radius: float | None = None,
    weights: str = "midpoint",
    order=None,
    goal_cell: int | None = None,
    tol: float = 1e-9,
    progress=None,
) -> Deployment:
    r"""Decompose, order and build the per-cell policies of a free space.

    Parameters
    ----------
    free_space : FreeSpace
    goal : array_like (2,)
        Must lie in the free space (not in a hole, not on its boundary).
    method : {"auto", "given", "hm", "optimal", "triangles"}, keyword-only
        "auto" uses the free space's own cells when it has them (a mesh),
        otherwise "hm" (constrained Delaunay + Hertel-Mehlhorn).
    V_b : float, keyword-only
        Inlet boundary potential of every cell.
    eps_frac : float, keyword-only
        Centre-blend radius as a fraction of the centre's distance to the boundary.
    goal_a : float, optional, keyword-only
        Speed-shaping constant of the goal field, ``S = D^2/(D^2 + a)`` (units of
        length squared). Default ``(0.1 L)^2`` with ``L`` the square root of the
        goal cell's area: near the goal ``|q - q_goal|`` shrinks like ``a / t``,
        so the port's absolute ``a = 0.25`` makes small goal cells take very long
        to reach the goal ball.
    goal_radius : float, optional, keyword-only
        Radius of the goal ball (default: 1e-3 of the free space's extent).
    weights : {"midpoint", "centroid"}, keyword-only
        Dijkstra edge weights.
    order : (successor, outlet), optional, keyword-only
        A given order (with ``method="given"``): per cell its target (``None``
        for the goal cell) and its outlet face index in the given cells'
        numbering. Used instead of Dijkstra, after checking that every outlet
        is a face shared with the target (a deployment made elsewhere).
    goal_cell : int, optional, keyword-only
        With ``order``: the goal cell's index (default: the first cell holding
        the goal).
    tol : float, keyword-only
        Relative geometric tolerance (vertex merging, T-junction detection).
    progress : callable, optional, keyword-only
        Called as ``progress(done, total)`` while the cells are built (the longest phase
        of a large map: ``total`` is the number of cells), first with ``done = 0``.

    Returns
    -------
    Deployment

    Raises
    ------
    OutsideFreeSpaceError
        If the goal is not in the free space.
    DeploymentError
        If the cells do not fit together (overlap, gaps).

    Examples
    --------
    >>> fs = FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]])
    >>> dep = deploy(fs, (3.5, 0.5), method="triangles")
    >>> len(dep.cells), dep.goal_cell == dep.locate((3.5, 0.5))
    (2, np.True_)
    """
    g = as_finite_points(goal)
    if g.shape != (2,):
        raise InputError(f"goal must be one point (x, y), got shape {g.shape}")
    free_space.require_inside(g, name="goal")
    method, raw = _raw_cells(free_space, method)
    x0, y0, x1, y1 = free_space.geometry.bounds
    extent = max(x1 - x0, y1 - y0)
    goal_radius = _goal_radius(goal_radius, extent)

    # Our own decompositions are conforming (every cell edge is an edge of the triangulation,
    # no Steiner points), so only given cells can have T-junctions.
    polys, neighbor, across = connect_cells(free_space, raw, tol=tol, split=method == "given")

    tree = shapely.STRtree(_shapely_polygons(polys))
    hits = np.sort(tree.query(shapely.Point(g), predicate="intersects"))
    if len(hits) == 0:
        raise OutsideFreeSpaceError(f"goal {tuple(g.tolist())} is in no cell of the decomposition")
    goal_cell_all = int(hits[0])

    centroids = _centroids(polys)
    mids = [0.5 * (p + np.roll(p, -1, axis=0)) for p in polys]
    if order is None:
        dist, succ, outlet = order_toward(goal_cell_all, neighbor, centroids, mids, weights=weights)
    else:
        if method != "given":
            raise InputError("a given order needs method='given' (cells numbered as given)")
        goal_cell_all = _given_goal_cell(goal_cell, goal_cell_all, hits, len(polys))
        dist, succ, outlet = _given_order(raw, polys, neighbor, goal_cell_all, *order)
    keep = np.flatnonzero(np.isfinite(dist))
    remap = np.full(len(polys), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    unreachable = tuple(polys[i] for i in np.flatnonzero(~np.isfinite(dist)))
    if unreachable:
        log.info("%d cells are not connected to the goal cell", len(unreachable))

    kpolys = [polys[i] for i in keep]
    ksucc = [None if succ[i] is None else int(remap[succ[i]]) for i in keep]
    koutlet = [outlet[i] for i in keep]
    kgoal = int(remap[goal_cell_all])
    knb = tuple(readonly(np.where(neighbor[i] >= 0, remap[np.maximum(neighbor[i], 0)], -1), np.int64)
                for i in keep)
    kac = tuple(across[i] for i in keep)

    attractor = _goal_attractor(kpolys[kgoal], g, margin=min(0.5 * goal_radius, 1e-3 * extent),
                                 max_move=0.5 * goal_radius)
    if not np.array_equal(attractor, g):
        log.info("goal lies on a face of its cell; the goal policy converges to %s (within %.3g)",
                 attractor, np.hypot(*(attractor - g)))
    if goal_a is None:
        goal_a = 0.01 * float(shapely.Polygon(kpolys[kgoal]).area)
    if progress is not None:
        progress(0, len(kpolys))
    cells = build_cells(kpolys, ksucc, koutlet, kgoal, attractor, V_b=V_b, eps_frac=eps_frac,
                        goal_a=goal_a, collinear_tol=tol, progress=progress)
    return Deployment(
        free_space=free_space,
        goal=readonly(g),
        attractor=readonly(attractor),
        goal_radius=float(goal_radius),
        cells=cells,
        successor=tuple(ksucc),
        goal_cell=kgoal,
        neighbor=knb,
        across=kac,
        distance=readonly(dist[keep]),
        unreachable=unreachable,
        method=method,
        parameters={"V_b": V_b, "eps_frac": eps_frac, "goal_a": goal_a, "weights": weights, "tol": tol},
    )


def connect_cells(free_space: FreeSpace, cells, *, tol: float = 1e-9, split: bool = True):
    r"""Split T-junctions, match shared faces and check that the cells leave no gap.

    The deployment-time checks of :func:`deploy`, :math:`O(V \log V)` in the number of
    vertices ``V``.

    Parameters
    ----------
    free_space : FreeSpace
    cells : sequence of ndarray (n_i, 2)
        CCW convex cells covering ``free_space``.
    tol : float, keyword-only
        Relative geometric tolerance (vertex merging, T-junction detection, boundary faces).
    split : bool, keyword-only
        Whether to split T-junctions first; a conforming decomposition (every contact a
        whole face of both cells) may skip it: a T-junction it missed would leave an
        unmatched face inside the free space, which is refused.

    Returns
    -------
    cells : tuple of ndarray (m_i, 2)
    neighbor, across : tuple of ndarray (m_i,) int
        As :func:`face_adjacency`.

    Raises
    ------
    DeploymentError
        Overlapping cells, or a face neither shared nor on the free-space boundary.

    Examples
    --------
    >>> fs = FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> cells, nb, _ = connect_cells(fs, [np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float),
    ...                                   np.array([[1, 0], [2, 0], [2, 1], [1, 1]], float)])
    >>> nb[0].tolist()
    [-1, 1, -1, -1]
    """
    polys = split_t_junctions(cells, tol=tol) if split else tuple(cells)
    neighbor, across = face_adjacency(polys, tol=tol)
    x0, y0, x1, y1 = free_space.geometry.bounds
    extent = max(x1 - x0, y1 - y0)
    _check_boundary_faces(free_space, polys, neighbor, tol * extent, extent)
    return polys, neighbor, across


def _given_order(raw, polys, neighbor, goal_cell: int, successor, outlet):
    """Check and translate a given order to the split cells; distances count hops."""
    N = len(polys)
    if len(successor) != N or len(outlet) != N:
        raise DeploymentError(f"the order must give a successor and an outlet for each of the {N} cells")
    succ: list[int | None] = []
    out: list[int | None] = []
    for i in range(N):
        s, f = successor[i], outlet[i]
        if (s is None) != (f is None) or (s is None) != (i == goal_cell):
            raise DeploymentError(f"cell {i}: only the goal cell {goal_cell} may lack a target and an outlet")
        if s is None:
            succ.append(None)
            out.append(None)
            continue
        a = np.asarray(raw[i][f], dtype=float)
        new_f = int(np.argmin(np.hypot(*(polys[i] - a).T)))
        if int(neighbor[i][new_f]) != s:
            raise DeploymentError(f"cell {i}: outlet face {f} is not a whole face shared with its target {s}")
        succ.append(int(s))
        out.append(new_f)
    return _hops(succ, goal_cell), succ, out


def _hops(succ, goal_cell: int) -> np.ndarray:
    """Successor steps from each cell to the goal cell, ``(N,)``: each cell is walked once (O(N)).

    Raises
    ------
    DeploymentError
        A cell whose successors never reach the goal cell (a cycle), the smallest index.

    Examples
    --------
    >>> _hops([1, 2, None, 2], 2).tolist()
    [2.0, 1.0, 0.0, 1.0]
    """
    N = len(succ)
    dist = np.full(N, np.inf)
    dist[goal_cell] = 0.0
    state = np.zeros(N, dtype=np.int8)  # 0 unseen, 1 on the current walk, 2 done
    state[goal_cell] = 2
    for i in range(N):
        path = []
        j = i
        while j is not None and state[j] == 0:
            state[j] = 1
            path.append(j)
            j = succ[j]
        if j is None or state[j] == 1:  # a cycle (every smaller index reached the goal)
            raise DeploymentError(f"cell {i} does not reach the goal cell along its successors")
        base = dist[j]
        for k, c in enumerate(reversed(path), start=1):
            dist[c] = base + k
            state[c] = 2
    return dist


def _check_boundary_faces(free_space: FreeSpace, polys, neighbor, atol: float, extent: float) -> None:
    """Faces with no neighbour must lie on the free-space boundary (no gaps).

    A face that is a boundary segment (same end coordinates) passes at once (matched by
    sorting, which covers every face of our own decompositions); the midpoint of every
    other such face must be within ``10 * max(atol, 16 eps extent)`` of a boundary segment
    (one STRtree query for all of them; ``eps`` the float resolution, so the floor is
    relative to the map's size).
    """
    allv, owner, nxt, first = _flat([np.asarray(p, dtype=float) for p in polys])
    free = np.flatnonzero(np.concatenate(neighbor) < 0)
    if len(free) == 0:
        return
    coords, ring = shapely.get_coordinates(shapely.get_parts(free_space.geometry.boundary), return_index=True)
    same = ring[1:] == ring[:-1]
    segments = shapely.linestrings(np.stack([coords[:-1][same], coords[1:][same]], axis=1))
    ends = np.stack([coords[:-1][same], coords[1:][same]], axis=1).reshape(-1, 4)
    faces = np.concatenate([allv[free], allv[nxt[free]]], axis=1)
    rows = np.concatenate([ends, ends[:, [2, 3, 0, 1]], faces])
    _, label = np.unique(rows, axis=0, return_inverse=True)
    label = label.reshape(-1)
    on_boundary = np.isin(label[2 * len(ends):], label[: 2 * len(ends)])
    free = free[~on_boundary]
    if len(free) == 0:
        return
    mids = 0.5 * (allv[free] + allv[nxt[free]])
    reach = 10.0 * max(atol, 16.0 * np.finfo(float).eps * extent)
    hit, _ = shapely.STRtree(segments).query(shapely.points(mids), predicate="dwithin", distance=reach)
    near = np.zeros(len(free), dtype=bool)
    near[hit] = True
    if not near.all():
        k = int(free[np.flatnonzero(~near)[0]])
        i = int(owner[k])
        raise DeploymentError(
            f"face {k - int(first[i])} of cell {i} is neither shared with another cell nor on the free-space "
            "boundary: the cells leave a gap or overlap"
        )
