r"""The reduced ratio A/B of a cell's gain and its outward-rounded bounds on boxes (MATH.md section 6).

Notation as in :mod:`verify.gain.bound`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import numpy as np

from verify.interval.arithmetic import Interval, round_down, round_up

__all__ = ['dpq_coefficients', 'pq_coefficients', 'quad_argmax', 'quad_max', 'ratio_at', 'reduced_frame', 'slope_bound', 'value_bound', 'velocity_at']


# ---------------------------------------------------------------- the reduced ratio
def reduced_frame(X0, X1, D00, D01, D10, D11, mult=None):
    r"""``(M_ee, M_ep, M_pe, M_pp)`` of the gradient field, or of :math:`Y = m\hat X` given ``mult``.

    With :math:`e = \hat X`, :math:`p = e_\perp` and :math:`DY = e\nabla m^T + m(I - ee^T)DX/|X|`:
    :math:`M_{ee} = \nabla m\cdot e`, :math:`M_{ep} = \nabla m\cdot p`,
    :math:`M_{pe} = m\,p^TDX e/|X|`, :math:`M_{pp} = m\,p^TDX p/|X|` (for ``m > 0`` the
    frame of ``Y`` is the frame of ``X``).  ``mult = (m, m_x, m_y)`` as
    :func:`verify.interval.arithmetic.multiplier_pipeline` (``m_x = None``: constant ``m``, and then
    :math:`M_{ee} = M_{ep} = 0` exactly).  Works on numpy arrays and on the interval types.

    Parameters
    ----------
    X0, X1 : numpy.ndarray or Interval, shape (...,)
        Components of the field :math:`X` (nonzero: the frame needs :math:`\hat X`).
    D00, D01, D10, D11 : numpy.ndarray or Interval, shape (...,)
        Entries of the Jacobian :math:`DX`, ``D01`` being :math:`\partial X_0/\partial y`.
    mult : tuple or None, optional
        ``(m, m_x, m_y)``: the speed multiplier and its gradient (``m_x = None`` for a
        constant ``m``); ``None`` for the gradient field itself.

    Returns
    -------
    tuple of 4
        ``(M_ee, M_ep, M_pe, M_pp)``, of the input's type (``0.0`` entries for constant ``m``).
    """
    n2 = X0 * X0 + X1 * X1
    inv_n = n2.sqrt().recip() if hasattr(n2, "sqrt") else 1.0 / np.sqrt(n2)
    e0 = X0 * inv_n
    e1 = X1 * inv_n
    De0 = D00 * e0 + D01 * e1  # DX e
    De1 = D10 * e0 + D11 * e1
    Dp0 = D01 * e0 - D00 * e1  # DX p, p = (-e1, e0)
    Dp1 = D11 * e0 - D10 * e1
    M_pe = De1 * e0 - De0 * e1
    M_pp = Dp1 * e0 - Dp0 * e1
    if mult is None:
        return e0 * De0 + e1 * De1, e0 * Dp0 + e1 * Dp1, M_pe, M_pp
    m, mx, my = mult
    f = inv_n * m
    if mx is None:
        return 0.0, 0.0, M_pe * f, M_pp * f
    return mx * e0 + my * e1, my * e0 - mx * e1, M_pe * f, M_pp * f


def pq_coefficients(M, c, sn, cot, sigma):
    r"""``P_sigma, Q_sigma`` from the frame entries and :math:`c, \varsigma, \cot\vartheta`.

    Parameters
    ----------
    M : tuple of 4
        ``(M_ee, M_ep, M_pe, M_pp)`` from :func:`reduced_frame` (arrays or intervals).
    c : numpy.ndarray or Interval
        :math:`\cos\vartheta`.
    sn : numpy.ndarray or Interval
        :math:`\varsigma = \sin\vartheta`.
    cot : numpy.ndarray or Interval
        :math:`\cot\vartheta`, passed in so that callers compute it once.
    sigma : float
        Turn sign, ``+1`` or ``-1``.

    Returns
    -------
    P, Q
        The coefficients of :math:`sP_\sigma + s^2Q_\sigma`, same type as the inputs.
    """
    M_ee, M_ep, M_pe, M_pp = M
    P = (M_pp - M_ee) * c + (M_pe * (c * cot) - M_ep * sn) * float(sigma)
    Q = M_pe * (cot * (-float(sigma))) - M_pp
    return P, Q


def quad_max(P, Q, s_lo: float, s_hi: float) -> np.ndarray:
    r"""Upper bound of :math:`\max_{s\in[s_{lo},s_{hi}]} sP + s^2Q` given upper bounds ``P``, ``Q``.

    Since ``s > 0`` the quadratic is increasing in ``P`` and ``Q``; candidates are both
    ends and the vertex :math:`-P^2/(4Q)` when ``Q < 0`` and :math:`-P/(2Q)` is in range.
    Every candidate is rounded upward: each IEEE result (at most half an ulp off) is moved
    up by at least one ulp (:func:`verify.interval.arithmetic.round_up`), ``s**2`` is taken at the end of
    its enclosure that the sign of ``Q`` selects, and ``4|Q|`` is exact.

    Parameters
    ----------
    P, Q : array_like, shape (...,)
        Upper bounds of the linear and quadratic coefficients (floats).
    s_lo, s_hi : float or array_like, shape (...,)
        The speed-ratio range, ``0 < s_lo <= s_hi`` (broadcast with ``P``).

    Returns
    -------
    numpy.ndarray, shape (...,)
        A sound upper bound of the maximum; ``inf`` where a NaN arose.
    """
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    neg = Q < 0
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        ends = []
        for s in (s_lo, s_hi):
            s2 = s * s
            s2 = np.where(neg, round_down(s2), round_up(s2))
            ends.append(round_up(round_up(P * s) + round_up(Q * s2)))
        ub = np.maximum(ends[0], ends[1])
        sv = np.where(neg, -P / np.where(neg, 2.0 * Q, -1.0), -1.0)
        inside = neg & (sv >= s_lo * (1 - 1e-9)) & (sv <= s_hi * (1 + 1e-9))
        if np.any(inside):
            vert = round_up(round_up(P * P) / (-4.0 * Q))  # Q < 0 there
            ub = np.where(inside, np.maximum(ub, vert), ub)
    ub = np.where(np.isnan(ub), np.inf, ub)
    return ub


def value_bound(M, c, sn, sigma: float, s_lo: float, s_hi: float, *, quad_max=quad_max) -> np.ndarray:
    r"""Upper bound of :math:`\max sP_\sigma + s^2Q_\sigma` over ``s`` in ``[s_lo, s_hi]`` and ``M`` in its intervals.

    In :math:`sP + s^2Q` the coefficient of :math:`M_{ee}` is :math:`-sc \le 0`, of
    :math:`M_{ep}` :math:`-\sigma\varsigma s`, of :math:`M_{pe}` :math:`\sigma s c(c - s)/\varsigma`
    and of :math:`M_{pp}` :math:`s(c - s)`: their signs are fixed on ``s <= c`` and on
    ``s >= c``.  On each side every ``M`` is put at the end its coefficient's sign selects
    (exact for the linear dependence), then the quadratic in ``s`` is maximized; the sliver
    ``s`` in ``[c.lo, c.hi]`` (``c`` is a tight enclosure) takes the interval bound.  This
    keeps the correlation between ``P`` and ``Q`` that bounding them separately loses.
    ``quad_max`` (keyword-only, default :func:`quad_max`) bounds each quadratic: an injection
    point for tests, which pass a wrong one to see the falsifier catch it.

    Parameters
    ----------
    M : tuple of 4 Interval
        Enclosures of ``(M_ee, M_ep, M_pe, M_pp)`` over a box.
    c : Interval
        Tight enclosure of :math:`\cos\vartheta` over the box's angle slice.
    sn : Interval
        Enclosure of :math:`\sin\vartheta`, positive.
    sigma : float
        The turn sign :math:`\sigma = \pm 1`.
    s_lo, s_hi : float
        Bounds of the speed ratio ``s``.
    quad_max : callable, keyword-only
        ``quad_max(P, Q, s_lo, s_hi)``, the sound maximizer of each quadratic.

    Returns
    -------
    numpy.ndarray
        Upper bound per box (``-inf`` only if every ``s`` range is empty).
    """
    M_ee, M_ep, M_pe, M_pp = M
    cot = c / sn
    P, Q = pq_coefficients(M, c, sn, cot, sigma)
    a, b = np.maximum(c.lo, s_lo), np.minimum(c.hi, s_hi)
    with np.errstate(invalid="ignore"):
        out = np.where(a <= b, quad_max(P.hi, Q.hi, a, b), -np.inf)
    for below in (True, False):
        pe = M_pe.hi if (sigma > 0) == below else M_pe.lo
        pp = M_pp.hi if below else M_pp.lo
        sel = tuple(Interval.point(v) for v in (M_ee.lo, M_ep.lo if sigma > 0 else M_ep.hi, pe, pp))
        P, Q = pq_coefficients(sel, c, sn, cot, sigma)
        a, b = (np.full(c.lo.shape, s_lo), np.minimum(c.lo, s_hi)) if below else (np.maximum(c.hi, s_lo),
                                                                                   np.full(c.lo.shape, s_hi))
        with np.errstate(invalid="ignore"):
            out = np.maximum(out, np.where(a <= b, quad_max(P.hi, Q.hi, a, b), -np.inf))
    return out


def dpq_coefficients(M, c, sn, inv_sn2, sigma):
    r""":math:`\partial_\vartheta P_\sigma`, :math:`\partial_\vartheta Q_\sigma` (checked by :func:`verify.gain.symbolic.derived_facts`).

    Parameters
    ----------
    M : tuple of 4 Interval
        The frame entries, as :func:`reduced_frame` returns them.
    c, sn : Interval
        Cosine and sine of the orientation error; ``sn`` needs ``square()``.
    inv_sn2 : Interval
        Enclosure of :math:`1/\varsigma^2`.
    sigma : float
        ``+1`` or ``-1``, the side the velocity is turned to.

    Returns
    -------
    Pd, Qd : Interval
        Enclosures of the two derivatives.
    """
    M_ee, M_ep, M_pe, M_pp = M
    Pd = -(sn * (M_pp - M_ee)) - (c * ((1.0 + sn.square()) * inv_sn2 * M_pe + M_ep)) * sigma
    return Pd, M_pe * inv_sn2 * sigma


def slope_bound(M, c, sn, inv_sn2, sigma: float, s_lo: float, s_hi: float) -> np.ndarray:
    r"""Upper bound (``>= 0``) of :math:`|\partial_\vartheta(sP_\sigma + s^2Q_\sigma)|` over ``s``, ``M`` and the slice.

    Interval bounds of :math:`P'`, :math:`Q'`, each end maximized over ``s`` (splitting at
    the sign changes as :func:`value_bound` does was measured slower: this term is
    multiplied by the slice half-width).

    Parameters
    ----------
    M : tuple of 4 Interval
        Frame enclosures over the box.
    c, sn, inv_sn2 : Interval
        :math:`\cos\vartheta`, :math:`\sin\vartheta` and :math:`1/\sin^2\vartheta` over
        the angle slice.
    sigma : float
        Turn sign (``+1``/``-1``).
    s_lo, s_hi : float
        Speed-ratio interval over which the slope is maximized.

    Returns
    -------
    numpy.ndarray
        Nonnegative sound bound of the slope in :math:`\vartheta` (per radian).
    """
    Pd, Qd = dpq_coefficients(M, c, sn, inv_sn2, sigma)
    D = np.maximum(quad_max(Pd.hi, Qd.hi, s_lo, s_hi), quad_max(-Pd.lo, -Qd.lo, s_lo, s_hi))
    return np.maximum(D, 0.0)


def quad_argmax(P, Q, s_lo: float, s_hi: float):
    """Float ``(max, argmax)`` of :math:`sP + s^2Q` over ``[s_lo, s_hi]`` (for samples).

    Parameters
    ----------
    P, Q : numpy.ndarray, shape (...,)
        Float coefficients at sampled states.
    s_lo, s_hi : float
        Ends of the range of ``s``.

    Returns
    -------
    value : numpy.ndarray, shape (...,)
        The maximum, not rounded (an estimate); ``-inf`` where it is NaN.
    s : numpy.ndarray, shape (...,)
        Where it is attained (an end or the vertex :math:`-P/(2Q)`).
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        sv = np.clip(np.where(Q < 0, -P / np.where(Q < 0, 2.0 * Q, -1.0), s_lo), s_lo, s_hi)
    v_lo = s_lo * P + s_lo * s_lo * Q
    v_hi = s_hi * P + s_hi * s_hi * Q
    v_v = sv * P + sv * sv * Q
    s = np.where(v_hi > v_lo, s_hi, s_lo)
    v = np.maximum(v_lo, v_hi)
    s = np.where(v_v > v, sv, s)
    v = np.maximum(v, v_v)
    return np.where(np.isnan(v), -np.inf, v), s


def ratio_at(cell, q, theta, s, sigma, *, kind: str = "gradient") -> np.ndarray:
    r""":math:`A/B` at explicit states, from the float field and the *symbolic* ``A``, ``B``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    q : array_like, shape (..., 2)
    theta, s, sigma : array_like, shape (...,)
        Orientation error, speed ratio, turn sign (states
        :math:`\dot q = s|X|R(\sigma\vartheta)X/|X|`).
    kind : {"gradient", "unit", "speed"}

    Returns
    -------
    numpy.ndarray, shape (...,)
        ``nan`` where ``B <= 0``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> r = ratio_at(cell, [[0.3, 0.4]], [0.5], [1.0], [1.0])
    >>> r.shape
    (1,)
    """
    from verify.gain.symbolic import ratio_numeric

    q = np.asarray(q, dtype=float)
    with np.errstate(all="ignore"):  # the falsifier may probe a vertex: non-finite, rejected
        X, DX = cell.field_and_jacobian(q, kind=kind)
        qd = velocity_at(X, theta, s, sigma)
        return ratio_numeric(X, DX, qd)


def velocity_at(X, theta, s, sigma):
    r"""Return the velocities ``(..., 2)``: ``X`` turned by ``sigma * theta`` and scaled by ``s``.

    Parameters
    ----------
    X : array_like
        Field vectors ``(..., 2)``.
    theta : array_like
        Turning angles (radians), broadcast with ``X[..., 0]``.
    s : array_like
        Speed ratios, broadcast likewise.
    sigma : array_like
        Turning signs (``+1`` or ``-1``), broadcast likewise.
    """
    ang = np.asarray(sigma, dtype=float) * np.asarray(theta, dtype=float)
    ca, sa = np.cos(ang), np.sin(ang)
    s = np.asarray(s, dtype=float)
    return np.stack([s * (ca * X[..., 0] - sa * X[..., 1]), s * (sa * X[..., 0] + ca * X[..., 1])], axis=-1)
