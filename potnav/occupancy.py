r"""Occupancy grids: ROS map_server / Nav2 maps and MovingAI ``.map`` grids, traced to a free space.

ROS ``map_server`` / Nav2 (a YAML file, :mod:`potnav.mapyaml`, beside a PGM or
PNG image, :mod:`potnav.images`). A pixel's shade ``s`` in [0, 1] is the mean
of its colour channels (in ``trinary`` mode the alpha channel is averaged in
too, as map_server does); its occupancy probability is ``p = 1 - s`` (``p = s``
with ``negate``), that is ``p = (255 - v) / 255`` for an 8-bit value ``v``.

=========  =================================================================
mode       cell value
=========  =================================================================
trinary    occupied if ``p > occupied_thresh``, free if ``p < free_thresh``,
           else unknown
scale      as trinary, but a pixel that is not opaque is unknown and one
           between the thresholds gets the probability ``round(100 (p -
           free_thresh) / (occupied_thresh - free_thresh))`` (not free)
raw        ``n = round(255 s)``: 0 free, 1..100 that probability (100
           occupied; any n > 0 is not free), above 100 unknown
=========  =================================================================

The image's row 0 is the top of the map (largest y). Pixel ``(i, j)`` covers
``[j, j + 1] x [H - 1 - i, H - i]`` times ``resolution``, rotated by ``yaw``
about, then moved to, ``origin = (x0, y0)``: the lower-left corner of the image.

MovingAI ``.map`` (``type octile``, ``height H``, ``width W``, ``map``, then H
rows of W characters): ``.``, ``G`` (passable) and ``S`` (swamp, passable from
terrain) are free; ``@``, ``O`` (out of bounds), ``T`` (trees) and ``W``
(water: not passable from terrain) are obstacles. Grid units, MovingAI's own
axes: ``x`` the column, ``y`` the row (downwards), so the cell ``(x, y)`` is
``[x, x + 1] x [y, y + 1]`` and scenario coordinates need no change.

Unknown cells are obstacles unless ``unknown="free"``. The free space is the
exact union of the free pixel squares (:func:`potnav.tracing.trace_free`,
4-connected), so every point of it lies in a free pixel.

Notation
--------
=========  =============================================================
H, W       grid rows and columns
p          occupancy probability of a pixel
res        map units per pixel; (x0, y0, yaw) the origin pose
(X, Y)     grid frame of :mod:`potnav.tracing`: ``X = j``, ``Y = H - i``
=========  =============================================================
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from potnav.errors import FormatError, GeometryError, InputError
from potnav.images import read_image
from potnav.mapyaml import MapYaml, parse_map_yaml
from potnav.textio import read_text
from potnav.tracing import trace_free

__all__ = [
    "FREE",
    "GRID_SUFFIXES",
    "OCCUPIED",
    "UNKNOWN",
    "UNKNOWN_POLICIES",
    "OccupancyGrid",
    "classify",
    "load_grid",
    "read_map_yaml",
    "read_movingai",
]

FREE, OCCUPIED, UNKNOWN = 0, 100, -1
GRID_SUFFIXES = (".yaml", ".yml", ".map")
UNKNOWN_POLICIES = ("obstacle", "free")
_MOVINGAI_FREE = frozenset(".GS")
_MOVINGAI_BLOCKED = frozenset("@OTW")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    r"""A grid of cell values (``nav_msgs/OccupancyGrid`` values) placed in a map frame.

    Attributes
    ----------
    cells : (H, W) int8 array, read-only
        :data:`FREE` (0), :data:`OCCUPIED` (100), :data:`UNKNOWN` (-1) or a
        probability 1..99; row 0 is the top of the image.
    resolution : float
        Map units per cell.
    origin : (x0, y0, yaw)
        Pose of the lower-left corner (ROS); ``(0, 0, 0)`` for MovingAI.
    y_down : bool
        MovingAI axes: ``y`` is the row index (no flip, no origin).
    source : str
    files : tuple of (name, sha256) pairs
        The files read: the YAML's file name and its image as the YAML names it, or the ``.map``'s name.

    Examples
    --------
    >>> g = OccupancyGrid(np.array([[0, 100], [0, 0]], dtype=np.int8), resolution=0.5, origin=(1.0, 2.0, 0.0))
    >>> g.free_space().bounds
    (1.0, 2.0, 2.0, 3.0)
    >>> g.pixel_of([[1.25, 2.75], [1.75, 2.75]]).tolist()
    [[0.5, 0.5], [0.5, 1.5]]
    """

    cells: np.ndarray
    resolution: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    y_down: bool = False
    source: str = "occupancy array"
    files: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        cells = np.array(self.cells, dtype=np.int8)
        if cells.ndim != 2 or 0 in cells.shape:
            raise InputError(f"an occupancy grid must be a non-empty 2-d array, got shape {cells.shape}")
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0):
            raise InputError(f"resolution must be finite and > 0, got {self.resolution!r}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
            raise InputError(f"origin must be 3 finite numbers (x, y, yaw), got {self.origin!r}")
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", origin)

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    def free_mask(self, *, unknown: str = "obstacle") -> np.ndarray:
        r"""``(H, W)`` bool: the free cells (and unknown ones with ``unknown="free"``).

        Parameters
        ----------
        unknown : {"obstacle", "free"}, keyword-only, optional
            How unknown cells count (default ``"obstacle"``).

        Returns
        -------
        numpy.ndarray of bool, shape (H, W)
            The free cells.

        Examples
        --------
        >>> g = OccupancyGrid(np.array([[0, -1, 100, 50]], dtype=np.int8))
        >>> g.free_mask().tolist(), g.free_mask(unknown="free").tolist()
        ([[True, False, False, False]], [[True, True, False, False]])
        """
        if unknown not in UNKNOWN_POLICIES:
            raise InputError(f"unknown must be one of {', '.join(UNKNOWN_POLICIES)}, got {unknown!r}")
        free = self.cells == FREE
        return free | (self.cells == UNKNOWN) if unknown == "free" else free

    def to_map(self, XY) -> np.ndarray:
        r"""Grid-frame points ``(X, Y)`` (:mod:`potnav.tracing`) to map coordinates, shape ``(..., 2)``.

        Parameters
        ----------
        XY : array_like, shape (..., 2)
            Points in the grid frame (:mod:`potnav.tracing`: pixel corners at integers).

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            Map points.
        """
        XY = np.asarray(XY, dtype=float)
        if self.y_down:
            return np.stack([XY[..., 0], self.shape[0] - XY[..., 1]], axis=-1) * self.resolution
        x0, y0, yaw = self.origin
        u, v = XY[..., 0] * self.resolution, XY[..., 1] * self.resolution
        if yaw == 0.0:
            return np.stack([x0 + u, y0 + v], axis=-1)
        c, s = math.cos(yaw), math.sin(yaw)
        return np.stack([x0 + c * u - s * v, y0 + s * u + c * v], axis=-1)

    def pixel_of(self, q) -> np.ndarray:
        r"""Map points ``(..., 2)`` to fractional ``(row, col)`` indices: pixel ``(floor(row), floor(col))``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Map points.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            Fractional ``(row, col)`` indices.
        """
        q = np.asarray(q, dtype=float)
        if self.y_down:
            return np.stack([q[..., 1], q[..., 0]], axis=-1) / self.resolution
        x0, y0, yaw = self.origin
        dx, dy = q[..., 0] - x0, q[..., 1] - y0
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = (c * dx + s * dy) / self.resolution, (-s * dx + c * dy) / self.resolution
        return np.stack([self.shape[0] - v, u], axis=-1)

    def free_space(self, *, unknown: str = "obstacle") -> shapely.Polygon | shapely.MultiPolygon:
        r"""Return the exact union of the free cells in map coordinates (valid, oriented).

        Parameters
        ----------
        unknown : {"obstacle", "free"}, keyword-only, optional
            Unknown cells are obstacles (the default) or free space, as in :meth:`free_mask`.

        Returns
        -------
        shapely.Polygon or shapely.MultiPolygon
            The free space, map units.

        Raises
        ------
        GeometryError
            No free cell.
        """
        free = self.free_mask(unknown=unknown)
        if not free.any():
            raise GeometryError(f"{self.source} has no free cell"
                                + ("" if unknown == "free" else " (unknown cells count as obstacles)"))
        geometry = trace_free(free)
        mapped = shapely.transform(geometry, lambda xy: self.to_map(xy))
        return shapely.orient_polygons(mapped)


def classify(channels: np.ndarray, has_alpha: bool, settings: MapYaml) -> np.ndarray:
    r"""map_server's cell values of an image (see the module docstring).

    Parameters
    ----------
    channels : (H, W, C) float array in [0, 1]
    has_alpha : bool
    settings : MapYaml

    Returns
    -------
    (H, W) int8 array

    Examples
    --------
    >>> from potnav.mapyaml import MapYaml
    >>> s = MapYaml("m.pgm", 0.05, (0, 0, 0), occupied_thresh=0.65, free_thresh=0.196)
    >>> v = np.array([[[0], [205], [254], [255]]]) / 255
    >>> classify(v, False, s).tolist()
    [[100, -1, 0, 0]]
    """
    color = channels[..., :-1] if has_alpha and settings.mode != "trinary" else channels
    shade = color.mean(axis=-1)
    if settings.mode == "raw":
        n = np.rint(shade * 255.0)
        return np.where(n > 100, UNKNOWN, n).astype(np.int8)
    p = shade if settings.negate else 1.0 - shade
    occupied, free = p > settings.occupied_thresh, p < settings.free_thresh
    cells = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if settings.mode == "scale":
        span = settings.occupied_thresh - settings.free_thresh
        between = np.rint(100 * (p - settings.free_thresh) / span) if span > 0 else np.full(p.shape, 100.0)
        cells = np.clip(between, 1, 99).astype(np.int8)
    cells[occupied] = OCCUPIED
    cells[free] = FREE
    if settings.mode == "scale" and has_alpha:
        cells[channels[..., -1] < 1.0] = UNKNOWN  # not opaque: unknown, whatever the shade
    return cells


def read_map_yaml(path: str | os.PathLike[str]) -> OccupancyGrid:
    r"""Read a map_server / Nav2 map: the YAML file and the image it names.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file; a relative image path is relative to its folder.

    Returns
    -------
    OccupancyGrid
        The grid, with the YAML's resolution and origin.

    Raises
    ------
    OSError
        The YAML or the image cannot be read (passed through; a missing image
        names the path looked for).
    FormatError
        See :func:`potnav.mapyaml.parse_map_yaml` and :func:`potnav.images.read_image`.
    """
    path = Path(path)
    settings = parse_map_yaml(read_text(path, what="map YAML"), source=f"map YAML {os.fspath(path)}")
    image = Path(settings.image)
    if not image.is_absolute():
        image = path.parent / image
    if not image.is_file():
        raise FormatError(f"map YAML {os.fspath(path)}: its image {settings.image!r} is not a file "
                          f"(looked for {os.fspath(image)})")
    channels, alpha = read_image(image)
    return OccupancyGrid(classify(channels, alpha, settings), resolution=settings.resolution,
                         origin=settings.origin, source=f"map {os.fspath(path)}",
                         files=((path.name, _sha256(path)), (settings.image, _sha256(image))))


def _movingai_header(lines: list[str], where: str) -> tuple[int, int, int]:
    """Height, width and the index of the first grid row."""
    header: dict[str, str] = {}
    for k, line in enumerate(lines):
        words = line.split()
        if words == ["map"]:
            break
        if len(words) != 2 or words[0] not in ("type", "height", "width") or words[0] in header:
            raise FormatError(f"{where} line {k + 1}: expected 'type T', 'height H', 'width W' or 'map', "
                              f"got {line.strip()[:60]!r}")
        header[words[0]] = words[1]
    else:
        raise FormatError(f"{where}: no 'map' line")
    for key in ("height", "width"):
        if not header.get(key, "").isdigit() or int(header[key]) < 1:
            raise FormatError(f"{where}: {key} must be a positive integer, got {header.get(key)!r}")
    return int(header["height"]), int(header["width"]), k + 1


def read_movingai(path: str | os.PathLike[str]) -> OccupancyGrid:
    r"""Read a MovingAI ``.map`` grid (grid units, ``y`` down; see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.map`` file.

    Returns
    -------
    OccupancyGrid
        The grid (resolution 1, ``y`` down).

    Raises
    ------
    FormatError
        A bad header, a row count or row length that differs from ``height`` /
        ``width``, a character the format does not define.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = Path(tmp) / "m.map"
    ...     _ = p.write_text("type octile\nheight 2\nwidth 3\nmap\n..@\nTG.\n")
    ...     g = read_movingai(p)
    >>> g.cells.tolist()
    [[0, 0, 100], [100, 0, 0]]
    """
    path = Path(path)
    where = f"MovingAI map {os.fspath(path)}"
    lines = read_text(path, what="MovingAI map").splitlines()
    height, width, first = _movingai_header(lines, where)
    rows = [line.rstrip("\r") for line in lines[first:]]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise FormatError(f"{where}: {len(rows)} grid rows, the header says height {height}")
    bad = [k for k, row in enumerate(rows) if len(row) != width]
    if bad:
        raise FormatError(f"{where}: row {bad[0] + 1} has {len(rows[bad[0]])} cells, the header says width {width}")
    chars = np.array([list(row) for row in rows])
    known = np.isin(chars, list(_MOVINGAI_FREE | _MOVINGAI_BLOCKED))
    if not known.all():
        i, j = np.argwhere(~known)[0]
        raise FormatError(f"{where}: row {i + 1} column {j + 1} holds {str(chars[i, j])!r}, not one of . G S @ O T W")
    cells = np.where(np.isin(chars, list(_MOVINGAI_FREE)), FREE, OCCUPIED).astype(np.int8)
    return OccupancyGrid(cells, y_down=True, source=f"MovingAI map {os.fspath(path)}",
                         files=((path.name, _sha256(path)),))


def load_grid(path: str | os.PathLike[str]) -> OccupancyGrid:
    r"""Read a grid by extension: ``.yaml``/``.yml`` (map_server) or ``.map`` (MovingAI).

    Parameters
    ----------
    path : str or os.PathLike
        The grid file.

    Returns
    -------
    OccupancyGrid
        The grid.
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return read_map_yaml(path)
    if suffix == ".map":
        return read_movingai(path)
    raise FormatError(f"{os.fspath(path)!r} is not an occupancy grid (expected {', '.join(GRID_SUFFIXES)})")
