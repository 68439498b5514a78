r"""Built-in example free spaces.

Notation
--------
==========  ===============================================================
``maze``    a maze-like polygon with two walls and two holes (the demo's)
``goal``    default goal point ``(2,)``
``starts``  default start points ``(k, 2)``
``N``       number of cells asked of a generated map
``W, H``    maze size in maze nodes (columns, rows)
``w``       width of a corridor square (map units)
==========  ===============================================================

Generated maps for tests and benchmarks at scale (deterministic from their arguments):
:func:`grid_maze` (a maze of ``W x H`` nodes on a random spanning tree of the grid, optionally
with loops, so holes; about ``N`` convex cells) and :func:`corridor` (``N`` squares in a row,
the goal in the first or the last).  Both can carry their squares as the given decomposition
(``FreeSpace.cells``, used by ``deploy(method="auto")``), so that the cell count is exactly
what was asked.

Bundled data files (package data, :func:`data_path`): the polyanya navigation meshes
``arena.mesh`` and ``arena-merged.mesh``, the scenario file ``arena.scen`` and the mesh
format's ``format.txt`` (Copyright (c) 2017 Michael Cui, Daniel Harabor; MIT licence, in
``potnav/data/polyanya/LICENSE`` with a ``README.md`` saying where they come from).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

from potnav.errors import InputError
from potnav.geometry import FreeSpace
from potnav.reprs import brief_repr

__all__ = ["HM_CELLS_PER_NODE", "Example", "corridor", "data_path", "grid_maze", "maze"]


@dataclass(frozen=True, eq=False)
class Example:
    """A named free space with a default goal and default starts."""

    __repr__ = brief_repr

    name: str
    free_space: FreeSpace
    goal: np.ndarray
    starts: np.ndarray


def maze() -> Example:
    r"""Return the maze of the demo: a 10 x 8 room, two walls, two pillars.

    Examples
    --------
    >>> ex = maze()
    >>> round(ex.free_space.geometry.area, 6)
    72.5
    >>> bool(ex.free_space.contains(ex.goal))
    True
    """
    shell = [
        (0, 0), (3, 0), (3, 5.5), (3.5, 5.5), (3.5, 0), (10, 0),
        (10, 8), (7, 8), (7, 2.5), (6.5, 2.5), (6.5, 8), (0, 8),
    ]
    holes = [
        [(1, 2.5), (1, 3.5), (2, 3.5), (2, 2.5)],
        [(8, 4.5), (8, 5.5), (9, 5.5), (9, 4.5)],
    ]
    fs = FreeSpace.from_vertices(shell, holes=holes)
    goal = np.array([9.0, 7.0])
    starts = np.array([[0.7, 0.7], [2.2, 1.0], [0.5, 5.0], [1.5, 7.2], [2.4, 4.6]])
    for a in (goal, starts):
        a.setflags(write=False)
    return Example("maze", fs, goal, starts)


def data_path(name: str) -> Path:
    r"""Path of a bundled data file (package data under ``potnav/data/polyanya/``).

    Parameters
    ----------
    name : str
        A file name of that directory: ``"arena.mesh"``, ``"arena-merged.mesh"``,
        ``"arena.scen"``, ``"format.txt"``, ``"LICENSE"`` or ``"README.md"``.

    Returns
    -------
    pathlib.Path
        The file in the installed package (pip installs packages as plain files).

    Raises
    ------
    InputError
        ``name`` is not one of the bundled files (the message lists them).

    Examples
    --------
    >>> p = data_path("arena.mesh")
    >>> p.name, p.is_file()
    ('arena.mesh', True)
    >>> len(FreeSpace.from_mesh(p).cells)
    120
    >>> data_path("../geometry.py")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: no bundled data file '../geometry.py'; bundled: LICENSE, README.md, ...
    """
    root = resources.files(__package__) / "data" / "polyanya"
    names = sorted(entry.name for entry in root.iterdir() if entry.is_file())
    if name not in names:
        raise InputError(f"no bundled data file {name!r}; bundled: {', '.join(names)}")
    return Path(str(root / name))


#: Convex cells per maze node of the Hertel-Mehlhorn decomposition of a :func:`grid_maze`
#: (measured: 0.57-0.59 for 300...8000 nodes without loops, seeds 0 and 1).
HM_CELLS_PER_NODE = 0.58


def _count(n, *, name: str, low: int) -> int:
    """``n`` as an integer of at least ``low``, or :class:`InputError`."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < low:
        raise InputError(f"{name} must be an integer >= {low}, got {n!r}")
    return int(n)


def _squares(lo: np.ndarray, w: float) -> tuple[np.ndarray, ...]:
    """Counter-clockwise squares of side ``w`` with lower-left corners ``lo`` ``(k, 2)``."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) * w
    sq = lo[:, None, :] + corners[None]
    sq.setflags(write=False)
    return tuple(sq)


def _maze_edges(W: int, H: int, rng: np.random.Generator, loops: float):
    """Return the open edges of a ``W x H`` grid maze.

    Open edges of a ``W x H`` grid maze: a random spanning tree, plus a ``loops`` fraction of
    the other edges.  Returns the node pairs ``(e, 2)`` (node ``i + W j``), sorted.
    """
    ids = np.arange(W * H).reshape(H, W)
    pairs = np.concatenate([np.stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()], axis=1),
                            np.stack([ids[:-1, :].ravel(), ids[1:, :].ravel()], axis=1)])
    weight = rng.random(len(pairs)) + 1.0  # distinct positive weights (ties have probability 0)
    graph = coo_matrix((weight, (pairs[:, 0], pairs[:, 1])), shape=(W * H, W * H))
    tree = minimum_spanning_tree(graph).tocoo()
    in_tree = np.zeros(len(pairs), dtype=bool)
    key = pairs[:, 0] * (W * H) + pairs[:, 1]
    tkey = np.minimum(tree.row, tree.col) * (W * H) + np.maximum(tree.row, tree.col)
    in_tree[np.isin(key, tkey)] = True
    extra = ~in_tree & (rng.random(len(pairs)) < loops)
    return pairs[in_tree | extra]


def grid_maze(n: int = 1000, *, seed: int = 0, loops: float = 0.0, width: float = 1.0,
              given_cells: bool = False) -> Example:
    r"""Return a maze of about ``n`` convex cells: corridors of width ``width`` on a random spanning tree.

    The maze has ``W x H`` nodes (``W`` about ``1.3 H``), each a ``width`` square at
    ``(2i, 2j) width``, joined to its tree neighbours by a ``width`` square between them, so
    walls are as thick as corridors and no two free squares touch at a corner only.  The
    free space is the union of those squares: one polygon without holes (a tree), with
    holes when ``loops > 0`` opens that fraction of the other grid edges too.  The goal is
    the centre of the top-right node, the starts the centres of 5 random nodes.

    Parameters
    ----------
    n : int
        Cells wanted, at least 10.  With ``given_cells=False`` the maze gets
        ``n / HM_CELLS_PER_NODE`` nodes, so that ``deploy(method="auto")`` (Hertel-Mehlhorn)
        makes about ``n`` cells (within about 10 %); with ``given_cells=True`` it gets about
        ``n / 2`` nodes and the ``2 W H - 1`` (more with loops) free squares are the cells.
    seed : int, keyword-only
        Seed of the tree, the loops and the starts (``numpy.random.default_rng``).
    loops : float, keyword-only
        Fraction in [0, 1] of the non-tree grid edges also opened.
    width : float, keyword-only
        Corridor width (map units), positive.
    given_cells : bool, keyword-only
        Give the free squares as the decomposition (``FreeSpace.cells``).

    Returns
    -------
    Example
        ``name`` is ``"grid-maze-WxH-sSEED"``.

    Examples
    --------
    >>> ex = grid_maze(200, seed=1)
    >>> ex.name, ex.free_space.area, len(ex.free_space.geometry.interiors)
    ('grid-maze-22x16-s1', 703.0, 0)
    >>> bool(ex.free_space.contains(ex.goal)) and bool(ex.free_space.contains(ex.starts).all())
    True
    >>> len(grid_maze(200, seed=1, given_cells=True).free_space.cells)
    197
    >>> grid_maze(200, seed=1).free_space.geometry.equals(ex.free_space.geometry)  # deterministic
    True
    """
    n = _count(n, name="n", low=10)
    if not (isinstance(loops, (int, float)) and 0.0 <= loops <= 1.0):
        raise InputError(f"loops must be a fraction in [0, 1], got {loops!r}")
    if not (isinstance(width, (int, float)) and math.isfinite(width) and width > 0):
        raise InputError(f"width must be a positive length, got {width!r}")
    nodes = (n + 1) / 2 if given_cells else n / HM_CELLS_PER_NODE
    H = max(2, round(math.sqrt(nodes / 1.3)))
    W = max(2, round(nodes / H))
    rng = np.random.default_rng(seed)
    edges = _maze_edges(W, H, rng, float(loops))
    node_xy = np.stack(np.divmod(np.arange(W * H), W)[::-1], axis=1) * 2.0  # (2i, 2j)
    lo = np.concatenate([node_xy, 0.5 * (node_xy[edges[:, 0]] + node_xy[edges[:, 1]])]) * width
    squares = _squares(lo, float(width))
    geometry = shapely.simplify(shapely.coverage_union_all(shapely.polygons(np.stack(squares))), 0.0)
    fs = FreeSpace(geometry, cells=squares if given_cells else None, source=f"grid_maze({n}, seed={seed})")
    centre = (node_xy + 0.5) * width
    goal = centre[-1].copy()
    starts = centre[np.sort(rng.choice(W * H - 1, size=min(5, W * H - 1), replace=False))]
    for a in (goal, starts):
        a.setflags(write=False)
    return Example(f"grid-maze-{W}x{H}-s{seed}", fs, goal, starts)


def corridor(n: int = 1000, *, goal: str = "last", width: float = 1.0) -> Example:
    r"""Return a straight corridor of ``n`` squares of side ``width``, given as its decomposition.

    The squares ``[k w, (k + 1) w] x [0, w]`` are the free space's given cells, so
    ``deploy`` builds exactly ``n`` cells and every cell's path to the goal is a chain:
    the order is as deep as the map is long (the worst case of depth-dependent checks).

    Parameters
    ----------
    n : int
        Number of squares, at least 1.
    goal : {"last", "first"}, keyword-only
        The goal at the centre of the last square (``x = (n - 1/2) w``) or of the first.
    width : float, keyword-only
        Side of a square (map units), positive.

    Returns
    -------
    Example
        Starts at the centres of the two end squares and of the middle one.

    Examples
    --------
    >>> ex = corridor(4000, goal="first")
    >>> ex.name, len(ex.free_space.cells), ex.goal.tolist(), ex.free_space.bounds
    ('corridor-4000-first', 4000, [0.5, 0.5], (0.0, 0.0, 4000.0, 1.0))
    """
    n = _count(n, name="n", low=1)
    if goal not in ("last", "first"):
        raise InputError(f"goal must be 'last' or 'first', got {goal!r}")
    if not (isinstance(width, (int, float)) and math.isfinite(width) and width > 0):
        raise InputError(f"width must be a positive length, got {width!r}")
    w = float(width)
    lo = np.stack([np.arange(n) * w, np.zeros(n)], axis=1)
    fs = FreeSpace(shapely.box(0.0, 0.0, n * w, w), cells=_squares(lo, w), source=f"corridor({n})")
    centres = lo + 0.5 * w
    g = centres[-1 if goal == "last" else 0].copy()
    starts = centres[np.unique([0, n // 2, n - 1])]
    for a in (g, starts):
        a.setflags(write=False)
    return Example(f"corridor-{n}-{goal}", fs, g, starts)
