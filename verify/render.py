"""Turn potnav objects into the plain data that :mod:`reports` renders.

Notation
--------
==============  =====================================================
``components``  per free-space polygon, ``[exterior, *holes]`` rings
==============  =====================================================
"""

from __future__ import annotations

import numpy as np
import shapely

__all__ = ["free_space_rings"]


def free_space_rings(free_space) -> list[list[np.ndarray]]:
    """Rings of every component of a free space, exterior first.

    Parameters
    ----------
    free_space : potnav.geometry.FreeSpace
        The free space (one polygon or several).

    Returns
    -------
    list of list of numpy.ndarray
        One list a component: its exterior ring, then its holes, each of shape (n, 2), closed
        (first point repeated).

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> fs = FreeSpace.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> [len(r) for r in free_space_rings(fs)[0]]
    [5]
    """
    geom = free_space.geometry
    polys = list(geom.geoms) if isinstance(geom, shapely.MultiPolygon) else [geom]
    return [
        [np.asarray(p.exterior.coords), *[np.asarray(h.coords) for h in p.interiors]]
        for p in polys
    ]
