r"""The outlet field near the exit vertices, without cancellation (log-polar disk coordinates).

Near an exit vertex :math:`v_k` the composition :math:`X = -D\varphi^T\nabla\gamma_d(\varphi)` of
:class:`potnav.cell.Cell` loses every digit: the two face lines through :math:`v_k` make
:math:`\tilde\beta = O(r^2)` at distance ``r``, so :math:`1 - |\varphi| = O(r^2)` is below the
resolution of :math:`|\varphi| \approx 1` once ``r`` is about :math:`10^{-8}` of the cell size, and
:math:`\nabla\gamma_d` (of size ``1/r``) is then evaluated at a point whose distance to the
boundary is lost.  At arena-merged cell 3, :math:`3\cdot10^{-9}` from the exit vertex, the float
field pointed at 51.2° where the true field points at 121.9°.

Here the same field is written in the coordinates that stay accurate there: the angle
:math:`\theta` of :math:`q - q_x` and :math:`u = -\log|\varphi| = \operatorname{log1p}(w)`,
:math:`w = \tilde\beta/|q - q_x|` (outside the centre blend, :math:`\rho_\varepsilon = |q-q_x|`).
With :math:`r = e^{-u}`, :math:`\delta_k = \alpha_k - \theta`,
:math:`D_k = (1-r)^2 + 4r\sin^2(\delta_k/2)` and
:math:`T_k = \operatorname{atan2}(r\sin\delta_k,\ (1-r) + 2r\sin^2(\delta_k/2))`:

.. math::

    \gamma = \frac{V_b(\alpha_1-\alpha_0)}{2\pi} + \frac{V_b}{\pi}(T_1 - T_0), \qquad
    \partial_u T = -\frac{r\sin\delta}{D}, \quad \partial_\delta T = \frac{r((1-r) - 2\sin^2(\delta/2))}{D},

    \partial_{uu} T = -\partial_{\delta\delta} T = \frac{r\sin\delta\,(1-r^2)}{D^2}, \qquad
    \partial_{u\delta} T = \frac{r\,(2(1+r^2)\sin^2(\delta/2) - (1-r)^2)}{D^2},

and :math:`X = -(\gamma_u\nabla u + \gamma_\theta\nabla\theta)`,
:math:`DX = -(\gamma_{uu}\nabla u\nabla u^T + \gamma_{u\theta}(\nabla u\nabla\theta^T +
\nabla\theta\nabla u^T) + \gamma_{\theta\theta}\nabla\theta\nabla\theta^T + \gamma_u\nabla^2u
+ \gamma_\theta\nabla^2\theta)`.  With :math:`m_i = n_i/d_i`, :math:`S = \sum_i m_i` and
:math:`t = (q-q_x)/|q-q_x|^2`: :math:`\nabla\log w = a = S - t`,
:math:`\nabla u = \frac{w}{1+w}a`,
:math:`\nabla^2 u = \frac{w}{1+w}\big(B - \frac{w}{1+w}aa^T\big)` with
:math:`B = aa^T + \nabla a = \sum_i m_i P_i^T - St^T - tS^T - (I - 3\hat r\hat r^T)/|q-q_x|^2`,
:math:`P_i = \sum_{j\ne i} m_j` (prefix plus suffix sums, so the :math:`1/d_i^2` terms that
cancel in :math:`aa^T + \nabla a` are never formed).  Every quantity is a sum of terms of one
sign or a difference of accurately known small numbers: the distances are measured from the
nearest vertex of each face line (``q - v`` is exact near ``v``), and :math:`\delta_k` is the
angle between :math:`v_k - q_x` and :math:`q - q_x` from the cross product with ``q - v_k``.

Notation
--------
===============  ==============================================================
symbol           meaning
===============  ==============================================================
``q``            cell point ``(..., 2)``; ``q_x`` the analytic centre
``d_i, n_i``     distance to face line ``i`` and its unit inward normal
``w``            :math:`\tilde\beta/|q - q_x|`; ``u = log1p(w)`` = :math:`-\log|\varphi|`
``theta``        polar angle of :math:`q - q_x`; ``delta_k`` = :math:`\alpha_k - \theta`
``alpha_k``      exit angles; ``v_k`` exit vertices (``alpha_1`` at the outlet's start)
``gamma``        pullback potential; ``X = -grad gamma``, ``DX = -Hess gamma``
===============  ==============================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.reprs import brief_repr

__all__ = ["ExitFrame"]


def _line_ends(v: np.ndarray, face_line: np.ndarray, n_lines: int) -> np.ndarray:
    """Return the vertices on each supporting line in index order, ``(L, w, 2)``, the last repeated to width ``w``.

    Examples
    --------
    >>> v = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    >>> _line_ends(v, np.array([0, 0, 1, 2]), 3)[:, :, 0].tolist()
    [[0.0, 1.0, 2.0], [2.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    """
    n = v.shape[0]
    faces = np.arange(n)
    on = np.zeros((n_lines, n), dtype=bool)  # on[l, k]: vertex k ends a face of line l
    on[face_line, faces] = True
    on[face_line, (faces + 1) % n] = True
    count = on.sum(axis=1)
    width = 1 + int(np.bincount(face_line, minlength=n_lines).max())
    first = np.argsort(~on, axis=1, kind="stable")[:, :width]  # the vertices of each line, in index order
    pick = np.minimum(np.arange(width)[None, :], count[:, None] - 1)  # repeat the last up to the width
    return v[np.take_along_axis(first, pick, axis=1)]


@dataclass(frozen=True, eq=False)
class ExitFrame:
    r"""The gradient field of an outlet cell near its exit vertices, evaluated without cancellation.

    Build with :meth:`from_diskmap`; :meth:`evaluate` works on component arrays (the hot path of
    :class:`potnav.cell.Cell`) and :meth:`near` selects the points it is used for.

    Attributes
    ----------
    center : numpy.ndarray, shape (2,)
        Analytic centre :math:`q_x`.
    normals : numpy.ndarray, shape (L, 2)
        Unit inward normals of the face lines.
    line_ends : numpy.ndarray, shape (L, m, 2)
        The cell vertices on each face line, padded by repetition (distances are measured from
        the nearest, so that ``q - v`` is exact near ``v``).
    log_scale : float
        :math:`\log g`, :math:`\tilde\beta = g\prod_i d_i/d_i(q_x)`.
    center_distances : numpy.ndarray, shape (L,)
        :math:`d_i(q_x)`.
    exit_vertices : numpy.ndarray, shape (2, 2)
        :math:`v_0, v_1` (angles :math:`\alpha_0, \alpha_1`).
    alpha : tuple of float
        Exit angles :math:`(\alpha_0, \alpha_1)`.
    V_b : float
        Inlet value.
    vertices : numpy.ndarray, shape (n, 2)
        The cell's vertices.
    radius : numpy.ndarray, shape (n,)
        Points within ``radius[j]`` of ``vertices[j]`` use this evaluation (:meth:`near`); it keeps
        them outside the centre blend.  Near the exit vertices it is what makes the field right;
        near the others, where ``X`` vanishes, it keeps ``X``'s relative error at round-off
        (the composition's grows like ``1e-16/r`` there).

    Examples
    --------
    The unit square 1e-10 from its exit vertex ``(1, 1)`` on the diagonal, where the float
    composition divides by zero: the field points at 135° (checked against
    :class:`verify.gain.mpfield.ReferenceField`), and ``gamma`` is ``V_b/2``.

    >>> from potnav.diskmap import DiskMap
    >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> ef = ExitFrame.from_diskmap(dm, V_b=1.0)
    >>> x = y = np.array([1.0 - 1e-10])
    >>> bool(ef.near(x, y)[0])
    True
    >>> g, X0, X1, _ = ef.evaluate(x, y, order=1)
    >>> round(float(np.degrees(np.arctan2(X1[0], X0[0]))), 6), round(float(g[0]), 6)
    (135.0, 0.5)
    """

    __repr__ = brief_repr

    center: np.ndarray
    normals: np.ndarray
    line_ends: np.ndarray
    log_scale: float
    center_distances: np.ndarray
    exit_vertices: np.ndarray
    alpha: tuple[float, float]
    V_b: float
    vertices: np.ndarray
    radius: np.ndarray

    @classmethod
    def from_diskmap(cls, dm, *, V_b: float, radius_frac: float = 0.05) -> ExitFrame:
        """Return the exit frame of an outlet cell's :class:`~potnav.diskmap.DiskMap`.

        Parameters
        ----------
        dm : DiskMap
            With an outlet.
        V_b : float
            Inlet value of the outlet potential.
        radius_frac : float, keyword-only
            Neighbourhood radius as a fraction of each vertex's distance to :math:`q_x` (capped so that
            it stays outside the centre blend).

        Returns
        -------
        ExitFrame
        """
        v = dm.vertices
        n = v.shape[0]
        ends = _line_ends(v, dm.face_line, len(dm.normals))
        reach = np.hypot(*(v - dm.center).T)
        arrays = {"normals": dm.normals, "line_ends": ends, "exit_vertices": v[[(dm.outlet + 1) % n, dm.outlet]],
                  "center_distances": dm.center_distances, "vertices": v,
                  "radius": np.minimum(radius_frac * reach, 0.5 * (reach - dm.epsilon))}
        for arr in arrays.values():
            arr.setflags(write=False)
        return cls(center=dm.center, alpha=dm.exit_angles, log_scale=float(np.mean(np.log(dm.center_distances))), V_b=float(V_b),
                   **arrays)

    def at_exit_vertex(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r"""Mask, shape ``(k,)``, of the points that are an exit vertex: the field's singularities.

        There :math:`\varphi(q) = E_k`, where the outlet potential's gradient is unbounded and its
        direction depends on the way in: no value of ``X`` or ``DX`` is right (:class:`potnav.cell.Cell`
        returns NaN there, without dividing by zero).

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            Coordinates of the points.

        Returns
        -------
        numpy.ndarray of bool, shape (k,)
            True at an exit vertex (exact float equality).

        Examples
        --------
        >>> from potnav.diskmap import DiskMap
        >>> ef = ExitFrame.from_diskmap(DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2), V_b=1.0)
        >>> ef.at_exit_vertex(np.array([1.0, 0.0, 0.5]), np.array([1.0, 1.0, 1.0])).tolist()
        [True, True, False]
        """
        out = np.zeros(np.shape(x), dtype=bool)
        for a, b in self.exit_vertices.tolist():
            out |= (x == a) & (y == b)
        return out

    def near(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Mask, shape ``(k,)``, of the points within :attr:`radius` of a vertex, in the closed cell.

        Points outside, and the vertices themselves (on two face lines), keep the composition.

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            The points' coordinates, map units.

        Returns
        -------
        mask : numpy.ndarray of bool, shape (k,)
            True within the radius of a vertex, in the closed cell and not on two face lines.
        """
        out = np.zeros(np.shape(x), dtype=bool)
        for (a, b), r in zip(self.vertices.tolist(), self.radius.tolist()):
            out |= np.hypot(x - a, y - b) < r
        if np.any(out):
            d = np.sort(self._distances(x[out], y[out]), axis=1)
            out[out] = (d[:, 0] >= 0.0) & (d[:, 1] > 0.0)  # in the closed cell, not on two lines (a vertex)
        return out

    def _distances(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``d_i`` from the nearer end vertex of each line, shape ``(k, L)``."""
        dx = x[:, None, None] - self.line_ends[None, :, :, 0]
        dy = y[:, None, None] - self.line_ends[None, :, :, 1]
        pick = (dx * dx + dy * dy).argmin(axis=2)[..., None]
        dx = np.take_along_axis(dx, pick, axis=2)[..., 0]
        dy = np.take_along_axis(dy, pick, axis=2)[..., 0]
        return self.normals[:, 0] * dx + self.normals[:, 1] * dy

    def _angles(self, x, y, rx, ry):
        r""":math:`\delta_0, \delta_1` from cross products with ``q - v_k``, each ``(k,)``."""
        out = []
        for vx, vy in self.exit_vertices.tolist():
            ex, ey = vx - self.center[0], vy - self.center[1]
            cross = ex * (y - vy) - ey * (x - vx)  # = e x (q - q_x), exact near v_k
            out.append(-np.arctan2(cross, ex * rx + ey * ry))
        return out

    def _angle_terms(self, u, w, deltas, order: int):
        """``gamma`` and its (u, theta) derivatives, each ``(k,)``."""
        r = np.exp(-u)
        one_minus_r = w / (1.0 + w)
        c = self.V_b / math.pi
        gamma = np.zeros_like(u)
        G = [np.zeros_like(u) for _ in range(5)]  # G_u, G_t, G_uu, G_ut, G_tt
        for sign, d in ((1.0, deltas[1]), (-1.0, deltas[0])):
            s2 = np.sin(0.5 * d) ** 2
            sd = np.sin(d)
            D = one_minus_r * one_minus_r + 4.0 * r * s2
            gamma = gamma + sign * c * np.arctan2(r * sd, one_minus_r + 2.0 * r * s2)
            if order >= 1:
                G[0] += sign * c * (-r * sd / D)
                G[1] -= sign * c * (0.5 * one_minus_r * (1.0 + r) / D)  # d_delta T + 1/2: no cancellation
            if order >= 2:
                D2 = D * D
                t_uu = r * sd * one_minus_r * (1.0 + r) / D2
                G[2] += sign * c * t_uu
                G[3] -= sign * c * (r * (2.0 * (1.0 + r * r) * s2 - one_minus_r * one_minus_r) / D2)
                G[4] -= sign * c * t_uu
        return gamma, G

    def evaluate(self, x: np.ndarray, y: np.ndarray, *, order: int = 2):
        r"""Potential, gradient field and its Jacobian at points outside the centre blend.

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            Point coordinates (inside the cell, :math:`|q - q_x| \ge \varepsilon`).
        order : {0, 1, 2}
            Highest derivative of :math:`\gamma`.

        Returns
        -------
        gamma : numpy.ndarray, shape (k,)
        X0, X1 : numpy.ndarray, shape (k,), or None (order 0)
        J : tuple of 4 numpy.ndarray ``(d00, d01, d10, d11)``, or None (order < 2)
        """
        rx, ry = x - self.center[0], y - self.center[1]
        n2 = rx * rx + ry * ry
        d = self._distances(x, y)
        with np.errstate(divide="ignore"):
            ell = np.log(d / self.center_distances)  # -inf on a face line
        base = self.log_scale - 0.5 * np.log(n2)
        w = np.exp(base + np.sum(ell, axis=1))
        u = np.log1p(w)
        gamma, G = self._angle_terms(u, w, self._angles(x, y, rx, ry), order)
        gamma = gamma + self.V_b * (self.alpha[1] - self.alpha[0]) / (2.0 * math.pi)
        if order == 0:
            return gamma, None, None, None
        # On a face line (d_k = 0, w = 0) grad u is the finite limit w n_k/d_k = c: no 0 * inf.
        k = np.argmin(d, axis=1)
        on = np.take_along_axis(d, k[:, None], axis=1)[:, 0] == 0.0
        rows = np.flatnonzero(on)
        m = self.normals[None] / np.where(d == 0.0, np.inf, d)[..., None]  # (k, L, 2); 0 for the face line
        S = m.sum(axis=1)
        ell[rows, k[rows]] = 0.0
        c = (np.exp(base + np.sum(ell, axis=1)) / self.center_distances[k])[:, None] * self.normals[k]
        tx, ty = rx / n2, ry / n2
        ax, ay = S[:, 0] - tx, S[:, 1] - ty
        f = w / (1.0 + w)
        ux, uy = np.where(on, c[:, 0], f * ax), np.where(on, c[:, 1], f * ay)
        thx, thy = -ry / n2, rx / n2  # grad theta
        X0 = -(G[0] * ux + G[1] * thx)
        X1 = -(G[0] * uy + G[1] * thy)
        if order == 1:
            return gamma, X0, X1, None
        zero = np.zeros_like(m[:, :1])
        P = np.concatenate([zero, np.cumsum(m[:, :-1], axis=1)], axis=1)  # exclusive prefix sums (no
        P = P + np.concatenate([np.cumsum(m[:, :0:-1], axis=1)[:, ::-1], zero], axis=1)  # subtraction of m_i)
        M = np.einsum("kia,kib->kab", m, P)
        inv = 1.0 / n2
        rxx, rxy, ryy = rx * rx * inv, rx * ry * inv, ry * ry * inv
        Bxx = M[:, 0, 0] - 2.0 * S[:, 0] * tx - (1.0 - 3.0 * rxx) * inv
        Bxy = M[:, 0, 1] - S[:, 0] * ty - tx * S[:, 1] + 3.0 * rxy * inv
        Byy = M[:, 1, 1] - 2.0 * S[:, 1] * ty - (1.0 - 3.0 * ryy) * inv
        uxx = np.where(on, 2.0 * ux * ax - ux * ux, f * (Bxx - f * ax * ax))  # face: c a^T + a c^T - c c^T
        uxy = np.where(on, ux * ay + ax * uy - ux * uy, f * (Bxy - f * ax * ay))
        uyy = np.where(on, 2.0 * uy * ay - uy * uy, f * (Byy - f * ay * ay))
        i2 = inv * inv
        txx, txy, tyy = 2.0 * rx * ry * i2, (ry * ry - rx * rx) * i2, -2.0 * rx * ry * i2
        Gu, Gt, Guu, Gut, Gtt = G
        d00 = -(Guu * ux * ux + 2.0 * Gut * ux * thx + Gtt * thx * thx + Gu * uxx + Gt * txx)
        d01 = -(Guu * ux * uy + Gut * (ux * thy + thx * uy) + Gtt * thx * thy + Gu * uxy + Gt * txy)
        d11 = -(Guu * uy * uy + 2.0 * Gut * uy * thy + Gtt * thy * thy + Gu * uyy + Gt * tyy)
        return gamma, X0, X1, (d00, d01, d01, d11)
