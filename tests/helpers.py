"""Shared builders for deployment and simulation tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely

from potnav.examples import data_path
from potnav.geometry import FreeSpace

__all__ = ["DATA", "ROOT", "HYST_MISSING", "hyst_jar", "two_cell_free_space", "scenarios"]

#: the bundled polyanya data (package data of potnav, see potnav/data/polyanya/README.md)
DATA = data_path("arena.mesh").parent
#: the repository's root directory (the parent of ``tests/``)
ROOT = Path(__file__).resolve().parents[1]
#: skip reason of a test that needs HyST when :func:`hyst_jar` is None
HYST_MISSING = "HyST not found at ../shared/tools/hyst (not part of a plain clone)"


def hyst_jar() -> Path | None:
    """The external HyST jar ``../shared/tools/hyst/Hyst.jar`` beside the repository root, or None.

    HyST is an outside tool, never part of the repository: a plain clone has no ``../shared``,
    so a test needing it does ``jar = hyst_jar()`` and, when that is None,
    ``pytest.skip(HYST_MISSING)``.
    """
    jar = ROOT.parent / "shared" / "tools" / "hyst" / "Hyst.jar"
    return jar if jar.is_file() else None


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
