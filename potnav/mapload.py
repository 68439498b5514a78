r"""A map file to a free space, with the grid, simplification and footprint options, and its provenance.

:func:`load_map` reads any map :meth:`potnav.geometry.FreeSpace.load` reads,
plus occupancy grids (``.yaml``/``.yml`` map_server maps and MovingAI ``.map``
grids, :mod:`potnav.occupancy`), then applies, in this order, the robot's
footprint (:func:`potnav.footprint.erode`) and a simplification
(:func:`potnav.footprint.simplify_inside`). Both only remove free space. The
provenance (files and their sha256, the options, what the erosion did) is plain
data for a certificate.

Notation
--------
=========  ===============================================
X          the free space read (traced, for a grid)
R          robot radius; X_R the eroded free space
tol        simplification tolerance, map units
=========  ===============================================
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from potnav.errors import GeometryError, InputError
from potnav.footprint import Erosion, erode, simplify_inside
from potnav.geometry import FreeSpace
from potnav.occupancy import GRID_SUFFIXES, UNKNOWN_POLICIES, OccupancyGrid, load_grid

__all__ = ["CLEAN_TOL", "LoadedMap", "from_grid", "is_grid_path", "load_map"]

log = logging.getLogger(__name__)

#: After an erosion, :func:`potnav.footprint.simplify_inside` by this fraction of the map's extent.
CLEAN_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class LoadedMap:
    r"""A free space and where it came from.

    Attributes
    ----------
    free_space : FreeSpace
    provenance : dict
        Plain data: ``files`` ([{path, sha256}], file names), ``grid`` ({rows, cols,
        resolution, origin, unknown} for a grid), ``simplify``, ``robot_radius``,
        ``erosion`` (:meth:`potnav.footprint.Erosion.to_dict`, with a radius).
    erosion : Erosion or None
    """

    free_space: FreeSpace
    provenance: dict
    erosion: Erosion | None = None


def is_grid_path(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names an occupancy grid by its extension.

    Parameters
    ----------
    path : str or os.PathLike
        A file name.

    Returns
    -------
    bool
        True for the extensions of :data:`GRID_SUFFIXES`.
    """
    return Path(path).suffix.lower() in GRID_SUFFIXES


def _shrink(geometry, *, simplify: float | None, robot_radius: float | None, what: str):
    erosion = None
    if robot_radius is not None:
        erosion = erode(geometry, robot_radius)
        if erosion.geometry.is_empty:
            raise GeometryError(f"nothing of {what} is left for a robot of radius {robot_radius:g}")
        if erosion.vanished or erosion.split:
            log.warning("%s", erosion.summary())
        # the rounding margin leaves slivers and notches ~1e-9 of the extent wide where offsets of walls
        # R apart meet; a conservative clean-up at 1e-6 of the extent removes them (the cells need it)
        x0, y0, x1, y1 = erosion.geometry.bounds
        geometry = simplify_inside(erosion.geometry, CLEAN_TOL * max(x1 - x0, y1 - y0))
    if simplify is not None:
        geometry = simplify_inside(geometry, simplify)
    return geometry, erosion


def _finish(geometry, *, cells, source: str, provenance: dict, simplify, robot_radius, what: str) -> LoadedMap:
    if simplify is None and robot_radius is None:
        return LoadedMap(FreeSpace(geometry, cells=cells, source=source), provenance)
    shrunk, erosion = _shrink(geometry, simplify=simplify, robot_radius=robot_radius, what=what)
    notes = [f"robot radius {robot_radius:g}" if robot_radius is not None else "",
             f"simplified by {simplify:g}" if simplify is not None else ""]
    source = f"{source} ({', '.join(n for n in notes if n)})"
    provenance = {**provenance, "simplify": simplify, "robot_radius": robot_radius,
                  "erosion": erosion.to_dict() if erosion is not None else None}
    # a given decomposition does not survive the shrinking: the cells are rebuilt
    return LoadedMap(FreeSpace(shrunk, source=source), provenance, erosion)


def from_grid(grid: OccupancyGrid, *, unknown: str = "obstacle", simplify: float | None = None,
              robot_radius: float | None = None) -> LoadedMap:
    r"""Return the free space of an occupancy grid (traced exactly, then shrunk as asked).

    Parameters
    ----------
    grid : OccupancyGrid
    unknown : {"obstacle", "free"}, keyword-only
    simplify, robot_radius : float or None, keyword-only
        Map units.

    Returns
    -------
    LoadedMap

    Examples
    --------
    >>> import numpy as np
    >>> g = OccupancyGrid(np.zeros((4, 6), dtype=np.int8), resolution=0.5)
    >>> m = from_grid(g, robot_radius=0.25)
    >>> [round(b, 4) for b in m.free_space.bounds], m.provenance["grid"]["rows"]
    ([0.25, 0.25, 2.75, 1.75], 4)
    """
    if unknown not in UNKNOWN_POLICIES:
        raise InputError(f"unknown must be one of {', '.join(UNKNOWN_POLICIES)}, got {unknown!r}")
    rows, cols = grid.shape
    provenance = {"files": [{"path": p, "sha256": h} for p, h in grid.files],
                  "grid": {"rows": rows, "cols": cols, "resolution": grid.resolution, "origin": list(grid.origin),
                           "y_down": grid.y_down, "unknown": unknown}}
    source = f"{grid.source} ({rows} x {cols} cells, unknown cells as {unknown})"
    return _finish(grid.free_space(unknown=unknown), cells=None, source=source, provenance=provenance,
                   simplify=simplify, robot_radius=robot_radius, what=grid.source)


def load_map(path: str | os.PathLike[str], *, unknown: str | None = None, simplify: float | None = None,
             robot_radius: float | None = None) -> LoadedMap:
    r"""Read a map file (any :meth:`FreeSpace.load` format or an occupancy grid) and shrink it as asked.

    Parameters
    ----------
    path : str or path-like
    unknown : {"obstacle", "free"} or None, keyword-only
        Grids only (None: ``"obstacle"``).
    simplify, robot_radius : float or None, keyword-only

    Returns
    -------
    LoadedMap

    Raises
    ------
    InputError
        ``unknown`` for a map that is not a grid.
    FormatError, GeometryError, OSError
        As the readers raise them; GeometryError also when nothing is left.
    """
    name = os.fspath(path)
    if is_grid_path(name):
        return from_grid(load_grid(name), unknown=unknown or "obstacle", simplify=simplify,
                         robot_radius=robot_radius)
    if unknown is not None:
        raise InputError(f"--unknown applies to occupancy grids (.yaml, .map) only, not {name!r}")
    fs = FreeSpace.load(name)
    provenance = {"files": [{"path": Path(name).name, "sha256": hashlib.sha256(Path(name).read_bytes()).hexdigest()}]}
    return _finish(fs.geometry, cells=fs.cells, source=fs.source, provenance=provenance, simplify=simplify,
                   robot_radius=robot_radius, what=f"the free space of {name}")
