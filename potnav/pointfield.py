r"""One point at a time: a cell's field and Jacobian in plain floats (the controller's hot path).

:class:`potnav.cell.Cell` evaluates on arrays; for a single point its numpy overhead is most
of the cost (hundreds of µs).  :class:`PointField` holds a cell's constants as Python floats
and runs the same operations, in the same order, on one point: :math:`\varphi` and its first
two derivatives (:mod:`potnav.diskmap`, renormalised every ``_RENORM_EVERY`` factors as
there), the disk potential (:meth:`potnav.potential.OutletPotential.point_derivatives`,
:meth:`potnav.potential.GoalPotential.point_derivatives`), the exit-vertex frame
(:mod:`potnav.exitframe`) and the ``unit``/``speed`` scaling.  The only arithmetic that
differs is that of the transcendental functions (``math`` against numpy's, within an ulp)
and the order of a few sums, so the two paths agree to round-off (tested to ``1e-12``
relative, ``tests/test_pointfield.py``).

Notation
--------
=============  ==============================================================
``x, y``       the point's coordinates (floats)
``X, DX``      field ``(X0, X1)`` and Jacobian ``(d00, d01, d10, d11)``,
               ``d_ia`` :math:`= \partial_a X_i`
``m_i``        :math:`n_i / d_i(q_x)`, the boundary product's factors
``g``          :math:`\beta(q_x)^{1/L}` (:mod:`potnav.diskmap`)
``w``          :math:`w = \rho_\varepsilon + \tilde\beta`
``S``          goal shaping :math:`D^2/(D^2 + a)`
=============  ==============================================================
"""

from __future__ import annotations

import math

import numpy as np

from potnav.cell import FIELD_KINDS
from potnav.errors import InputError

__all__ = ["PointField"]

_RENORM_EVERY = 16  # as potnav.diskmap._RENORM_EVERY (tested equal)
_NAN6 = (math.nan,) * 6


def _log(r: float) -> float:
    """``np.log`` of a non-negative float without the exception: ``-inf`` at 0."""
    return math.log(r) if r > 0.0 else (-math.inf if r == 0.0 else math.nan)


def _renormalise(parts: list) -> tuple[list, int]:
    """Divide ``parts`` by a common power of two (exact), as ``potnav.diskmap._renormalise``."""
    if any(p != p for p in parts):
        return parts, 0
    big = max(abs(p) for p in parts)
    if big == math.inf:
        return parts, 0
    e = math.frexp(big)[1]
    return [math.ldexp(p, -e) for p in parts], e


def _pair_sums(m: list) -> tuple:
    r"""``M = sum_i m_i P_i^T`` entries ``(xx, xy, yy)``, :math:`P_i = \sum_{j\ne i} m_j` as prefix plus suffix sums."""
    L = len(m)
    pre = [(0.0, 0.0)] * L
    suf = [(0.0, 0.0)] * L
    a0 = a1 = b0 = b1 = 0.0
    for i in range(1, L):
        a0 += m[i - 1][0]
        a1 += m[i - 1][1]
        pre[i] = (a0, a1)
        b0 += m[L - i][0]
        b1 += m[L - i][1]
        suf[L - 1 - i] = (b0, b1)
    Mxx = Mxy = Myy = 0.0
    for (m0, m1), (p0, p1), (s0, s1) in zip(m, pre, suf):
        P0, P1 = p0 + s0, p1 + s1
        Mxx += m0 * P0
        Mxy += m0 * P1
        Myy += m1 * P1
    return Mxx, Mxy, Myy


class PointField:
    """A cell's field and exact Jacobian at one point, in plain floats.

    Parameters
    ----------
    cell : Cell

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> pf = PointField(cell)
    >>> X0, X1, *DX = pf.field_and_jacobian(0.3, 0.4, "unit")
    >>> X, J = cell.field_and_jacobian([0.3, 0.4])
    >>> bool(np.allclose([X0, X1], X, rtol=1e-14, atol=0) and np.allclose(DX, J.ravel(), rtol=1e-13, atol=1e-15))
    True
    """

    def __init__(self, cell) -> None:
        dm = cell.diskmap
        self.cell = cell
        self._c = tuple(dm.center.tolist())
        self._rot = tuple(dm.rotation.ravel().tolist())
        self._m = (dm.normals / dm.center_distances[:, None]).tolist()
        self._g = math.exp(float(np.mean(np.log(dm.center_distances))))
        self._eps = float(dm.epsilon)
        pot = cell.disk_potential
        self._pot = getattr(pot, "point_derivatives", None) or (
            lambda px, py: tuple(float(d[0]) for d in pot.derivatives(np.array([px]), np.array([py]), order=2)))
        self._goal = None if cell.goal is None else (*cell.goal.tolist(), float(cell.goal_a))
        ef = cell.exit_frame
        self._ef = None
        if ef is not None:
            self._ef = {
                "normals": ef.normals.tolist(), "ends": ef.line_ends.tolist(), "cd": ef.center_distances.tolist(),
                "log_scale": float(ef.log_scale), "exits": [tuple(v) for v in ef.exit_vertices.tolist()],
                "alpha": tuple(ef.alpha), "c": ef.V_b / math.pi,
                "near": list(zip(ef.vertices.tolist(), ef.radius.tolist())),
            }

    # ---------------------------------------------------------------- phi
    def _product(self, rx: float, ry: float):
        r""":math:`\tilde\beta` with its gradient and Hessian, ``(f, gx, gy, hxx, hxy, hyy)``."""
        m = self._m
        g = self._g
        mx, my = m[0]
        f = g * (1.0 + mx * rx + my * ry)
        gx, gy = g * mx, g * my
        hxx = hxy = hyy = 0.0
        exponent = None
        for k in range(1, len(m)):
            mx, my = m[k]
            d = 1.0 + mx * rx + my * ry
            hxx = hxx * d + (2.0 * mx) * gx
            hxy = hxy * d + my * gx + mx * gy
            hyy = hyy * d + (2.0 * my) * gy
            gx = gx * d + mx * f
            gy = gy * d + my * f
            f = f * d
            if k % _RENORM_EVERY == 0:
                (f, gx, gy, hxx, hxy, hyy), e = _renormalise([f, gx, gy, hxx, hxy, hyy])
                exponent = e if exponent is None else exponent + e
        if exponent is not None:
            return tuple(math.ldexp(p, exponent) for p in (f, gx, gy, hxx, hxy, hyy))
        return f, gx, gy, hxx, hxy, hyy

    def _map(self, x: float, y: float):
        r""":math:`\varphi`, :math:`D\varphi` and :math:`D^2\varphi` at one point (``DiskMap.components``, order 2)."""
        rx = x - self._c[0]
        ry = y - self._c[1]
        r00, r01, r10, r11 = self._rot
        sx = r00 * rx + r01 * ry
        sy = r10 * rx + r11 * ry
        f, gx, gy, hxx, hxy, hyy = self._product(rx, ry)
        u = rx * rx + ry * ry
        e = self._eps
        t = math.sqrt(u)
        if t < e:
            rho = u * (3.0 / (4.0 * e) - u / (8.0 * e**3)) + 3.0 * e / 8.0
            a = 3.0 / (2.0 * e) - u / (2.0 * e**3)
            b = -1.0 / e**3
        else:
            rho = t
            inv_t = 1.0 / t
            a = inv_t
            b = -(inv_t * inv_t * inv_t)
        inv_w = 1.0 / (f + rho)
        p0 = sx * inv_w
        p1 = sy * inv_w
        wx = a * rx + gx
        wy = a * ry + gy
        jac = ((r00 - p0 * wx) * inv_w, (r01 - p0 * wy) * inv_w, (r10 - p1 * wx) * inv_w, (r11 - p1 * wy) * inv_w)
        brx = b * rx
        wxx = a + brx * rx + hxx
        wxy = brx * ry + hxy
        wyy = a + b * ry * ry + hyy
        hess = []
        for pk, jx, jy in ((p0, jac[0], jac[1]), (p1, jac[2], jac[3])):
            hess += [-(2.0 * jx * wx + pk * wxx) * inv_w, -(jy * wx + jx * wy + pk * wxy) * inv_w,
                     -(2.0 * jy * wy + pk * wyy) * inv_w]
        return p0, p1, jac, hess

    def _composition(self, x: float, y: float):
        r"""Gradient field and Jacobian by :math:`-D\varphi^T\nabla\gamma_d` (``Cell._composition``)."""
        p0, p1, (j00, j01, j10, j11), (h0_00, h0_01, h0_11, h1_00, h1_01, h1_11) = self._map(x, y)
        gx, gy, hxx, hxy, hyy = self._pot(p0, p1)
        a00 = hxx * j00 + hxy * j10
        a01 = hxx * j01 + hxy * j11
        a10 = hxy * j00 + hyy * j10
        a11 = hxy * j01 + hyy * j11
        d01 = -(j00 * a01 + j10 * a11 + gx * h0_01 + gy * h1_01)
        return (-(j00 * gx + j10 * gy), -(j01 * gx + j11 * gy),
                -(j00 * a00 + j10 * a10 + gx * h0_00 + gy * h1_00), d01, d01,
                -(j01 * a01 + j11 * a11 + gx * h0_11 + gy * h1_11))

    # ---------------------------------------------------------- exit frame
    def _line_distances(self, x: float, y: float) -> list:
        """``d_i`` from the nearer end vertex of each face line (``ExitFrame._distances``)."""
        out = []
        for (nx, ny), ends in zip(self._ef["normals"], self._ef["ends"]):
            best = math.inf
            bx = by = 0.0
            for vx, vy in ends:
                dx, dy = x - vx, y - vy
                s = dx * dx + dy * dy
                if s < best:
                    best, bx, by = s, dx, dy
            out.append(nx * bx + ny * by)
        return out

    def _near(self, x: float, y: float):
        """Return the face-line distances if the exit frame is used at ``(x, y)`` (``ExitFrame.near``), else ``None``."""
        if not any(math.hypot(x - a, y - b) < r for (a, b), r in self._ef["near"]):
            return None
        d = self._line_distances(x, y)
        s = sorted(d)
        return d if s[0] >= 0.0 and s[1] > 0.0 else None

    def _angle_terms(self, u: float, w: float, x: float, y: float, rx: float, ry: float) -> tuple:
        """``(G_u, G_t, G_uu, G_ut, G_tt)`` (``ExitFrame._angles`` and ``_angle_terms``, order 2)."""
        ef = self._ef
        cx, cy = self._c
        deltas = []
        for vx, vy in ef["exits"]:
            ex, ey = vx - cx, vy - cy
            deltas.append(-math.atan2(ex * (y - vy) - ey * (x - vx), ex * rx + ey * ry))
        r = math.exp(-u)
        omr = w / (1.0 + w)
        c = ef["c"]
        Gu = Gt = Guu = Gut = Gtt = 0.0
        for sign, d in ((1.0, deltas[1]), (-1.0, deltas[0])):
            s2 = math.sin(0.5 * d) ** 2
            sd = math.sin(d)
            D = omr * omr + 4.0 * r * s2
            sc = sign * c
            Gu += sc * (-r * sd / D)
            Gt -= sc * (0.5 * omr * (1.0 + r) / D)
            D2 = D * D
            t_uu = r * sd * omr * (1.0 + r) / D2
            Guu += sc * t_uu
            Gut -= sc * (r * (2.0 * (1.0 + r * r) * s2 - omr * omr) / D2)
            Gtt -= sc * t_uu
        return Gu, Gt, Guu, Gut, Gtt

    def _exit_frame(self, x: float, y: float, d: list):
        """Gradient field and Jacobian near a vertex (``ExitFrame.evaluate``, order 2)."""
        ef = self._ef
        rx, ry = x - self._c[0], y - self._c[1]
        n2 = rx * rx + ry * ry
        ell = [_log(di / ci) for di, ci in zip(d, ef["cd"])]
        base = ef["log_scale"] - 0.5 * math.log(n2)
        w = math.exp(base + sum(ell))
        Gu, Gt, Guu, Gut, Gtt = self._angle_terms(math.log1p(w), w, x, y, rx, ry)
        k = min(range(len(d)), key=d.__getitem__)
        on = d[k] == 0.0
        m = [(nx / di, ny / di) if di != 0.0 else (nx * 0.0, ny * 0.0) for (nx, ny), di in zip(ef["normals"], d)]
        S0 = sum(p[0] for p in m)
        S1 = sum(p[1] for p in m)
        tx, ty = rx / n2, ry / n2
        ax, ay = S0 - tx, S1 - ty
        f = w / (1.0 + w)
        if on:
            ell[k] = 0.0
            cn = math.exp(base + sum(ell)) / ef["cd"][k]
            ux, uy = cn * ef["normals"][k][0], cn * ef["normals"][k][1]
        else:
            ux, uy = f * ax, f * ay
        thx, thy = -ry / n2, rx / n2
        X0 = -(Gu * ux + Gt * thx)
        X1 = -(Gu * uy + Gt * thy)
        Mxx, Mxy, Myy = _pair_sums(m)
        inv = 1.0 / n2
        rxx, rxy, ryy = rx * rx * inv, rx * ry * inv, ry * ry * inv
        Bxx = Mxx - 2.0 * S0 * tx - (1.0 - 3.0 * rxx) * inv
        Bxy = Mxy - S0 * ty - tx * S1 + 3.0 * rxy * inv
        Byy = Myy - 2.0 * S1 * ty - (1.0 - 3.0 * ryy) * inv
        if on:
            uxx, uxy, uyy = 2.0 * ux * ax - ux * ux, ux * ay + ax * uy - ux * uy, 2.0 * uy * ay - uy * uy
        else:
            uxx, uxy, uyy = f * (Bxx - f * ax * ax), f * (Bxy - f * ax * ay), f * (Byy - f * ay * ay)
        i2 = inv * inv
        txx, txy, tyy = 2.0 * rx * ry * i2, (ry * ry - rx * rx) * i2, -2.0 * rx * ry * i2
        d00 = -(Guu * ux * ux + 2.0 * Gut * ux * thx + Gtt * thx * thx + Gu * uxx + Gt * txx)
        d01 = -(Guu * ux * uy + Gut * (ux * thy + thx * uy) + Gtt * thx * thy + Gu * uxy + Gt * txy)
        d11 = -(Guu * uy * uy + 2.0 * Gut * uy * thy + Gtt * thy * thy + Gu * uyy + Gt * tyy)
        return X0, X1, d00, d01, d01, d11

    # -------------------------------------------------------------- public
    def gradient_field(self, x: float, y: float) -> tuple:
        """Return the gradient field and its Jacobian, ``(X0, X1, d00, d01, d10, d11)`` (NaN at an exit vertex).

        Parameters
        ----------
        x, y : float
            A finite point.
        """
        if self._ef is None:
            return self._composition(x, y)
        if (x, y) in self._ef["exits"]:
            return _NAN6
        d = self._near(x, y)
        return self._composition(x, y) if d is None else self._exit_frame(x, y, d)

    def field_and_jacobian(self, x: float, y: float, kind: str) -> tuple:
        """``(X0, X1, d00, d01, d10, d11)`` of ``cell.field_and_jacobian([x, y], kind=kind)``, in floats.

        Where plain float arithmetic would raise (a division by zero, an overflow: points far
        outside the cell), the cell's own evaluation gives the value (``inf``/``NaN``, as numpy).

        Parameters
        ----------
        x, y : float
            A finite point.
        kind : {"gradient", "unit", "speed"}
        """
        if kind not in FIELD_KINDS:
            raise InputError(f"kind must be one of {FIELD_KINDS}, got {kind!r}")
        try:
            return self._field(x, y, kind)
        except (ArithmeticError, ValueError):
            with np.errstate(all="ignore"):
                X, DX = self.cell.field_and_jacobian(np.array([x, y]), kind=kind)
            return (*X.tolist(), *DX.ravel().tolist())

    def _field(self, x: float, y: float, kind: str) -> tuple:
        X0, X1, d00, d01, d10, d11 = self.gradient_field(x, y)
        if kind == "gradient":
            return X0, X1, d00, d01, d10, d11
        if kind == "speed":
            v, gv = self.cell.speed_profile.evaluate(np.array([[x, y]]))
            m, mx, my = float(v[0]), float(gv[0, 0]), float(gv[0, 1])
        else:
            m, mx, my = 1.0, 0.0, 0.0
        if self._goal is not None:
            gx, gy, a = self._goal
            dx = x - gx
            dy = y - gy
            d2 = dx * dx + dy * dy
            inv = 1.0 / (d2 + a)
            S, k = d2 * inv, 2.0 * a * inv * inv
            m, mx, my = m * S, mx * S + m * k * dx, my * S + m * k * dy
        n2 = X0 * X0 + X1 * X1
        inv = 1.0 / math.sqrt(n2) if n2 > 0 else 0.0
        u0 = X0 * inv
        u1 = X1 * inv
        c0 = u0 * d00 + u1 * d10
        c1 = u0 * d01 + u1 * d11
        mi = m * inv
        return (m * u0, m * u1, u0 * mx + mi * (d00 - u0 * c0), u0 * my + mi * (d01 - u0 * c1),
                u1 * mx + mi * (d10 - u1 * c0), u1 * my + mi * (d11 - u1 * c1))
