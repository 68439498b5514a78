r"""Outward-rounded enclosures of a cell's field X, its Jacobian DX and gamma over interval boxes.

The interval twins of the float pipeline of :mod:`potnav.diskmap`, :mod:`potnav.potential` and
:mod:`potnav.cell`, operation by operation, on :class:`verify.interval.arithmetic.Interval` and
:class:`~verify.interval.arithmetic.GradInterval`.

Notation as in :mod:`verify.interval.arithmetic`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.errors import InputError
from verify.interval.arithmetic import Interval
from verify.interval.gradient import GradInterval, box_offsets, mean_value, mean_value_offsets, select_branches
from verify.interval.multiplier import multiplier_pipeline, no_tape, scaled_unit, speed_pipeline

__all__ = ["enclose", "field_enclosure", "field_pipeline", "field_pipeline_pair", "field_pipeline_seeded", "FieldEnclosure",
           "multiplier_pipeline", "scaled_unit", "speed_pipeline"]


@dataclass(frozen=True)
class FieldEnclosure:
    r"""Enclosures of ``X`` and ``DX`` over boxes.

    Attributes
    ----------
    X : tuple of 2 Interval
        ``X[i]`` encloses :math:`X_i`.
    DX : tuple of 2 tuples of 2 Interval
        ``DX[i][a]`` encloses :math:`\partial X_i/\partial q_a`.
    """

    X: tuple
    DX: tuple


def _blend(u, e: float):
    r"""Enclosures of ``(rho, a, b)`` of the centre blend over ``u = t**2`` (both branches).

    ``u`` is an :class:`Interval` or a :class:`GradInterval`.  The inner branch (``t < e``)
    is evaluated on ``u`` intersected with ``[0, e**2]``, the outer one on ``u`` intersected
    with ``[e**2, inf)``; a box meeting both takes the hull (value and derivative).
    """
    uv = u.v if isinstance(u, GradInterval) else u
    E = Interval.point(e)
    e2 = E.square()
    e3 = e2 * E
    inner = uv.lo < e2.hi
    outer = uv.hi >= e2.lo
    ui = u.intersect(Interval(np.zeros_like(uv.lo), np.full_like(uv.lo, e2.hi)))
    c34 = 3.0 / (4.0 * E)
    c18 = 1.0 / (8.0 * e3)
    rho_i = ui * (c34 - ui * c18) + (3.0 / 8.0) * E
    a_i = 3.0 / (2.0 * E) - ui * (1.0 / (2.0 * e3))
    b_i = ui * 0.0 - (1.0 / e3)
    uo = u.intersect(Interval(np.full_like(uv.lo, e2.lo), np.full_like(uv.lo, np.inf)))
    t = uo.sqrt()
    a_o = t.recip()
    rho_o, b_o = t, -(a_o.cube())
    return tuple(select_branches(inner, outer, vi, vo) for vi, vo in ((rho_i, rho_o), (a_i, a_o), (b_i, b_o)))


class _Tape:
    r"""Checkpoints shared by a midpoint run and a box run of :func:`field_pipeline`.

    The midpoint run (plain intervals) records each checkpoint value; the box run
    (:class:`GradInterval`) replaces each checkpoint's value by its mean-value enclosure
    (midpoint value plus gradient enclosure times the box offset) intersected with the
    direct enclosure.  Both are valid enclosures of the same intermediate quantity over
    the box, so their intersection is too; the derivative enclosures are unchanged.  This
    stops dependency blow-up from compounding through the pipeline.
    """

    def __init__(self):
        self.values = []
        self.box = None
        self.index = 0

    def __call__(self, v):
        if self.box is None:
            self.values.append(v)
            return v
        mid = self.values[self.index]
        self.index += 1
        if not isinstance(v, GradInterval):
            return v
        return v.with_value(mean_value_offsets(mid, v, self.box))




def field_pipeline_pair(cell, x: Interval, y: Interval, xm, ym, *, kind: str = "gradient", factored: bool = False):
    r"""Run :func:`field_pipeline` at the points ``(xm, ym)`` and, tightened, over the boxes.

    Parameters
    ----------
    cell : potnav.cell.Cell
    x, y : Interval, shape (k,)
        Boxes.
    xm, ym : numpy.ndarray, shape (k,)
        Points inside the boxes.
    kind : {"gradient", "unit", "speed"}
    factored : bool, keyword-only
        Return the gradient field and the multiplier separately (see :func:`field_pipeline`).

    Returns
    -------
    box : tuple
        ``(X, DX)`` (``(X, DX, mult)`` if ``factored``) as :class:`GradInterval` over the boxes.
    mid : tuple
        The same as :class:`Interval` at the points.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> x, y = Interval.of([0.4], [0.41]), Interval.of([0.3], [0.31])
    >>> box, mid = field_pipeline_pair(cell, x, y, np.array([0.405]), np.array([0.305]))
    >>> bool(box[0][0].v.contains(cell.field([0.401, 0.309], kind="gradient")[0])[0])
    True
    """
    return field_pipeline_seeded(cell, GradInterval.variable(x, 0), GradInterval.variable(y, 1), Interval.point(xm),
                                 Interval.point(ym), (x, y, xm, ym), kind=kind, factored=factored)


def field_pipeline_seeded(cell, xs: GradInterval, ys: GradInterval, x_mid: Interval, y_mid: Interval, coords, *,
                          kind: str = "gradient", factored: bool = False):
    r"""As :func:`field_pipeline_pair` in any box coordinates ``(u, w)`` (e.g. polar around a vertex).

    Parameters
    ----------
    cell : potnav.cell.Cell
    xs, ys : GradInterval, shape (k,)
        Enclosures of ``x(u, w)``, ``y(u, w)`` and of their derivatives in ``(u, w)`` over the boxes.
    x_mid, y_mid : Interval, shape (k,)
        Enclosures of ``x``, ``y`` at the points ``(u_m, w_m)``.
    coords : tuple
        ``(U, W, u_m, w_m)``: the coordinate boxes (Interval) and points (arrays), for the
        mean-value re-enclosure of every intermediate quantity.
    kind, factored : keyword-only
        As :func:`field_pipeline`.

    Returns
    -------
    box, mid : tuple
        As :func:`field_pipeline_pair`; derivatives are in ``(u, w)``.
    """
    tape = _Tape()
    run = dict(kind=kind, factored=factored, _tape=tape)
    mid = field_pipeline(cell, x_mid, y_mid, **run)
    tape.box = box_offsets(*coords)
    box = field_pipeline(cell, xs, ys, **run)
    return box, mid


def _map_pipeline(dm, x, y, T):
    r""":math:`\varphi`, :math:`D\varphi` and the Hessians of :math:`\varphi_k` (``DiskMap.components``, order 2)."""
    rx = x - float(dm.center[0])
    ry = y - float(dm.center[1])
    (r00, r01), (r10, r11) = dm.rotation.tolist()
    sx = rx * r00 + ry * r01
    sy = rx * r10 + ry * r11
    m = dm.normals / dm.center_distances[:, None]
    g = math.exp(float(np.mean(np.log(dm.center_distances))))
    f = (rx * float(m[0, 0]) + ry * float(m[0, 1]) + 1.0) * g
    zero = x * 0.0
    gx = zero + g * float(m[0, 0])
    gy = zero + g * float(m[0, 1])
    hxx = hxy = hyy = zero
    for mx, my in m[1:].tolist():
        d = rx * mx + ry * my + 1.0
        hxx = hxx * d + gx * (2.0 * mx)
        hxy = hxy * d + gx * my + gy * mx
        hyy = hyy * d + gy * (2.0 * my)
        gx = gx * d + f * mx
        gy = gy * d + f * my
        f = f * d
        f, gx, gy, hxx, hxy, hyy = (T(v) for v in (f, gx, gy, hxx, hxy, hyy))
    u = rx.square() + ry.square()
    rho, a, b = (T(v) for v in _blend(T(u), dm.epsilon))
    inv_w = T((f + rho).recip())
    p0 = T(sx * inv_w)
    p1 = T(sy * inv_w)
    wx = a * rx + gx
    wy = a * ry + gy
    j00 = (r00 - p0 * wx) * inv_w
    j01 = (r01 - p0 * wy) * inv_w
    j10 = (r10 - p1 * wx) * inv_w
    j11 = (r11 - p1 * wy) * inv_w
    j00, j01, j10, j11 = (T(v) for v in (j00, j01, j10, j11))
    brx = b * rx
    wxx = a + brx * rx + hxx
    wxy = brx * ry + hxy
    wyy = a + b * ry.square() + hyy
    wx, wy, wxx, wxy, wyy = (T(v) for v in (wx, wy, wxx, wxy, wyy))
    hess = []
    for pk, jx, jy in ((p0, j00, j01), (p1, j10, j11)):
        hess.append(
            (
                T(-((jx * wx * 2.0 + pk * wxx) * inv_w)),
                T(-((jy * wx + jx * wy + pk * wxy) * inv_w)),
                T(-((jy * wy * 2.0 + pk * wyy) * inv_w)),
            )
        )
    return (p0, p1), (j00, j01, j10, j11), hess


def _outlet_derivatives(pot, p0, p1, T):
    """``(g_x, g_y, h_xx, h_xy)`` of :meth:`potnav.potential.OutletPotential.derivatives` (``h_yy = -h_xx``)."""
    kk = pot.V_b / math.pi
    inv = []
    for alpha in (pot.alpha0, pot.alpha1):
        zx = math.cos(alpha) - p0
        zy = math.sin(alpha) - p1
        mm = T((zx.square() + zy.square()).recip())
        inv.append((T(zx * mm), T(-(zy * mm))))
    (re0, im0), (re1, im1) = inv
    ggx = (im0 - im1) * kk
    ggy = (re0 - re1) * kk
    sq_re = (re0 - im0) * (re0 + im0) - (re1 - im1) * (re1 + im1)
    sq_im = (re0 * im0 - re1 * im1) * 2.0
    Hxx, Hxy, ggx, ggy = T(sq_im * kk), T(sq_re * kk), T(ggx), T(ggy)
    return ggx, ggy, Hxx, Hxy, -Hxx


def _cmul(a, b):
    """Complex product of ``(re, im)`` pairs of interval values."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def _goal_derivatives(pot, p0, p1, T):
    r"""``(g_x, g_y, h_xx, h_xy, h_yy)`` of :meth:`potnav.potential.GoalPotential.derivatives`.

    :math:`M = (p - c)/(1 - \bar cp)`, :math:`M' = (1-|c|^2)/(1-\bar cp)^2`, gradient
    :math:`M\overline{M'}`, Hessian from :math:`|M'|^2` and :math:`\bar M\,2\bar c M'/(1-\bar cp)`,
    with ``c`` the stored float pair and :math:`1 - |c|^2` enclosed from it.
    """
    cr, ci = (float(v) for v in pot.c)
    k = 1.0 - (Interval.point(cr).square() + Interval.point(ci).square())
    den = (1.0 - (p0 * cr + p1 * ci), -(p1 * cr - p0 * ci))  # 1 - conj(c) p
    mag = T((den[0].square() + den[1].square()).recip())
    inv = (T(den[0] * mag), T(-(den[1] * mag)))  # 1 / (1 - conj(c) p)
    M = tuple(T(v) for v in _cmul((p0 - cr, p1 - ci), inv))
    inv2 = _cmul(inv, inv)
    dM = (T(inv2[0] * k), T(inv2[1] * k))
    gx, gy = _cmul(M, (dM[0], -dM[1]))  # M conj(M')
    B = _cmul(_cmul((M[0], -M[1]), dM), inv)  # conj(M) M' / (1 - conj(c) p), times 2 conj(c) below
    Br, Bi = _cmul(B, (2.0 * cr, -2.0 * ci))
    A = dM[0].square() + dM[1].square()
    A, Br, Bi, gx, gy = (T(v) for v in (A, Br, Bi, gx, gy))
    return gx, gy, A + Br, -Bi, A - Br


@np.errstate(over="ignore", divide="ignore", invalid="ignore")
def field_pipeline(cell, x, y, *, kind: str = "gradient", factored: bool = False, _tape=None):
    r"""Return the closed-form field of a cell (outlet or goal) on a generic interval type.

    Mirrors :meth:`potnav.diskmap.DiskMap.components`,
    :meth:`potnav.potential.OutletPotential.derivatives` /
    :meth:`potnav.potential.GoalPotential.derivatives` and ``Cell._kernel`` operation by
    operation (up to exact rewritings such as :math:`S = 1 - a/(D^2 + a)`).

    Parameters
    ----------
    cell : potnav.cell.Cell
    x, y : Interval or GradInterval, shape (k,)
        Box coordinates (``GradInterval.variable(box, 0 / 1)`` to get derivatives).
    kind : {"gradient", "unit", "speed"}
    factored : bool, keyword-only
        Return ``(X, DX, mult)``: the *gradient* field and the multiplier of
        :func:`multiplier_pipeline` (``None`` for ``"gradient"``), instead of the field of ``kind``.

    Returns
    -------
    X : tuple of 2
    DX : tuple of 2 tuples of 2
        Same type as ``x``.

    Raises
    ------
    InputError
        Unsupported kind, or a speed profile without interval version.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> X, DX = field_pipeline(cell, Interval.point([0.3]), Interval.point([0.4]))
    >>> bool(X[1].contains(cell.field([0.3, 0.4], kind="gradient")[1], slack=1e-12)[0])
    True
    >>> goal = Cell.build([[0, 0], [2, 0], [2, 1], [0, 1]], goal=[1.5, 0.5])
    >>> X, DX = field_pipeline(goal, Interval.point([0.3]), Interval.point([0.4]), kind="unit")
    >>> bool(X[0].contains(goal.field([0.3, 0.4], kind="unit")[0], slack=1e-12)[0])
    True
    """
    T = _tape if _tape is not None else no_tape
    if kind not in ("gradient", "unit", "speed"):
        raise InputError(f"kind must be 'gradient', 'unit' or 'speed', got {kind!r}")
    (p0, p1), (j00, j01, j10, j11), ((h0_00, h0_01, h0_11), (h1_00, h1_01, h1_11)) = _map_pipeline(
        cell.diskmap, x, y, T)
    derivs = _goal_derivatives if cell.is_goal else _outlet_derivatives
    ggx, ggy, Hxx, Hxy, Hyy = derivs(cell.disk_potential, p0, p1, T)
    X0 = -(j00 * ggx + j10 * ggy)
    X1 = -(j01 * ggx + j11 * ggy)
    a00 = Hxx * j00 + Hxy * j10
    a01 = Hxx * j01 + Hxy * j11
    a10 = Hxy * j00 + Hyy * j10
    a11 = Hxy * j01 + Hyy * j11
    a00, a01, a10, a11 = (T(v) for v in (a00, a01, a10, a11))
    d00 = -(j00 * a00 + j10 * a10 + ggx * h0_00 + ggy * h1_00)
    d01 = -(j00 * a01 + j10 * a11 + ggx * h0_01 + ggy * h1_01)
    d11 = -(j01 * a01 + j11 * a11 + ggx * h0_11 + ggy * h1_11)
    X0, X1, d00, d01, d11 = (T(v) for v in (X0, X1, d00, d01, d11))
    X, DX = (X0, X1), ((d00, d01), (d01, d11))
    mult = multiplier_pipeline(cell, x, y, kind=kind, _tape=_tape)
    if factored:
        return X, DX, mult
    if mult is None:
        return X, DX
    return scaled_unit(X, DX, mult)


@np.errstate(over="ignore", divide="ignore", invalid="ignore")
def enclose(cell, x: Interval, y: Interval, *, kind: str = "gradient", post=None) -> tuple:
    r"""Mean-value enclosures over boxes of functions of the field.

    Runs :func:`field_pipeline` with :class:`GradInterval` over the boxes and with
    :class:`Interval` at the box midpoints, maps both through ``post(X, DX)`` and combines
    them with :func:`mean_value`.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell or the goal cell.
    x, y : Interval, shape (k,)
        Boxes.
    kind : {"gradient", "unit", "speed"}
    post : callable or None
        ``post(X, DX) -> tuple`` of values of the generic type; ``None`` gives the six
        entries ``(X0, X1, DX00, DX01, DX10, DX11)``.

    Returns
    -------
    tuple of Interval, each shape (k,)

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> x, y = Interval.of([0.40], [0.41]), Interval.of([0.30], [0.31])
    >>> X0 = enclose(cell, x, y)[0]
    >>> bool(X0.contains(cell.field([0.405, 0.305], kind="gradient")[0])[0])
    True
    """
    if post is None:

        def post(X, DX):
            return (X[0], X[1], DX[0][0], DX[0][1], DX[1][0], DX[1][1])

    xm = np.clip(x.mid, x.lo, x.hi)
    ym = np.clip(y.mid, y.lo, y.hi)
    box, mid = field_pipeline_pair(cell, x, y, xm, ym, kind=kind)
    box, mid = post(*box), post(*mid)
    return tuple(mean_value(fm, fb, x, y, xm, ym) for fm, fb in zip(mid, box))


def field_enclosure(cell, x: Interval, y: Interval, *, kind: str = "gradient") -> FieldEnclosure:
    r"""Enclose a cell's field and Jacobian over boxes ``x`` :math:`\times` ``y``.

    Mean-value form (see :func:`enclose`).  The boxes may stick out of the cell: the same
    closed form is enclosed there too (it is finite wherever the enclosure is).

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell or the goal cell.
    x, y : Interval, shape (k,)
        Box coordinates.
    kind : {"gradient", "unit", "speed"}
        Field variant; ``"unit"``/``"speed"`` enclose :math:`m\hat X` and
        :math:`\hat X\nabla m^T + m(I - \hat X\hat X^T)DX/|X|` (:func:`scaled_unit`).

    Returns
    -------
    FieldEnclosure

    Raises
    ------
    InputError
        As :func:`field_pipeline` (kind; speed profile without interval version).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> enc = field_enclosure(cell, Interval.of([0.4], [0.41]), Interval.of([0.3], [0.31]))
    >>> X = cell.field([0.405, 0.305], kind="gradient")
    >>> bool(enc.X[0].contains(X[0])[0] and enc.X[1].contains(X[1])[0])
    True
    """
    X0, X1, d00, d01, d10, d11 = enclose(cell, x, y, kind=kind)
    return FieldEnclosure((X0, X1), ((d00, d01), (d10, d11)))
