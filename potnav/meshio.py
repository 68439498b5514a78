r"""Read and write navigation meshes in the polyanya mesh format, version 2.

A mesh is a set of convex polygons over shared vertices; its union is the free
space and its polygons are ready-made cells. The format (``format.txt`` of
the polyanya data, MIT licence, Cui & Harabor 2017) is a whitespace-insensitive
token stream::

    mesh
    2
    V P
    x y  m  p_0 ... p_{m-1}            (V vertex records)
    n  v_0 ... v_{n-1}  p_0 ... p_{n-1}  (P polygon records)

This module is structural only (counts, indices, neighbour arrays); the
geometric checks (convex, counter-clockwise, non-overlapping polygons) live in
:meth:`potnav.geometry.FreeSpace.from_mesh`.

Notation
--------
==========  ==============================================================
V, P        number of vertices, number of polygons
v[i]        vertex indices of one polygon, counter-clockwise
p[i]        polygon across the edge ``v[i-1] -> v[i]`` (version 2), -1 if none
m           number of neighbour entries of a vertex
-1          "no polygon": outside the map or an obstacle
==========  ==============================================================
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from potnav.errors import FormatError, InputError
from potnav.reprs import brief_repr

__all__ = [
    "Mesh",
    "parse_mesh",
    "read_mesh",
    "format_mesh",
    "write_mesh",
    "polygon_neighbours",
    "vertex_neighbours",
    "read_text",
]

logger = logging.getLogger(__name__)

_NONE = -1


def _frozen(values, dtype) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


def _edge_owners(polygons: Sequence[np.ndarray]) -> dict[tuple[int, int], tuple[int, int]]:
    """Map each directed edge ``(v[k-1], v[k])`` to ``(polygon, k)``.

    Raises
    ------
    FormatError
        If two polygons traverse the same directed edge (they overlap, or one
        of them is clockwise).
    """
    owners: dict[tuple[int, int], tuple[int, int]] = {}
    for index, poly in enumerate(polygons):
        ring = [int(v) for v in poly]
        for k, (a, b) in enumerate(zip(ring[-1:] + ring[:-1], ring)):
            previous = owners.setdefault((a, b), (index, k))
            if previous != (index, k):
                raise FormatError(
                    f"polygons {previous[0]} and {index} both traverse edge "
                    f"({a} -> {b}) in the same direction (overlapping or clockwise polygons)"
                )
    return owners


def polygon_neighbours(polygons: Sequence[Sequence[int]]) -> tuple[np.ndarray, ...]:
    r"""Polygon neighbour arrays of the version 2 format.

    Parameters
    ----------
    polygons : sequence of (n_k,) int arrays
        Vertex indices of each polygon, counter-clockwise.

    Returns
    -------
    tuple of (n_k,) int arrays
        ``p[k]`` is the polygon that shares the edge ``v[k-1], v[k]``
        (traversed as ``v[k] -> v[k-1]``), or -1.

    Raises
    ------
    FormatError
        If a directed edge is used twice.

    Examples
    --------
    >>> [p.tolist() for p in polygon_neighbours([[0, 1, 3], [1, 2, 3]])]
    [[-1, -1, 1], [0, -1, -1]]
    """
    rings = [np.asarray(poly, dtype=np.int64) for poly in polygons]
    owners = _edge_owners(rings)
    result = []
    for ring in rings:
        prev = np.roll(ring, 1)
        result.append(
            _frozen([owners.get((int(b), int(a)), (_NONE,))[0] for a, b in zip(prev, ring)], np.int64)
        )
    return tuple(result)


def vertex_neighbours(
    vertices: np.ndarray,
    polygons: Sequence[Sequence[int]],
    neighbours: Sequence[Sequence[int]],
) -> tuple[np.ndarray, ...]:
    r"""Vertex neighbour lists: polygons around each vertex, counter-clockwise.

    A gap between two consecutive polygons around a vertex (an obstacle or
    the outside) appears as one -1, so adjacent obstacles are merged.

    Parameters
    ----------
    vertices : (V, 2) float array
    polygons : sequence of (n_k,) int arrays, counter-clockwise
    neighbours : sequence of (n_k,) int arrays
        Polygon neighbour arrays (:func:`polygon_neighbours`).

    Returns
    -------
    tuple of V int arrays
        Counter-clockwise around the vertex (y axis up), starting from the
        polygon whose first edge has the smallest polar angle. (The example in
        ``format.txt`` draws y downward, so its lists run the other way; the
        format says the order does not matter.)

    Examples
    --------
    >>> xy = np.array([[0.0, 0.0], [1.5, 0.0], [1.5, 1.5], [0.0, 1.5]])
    >>> polys = [[0, 1, 3], [1, 2, 3]]
    >>> [p.tolist() for p in vertex_neighbours(xy, polys, polygon_neighbours(polys))]
    [[0, -1], [1, 0, -1], [1, -1], [0, 1, -1]]
    """
    xy = np.asarray(vertices, dtype=float)
    wedges: list[list[tuple[float, int, bool]]] = [[] for _ in range(len(xy))]
    for index, (poly, nbrs) in enumerate(zip(polygons, neighbours)):
        ring = [int(v) for v in poly]
        n = len(ring)
        for k, v in enumerate(ring):
            dx, dy = xy[ring[(k + 1) % n]] - xy[v]
            # the polygon occupies the wedge from the edge to v[k+1] counter-clockwise
            # to the edge to v[k-1]; across that last edge lies p[k]
            wedges[v].append((math.atan2(dy, dx), index, int(nbrs[k]) == _NONE))
    result = []
    for around in wedges:
        entries: list[int] = []
        for _, index, open_after in sorted(around):
            entries.append(index)
            if open_after:
                entries.append(_NONE)
        result.append(_frozen(entries, np.int64))
    return tuple(result)


@dataclass(frozen=True, eq=False)
class Mesh:
    r"""A polyanya navigation mesh (version 2), structurally valid.

    Attributes
    ----------
    vertices : (V, 2) float array, read-only
    polygons : tuple of P (n_k,) int arrays, read-only
        Vertex indices, counter-clockwise.
    polygon_neighbours : tuple of P (n_k,) int arrays, read-only
        ``polygon_neighbours[j][k]`` is the polygon across edge ``v[k-1], v[k]``
        of polygon ``j``, or -1.
    vertex_neighbours : tuple of V int arrays, read-only
        Polygons around each vertex (-1 for a gap).

    Examples
    --------
    >>> mesh = Mesh.from_cells([[[0, 0], [1, 0], [0, 1]], [[1, 0], [1, 1], [0, 1]]])
    >>> mesh.vertices.shape, len(mesh.polygons)
    ((4, 2), 2)
    >>> [p.tolist() for p in mesh.polygon_neighbours]
    [[-1, -1, 1], [0, -1, -1]]
    >>> parse_mesh(format_mesh(mesh)) == mesh
    True
    """

    __repr__ = brief_repr

    vertices: np.ndarray
    polygons: tuple[np.ndarray, ...]
    polygon_neighbours: tuple[np.ndarray, ...]
    vertex_neighbours: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        xy = np.array(self.vertices, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise InputError(f"mesh vertices must have shape (V, 2), got {xy.shape}")
        if not np.isfinite(xy).all():
            bad = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
            raise FormatError(f"mesh vertex {bad} has a non-finite coordinate")
        xy.setflags(write=False)
        n_vertices, n_polygons = len(xy), len(self.polygons)
        polygons = tuple(_frozen(p, np.int64) for p in self.polygons)
        p_nbrs = tuple(_frozen(p, np.int64) for p in self.polygon_neighbours)
        v_nbrs = tuple(_frozen(p, np.int64) for p in self.vertex_neighbours)
        if len(p_nbrs) != n_polygons or len(v_nbrs) != n_vertices:
            raise FormatError(
                f"mesh has {n_vertices} vertices and {n_polygons} polygons but "
                f"{len(v_nbrs)} vertex and {len(p_nbrs)} polygon neighbour lists"
            )
        for j, (ring, nbrs) in enumerate(zip(polygons, p_nbrs)):
            _check_polygon(j, ring, nbrs, n_vertices, n_polygons)
        for i, nbrs in enumerate(v_nbrs):
            if nbrs.ndim != 1:
                raise FormatError(f"mesh vertex {i}: neighbour list must be one-dimensional")
            _check_range(nbrs, _NONE, n_polygons, f"mesh vertex {i}: neighbour index")
        object.__setattr__(self, "vertices", xy)
        object.__setattr__(self, "polygons", polygons)
        object.__setattr__(self, "polygon_neighbours", p_nbrs)
        object.__setattr__(self, "vertex_neighbours", v_nbrs)

    def __eq__(self, other: object) -> bool:
        """Compare by value with ``other``."""
        if not isinstance(other, Mesh):
            return NotImplemented
        return bool(
            np.array_equal(self.vertices, other.vertices)
            and _same_lists(self.polygons, other.polygons)
            and _same_lists(self.polygon_neighbours, other.polygon_neighbours)
            and _same_lists(self.vertex_neighbours, other.vertex_neighbours)
        )

    @classmethod
    def from_cells(cls, cells: Iterable[np.ndarray]) -> Mesh:
        r"""Build a mesh from convex counter-clockwise cells.

        Vertices with exactly equal coordinates are merged; neighbour arrays
        are computed (:func:`polygon_neighbours`, :func:`vertex_neighbours`).
        Where cells meet in a T-junction, the edges are not shared by index and
        the neighbour entries are -1.

        Parameters
        ----------
        cells : iterable of (n_k, 2) float arrays

        Returns
        -------
        Mesh

        Examples
        --------
        >>> Mesh.from_cells([[[0, 0], [1, 0], [1, 1], [0, 1]]]).vertex_neighbours[0].tolist()
        [0, -1]
        """
        arrays = [np.asarray(c, dtype=float) for c in cells]
        for k, cell in enumerate(arrays):
            if cell.ndim != 2 or cell.shape[1] != 2:
                raise InputError(f"cell {k} must have shape (n, 2), got {cell.shape}")
        if not arrays:
            return cls(np.zeros((0, 2)), (), (), ())
        sizes = np.array([len(c) for c in arrays])
        xy, inverse = np.unique(np.concatenate(arrays), axis=0, return_inverse=True)
        polygons = tuple(np.split(inverse.reshape(-1), np.cumsum(sizes)[:-1]))
        p_nbrs = polygon_neighbours(polygons)
        return cls(xy, polygons, p_nbrs, vertex_neighbours(xy, polygons, p_nbrs))

    def cells(self) -> tuple[np.ndarray, ...]:
        r"""Polygon coordinates.

        Returns
        -------
        tuple of P (n_k, 2) float arrays, read-only, counter-clockwise as stored.

        Examples
        --------
        >>> Mesh.from_cells([[[0, 0], [1, 0], [0, 1]]]).cells()[0].tolist()
        [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
        """
        return tuple(_frozen(self.vertices[ring], float) for ring in self.polygons)


def _same_lists(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def _check_polygon(j: int, ring: np.ndarray, nbrs: np.ndarray, n_vertices: int, n_polygons: int) -> None:
    """Check polygon ``j``'s vertex ring and neighbour list, else :class:`FormatError`."""
    where = f"mesh polygon {j}"
    if ring.ndim != 1 or len(ring) < 3:
        raise FormatError(f"{where} has {ring.size} vertices; a polygon needs at least 3")
    if nbrs.shape != ring.shape:
        raise FormatError(f"{where} has {len(ring)} vertices but {nbrs.size} neighbours")
    _check_range(ring, 0, n_vertices, f"{where}: vertex index")
    _check_range(nbrs, _NONE, n_polygons, f"{where}: neighbour index")
    if len(np.unique(ring)) != len(ring):
        raise FormatError(f"{where} repeats a vertex: {ring.tolist()}")
    if (nbrs == j).any():
        raise FormatError(f"{where} lists itself as a neighbour")


def _check_range(values: np.ndarray, low: int, high: int, what: str) -> None:
    bad = (values < low) | (values >= high)
    if bad.any():
        raise FormatError(f"{what} {int(values[bad][0])} is out of range [{low}, {high})")


class _Tokens:
    """Whitespace-insensitive token stream that knows each token's line."""

    def __init__(self, text: str) -> None:
        self._items: Iterator[tuple[str, int]] = (
            (token, lineno)
            for lineno, line in enumerate(text.splitlines(), start=1)
            for token in line.split()
        )
        self.line = 0

    def word(self, what: str) -> str:
        item = next(self._items, None)
        if item is None:
            raise FormatError(f"mesh text ended early: expected {what}")
        token, self.line = item
        return token

    def integer(self, what: str, *, minimum: int | None = None) -> int:
        token = self.word(what)
        try:
            value = int(token)
        except ValueError:
            raise FormatError(f"line {self.line}: expected an integer for {what}, got {token!r}") from None
        if minimum is not None and value < minimum:
            raise FormatError(f"line {self.line}: {what} must be >= {minimum}, got {value}")
        return value

    def number(self, what: str) -> float:
        token = self.word(what)
        try:
            value = float(token)
        except ValueError:
            raise FormatError(f"line {self.line}: expected a number for {what}, got {token!r}") from None
        if not math.isfinite(value):
            raise FormatError(f"line {self.line}: {what} is not finite ({token!r})")
        return value

    def integers(self, count: int, what: str) -> list[int]:
        return [self.integer(what) for _ in range(count)]

    def rest(self) -> tuple[str, int] | None:
        return next(self._items, None)


def parse_mesh(text: str, *, check_neighbours: bool = True) -> Mesh:
    r"""Parse the text of a polyanya version 2 mesh.

    Parameters
    ----------
    text : str
        The whole file; any whitespace separates tokens.
    check_neighbours : bool, keyword-only
        Also require the polygon neighbour arrays to equal those implied by
        shared edges (:func:`polygon_neighbours`) and each vertex's list to name
        exactly the polygons that use it.

    Returns
    -------
    Mesh

    Raises
    ------
    FormatError
        Wrong header or version, wrong counts, non-numeric tokens, indices out
        of range, trailing tokens, inconsistent neighbour arrays.

    Examples
    --------
    >>> mesh = parse_mesh('''mesh 2  4 2
    ... 0 0 2 0 -1   1.5 0 3 0 1 -1   1.5 1.5 2 1 -1   0 1.5 3 -1 1 0
    ... 3 0 1 3 -1 -1 1   3 1 2 3 0 -1 -1''')
    >>> mesh.polygons[1].tolist(), mesh.polygon_neighbours[1].tolist()
    ([1, 2, 3], [0, -1, -1])
    """
    if not isinstance(text, str):
        raise InputError(f"mesh text must be a str, got {type(text).__name__}")
    tokens = _Tokens(text)
    header = tokens.word("the header 'mesh'")
    if header != "mesh":
        raise FormatError(f"line {tokens.line}: expected the header 'mesh', got {header!r}")
    version = tokens.integer("the format version")
    if version != 2:
        raise FormatError(f"line {tokens.line}: unsupported mesh version {version}; only version 2 is read")
    n_vertices = tokens.integer("the vertex count V", minimum=0)
    n_polygons = tokens.integer("the polygon count P", minimum=0)
    xy, v_nbrs = [], []
    for i in range(n_vertices):
        xy.append((tokens.number(f"vertex {i}'s x"), tokens.number(f"vertex {i}'s y")))
        count = tokens.integer(f"vertex {i}'s neighbour count", minimum=0)
        v_nbrs.append(tokens.integers(count, f"vertex {i}'s neighbours"))
    polygons, p_nbrs = [], []
    for j in range(n_polygons):
        count = tokens.integer(f"polygon {j}'s vertex count", minimum=3)
        polygons.append(tokens.integers(count, f"polygon {j}'s vertices"))
        p_nbrs.append(tokens.integers(count, f"polygon {j}'s neighbours"))
    extra = tokens.rest()
    if extra is not None:
        raise FormatError(f"line {extra[1]}: unexpected token {extra[0]!r} after the last polygon")
    mesh = Mesh(np.array(xy, dtype=float).reshape(-1, 2), tuple(polygons), tuple(p_nbrs), tuple(v_nbrs))
    if check_neighbours:
        _check_neighbours(mesh)
    return mesh


def _check_neighbours(mesh: Mesh) -> None:
    expected = polygon_neighbours(mesh.polygons)
    for j, (given, wanted) in enumerate(zip(mesh.polygon_neighbours, expected)):
        bad = np.flatnonzero(given != wanted)
        if bad.size:
            k = int(bad[0])
            ring = mesh.polygons[j]
            raise FormatError(
                f"mesh polygon {j}: p[{k}] = {int(given[k])}, but the polygon across edge "
                f"({int(ring[k - 1])}, {int(ring[k])}) is {int(wanted[k])}"
            )
    users: list[set[int]] = [set() for _ in range(len(mesh.vertices))]
    for j, ring in enumerate(mesh.polygons):
        for v in ring:
            users[int(v)].add(j)
    for i, (listed, used) in enumerate(zip(mesh.vertex_neighbours, users)):
        named = set(listed.tolist()) - {_NONE}
        if named != used:
            raise FormatError(
                f"mesh vertex {i} lists polygons {sorted(named)} but is used by polygons {sorted(used)}"
            )


def read_mesh(path: str | os.PathLike[str], *, check_neighbours: bool = True) -> Mesh:
    r"""Read a polyanya version 2 mesh file.

    Parameters
    ----------
    path : str or path-like
    check_neighbours : bool, keyword-only
        See :func:`parse_mesh`.

    Returns
    -------
    Mesh

    Raises
    ------
    InputError
        If the file cannot be read.
    FormatError
        See :func:`parse_mesh`.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "one.mesh"
    ...     write_mesh(path, Mesh.from_cells([[[0, 0], [1, 0], [0, 1]]]))
    ...     len(read_mesh(path).polygons)
    1
    """
    return parse_mesh(read_text(path), check_neighbours=check_neighbours)


def read_text(path: str | os.PathLike[str]) -> str:
    r"""Read a UTF-8 text file, turning OS and decoding errors into InputError.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    str

    Raises
    ------
    InputError
        If the file is missing, unreadable or not UTF-8.

    Examples
    --------
    >>> read_text("/nonexistent/free-space.wkt")
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: cannot read '/nonexistent/free-space.wkt': No such file or directory
    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise InputError(f"cannot read {os.fspath(path)!r}: {reason}") from None


def _number(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def format_mesh(mesh: Mesh) -> str:
    r"""Serialise a mesh as polyanya version 2 text (one record a line).

    Coordinates are written with the shortest representation that reads back
    to the same float.

    Parameters
    ----------
    mesh : Mesh

    Returns
    -------
    str

    Examples
    --------
    >>> print(format_mesh(Mesh.from_cells([[[0, 0], [1, 0], [0, 0.5]]])), end="")
    mesh
    2
    3 1
    0 0 2 0 -1
    0 0.5 2 0 -1
    1 0 2 0 -1
    3 0 2 1 -1 -1 -1
    """
    lines = ["mesh", "2", f"{len(mesh.vertices)} {len(mesh.polygons)}"]
    for (x, y), nbrs in zip(mesh.vertices, mesh.vertex_neighbours):
        lines.append(" ".join([_number(x), _number(y), str(len(nbrs)), *map(str, nbrs.tolist())]))
    for ring, nbrs in zip(mesh.polygons, mesh.polygon_neighbours):
        lines.append(" ".join(map(str, [len(ring), *ring.tolist(), *nbrs.tolist()])))
    return "\n".join(lines) + "\n"


def write_mesh(path: str | os.PathLike[str], mesh: Mesh) -> None:
    r"""Write a mesh file (see :func:`format_mesh`).

    Parameters
    ----------
    path : str or path-like
    mesh : Mesh

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     write_mesh(Path(tmp) / "m.mesh", Mesh.from_cells([[[0, 0], [1, 0], [0, 1]]]))
    """
    Path(path).write_text(format_mesh(mesh), encoding="utf-8")
