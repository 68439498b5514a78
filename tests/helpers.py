"""Shared builders for deployment and simulation tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely

from potnav.examples import data_path
from potnav.geometry import FreeSpace

__all__ = ["DATA", "ROOT", "two_cell_free_space", "scenarios"]

#: the bundled polyanya data (package data of potnav, see potnav/data/polyanya/README.md)
#: Shared cells (read-only float arrays, shape (n, 2), counter-clockwise): the unit square and
#: the pentagon of MATH.md.
SQUARE = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], dtype=float)
SQUARE.setflags(write=False)
PENTAGON = np.array([(0, 0), (2.5, -0.5), (4, 1), (3, 2.5), (0, 2)], dtype=float)
PENTAGON.setflags(write=False)

DATA = data_path("arena.mesh").parent
#: the repository's root directory (the parent of ``tests/``)
ROOT = Path(__file__).resolve().parents[1]


def two_cell_free_space(vertices, outlet: int) -> tuple[FreeSpace, np.ndarray]:
    """The cell ``vertices`` plus a target triangle glued on its outlet face.

    Returns the free space (with the two cells given) and the target's centroid.
    """
    v = np.asarray(vertices, dtype=float)
    a, b = v[outlet], v[(outlet + 1) % len(v)]
    e = b - a
    out = np.array([e[1], -e[0]])  # outward for a CCW cell
    apex = 0.5 * (a + b) + out
    tri = np.array([b, a, apex])
    geom = shapely.union_all([shapely.Polygon(v), shapely.Polygon(tri)])
    return FreeSpace(geom, cells=(v, tri)), tri.mean(axis=0)


def scenarios(path: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, goal) pairs of a MovingAI ``.scen`` file, at grid-cell centres (x + 0.5, y + 0.5)."""
    pairs = []
    for line in path.read_text().splitlines()[1:]:
        f = line.split("\t")
        if len(f) < 8:
            continue
        s = np.array([float(f[4]), float(f[5])]) + 0.5
        g = np.array([float(f[6]), float(f[7])]) + 0.5
        pairs.append((s, g))
    return pairs
