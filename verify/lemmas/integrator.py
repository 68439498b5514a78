r"""The integrator of the lemma checks: one RK4 step, runs in one cell with located exits.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.cell import Cell
from potnav.errors import InputError
from verify.lemmas.construction import Construction
from verify.lemmas.fuzz import (
    cell_length,
)

__all__ = ['exit_vertex_distance', 'inlet_distance', 'integrate', 'nearest_face', 'rk4_step', 'Trajectory', 'turn_angle']


# ----------------------------------------------------------------------------- integrator
@dataclass(frozen=True, eq=False)
class Trajectory:
    """A single-cell run of :func:`integrate`.

    Attributes
    ----------
    t : numpy.ndarray, shape (k,)
    q : numpy.ndarray, shape (k, 2)
    e : numpy.ndarray, shape (k, 2) or None
        Velocity error (dynamic runs).
    X : numpy.ndarray, shape (k, 2)
        Field at ``q``.
    status : {"exited", "timed_out", "nonfinite"}
    exit_face : int
        Face nearest to the crossing point (``-1`` unless exited); nearest-segment, not
        first-line, so nearly collinear neighbours of the outlet are told apart.
    outlet_exit : bool
        Whether the crossing is on the outlet face.
    """

    t: np.ndarray
    q: np.ndarray
    e: np.ndarray | None
    X: np.ndarray
    status: str
    exit_face: int
    outlet_exit: bool


def rk4_step(f, y: np.ndarray, h: float, k1: np.ndarray) -> np.ndarray:
    """One classical RK4 step of ``y' = f(y)`` from ``y`` over ``h``, given ``k1 = f(y)``.

    The one integrator step of the lemma checks (:func:`integrate` and the finite difference
    of the certified Lemma 3.3).

    Examples
    --------
    >>> y = rk4_step(lambda y: -y, np.array([1.0]), 0.1, np.array([-1.0]))
    >>> bool(abs(y[0] - np.exp(-0.1)) < 1e-6)
    True
    """
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def integrate(
    construction: Construction,
    cell: Cell,
    q0,
    e0=None,
    *,
    K: float | None = None,
    t_max: float,
    max_steps: int = 4000,
    step_frac: float = 0.1,
    gain_step: float = 0.1,
    settled: float = 1e-12,
    exit_tol: float = 1e-12,
    vertex_tol: float = 1e-5,
    max_turn: float = 0.05,
    min_fac: float = 1e-6,
) -> Trajectory:
    r"""RK4 run in one cell until it leaves the closed cell or times out.

    Parameters
    ----------
    construction : Construction
    cell : Cell
    q0 : array_like, shape (2,)
    e0 : array_like, shape (2,), optional
        Initial velocity error; ``None`` for the kinematic system :math:`\dot q = X`.
    K : float, optional
        Gain (dynamic runs).
    t_max : float
    max_steps : int
    step_frac : float
        Step bound: ``step_frac * min(w, r_v, d_in) / |qdot|``, ``w`` the centre's distance
        to the boundary (slivers), ``r_v`` the distance to the nearest vertex (the field's
        derivative grows like ``1/r_v``), ``d_in`` the distance to the inlet lines (the
        potential's boundary layer; floored at ``1e-9 w``).
    gain_step : float
        Step bound ``gain_step / K`` while ``|e| > settled |X|`` (afterwards ``2 / K``,
        inside RK4's stability interval).
    settled : float
    exit_tol : float
        Leaving means a distance below ``-exit_tol * L``.
    max_turn : float
        A step is retried with a quarter of the step when the field ``X`` turns by more
        than ``max_turn`` radians or its magnitude changes by more than that factor (log)
        over it; the field's length scale can be far below the bounds above (slivers).
    min_fac : float
        Smallest step reduction factor; below it a step is taken as it is.
    vertex_tol : float
        A crossing within ``vertex_tol * L`` of the outlet segment (its end vertices
        included: the exit zone is closed) counts as an outlet exit, and so does coming
        within ``vertex_tol * L`` of an exit vertex.  Integral curves of
        slivers end within ``1e-6 L`` of an exit vertex, where ``X`` is unbounded and its
        direction is not resolvable in double precision.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> from verify.lemmas.construction import PAPER
    >>> cell = PAPER.cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2)
    >>> tr = integrate(PAPER, cell, [0.5, 0.3], t_max=10.0)
    >>> tr.status, tr.outlet_exit, bool(abs(tr.q[-1, 1] - 1) < 1e-9)
    ('exited', True, True)
    """
    L = cell_length(cell.vertices)
    dyn = e0 is not None

    verts = cell.vertices
    width = float(np.min(cell.distances(cell.diskmap.center)))  # slivers: thinner than L
    ends = verts[[cell.outlet, (cell.outlet + 1) % len(verts)]]
    inlet_lines = np.flatnonzero(np.arange(len(cell.normals)) != cell.face_line[cell.outlet])

    def f(y):
        if construction.feedforward:  # eq. 3's error rate needs no Jacobian
            X, DX = construction.field(cell, y[:2]), None
        else:
            X, DX = construction.field_and_jacobian(cell, y[:2])
        if not dyn:
            return X, X
        e = y[2:]
        return np.concatenate([X + e, construction.error_rate(X, DX, e, K=K)]), X

    y = np.concatenate([np.asarray(q0, float), np.asarray(e0, float)]) if dyn else np.asarray(q0, float).copy()
    ts, ys, Xs = [0.0], [y.copy()], []
    if not np.all(np.isfinite(y)):
        raise InputError("initial state must be finite")
    t = 0.0
    status, line = "timed_out", -1
    d_old = cell.distances(y[:2])
    with np.errstate(all="ignore"):
        k1, X = f(y)
        Xs.append(X)
        fac, accepted = 1.0, 0
        for _ in range(4 * max_steps):
            if accepted >= max_steps or t >= t_max:
                break
            sp = float(np.hypot(*k1[:2]))
            if not np.all(np.isfinite(k1)):
                status = "nonfinite"
                break
            h = t_max - t
            if sp > 0:
                r_v = float(np.min(np.hypot(*(verts - y[:2]).T)))
                d_in = float(np.min(d_old[inlet_lines])) if len(inlet_lines) else width
                scale = min(width, max(r_v, 1e-9 * L), max(d_in, 1e-9 * width))
                h = min(h, fac * step_frac * scale / sp)
            if dyn:
                big = float(np.hypot(*y[2:])) > settled * float(np.hypot(*X))
                h = min(h, (gain_step if big else 2.0) / K)
            if h <= 0:
                break
            y_new = rk4_step(lambda z: f(z)[0], y, h, k1)
            d_new = cell.distances(y_new[:2])
            out = d_new < -exit_tol * L
            if np.any(out):
                lam = np.where(out, d_old / (d_old - d_new), np.inf)
                lt = float(np.clip(lam.min(), 0.0, 1.0))
                y_c = y + lt * (y_new - y)
                k_c, X_c = f(y_c)
                if turn_angle(X, X_c) > max_turn and fac > min_fac:
                    fac *= 0.25
                    continue
                y, t = y_c, t + lt * h
                line = nearest_face(verts, y[:2], prefer=cell.outlet, tol=vertex_tol * L)
                ts.append(t)
                ys.append(y.copy())
                Xs.append(X_c)
                status = "exited"
                break
            k_new, X_new = f(y_new)
            if turn_angle(X, X_new) > max_turn and fac > min_fac:
                fac *= 0.25
                continue
            y, d_old, t, k1, X = y_new, d_new, t + h, k_new, X_new
            ts.append(t)
            ys.append(y.copy())
            Xs.append(X)
            accepted += 1
            fac = min(1.0, 2.0 * fac)
            if float(np.min(np.hypot(*(ends - y[:2]).T))) <= vertex_tol * L:
                status, line = "exited", int(cell.outlet)  # reached an exit vertex: in the exit zone
                break
    Y = np.array(ys)
    return Trajectory(
        t=np.array(ts),
        q=Y[:, :2],
        e=Y[:, 2:] if dyn else None,
        X=np.array(Xs),
        status=status,
        exit_face=line,
        outlet_exit=status == "exited" and line == cell.outlet,
    )


def turn_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Return the turning angle between vectors ``a`` and ``b`` ``(2,)``, or ``|log(|b|/|a|)|`` if larger."""
    na, nb = float(np.hypot(*a)), float(np.hypot(*b))
    if na == 0 or nb == 0:
        return 0.0 if na == nb else math.inf
    ang = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))
    return max(ang, abs(math.log(nb / na)))


def nearest_face(vertices: np.ndarray, q: np.ndarray, *, prefer: int, tol: float) -> int:
    """Return the face (segment) of ``vertices`` ``(n, 2)`` nearest to ``q`` ``(2,)``; ``prefer`` if within ``tol``."""
    a = vertices
    e = np.roll(vertices, -1, axis=0) - a
    s = np.clip(np.einsum("fk,fk->f", q - a, e) / np.einsum("fk,fk->f", e, e), 0.0, 1.0)
    dist = np.hypot(*(a + s[:, None] * e - q).T)
    return int(prefer) if dist[prefer] <= tol else int(np.argmin(dist))


def inlet_distance(cell: Cell, q: np.ndarray) -> float:
    """Distance from ``q`` ``(2,)`` to the nearest inlet line."""
    d = cell.distances(q)
    inlet = np.arange(len(cell.normals)) != cell.face_line[cell.outlet]
    return float(np.min(d[inlet])) if np.any(inlet) else math.inf


def exit_vertex_distance(cell: Cell, q: np.ndarray) -> float:
    """Distance from ``q`` ``(2,)`` to the nearer outlet end vertex."""
    n = len(cell.vertices)
    ends = cell.vertices[[cell.outlet, (cell.outlet + 1) % n]]
    return float(np.min(np.hypot(*(ends - q).T)))
