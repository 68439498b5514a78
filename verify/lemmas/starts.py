"""Where a lemma predicate starts: the cell of a case, its scale and crossing time, a start point and the field there.

Each raises :class:`~potnav.errors.PotnavError` when the case is outside the lemma's
hypotheses; the predicates turn that into an ``invalid`` result.
"""

from __future__ import annotations

import math

import numpy as np

from potnav.errors import InputError
from verify.lemmas.cases import Case
from verify.lemmas.construction import Construction
from verify.lemmas.fuzz import cell_length, place_point
from verify.lemmas.integrator import Trajectory

__all__ = ["orientation_error", "rotate", "setup_cell", "start_point", "trace_path"]


def setup_cell(case: Case, construction: Construction):
    """Return the cell, its scale ``L`` and crossing time ``T``, or raise ``PotnavError``.

    Parameters
    ----------
    case : Case
        The case (its ``vertices`` and ``outlet``).
    construction : Construction
        The construction that builds the cell and its field.

    Returns
    -------
    cell : object
        The cell the construction builds.
    L : float
        The cell's length scale (:func:`verify.lemmas.fuzz.cell_length`).
    T : float
        ``L / |X|`` at the vertex centroid: a crossing time.
    """
    cell = construction.cell(np.array(case.vertices, dtype=float), case.outlet)
    L = cell_length(cell.vertices)
    X = construction.field_and_jacobian(cell, cell.vertices.mean(axis=0))[0]
    nX = float(np.hypot(*X))
    if not (np.isfinite(nX) and nX > 0 and L > 0):
        raise InputError("no finite crossing time")
    return cell, L, L / nX


def rotate(v, psi):
    """Return the vector ``v`` rotated by ``psi``.

    Parameters
    ----------
    v : array_like, shape (2,)
        A vector.
    psi : float
        The angle, radians (counter-clockwise).

    Returns
    -------
    numpy.ndarray, shape (2,)
        The rotated vector.
    """
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def orientation_error(v, X):
    r"""Return the orientation error theta between rows of ``v`` and ``X`` (0 where ``v = 0``).

    Parameters
    ----------
    v : numpy.ndarray, shape (..., 2)
        Velocities.
    X : numpy.ndarray, shape (..., 2)
        The field at the same points.

    Returns
    -------
    numpy.ndarray, shape (...)
        The unsigned angle between ``v`` and ``X``, in [0, pi].
    """
    cross = np.abs(v[..., 0] * X[..., 1] - v[..., 1] * X[..., 0])
    dot = np.sum(v * X, axis=-1)
    return np.arctan2(cross, dot)


def trace_path(tr: Trajectory, ylabel: str, y) -> dict:
    """Return the trace of a claim result: the path of ``tr`` and ``y`` over its time.

    Parameters
    ----------
    tr : Trajectory
        The run.
    ylabel : str
        What ``y`` is.
    y : array_like, shape (n,)
        One value a sample of ``tr``.

    Returns
    -------
    dict
        ``path``, ``x`` (the times), ``y``, ``xlabel``, ``ylabel``, as plain lists.
    """
    return {"path": tr.q.tolist(), "x": tr.t.tolist(), "y": np.asarray(y, float).tolist(),
            "xlabel": "t", "ylabel": ylabel}


def start_point(case, construction, *, interior: bool):
    """Return the cell, ``L``, ``T``, the start point and the field there; raise ``PotnavError`` out of hypothesis.

    Parameters
    ----------
    case : Case
        The case (cell and start point).
    construction : Construction
        The construction that builds the cell and its field.
    interior : bool
        Require a start strictly inside the cell (not on a face).

    Returns
    -------
    tuple
        ``(cell, L, T, q0, X0)``: :func:`setup_cell`'s three, the start ``q0`` and the field
        ``X0`` there, both of shape (2,).
    """
    cell, L, T = setup_cell(case, construction)
    q0 = place_point(cell.vertices, case.point, outlet=cell.outlet)
    if interior and case.point[0] == "face":
        raise InputError("a face point is not interior")
    d = cell.distances(q0)
    if np.any(d < -1e-12 * L) or (interior and not np.all(d > 0)):
        raise InputError("start point not in the cell")
    X0 = construction.field(cell, q0)
    if not (np.all(np.isfinite(X0)) and np.hypot(*X0) > 0):
        raise InputError("field zero or not finite at the start")
    return cell, L, T, q0, X0
