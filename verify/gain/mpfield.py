r"""A high-precision reference for an outlet cell's potential and gradient field (mpmath).

An oracle independent of the float pipeline: the cell's definition (MATH.md sections 2–3) is
evaluated term by term in ``dps`` decimal digits: exact face lines through the cell's vertices,
:math:`\tilde\beta = g\prod_i d_i/d_i(q_x)`, :math:`\varphi = R(q-q_x)/(|q-q_x| + \tilde\beta)` and
:math:`\gamma_d` by its atan2 formula, with :math:`X = -\nabla\gamma` and :math:`DX = -\nabla^2\gamma`
by mpmath's own numerical differentiation (``mp.diff``, carried out at extra precision).  Only
the cell's float parameters are shared (vertices, analytic centre, rotation, :math:`V_b`), which
define the field.  Points must lie outside the centre blend (:math:`|q - q_x| \ge \varepsilon`).

Notation
--------
==========  ================================================================
``q``       cell point; ``q_x`` analytic centre; ``R`` rotation by ``psi``
``gamma``   pullback potential :math:`\gamma_d\circ\varphi`
``X, DX``   :math:`-\nabla\gamma`, :math:`-\nabla^2\gamma`
==========  ================================================================

Examples
--------
>>> from potnav.cell import Cell
>>> ref = ReferenceField(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2))
>>> round(ref.potential([0.9, 0.9]), 12) == round(float(ref.cell.potential([0.9, 0.9])), 12)
True
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np

from potnav.errors import InputError

__all__ = ["ReferenceField", "error_curve"]


class ReferenceField:
    """The potential and gradient field of an outlet cell in ``dps`` digits.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell.
    dps : int, keyword-only
        Decimal digits of the evaluation.
    """

    def __init__(self, cell, *, dps: int = 60):
        if cell.outlet is None:
            raise InputError("the reference field is for outlet cells")
        self.cell, self.dps = cell, int(dps)
        dm = cell.diskmap
        n = len(cell.vertices)
        with mp.workdps(self.dps):
            v = [(mp.mpf(float(a)), mp.mpf(float(b))) for a, b in cell.vertices]
            self._lines = []
            for line in range(len(dm.normals)):  # the exact line through a face's two vertices
                face = int(np.flatnonzero(dm.face_line == line)[0])
                self._lines.append((v[face], v[(face + 1) % n]))
            self._qx = tuple(mp.mpf(float(c)) for c in dm.center)
            psi = mp.mpf(float(dm.rotation_angle))
            self._cs = (mp.cos(psi), mp.sin(psi))
            self._dc = [self._d(k, *self._qx) for k in range(len(self._lines))]
            self._g = mp.exp(mp.fsum(mp.log(d) for d in self._dc) / len(self._dc))
            ends = (v[(cell.outlet + 1) % n], v[cell.outlet])
            self._alpha = [mp.atan2(*reversed(self._rotate(e[0] - self._qx[0], e[1] - self._qx[1]))) for e in ends]
            self._vb = mp.mpf(float(cell.V_b))
        self._eps = float(dm.epsilon)

    def _d(self, k, x, y):
        (ax, ay), (bx, by) = self._lines[k]
        return ((bx - ax) * (y - ay) - (by - ay) * (x - ax)) / mp.hypot(bx - ax, by - ay)

    def _rotate(self, x, y):
        c, s = self._cs
        return c * x - s * y, s * x + c * y

    def _gamma(self, x, y):
        rx, ry = x - self._qx[0], y - self._qx[1]
        beta = self._g
        for k, dc in enumerate(self._dc):
            beta *= self._d(k, x, y) / dc
        sx, sy = self._rotate(rx, ry)
        w = mp.hypot(sx, sy) + beta
        px, py = sx / w, sy / w
        a0, a1 = self._alpha
        total = self._vb * (a1 - a0) / (2 * mp.pi)
        for sign, a in ((1, a1), (-1, a0)):
            ca, sa = mp.cos(a), mp.sin(a)
            total += sign * self._vb / mp.pi * mp.atan2(px * sa - py * ca, 1 - px * ca - py * sa)
        return total

    def _point(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape != (2,):
            raise InputError(f"one point of shape (2,) expected, got {q.shape}")
        if math.hypot(*(q - self.cell.diskmap.center)) < self._eps:
            raise InputError("the reference field is defined outside the centre blend")
        return mp.mpf(float(q[0])), mp.mpf(float(q[1]))

    def potential(self, q) -> float:
        r""":math:`\gamma(q)` rounded to a float; ``q`` of shape ``(2,)``.

        Parameters
        ----------
        q : array_like, shape (2,)
            One point, outside the centre blend (radius ``epsilon`` about the disk-map centre).

        Returns
        -------
        float
            The potential, evaluated with ``dps`` decimal digits and rounded to nearest.

        Raises
        ------
        potnav.errors.InputError
            For a wrong shape or a point inside the centre blend.
        """
        with mp.workdps(self.dps):
            return float(self._gamma(*self._point(q)))

    def field(self, q) -> tuple[np.ndarray, np.ndarray]:
        r"""``X(q)`` ``(2,)`` and ``DX(q)`` ``(2, 2)`` of the gradient field, rounded to floats.

        Parameters
        ----------
        q : array_like, shape (2,)
            A single point of the cell, away from the centre blend (else ``InputError``).

        Returns
        -------
        X : numpy.ndarray, shape (2,)
            :math:`-\nabla\gamma(q)`, by mpmath numerical differentiation.
        DX : numpy.ndarray, shape (2, 2)
            The Jacobian of ``X`` (minus the Hessian of :math:`\gamma`, symmetric).
        """
        with mp.workdps(self.dps):
            x, y = self._point(q)
            d = {o: mp.diff(self._gamma, (x, y), o) for o in ((1, 0), (0, 1), (2, 0), (1, 1), (0, 2))}
        X = -np.array([float(d[1, 0]), float(d[0, 1])])
        DX = -np.array([[float(d[2, 0]), float(d[1, 1])], [float(d[1, 1]), float(d[0, 2])]])
        return X, DX


def _near_vertex_points(cell, distance: float, n: int, rng) -> np.ndarray:
    """``n`` points inside ``cell`` at ``distance`` from its vertices (cycling), shape ``(n, 2)``."""
    v = cell.vertices
    out = np.empty((n, 2))
    for k in range(n):
        a, b, c = v[k % len(v) - 1], v[k % len(v)], v[(k % len(v) + 1) % len(v)]
        t0, t1 = (math.atan2(*(p - b)[::-1]) for p in (c, a))  # the interior wedge at b, CCW
        span = (t1 - t0) % (2.0 * math.pi)
        ang = t0 + span * rng.uniform(0.02, 0.98)
        out[k] = b + distance * np.array([math.cos(ang), math.sin(ang)])
    return out


def error_curve(cells, distances, *, per_distance: int = 100, seed: int = 0, dps: int = 60) -> list[dict]:
    """Relative error of the float field against :class:`ReferenceField` near the vertices.

    Parameters
    ----------
    cells : sequence of potnav.cell.Cell
        Outlet cells.
    distances : sequence of float
        Distances to a vertex, in units of each cell's shortest face.
    per_distance : int, keyword-only
        Points per cell and distance (spread over the vertices, the exit vertices included).
    seed : int, keyword-only
    dps : int, keyword-only

    Returns
    -------
    list of dict
        Per distance: ``distance``, ``points``, and the maximum and median relative errors of
        ``X`` and ``DX`` (``X_max``, ``X_median``, ``DX_max``, ``DX_median``), the latter for the
        composition without the exit-vertex form (``X_max_plain``, ``X_median_plain``) too.
    """
    import dataclasses

    rng = np.random.default_rng(seed)
    refs = [(c, dataclasses.replace(c, exit_frame=None), ReferenceField(c, dps=dps)) for c in cells]
    rows = []
    for dist in distances:
        errs = {"X": [], "DX": [], "X_plain": []}
        for cell, plain, ref in refs:
            faces = np.hypot(*(np.roll(cell.vertices, -1, axis=0) - cell.vertices).T)
            for q in _near_vertex_points(cell, float(dist) * faces.min(), per_distance, rng):
                X, DX = ref.field(q)
                Xf, DXf = cell.field_and_jacobian(q, kind="gradient")
                errs["X"].append(np.linalg.norm(Xf - X) / np.linalg.norm(X))
                errs["DX"].append(np.linalg.norm(DXf - DX) / np.linalg.norm(DX))
                with np.errstate(all="ignore"):  # the composition alone divides by zero near exit vertices
                    errs["X_plain"].append(np.linalg.norm(plain.field(q, kind="gradient") - X) / np.linalg.norm(X))
        row = {"distance": float(dist), "points": len(errs["X"])}
        for key, vals in errs.items():
            row[f"{key.split('_')[0]}_max{'_plain' if 'plain' in key else ''}"] = float(np.max(vals))
            row[f"{key.split('_')[0]}_median{'_plain' if 'plain' in key else ''}"] = float(np.median(vals))
        rows.append(row)
    return rows


#: The cells of the measurement: arena-merged cell 3, the MATH.md pentagon, a thin triangle, a hexagon.
CURVE_CELLS = (
    ([[19, 1], [20, 1], [20, 2], [19, 2]], 2),
    ([[0, 0], [2.5, -0.5], [4, 1], [3, 2.5], [0, 2]], 3),
    ([[0, 0], [5, 0.3], [0.4, 1.0]], 1),
    ([[1, 0], [2, 0.2], [2.6, 1.1], [2, 2], [1, 2.1], [0.4, 1]], 4),
)


def main(argv=None) -> int:
    """``python -m verify.gain.mpfield``: the error curve as a Markdown table (and a figure)."""
    import argparse

    from potnav.cell import Cell

    p = argparse.ArgumentParser(prog="python -m verify.gain.mpfield", description=__doc__.splitlines()[0])
    p.add_argument("--per-distance", type=int, default=250, help="points per cell and distance (default 250)")
    p.add_argument("--figure", default=None, help="also draw the curve into this PNG")
    args = p.parse_args(argv)
    cells = [Cell.build(v, outlet=o) for v, o in CURVE_CELLS]
    distances = [10.0**k for k in range(-12, -2)]
    rows = error_curve(cells, distances, per_distance=args.per_distance)
    print(f"{sum(r['points'] for r in rows)} points, {len(cells)} cells; distance to a vertex in units of the "
          "cell's shortest face; relative error against the 60-digit reference")
    print("| distance | X max | X median | DX max | DX median | X max, composition alone |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['distance']:.0e} | {r['X_max']:.1e} | {r['X_median']:.1e} | {r['DX_max']:.1e} | "
              f"{r['DX_median']:.1e} | {r['X_max_plain']:.1e} |")
    if args.figure:
        from reports.figures import new_figure, save_png

        fig, (ax,) = new_figure(1, size=(6.4, 4.2))
        d = [r["distance"] for r in rows]
        for key, label, style in (("X_max_plain", "X, composition alone (max)", "o--"), ("X_max", "X (max)", "o-"),
                                  ("DX_max", "DX (max)", "s-"), ("X_median", "X (median)", "^:")):
            ax.loglog(d, [max(r[key], 1e-17) for r in rows], style, label=label)
        ax.set_xlabel("distance to the nearest vertex / shortest face")
        ax.set_ylabel("relative error vs 60-digit reference")
        ax.set_title(f"float field near cell vertices ({sum(r['points'] for r in rows)} points, {len(cells)} cells)")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=8)
        save_png(fig, args.figure)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
