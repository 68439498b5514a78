r"""Deployment files: a deployment as plain data, so one built elsewhere can be checked.

The JSON document::

    {
      "format": "potnav-deployment",
      "version": 1,
      "goal": [x, y],
      "goal_cell": k,
      "free_space": "POLYGON ((...))",        # optional WKT; default: union of the cells
      "cells": [
        {"vertices": [[x, y], ...], "successor": j or null, "outlet": f or null},
        ...
      ],
      "parameters": {"V_b": 1.0, "eps_frac": 0.5, "goal_a": 0.01, "goal_radius": 0.001}
    }

Face ``f`` of a cell is ``vertices[f] -> vertices[(f + 1) % n]``; vertices are
counter-clockwise. Loading checks types, shapes and ranges (one-line
:class:`~potnav.errors.FormatError`), not the geometry or the order: those are
what :mod:`verify.checks.order` checks and reports.

Notation
--------
=============  ===============================================
``cells[i]``   vertices ``(n_i, 2)`` of cell ``i``
``succ[i]``    its target cell (``None`` for the goal cell)
``outlet[i]``  its outlet face index (``None`` for the goal cell)
=============  ===============================================
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from potnav.errors import FormatError, GeometryError, PotnavError
from potnav.geometry import FreeSpace, check_coordinates
from potnav.textio import parse_json, read_text
from verify.result import plain

__all__ = ["DeploymentSpec", "FORMAT", "VERSION", "exact_wkt", "looks_like_deployment_file"]

FORMAT = "potnav-deployment"
VERSION = 1
_PARAMS = ("V_b", "eps_frac", "goal_a", "goal_radius")


def exact_wkt(geometry) -> str:
    r"""WKT of a polygon or multipolygon whose numbers read back as the same floats.

    ``shapely.to_wkt`` rounds (``0.1 + 0.2`` is written ``0.3``), which would
    move a free space off the cells that were built on it; here every
    coordinate is Python's shortest round-trip ``repr``.

    Parameters
    ----------
    geometry : shapely geometry
        The geometry (e.g. the free space).

    Examples
    --------
    >>> p = shapely.Polygon([(0.1 + 0.2, 0), (1, 0), (1, 1e-20)])
    >>> w = exact_wkt(p)
    >>> w
    'POLYGON ((0.30000000000000004 0.0, 1.0 0.0, 1.0 1e-20, 0.30000000000000004 0.0))'
    >>> bool(shapely.equals_exact(shapely.from_wkt(w), p, tolerance=0))
    True
    """
    def ring(r):
        return "(" + ", ".join(f"{x!r} {y!r}" for x, y in np.asarray(r.coords, dtype=float).tolist()) + ")"

    def poly(p):
        return "(" + ", ".join(ring(r) for r in [p.exterior, *p.interiors]) + ")"

    if geometry.geom_type == "Polygon":
        return "POLYGON " + poly(geometry) if not geometry.is_empty else "POLYGON EMPTY"
    if geometry.geom_type == "MultiPolygon":
        return "MULTIPOLYGON (" + ", ".join(poly(p) for p in geometry.geoms) + ")"
    raise GeometryError(f"a free space is a Polygon or MultiPolygon, got {geometry.geom_type}")


def _point(value: Any, where: str) -> np.ndarray:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise FormatError(f"{where} must be a pair of numbers [x, y]")
    p = np.array(value, dtype=float)
    if not np.all(np.isfinite(p)):
        raise FormatError(f"{where} must be finite")
    check_coordinates(p, what=where)
    return p


def _index_or_null(value: Any, where: str, upper: int) -> int | None:
    if value is None:
        return None
    if not isinstance(value, int) or isinstance(value, bool):
        raise FormatError(f"{where} must be an integer or null, got {value!r}")
    if not 0 <= value < upper:
        raise FormatError(f"{where} = {value} is out of range [0, {upper})")
    return int(value)


@dataclass(frozen=True, eq=False)
class DeploymentSpec:
    r"""A deployment as plain data (cells, order, outlets, goal).

    Attributes
    ----------
    cells : tuple of ndarray (n_i, 2)
    successor : tuple of (int or None)
    outlet : tuple of (int or None)
    goal : ndarray (2,)
    goal_cell : int
    free_space : shapely Polygon or MultiPolygon
    parameters : dict

    Examples
    --------
    >>> sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    >>> spec = DeploymentSpec.from_parts(sq, successor=[1, None], outlet=[1, None], goal=(1.5, 0.5),
    ...                                  goal_cell=1)
    >>> DeploymentSpec.from_json(spec.to_json()).to_json() == spec.to_json()
    True
    """

    cells: tuple
    successor: tuple
    outlet: tuple
    goal: np.ndarray
    goal_cell: int
    free_space: Any
    parameters: dict = field(default_factory=dict)

    @classmethod
    def from_parts(cls, cells, *, successor, outlet, goal, goal_cell, free_space=None, parameters=None):
        """Build from Python data, validating as :meth:`from_json` does.

        Parameters
        ----------
        cells : sequence of array_like, shape (n_i, 2)
            The cells' vertices, counter-clockwise.
        successor : sequence of int or None, keyword-only
            Each cell's target (``None`` for the goal cell).
        outlet : sequence of int or None, keyword-only
            Each cell's outlet face (``None`` for the goal cell).
        goal : array_like, shape (2,), keyword-only
            The goal point, map units.
        goal_cell : int, keyword-only
            Index of the goal's cell.
        free_space : shapely Polygon or MultiPolygon, optional, keyword-only
            Default: the union of the cells.
        parameters : dict, optional, keyword-only
            Deployment parameters (``V_b``, ``eps_frac``, ``goal_a``, ``goal_radius``).
        """
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "goal": [float(v) for v in goal],
            "goal_cell": goal_cell,
            "cells": [{"vertices": np.asarray(c, dtype=float).tolist(), "successor": s, "outlet": o}
                      for c, s, o in zip(cells, successor, outlet)],
            "parameters": dict(parameters or {}),
        }
        if free_space is not None:
            doc["free_space"] = exact_wkt(free_space)
        return cls.from_dict(doc)

    @classmethod
    def from_deployment(cls, dep) -> DeploymentSpec:
        """Return the plain-data form of a :class:`potnav.deployment.Deployment`.

        Parameters
        ----------
        dep : potnav.deployment.Deployment
            A deployment (its cells, order, goal and parameters).
        """
        params = {k: dep.parameters[k] for k in ("V_b", "eps_frac") if k in dep.parameters}
        params["goal_radius"] = dep.goal_radius
        params["goal_a"] = dep.cells[dep.goal_cell].goal_a
        return cls.from_parts(
            [c.vertices for c in dep.cells],
            successor=list(dep.successor),
            outlet=[c.outlet for c in dep.cells],
            goal=dep.goal,
            goal_cell=dep.goal_cell,
            free_space=dep.free_space.geometry,
            parameters=params,
        )

    @classmethod
    def from_json(cls, text: str, *, source: str = "deployment file") -> DeploymentSpec:
        """Parse and validate a deployment document (nesting depth checked first: :func:`potnav.textio.parse_json`).

        Parameters
        ----------
        text : str
            The JSON text.
        source : str, keyword-only
            Its name in error messages.
        """
        return cls.from_dict(parse_json(text, source=source))

    @classmethod
    def load(cls, path) -> DeploymentSpec:
        """Read a deployment file (:func:`potnav.textio.read_text`; an OSError passes through).

        Parameters
        ----------
        path : str or path-like
            A JSON file.
        """
        return cls.from_json(read_text(path, what="deployment file"), source=str(path))

    @classmethod
    def from_dict(cls, doc: Any) -> DeploymentSpec:
        """Validate a parsed document (types, shapes, ranges).

        Parameters
        ----------
        doc : Any
            The parsed JSON document (validated).
        """
        _check_header(doc)
        raw = doc["cells"]
        if not isinstance(raw, list) or not raw:
            raise FormatError("\"cells\" must be a non-empty list")
        N = len(raw)
        cells, succ, outl = [], [], []
        for i, c in enumerate(raw):
            arr, s, o = _cell_entry(c, f"cells[{i}]", N)
            cells.append(arr)
            succ.append(s)
            outl.append(o)
        goal = _point(doc["goal"], "goal")
        goal.setflags(write=False)
        gc = _index_or_null(doc["goal_cell"], "goal_cell", N)
        if gc is None:
            raise FormatError("goal_cell must be a cell index")
        params = _parameters(doc.get("parameters", {}))
        fs = _free_space(doc, cells)
        return cls(tuple(cells), tuple(succ), tuple(outl), goal, gc, fs, params)

    def to_dict(self) -> dict:
        """Return the JSON document as plain data."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "goal": plain(self.goal),
            "goal_cell": self.goal_cell,
            "free_space": exact_wkt(shapely.normalize(self.free_space)),
            "cells": [{"vertices": plain(c), "successor": s, "outlet": o}
                      for c, s, o in zip(self.cells, self.successor, self.outlet)],
            "parameters": dict(sorted(self.parameters.items())),
        }

    def to_deployment(self, *, tol: float = 1e-9):
        """Build the :class:`potnav.deployment.Deployment` with exactly this order.

        Call it only after :func:`verify.checks.order.run_order_checks` hold.

        Parameters
        ----------
        tol : float, keyword-only
            Geometric tolerance passed to :func:`potnav.deployment.deploy`.
        """
        from potnav.deployment import deploy

        params = {k: self.parameters[k] for k in ("V_b", "eps_frac", "goal_a", "goal_radius") if k in self.parameters}
        fs = FreeSpace(self.free_space, cells=self.cells)
        return deploy(fs, self.goal, method="given", order=(self.successor, self.outlet), goal_cell=self.goal_cell,
                      tol=tol, **params)

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys, repr floats), newline-terminated."""
        return json.dumps(self.to_dict(), sort_keys=True, indent=1) + "\n"


def _check_header(doc: Any) -> None:
    if not isinstance(doc, dict):
        raise FormatError("deployment document must be a JSON object")
    if doc.get("format") != FORMAT:
        raise FormatError(f"deployment document must have \"format\": \"{FORMAT}\"")
    if doc.get("version") != VERSION:
        raise FormatError(f"unsupported deployment version {doc.get('version')!r} (expected {VERSION})")
    for key in ("goal", "goal_cell", "cells"):
        if key not in doc:
            raise FormatError(f"deployment document lacks \"{key}\"")
    unknown = set(doc) - {"format", "version", "goal", "goal_cell", "cells", "free_space", "parameters"}
    if unknown:
        raise FormatError(f"unknown key(s) in deployment document: {sorted(unknown)}")


def _cell_entry(c: Any, where: str, N: int) -> tuple[np.ndarray, int | None, int | None]:
    """Return a cell entry's read-only vertices ``(n, 2)``, successor and outlet."""
    if not isinstance(c, dict) or set(c) - {"vertices", "successor", "outlet"} or "vertices" not in c:
        raise FormatError(f"{where} must be an object with \"vertices\", \"successor\", \"outlet\"")
    v = c["vertices"]
    if not isinstance(v, list) or len(v) < 3:
        raise FormatError(f"{where}.vertices must be a list of at least 3 points")
    arr = np.array([_point(p, f"{where}.vertices[{k}]") for k, p in enumerate(v)])
    arr.setflags(write=False)
    return (arr, _index_or_null(c.get("successor"), f"{where}.successor", N),
            _index_or_null(c.get("outlet"), f"{where}.outlet", len(arr)))


def _parameters(params: Any) -> dict[str, float]:
    if not isinstance(params, dict):
        raise FormatError("\"parameters\" must be an object")
    for k, val in params.items():
        if k not in _PARAMS:
            raise FormatError(f"unknown parameter {k!r} (known: {', '.join(_PARAMS)})")
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val) or val <= 0:
            raise FormatError(f"parameter {k} must be a positive finite number, got {val!r}")
    return {k: float(v) for k, v in params.items()}


def _free_space(doc: dict, cells: list):
    """Return the document's free space (WKT), else the union of the cells."""
    if "free_space" in doc:
        if not isinstance(doc["free_space"], str):
            raise FormatError("\"free_space\" must be a WKT string")
        try:
            return FreeSpace.from_wkt(doc["free_space"]).geometry
        except GeometryError as exc:
            raise FormatError(f"free_space: {exc}") from None
    try:
        return shapely.union_all([shapely.Polygon(c) for c in cells])
    except shapely.errors.GEOSException as exc:  # pragma: no cover - defensive
        raise FormatError(f"cannot form the union of the cells: {exc}") from None


def looks_like_deployment_file(path) -> bool:
    """Return True when ``path`` is a JSON file whose ``format`` is a potnav deployment.

    Parameters
    ----------
    path : str or path-like
        A file that may be a deployment file or a free-space file.
    """
    p = Path(path)
    if p.suffix.lower() != ".json":
        return False
    try:
        head = parse_json(read_text(p, what="deployment file"), source=str(p))
    except (OSError, PotnavError):
        return False
    return isinstance(head, dict) and head.get("format") == FORMAT
