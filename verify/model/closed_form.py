r"""Closed-form SpaceEx text of a cell's field and of the policies' flows (MATH §2–5).

The cell functions ``X1 .. DX22`` of :mod:`verify.automaton` are written out as
expressions in the state ``x, y, vx, vy`` that use only ``+ - * / ^`` and ``sqrt``
(what SpaceEx and HyST accept).  Everything is algebraic in ``q`` (MATH §2–4):

* :math:`r = q - q_x`, :math:`s = Rr`, :math:`\tilde\beta = g\prod_i(1 + m_i^Tr)` with
  :math:`m_i = n_i/d_i(q_x)`, :math:`g = \beta(q_x)^{1/L}` (the factors of
  :class:`potnav.diskmap.DiskMap`);
* :math:`w = \rho_\varepsilon(|r|) + \tilde\beta`, :math:`\varphi = s/w`.  The blend is a
  piece of its own: ``outer`` (:math:`|r| \ge \varepsilon`, :math:`\rho = |r|`, written
  ``sqrt((x - a)^2 + (y - b)^2)``) and ``centre`` (:math:`|r| \le \varepsilon`, the quartic,
  polynomial), each exact on its closed piece;
* :math:`w D\varphi = R - \varphi W^T` with :math:`W = \nabla w`;
* outlet cells: with :math:`A_k = E_k w - s` (complex, :math:`E_k = e^{i\alpha_k}`),
  :math:`f' = 1/(E_0-\varphi) - 1/(E_1-\varphi) = (E_1 - E_0)w^2\,\overline{A_0A_1}/Q`,
  :math:`Q = |A_0|^2|A_1|^2`, so :math:`\nabla\gamma_d = (V_b/\pi)(w^2/Q)\,G` with
  :math:`G = (\operatorname{Im}, \operatorname{Re})\,(E_1-E_0)\overline{A_0A_1}`;
* goal cell: :math:`\nabla F = M\overline{M'} = (1-|c|^2)w^2 H/|D|^4` with
  :math:`D = w - \bar c s` and :math:`G = (\operatorname{Re} H, \operatorname{Im} H)`,
  :math:`H = (s - cw)D`;
* then :math:`X_{grad} = -D\varphi^T\nabla\gamma_d = Z\,N`, :math:`N = w^3(W\,(p\cdot G) - R^TG)`,
  :math:`Z = \kappa/(w^4 Q) > 0`.  The ``unit`` field is :math:`\mu N/|N|` with
  :math:`\mu = 1` (outlet) or the goal shaping :math:`S = D_g^2/(D_g^2 + a)`; ``speed``
  multiplies by the speed profile (constant or :class:`potnav.speed.CornerSlowdown`;
  the envelope profile has no closed form and is refused).

Derivatives are exact, derived by hand (never finite differences), and the text is written
straight from the cell's numbers through :mod:`verify.model.sxtext` (no computer algebra:
the arena's export takes well under a second).  The product :math:`DX\,v` needs only the
directional derivative :math:`P = \partial_v N`:
:math:`\partial_v(N/|N|) = c\,(N_2, -N_1)/|N|^3` with :math:`c = N_2P_1 - N_1P_2`.
SpaceEx has no let-binding, so every reference to a part inlines its text; the forms keep
references few and parts short:

* :math:`\tilde\beta`, its gradient and :math:`\partial_v` of both are accumulated factor by
  factor (forward mode, as :class:`potnav.diskmap.DiskMap` does): no division by a face
  distance, so no singularity on the faces; each factor is written ``x + b y + c`` with its
  leading coefficient moved into the constant in front;
* :math:`N_i = W_i\tilde C - \tilde D_i` with :math:`\tilde C = w^3 (p\cdot G)(s/w)`,
  :math:`\tilde D = w^3 (R^TG)(s/w)` homogeneous in :math:`(r, w)` (the polynomials composed
  with :math:`s = Rr`), nested (Horner) in ``w`` and in ``r``, so ``W`` is written once and
  ``w`` five times per component;
* ``unit``/``speed``: :math:`u_{nom} = ((K\mu + \partial_v\mu)|N|^2 N + \mu c\,\nu)/|N|^3 - Kv`
  and :math:`|u_{nom}|^2 = (K\mu + \partial_v\mu - K v\cdot N/|N|)^2 +
  (\mu c/|N|^2 - K v\times N/|N|)^2` (the frame :math:`(N, \nu)/|N|`, :math:`\nu = (N_2, -N_1)`):
  ``c`` once, ``N`` twelve times;
* numbers are ``repr`` (exact, shortest), signs written as operators.

Examples
--------
>>> from potnav.cell import Cell
>>> from verify.model.expressions import evaluate_expression
>>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
>>> f = cell_forms(cell, piece="outer", kind="unit")
>>> q = [0.3, 0.7]
>>> X = [float(evaluate_expression(t, q + [0.0, 0.0])) for t in f.X]
>>> bool(np.allclose(X, cell.field(q, kind="unit"), rtol=1e-12))
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.errors import InputError
from potnav.speed import ConstantSpeed, CornerSlowdown
from verify.model.sxtext import (
    Text,
    combine,
    div,
    mul,
    number,
    poly_add,
    poly_diff,
    poly_mul,
    poly_scale,
    poly_text,
    power,
    spaceex_number,
    sqrt,
)
from verify.model.sxtext import horner as _horner_in

__all__ = [
    "MAX_FACE_LINES", "PIECES", "CellForms", "cell_forms", "closed_form_refusal", "piece_condition", "spaceex_number",
]

#: Pieces of a cell: outside and inside the centre blend radius.
PIECES = ("outer", "centre")
_VX, _VY = Text("vx"), Text("vy")


@dataclass(frozen=True)
class CellForms:
    r"""SpaceEx texts of one cell piece's field and of the policies built on it.

    Attributes
    ----------
    piece : {"outer", "centre"}
    kind : str
        Field kind.
    condition : str
        The piece as a non-strict condition (``|q - q_x|^2 >= eps^2`` or ``<= eps^2``).
    X : tuple of 2 str
        The field :math:`X(q)`.
    DXv : tuple of 2 str
        :math:`D_qX\,v`.
    u_nominal : tuple of 2 str
        :math:`K(X - v) + D_qX\,v` (paper eq. 3), with ``K`` = the ``K`` given.
    u_nominal_norm2 : str
        :math:`|u_{nom}|^2` (one compact form, not the sum of the squared components).
    u_intermediate : tuple of 2 str
        :math:`U_{max}(X - v)/|X - v|` (``None`` entries without ``U_max``).
    """

    piece: str
    kind: str
    condition: str
    X: tuple
    DXv: tuple
    u_nominal: tuple
    u_nominal_norm2: str
    u_intermediate: tuple


def piece_condition(cell, piece: str) -> str:
    """Return the closed piece of a cell as a condition in ``x, y``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    piece : {"outer", "centre"}

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> piece_condition(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2), "centre")
    '(x - 0.5)^2 + (y - 0.5)^2 <= 0.0625'
    """
    if piece not in PIECES:
        raise InputError(f"piece must be one of {PIECES}, got {piece!r}")
    cx, cy = (float(c) for c in cell.diskmap.center)
    e2 = float(cell.diskmap.epsilon) ** 2
    rel = ">=" if piece == "outer" else "<="
    return f"{power(_shift('x', cx), 2).text} + {power(_shift('y', cy), 2).text} {rel} {spaceex_number(e2)}"


def _shift(v: str, c: float) -> Text:
    return combine([(1.0, Text(v))], -float(c))


#: Most face lines of a cell whose field is written out: the products of the face distances and
#: their derivatives grow with the square and the cube of the lines.
MAX_FACE_LINES = 16


def closed_form_refusal(cell, kind: str, *, max_lines: int = MAX_FACE_LINES) -> str | None:
    """Why a cell's field of this kind has no closed form (one line), or ``None``.

    A cell with more than ``max_lines`` face lines is refused too (its expressions would be
    too large to write or to read).

    Parameters
    ----------
    cell : potnav.cell.Cell
    kind : {"gradient", "unit", "speed"}
    max_lines : int, keyword-only

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> closed_form_refusal(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2), "speed") is None
    True
    """
    if len(cell.diskmap.normals) > max_lines:
        return (f"{len(cell.diskmap.normals)} face lines: the closed-form field is written for cells of at most "
                f"{max_lines}")
    if kind == "speed" and not isinstance(cell.speed_profile, (ConstantSpeed, CornerSlowdown)):
        return (f"the speed field with the speed profile {type(cell.speed_profile).__name__} has no closed form "
                "(only ConstantSpeed and CornerSlowdown are written exactly)")
    return None


def _dot_v(a: Text | None, b: Text | None) -> Text | None:
    """Return ``a vx + b vy`` (``None`` terms are zero)."""
    terms = [(1.0, mul(a, _VX) if a is not None else None), (1.0, mul(b, _VY) if b is not None else None)]
    return None if all(t is None for _, t in terms) else combine(terms)


def _affine(a: float, b: float, c: float) -> Text:
    return combine([(a, Text("x")), (b, Text("y"))], c)


def _beta_parts(dm):
    r"""``beta~``, its gradient, ``dir beta~`` and ``dir grad beta~`` (forward mode over the factors).

    Each factor ``1 + m_i.(q - q_x)`` is written ``a (x + b y + c)`` (or in ``y`` first) with the
    larger coefficient ``a`` taken out into the constant in front.
    """
    m = dm.normals / dm.center_distances[:, None]
    qx = np.asarray(dm.center, dtype=float)
    scale = math.exp(float(np.mean(np.log(dm.center_distances))))
    T = dT = None
    grad = [None, None]
    dgrad = [None, None]
    for (a, c) in m.tolist():
        lead = a if abs(a) >= abs(c) else c
        scale *= lead
        mk = (a / lead, c / lead)
        f = _affine(mk[0], mk[1], (1.0 - (a * qx[0] + c * qx[1])) / lead)
        fv = _dot_v(number(mk[0]) if mk[0] else None, number(mk[1]) if mk[1] else None)
        if T is None:
            T, dT, grad, dgrad = f, fv, [number(mk[0]), number(mk[1])], [None, None]
            continue
        dgrad = [combine([(1.0, mul(dgrad[k], f) if dgrad[k] is not None else None),
                          (1.0, mul(grad[k], fv)), (mk[k], dT)]) for k in range(2)]
        grad = [combine([(1.0, mul(grad[k], f)), (mk[k], T)]) for k in range(2)]
        dT = combine([(1.0, mul(dT, f)), (1.0, mul(T, fv))])
        T = mul(T, f)
    g = number(scale)
    return mul(g, T), [mul(g, t) for t in grad], mul(g, dT), [None if t is None else mul(g, t) for t in dgrad]


def _map_parts(cell, piece: str):
    """Texts of ``w``, ``grad w``, ``dir w``, ``dir grad w``, ``s``, ``dir s`` (module notes)."""
    dm = cell.diskmap
    cx, cy = (float(c) for c in dm.center)
    rx, ry = _shift("x", cx), _shift("y", cy)
    beta, B, dbeta, dB = _beta_parts(dm)
    e = float(dm.epsilon)
    u = combine([(1.0, power(rx, 2)), (1.0, power(ry, 2))])
    rv = _dot_v(rx, ry)
    if piece == "outer":
        rho = sqrt(u)
        grad_rho = [div(rx, rho), div(ry, rho)]
        drho = div(rv, rho)
        urho = mul(u, rho)
        hv = [div(combine([(1.0, mul(_VX, u)), (-1.0, mul(rx, rv))]), urho),
              div(combine([(1.0, mul(_VY, u)), (-1.0, mul(ry, rv))]), urho)]
    else:
        a = combine([(-0.5 / e**3, u)], 1.5 / e)
        rho = combine([(1.0, mul(u, combine([(-0.125 / e**3, u)], 0.75 / e)))], 0.375 * e)
        grad_rho = [mul(a, rx), mul(a, ry)]
        drho = mul(a, rv)
        hv = [combine([(1.0, mul(a, _VX)), (-1.0 / e**3, mul(rx, rv))]),
              combine([(1.0, mul(a, _VY)), (-1.0 / e**3, mul(ry, rv))])]
    W = [combine([(1.0, grad_rho[k]), (1.0, B[k])]) for k in range(2)]
    dW = [combine([(1.0, hv[k]), (1.0, dB[k])]) for k in range(2)]
    w = combine([(1.0, rho), (1.0, beta)])
    dw = combine([(1.0, drho), (1.0, dbeta)])
    (r00, r01), (r10, r11) = (float(v) for v in dm.rotation[0]), (float(v) for v in dm.rotation[1])
    R = ((r00, r01), (r10, r11))
    return w, W, dw, dW, (rx, ry), (_VX, _VY), R


def _cpoly_mul(a, b):
    """Product of complex polynomials ``(re, im)``."""
    return (poly_add(poly_mul(a[0], b[0]), poly_scale(poly_mul(a[1], b[1]), -1.0)),
            poly_add(poly_mul(a[0], b[1]), poly_mul(a[1], b[0])))


_P0, _P1, _ONE = {(1, 0): 1.0}, {(0, 1): 1.0}, {(0, 0): 1.0}


def _disk_gradient(cell):
    """``G(p)`` (two polynomials in ``p``), ``Q(p) > 0`` and ``kappa > 0``: grad gamma_d = kappa G/Q."""
    if cell.is_goal:
        c0, c1 = (float(v) for v in cell.disk_potential.c)
        D = (poly_add(_ONE, poly_scale(_P0, -c0), poly_scale(_P1, -c1)), poly_add(poly_scale(_P0, c1),
                                                                                 poly_scale(_P1, -c0)))
        G = _cpoly_mul((poly_add(_P0, {(0, 0): -c0}), poly_add(_P1, {(0, 0): -c1})), D)
        D2 = poly_add(poly_mul(D[0], D[0]), poly_mul(D[1], D[1]))
        return G, poly_mul(D2, D2), 1.0 - (c0 * c0 + c1 * c1)
    E = [(math.cos(a), math.sin(a)) for a in cell.alpha]
    A = _cpoly_mul(*[(poly_add({(0, 0): ex}, poly_scale(_P0, -1.0)), poly_add({(0, 0): ey}, poly_scale(_P1, -1.0)))
                     for ex, ey in E])
    F = _cpoly_mul(({(0, 0): E[1][0] - E[0][0]}, {(0, 0): E[1][1] - E[0][1]}), (A[0], poly_scale(A[1], -1.0)))
    return (F[1], F[0]), poly_add(poly_mul(A[0], A[0]), poly_mul(A[1], A[1])), cell.V_b / math.pi


def _homogenised(p: dict, deg: int) -> dict:
    """``{k: part of degree deg - k}``: ``w^deg p(s / w) = sum_k part_k(s) w^k``."""
    out: dict = {}
    for (i, j), c in p.items():
        out.setdefault(deg - i - j, {})[(i, j)] = c
    return out


def _hw(parts: dict, s, w, ds=None, dw=None):
    """``T = sum_k part_k(s) w^k`` and, with ``ds, dw``, its derivative along ``v``."""
    T = _horner_in({k: poly_text(p, *s) for k, p in parts.items()}, w)
    if ds is None:
        return T
    lower = _horner_in({k - 1: poly_text(poly_scale(p, float(k)), *s) for k, p in parts.items() if k}, w)
    along = _horner_in({k: combine([(1.0, _times(poly_text(poly_diff(p, 0), *s), ds[0])),
                                    (1.0, _times(poly_text(poly_diff(p, 1), *s), ds[1]))])
                        for k, p in parts.items() if poly_diff(p, 0) or poly_diff(p, 1)}, w)
    return T, combine([(1.0, None if lower is None else mul(dw, lower)), (1.0, along)])


def _times(a, b):
    return None if a is None or b is None else mul(a, b)


def _direction(cell, piece: str):
    r"""``N``, ``P = dir N`` and, for the gradient kind, ``kappa``, ``Qt = w^4 Q(p)``, ``dir Qt``.

    ``N_i = W_i C~ - D~_i`` with ``C~ = w^3 (p.G)(s/w)``, ``D~_i = w^3 (R^T G)_i(s/w)``, each
    homogeneous in ``(s, w)`` and written in nested form in ``w``; the polynomials are composed
    with ``s = R r`` and written in ``r = q - q_x`` (shorter text than ``s``; ``dir r = v``).
    """
    w, W, dw, dW, r, dr, R = _map_parts(cell, piece)
    G, Q, kappa = _disk_gradient(cell)
    lin = ({(1, 0): R[0][0], (0, 1): R[0][1]}, {(1, 0): R[1][0], (0, 1): R[1][1]})
    C, dC = _hw(_homogenised(_compose(poly_add(poly_mul(_P0, G[0]), poly_mul(_P1, G[1])), lin), 3), r, w, dr, dw)
    N, P = [], []
    for i in range(2):
        Dp = poly_add(poly_scale(G[0], R[0][i]), poly_scale(G[1], R[1][i]))
        D, dD = _hw(_homogenised(_compose(Dp, lin), 3), r, w, dr, dw)
        N.append(combine([(1.0, mul(W[i], C)), (-1.0, D)]))
        P.append(combine([(1.0, mul(dW[i], C)), (1.0, mul(W[i], dC)), (-1.0, dD)]))
    Qt, dQt = _hw(_homogenised(_compose(Q, lin), 4), r, w, dr, dw)
    return N, P, kappa, Qt, dQt


def _compose(p: dict, lin) -> dict:
    """``p(L_0, L_1)`` for two polynomials ``L_0, L_1`` (here linear: ``s = R r``)."""
    out: dict = {}
    powers = [[_ONE], [_ONE]]
    for (i, j), c in p.items():
        for k, e in ((0, i), (1, j)):
            while len(powers[k]) <= e:
                powers[k].append(poly_mul(powers[k][-1], lin[k]))
        out = poly_add(out, poly_scale(poly_mul(powers[0][i], powers[1][j]), c))
    return out


def _speed_factor(cell, kind: str):
    """``mu`` and ``dir mu`` (``None`` for 1 and 0): the speed profile times the goal shaping."""
    why = closed_form_refusal(cell, kind)
    if why is not None:
        raise InputError(why)
    const, factors = 1.0, []  # factors d2 / (d2 + a) about points
    if kind == "speed":
        prof = cell.speed_profile
        if isinstance(prof, ConstantSpeed):
            const = float(prof.v)
        else:
            const = float(prof.v_max)
            factors += [(vx_, vy_, float(prof.radius**2)) for vx_, vy_ in prof.vertices.tolist()]
    if cell.is_goal and kind != "gradient":
        factors.append((*(float(c) for c in cell.goal), float(cell.goal_a)))
    hs, dhs = [], []
    for px, py, a in factors:
        dx, dy = _shift("x", px), _shift("y", py)
        d2 = combine([(1.0, power(dx, 2)), (1.0, power(dy, 2))])
        den = combine([(1.0, d2)], a)
        hs.append(div(d2, den))
        dhs.append(div(mul(number(2.0 * a), _dot_v(dx, dy)), power(den, 2)))
    mu = mul(number(const) if const != 1.0 else None, *hs) if (hs or const != 1.0) else None
    dmu = combine([(const, mul(dhs[k], *(hs[:k] + hs[k + 1:]))) for k in range(len(hs))]) if hs else None
    return mu, dmu


def _unit_forms(N, P, mu, dmu, K: float):
    """``X``, ``DXv``, ``u_nom``, ``|u_nom|^2`` and ``X - v`` up to a positive factor (unit and speed kinds).

    With ``m = |N|^2``, ``n = sqrt(m)``, ``c = N_1 P_0 - N_0 P_1`` and ``nu = (N_1, -N_0)``:
    ``X = mu N/n``, ``DXv = dmu N/n + mu c nu/(m n)``, ``u = ((K mu + dmu) m N + mu c nu)/(m n) - K v``;
    in the frame ``(N, nu)/n``: ``|u|^2 = (K mu + dmu - K v.N/n)^2 + (mu c/m - K (v x N)/n)^2``.
    """
    m = combine([(1.0, power(N[0], 2)), (1.0, power(N[1], 2))])
    n = sqrt(m)
    c = combine([(1.0, mul(N[1], P[0])), (-1.0, mul(N[0], P[1]))])
    nu = [(1.0, N[1]), (-1.0, N[0])]
    mc = mul(mu, c)
    mn = mul(m, n)
    v = (_VX, _VY)
    X = [div(mul(mu, N[i]), n) for i in range(2)]
    DXv = [combine([(1.0, None if dmu is None else div(mul(dmu, N[i]), n)),
                    (nu[i][0], div(mul(mc, nu[i][1]), mn))]) for i in range(2)]
    k0 = combine([(K, mu if mu is not None else number(1.0)), (1.0, dmu)])
    u = [combine([(1.0, div(combine([(1.0, mul(k0, m, N[i])), (nu[i][0], mul(mc, nu[i][1]))]), mn)), (-K, v[i])])
         for i in range(2)]
    tang = combine([(1.0, k0), (-K, div(combine([(1.0, mul(_VX, N[0])), (1.0, mul(_VY, N[1]))]), n))])
    nrm = combine([(1.0, div(mc, m)), (-K, div(combine([(1.0, mul(_VX, N[1])), (-1.0, mul(_VY, N[0]))]), n))])
    norm2 = combine([(1.0, power(tang, 2)), (1.0, power(nrm, 2))])
    e = [combine([(1.0, mul(mu, N[i])), (-1.0, mul(n, v[i]))]) for i in range(2)]
    return X, DXv, u, norm2, e


def _gradient_forms(N, P, kappa: float, Qt, dQt, K: float):
    """Return the same for the gradient kind: ``X = kappa N/Qt``, ``DXv = kappa (P Qt - N dQt)/Qt^2``."""
    v = (_VX, _VY)
    X = [div(mul(number(kappa), N[i]), Qt) for i in range(2)]
    DXv = [div(mul(number(kappa), combine([(1.0, mul(P[i], Qt)), (-1.0, mul(N[i], dQt))])), power(Qt, 2))
           for i in range(2)]
    u = [combine([(K, X[i]), (-K, v[i]), (1.0, DXv[i])]) for i in range(2)]
    norm2 = combine([(1.0, power(u[0], 2)), (1.0, power(u[1], 2))])
    e = [combine([(kappa, N[i]), (-1.0, mul(Qt, v[i]))]) for i in range(2)]
    return X, DXv, u, norm2, e


def cell_forms(cell, *, piece: str, kind: str = "unit", K: float = 1.0, U_max: float | None = None) -> CellForms:
    r"""Closed-form SpaceEx texts of a cell piece's field and policies.

    Parameters
    ----------
    cell : potnav.cell.Cell
    piece : {"outer", "centre"}, keyword-only
        Outside or inside the centre blend radius (:func:`piece_condition`).
    kind : {"gradient", "unit", "speed"}, keyword-only
    K : float, keyword-only
        Gain of :math:`u_{nom}`.
    U_max : float or None, keyword-only
        Acceleration limit of the intermediate law.

    Returns
    -------
    CellForms

    Raises
    ------
    InputError
        Unknown piece or kind; a speed profile without a closed form.
    """
    if piece not in PIECES:
        raise InputError(f"piece must be one of {PIECES}, got {piece!r}")
    if kind not in ("gradient", "unit", "speed"):
        raise InputError(f"kind must be 'gradient', 'unit' or 'speed', got {kind!r}")
    mu, dmu = _speed_factor(cell, kind)
    N, P, kappa, Qt, dQt = _direction(cell, piece)
    K = float(K)
    if kind == "gradient":
        X, DXv, u, norm2, e = _gradient_forms(N, P, kappa, Qt, dQt, K)
    else:
        X, DXv, u, norm2, e = _unit_forms(N, P, mu, dmu, K)
    if U_max is None:
        u_int = (None, None)
    else:
        en = sqrt(combine([(1.0, power(e[0], 2)), (1.0, power(e[1], 2))]))
        u_int = tuple(div(mul(number(U_max), e[i]), en).text for i in range(2))
    return CellForms(piece, kind, piece_condition(cell, piece), tuple(t.text for t in X), tuple(t.text for t in DXv),
                     tuple(t.text for t in u), norm2.text, u_int)
