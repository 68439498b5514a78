r"""Symbolic derivation of the orientation-error rate (paper eq. 4, 5; MATH.md section 6).

The closed loop is :math:`\ddot q = u`, :math:`u = K(X - \dot q) + DX\,\dot q` (paper eq. 3)
for a generic C1 field: ``X`` is two symbols, ``DX`` four, and along a trajectory
:math:`\dot X = DX\,\dot q`.  From :math:`\eta_u = \sin^2\vartheta` (eq. 4) sympy derives
:math:`\dot\eta_u` by the chain rule, compares it with the paper's eq. (5) as printed, and
splits it as :math:`\dot\eta_u = A - K B` with ``A``, ``B`` free of ``K``.

Notation
--------
==============  ==========================================================================
symbol          meaning
==============  ==========================================================================
``q, qd``       position and velocity :math:`q, \dot q`
``X, DX``       field value and Jacobian, ``DX[i, a]`` :math:`= \partial X_i/\partial q_a`
``theta``       orientation error :math:`\vartheta`, the angle between :math:`\dot q` and X
``eta_u``       :math:`\eta_u = \sin^2\vartheta` (paper eq. 4)
``A, B``        :math:`\dot\eta_u = A - K B`, both independent of K
``K``           velocity-regulation gain of eq. (3)
``K_min``       :math:`\sup_\Omega A/B` over ``B > 0`` (see :mod:`verify.gain.bound`)
``Omega``       the state domain of a gain certificate (see :mod:`verify.gain.bound`)
``delta``       radius of the vertex neighbourhoods excluded from ``Omega``
``s, sigma``    speed ratio :math:`|\dot q|/|X|` and turn sign,
                :math:`\dot q = s|X| R(\sigma\vartheta) X/|X|`
``e, e_perp``   :math:`e = X/|X|`, :math:`e_\perp = (-e_1, e_0)`
``M_ab``        :math:`a^T DX\, b` for ``a, b`` in ``{e, p = e_perp}``
==============  ==========================================================================

Derived facts (each is re-derived and checked by :func:`derived_facts`):

* eq. (5) as printed equals the derived :math:`\dot\eta_u` identically;
* :math:`B = 2(\dot q^TX)(|\dot q|^2|X|^2 - (\dot q^TX)^2)/(|\dot q|^4|X|^2)
  = 2\,(|X|/|\dot q|)\cos\vartheta\sin^2\vartheta`, so ``B >= 0`` exactly when
  :math:`\dot q^T X \ge 0`, and on :math:`\vartheta\in[0,\pi/2]` ``B = 0`` exactly at
  :math:`\vartheta = 0` and :math:`\vartheta = \pi/2`;
* with :math:`c = \cos\vartheta`, :math:`\varsigma = \sin\vartheta`:

  .. math::

      A/B = s\,\Big[c(M_{pp} - M_{ee}) + \sigma\,\frac{c^2 M_{pe} - \varsigma^2 M_{ep}}{\varsigma}\Big]
          + s^2\Big[-\sigma\,\frac{c\,M_{pe}}{\varsigma} - M_{pp}\Big],

  independent of :math:`|X|`; it is *not* homogeneous in ``s`` (a linear plus a quadratic
  term), and as :math:`\vartheta\to 0` it behaves like
  :math:`\sigma\, s(1 - s) M_{pe}/\vartheta`: unbounded unless ``s = 1`` or
  :math:`M_{pe} = e_\perp^T DX\, e = 0` (straight flow lines).

The derivation runs once, lazily, and is cached; no user text is ever sympified.

Examples
--------
>>> d = derivation()
>>> d.eq5_agrees
True
>>> import numpy as np
>>> X = np.array([[1.0, 0.0]]); DX = np.zeros((1, 2, 2)); qd = np.array([[1.0, 1.0]])
>>> float(B_numeric(X, DX, qd)[0])  # 2 (|X|/|qd|) cos(theta) sin(theta)**2 at theta = pi/4
0.5
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import numpy as np

from potnav.errors import InputError

__all__ = [
    "Derivation",
    "derivation",
    "derived_facts",
    "eta_dot_numeric",
    "A_numeric",
    "B_numeric",
    "ratio_numeric",
    "ratio_polar",
]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Derivation:
    r"""Result of the symbolic derivation (sympy objects and generated numpy functions).

    Attributes
    ----------
    eta_dot : sympy.Expr
        :math:`\dot\eta_u` in the symbols ``X0, X1, D00, D01, D10, D11, v0, v1, K``.
    eq5 : sympy.Expr
        The paper's eq. (5) transcribed.
    eq5_difference : sympy.Expr
        ``simplify(eta_dot - eq5)``.
    eq5_agrees : bool
        Whether the difference vanishes identically.
    A, B : sympy.Expr
        :math:`\dot\eta_u = A - K B`.
    A_func, B_func, eta_dot_func : callable
        Vectorized numpy functions of the 8 (9 with ``K``) scalar arrays.
    symbols : tuple of sympy.Symbol
        ``(X0, X1, D00, D01, D10, D11, v0, v1, K)``.
    """

    eta_dot: object
    eq5: object
    eq5_difference: object
    eq5_agrees: bool
    A: object
    B: object
    A_func: object
    B_func: object
    eta_dot_func: object
    symbols: tuple


@functools.lru_cache(maxsize=1)
def derivation() -> Derivation:
    r"""Derive :math:`\dot\eta_u` along the closed loop and compare it with eq. (5).

    Runs once (cached); takes about a second.

    Returns
    -------
    Derivation

    Examples
    --------
    >>> d = derivation()
    >>> d.eq5_difference
    0
    """
    import sympy as sp

    t = sp.Symbol("t", real=True)
    X0, X1, D00, D01, D10, D11, v0, v1 = sp.symbols("X0 X1 D00 D01 D10 D11 v0 v1", real=True)
    K = sp.Symbol("K", positive=True)
    # Trajectory functions of time; derivatives are substituted from the closed loop.
    fx0, fx1, fv0, fv1 = (sp.Function(n, real=True)(t) for n in ("x0", "x1", "w0", "w1"))
    eta = 1 - (fv0 * fx0 + fv1 * fx1) ** 2 / ((fv0**2 + fv1**2) * (fx0**2 + fx1**2))  # eq. (4)
    DX = sp.Matrix([[D00, D01], [D10, D11]])
    Xv = sp.Matrix([X0, X1])
    qd = sp.Matrix([v0, v1])
    Xdot = DX * qd  # chain rule: d/dt X(q(t)) = DX qd
    qdd = K * (Xv - qd) + DX * qd  # eq. (3)
    deta = sp.diff(eta, t)
    subs_d = {
        sp.Derivative(fx0, t): Xdot[0],
        sp.Derivative(fx1, t): Xdot[1],
        sp.Derivative(fv0, t): qdd[0],
        sp.Derivative(fv1, t): qdd[1],
    }
    eta_dot = deta.subs(subs_d).subs({fx0: X0, fx1: X1, fv0: v0, fv1: v1})
    eta_dot = sp.factor(sp.together(eta_dot))

    # Paper eq. (5), transcribed term by term (row vectors multiply Xdot).
    qq = (qd.T * qd)[0]
    XX = (Xv.T * Xv)[0]
    qX = (qd.T * Xv)[0]
    pref = 2 * qX**2 / (qq * XX) ** 2
    row = XX * qd.T + qq * Xv.T - (qq * XX / qX) * qd.T - (qq * XX / qX) * Xv.T
    bracket = (row * Xdot)[0] - K * ((qq * XX / qX) * XX - XX * qX)
    eq5 = pref * bracket
    diff = sp.simplify(sp.together(eta_dot - eq5))
    agrees = bool(diff == 0)

    A = sp.factor(sp.together(eta_dot.subs(K, 0)))
    B = sp.factor(sp.together(-sp.diff(eta_dot, K)))
    if sp.simplify(sp.together(eta_dot - (A - K * B))) != 0:  # pragma: no cover - algebra check
        raise InputError("eta_dot is not affine in K")
    syms = (X0, X1, D00, D01, D10, D11, v0, v1)
    A_func = sp.lambdify(syms, A, modules="numpy", cse=True)
    B_func = sp.lambdify(syms, B, modules="numpy", cse=True)
    E_func = sp.lambdify(syms + (K,), eta_dot, modules="numpy", cse=True)
    logger.debug("eta_dot derived; eq. (5) agrees: %s", agrees)
    return Derivation(eta_dot, eq5, diff, agrees, A, B, A_func, B_func, E_func, syms + (K,))


def _split(X, DX, qd):
    X = np.asarray(X, dtype=float)
    DX = np.asarray(DX, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if X.shape[-1:] != (2,) or qd.shape[-1:] != (2,) or DX.shape[-2:] != (2, 2):
        raise InputError("need X (..., 2), DX (..., 2, 2), qd (..., 2)")
    return (X[..., 0], X[..., 1], DX[..., 0, 0], DX[..., 0, 1], DX[..., 1, 0], DX[..., 1, 1],
            qd[..., 0], qd[..., 1])


def A_numeric(X, DX, qd) -> np.ndarray:
    r"""Return ``A`` of :math:`\dot\eta_u = A - KB` from the generated function.

    Parameters
    ----------
    X : array_like, shape (..., 2)
    DX : array_like, shape (..., 2, 2)
    qd : array_like, shape (..., 2)

    Returns
    -------
    numpy.ndarray, shape (...,)

    Examples
    --------
    >>> float(A_numeric([1.0, 0.0], np.zeros((2, 2)), [1.0, 1.0]))  # no Xdot: A = 0
    0.0
    """
    args = _split(X, DX, qd)
    return np.broadcast_to(derivation().A_func(*args), np.broadcast_shapes(*(a.shape for a in args))) * 1.0


def B_numeric(X, DX, qd) -> np.ndarray:
    r"""``B`` of :math:`\dot\eta_u = A - KB`; shapes as :func:`A_numeric`.

    Parameters
    ----------
    X : array_like, shape (..., 2)
        The field at the states.
    DX : array_like, shape (..., 2, 2)
        Its Jacobian, ``DX[..., i, j]`` :math:`= \partial X_i/\partial q_j` (``B`` does not
        depend on it, but the generated function takes it).
    qd : array_like, shape (..., 2)
        Velocities :math:`\dot q`; all three broadcast.

    Returns
    -------
    numpy.ndarray, shape (...,)
        ``B`` (``>= 0``, 0 where :math:`\dot q` is parallel to ``X``), float.

    Examples
    --------
    >>> round(float(B_numeric([2.0, 0.0], np.zeros((2, 2)), [1.0, 1.0])), 12)  # 2 (2/sqrt2) / (2 sqrt2)
    1.0
    """
    args = _split(X, DX, qd)
    return np.broadcast_to(derivation().B_func(*args), np.broadcast_shapes(*(a.shape for a in args))) * 1.0


def eta_dot_numeric(X, DX, qd, *, K: float) -> np.ndarray:
    r""":math:`\dot\eta_u` at gain ``K``; shapes as :func:`A_numeric`.

    Parameters
    ----------
    X, qd : array_like, shape (..., 2)
        Field vector and velocity at each state.
    DX : array_like, shape (..., 2, 2)
        Jacobian of the field.
    K : float, keyword-only
        The velocity-regulation gain (1/time).

    Returns
    -------
    numpy.ndarray, shape (...,)
        :math:`A - KB`, the rate of :math:`\eta_u = \sin^2\vartheta` (1/time).

    Examples
    --------
    >>> X, DX, qd = [1.0, 0.0], np.zeros((2, 2)), [1.0, 1.0]
    >>> float(eta_dot_numeric(X, DX, qd, K=2.0)) == float(-2.0 * B_numeric(X, DX, qd))
    True
    """
    args = _split(X, DX, qd)
    out = derivation().eta_dot_func(*args, float(K))
    return np.broadcast_to(out, np.broadcast_shapes(*(a.shape for a in args))) * 1.0


def ratio_numeric(X, DX, qd) -> np.ndarray:
    r""":math:`A/B` from the generated functions (``nan`` where ``B <= 0``).

    Parameters
    ----------
    X : array_like, shape (..., 2)
        Field values.
    DX : array_like, shape (..., 2, 2)
        Field Jacobians, broadcast with ``X``.
    qd : array_like, shape (..., 2)
        The velocity of each state.

    Returns
    -------
    numpy.ndarray, shape (...,)
        The gain the state requires, a float estimate; ``nan`` where ``B <= 0``.

    Examples
    --------
    >>> float(ratio_numeric([1.0, 0.0], np.zeros((2, 2)), [1.0, 1.0]))
    0.0
    """
    a = A_numeric(X, DX, qd)
    b = B_numeric(X, DX, qd)
    return np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)


def ratio_polar(M_ee, M_ep, M_pe, M_pp, theta, s, sigma) -> np.ndarray:
    r"""Return the reduced form of :math:`A/B` (see the module notes); everything broadcasts.

    .. math::

        A/B = s\,[c(M_{pp}-M_{ee}) + \sigma(c^2M_{pe} - \varsigma^2M_{ep})/\varsigma]
              + s^2\,[-\sigma c M_{pe}/\varsigma - M_{pp}]

    Parameters
    ----------
    M_ee, M_ep, M_pe, M_pp : array_like, shape (...,)
        :math:`a^TDX\,b` in the frame ``e = X/|X|``, ``p = e_perp``.
    theta : array_like, shape (...,)
        Orientation error in (0, pi/2].
    s : array_like, shape (...,)
        Speed ratio :math:`|\dot q|/|X|`, positive.
    sigma : array_like, shape (...,)
        +1 or -1: :math:`\dot q` is X turned by :math:`\sigma\vartheta`.

    Returns
    -------
    numpy.ndarray, shape (...,)

    Examples
    --------
    >>> float(ratio_polar(0.0, 0.0, 0.0, -1.0, np.pi / 2, 2.0, 1))  # s^2 * (-M_pp)
    4.0
    """
    theta = np.asarray(theta, dtype=float)
    c, sn = np.cos(theta), np.sin(theta)
    s = np.asarray(s, dtype=float)
    P = c * (np.asarray(M_pp) - M_ee) + sigma * (c * c * np.asarray(M_pe) - sn * sn * np.asarray(M_ep)) / sn
    Q = -sigma * c * np.asarray(M_pe) / sn - M_pp
    return s * P + s * s * Q


@functools.lru_cache(maxsize=1)
def derived_facts() -> dict:
    r"""Re-derive and check the facts stated in the module notes.

    Returns
    -------
    dict
        ``eq5_agrees`` (bool), ``eq5_difference`` (str), ``B_closed_form`` (bool: sympy
        shows ``B`` equals the closed form), ``B_polar`` (str, the polar form checked),
        ``B_polar_checked`` (bool: sympy shows it), ``B_nonnegative_iff`` (str),
        ``B_zero_on_0_pi2`` (str), ``ratio_reduction`` (bool: sympy shows ``A/B`` equals
        :func:`ratio_polar`), ``theta_to_0`` (str) and ``theta_limit_checked`` (bool: the
        leading term of :math:`\vartheta A/B` at 0, by a sympy series),
        ``theta_derivatives_checked`` (bool: :math:`\partial_\vartheta P_\sigma`,
        :math:`\partial_\vartheta Q_\sigma` as used by :mod:`verify.gain.bound`).

    Examples
    --------
    >>> f = derived_facts()
    >>> f["eq5_agrees"], f["B_closed_form"], f["B_polar_checked"], f["ratio_reduction"]
    (True, True, True, True)
    >>> f["theta_limit_checked"], f["theta_derivatives_checked"]
    (True, True)
    """
    import sympy as sp

    d = derivation()
    X0, X1, D00, D01, D10, D11, v0, v1, _K = d.symbols
    qq = v0**2 + v1**2
    XX = X0**2 + X1**2
    qX = v0 * X0 + v1 * X1
    B_closed = 2 * qX * (qq * XX - qX**2) / (qq**2 * XX)
    b_ok = sp.simplify(sp.together(d.B - B_closed)) == 0
    # Polar frame, algebraically: X = x e, qd = s x R(sigma theta) e with e = (e0, e1),
    # c = cos(theta), sn = sin(theta); identities reduced modulo e0^2 + e1^2 = 1, c^2 + sn^2 = 1.
    x, s = sp.symbols("x s", positive=True)
    e0, e1, c, sn = sp.symbols("e0 e1 c sn", real=True)

    def vanishes(expr) -> bool:
        num = sp.fraction(sp.together(expr))[0]
        r = sp.rem(sp.expand(num), e0**2 + e1**2 - 1, e0)
        r = sp.rem(sp.expand(r), c**2 + sn**2 - 1, c)
        return sp.expand(r) == 0

    e = sp.Matrix([e0, e1])
    p = sp.Matrix([-e1, e0])
    DXm = sp.Matrix([[D00, D01], [D10, D11]])
    Mee, Mep, Mpe, Mpp = ((a.T * DXm * b)[0] for a, b in ((e, e), (e, p), (p, e), (p, p)))
    polar_ok = ratio_ok = True
    for sgv in (1, -1):
        sub = {X0: x * e0, X1: x * e1, v0: s * x * (c * e0 - sgv * sn * e1), v1: s * x * (sgv * sn * e0 + c * e1)}
        B_polar = 2 * c * sn**2 / s
        red = s * (c * (Mpp - Mee) + sgv * (c**2 * Mpe - sn**2 * Mep) / sn) + s**2 * (-sgv * c * Mpe / sn - Mpp)
        polar_ok = polar_ok and vanishes(d.B.subs(sub) - B_polar)
        ratio_ok = ratio_ok and vanishes(d.A.subs(sub) - B_polar * red)
    # theta -> 0: theta * A/B -> sigma s (1 - s) M_pe
    th = sp.Symbol("theta", positive=True)
    mee, mep, mpe, mpp = sp.symbols("M_ee M_ep M_pe M_pp", real=True)
    lim_ok = True
    for sgv in (1, -1):
        ct, st = sp.cos(th), sp.sin(th)
        red = s * (ct * (mpp - mee) + sgv * (ct**2 * mpe - st**2 * mep) / st) + s**2 * (-sgv * ct * mpe / st - mpp)
        lead = sp.series(th * red, th, 0, 1).removeO()
        lim_ok = lim_ok and sp.simplify(lead - sgv * s * (1 - s) * mpe) == 0
    # theta-derivatives of P, Q used by the mean-value bound in verify.gain.bound
    deriv_ok = True
    for sgv in (1, -1):
        ct, st = sp.cos(th), sp.sin(th)
        P = ct * (mpp - mee) + sgv * (ct**2 * mpe - st**2 * mep) / st
        Q = -sgv * ct * mpe / st - mpp
        Pd = -st * (mpp - mee) - sgv * ct * ((1 + st**2) * mpe / st**2 + mep)
        Qd = sgv * mpe / st**2
        deriv_ok = deriv_ok and sp.simplify(sp.diff(P, th) - Pd) == 0 and sp.simplify(sp.diff(Q, th) - Qd) == 0
    return {
        "eq5_agrees": d.eq5_agrees,
        "eq5_difference": str(d.eq5_difference),
        "B_closed_form": bool(b_ok),
        "B_polar_checked": bool(polar_ok),
        "B_polar": "B = 2 (|X|/|qd|) cos(theta) sin(theta)**2",
        "B_nonnegative_iff": "qd.X >= 0 (theta <= pi/2)",
        "B_zero_on_0_pi2": "B = 0 exactly at theta = 0 and theta = pi/2 (and qd.X < 0 gives B < 0)",
        "ratio_reduction": bool(ratio_ok),
        "theta_to_0": "A/B ~ sigma * s * (1 - s) * M_pe / theta",
        "theta_limit_checked": bool(lim_ok),
        "theta_derivatives_checked": bool(deriv_ok),
    }
