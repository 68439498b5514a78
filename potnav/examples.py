r"""Built-in example free spaces.

Notation
--------
==========  ===============================================
``maze``    a maze-like polygon with two walls and two holes
``goal``    default goal point ``(2,)``
``starts``  default start points ``(k, 2)``
==========  ===============================================

Bundled data files (package data, :func:`data_path`): the polyanya navigation meshes
``arena.mesh`` and ``arena-merged.mesh``, the scenario file ``arena.scen`` and the mesh
format's ``format.txt`` (Copyright (c) 2017 Michael Cui, Daniel Harabor; MIT licence, in
``potnav/data/polyanya/LICENSE`` with a ``README.md`` saying where they come from).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from potnav.errors import InputError
from potnav.geometry import FreeSpace

__all__ = ["Example", "maze", "data_path"]


@dataclass(frozen=True, eq=False)
class Example:
    """A named free space with a default goal and default starts."""

    name: str
    free_space: FreeSpace
    goal: np.ndarray
    starts: np.ndarray


def maze() -> Example:
    r"""The maze of the demo: a 10 x 8 room, two walls, two pillars.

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
