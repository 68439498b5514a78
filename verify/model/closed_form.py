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
* :math:`\lambda w^2 D\varphi = M = \lambda wR - s W^T` with :math:`W = \lambda\nabla w`
  (:math:`\lambda = \rho` outside, 1 in the centre), a polynomial in ``x, y, rho``;
* outlet cells: with :math:`A_k = E_k w - s` (complex, :math:`E_k = e^{i\alpha_k}`),
  :math:`f' = 1/(E_0-\varphi) - 1/(E_1-\varphi) = (E_1 - E_0)w^2\,\overline{A_0A_1}/Q`,
  :math:`Q = |A_0|^2|A_1|^2`, so :math:`\nabla\gamma_d = (V_b/\pi)(w^2/Q)\,G` with
  :math:`G = (\operatorname{Im}, \operatorname{Re})\,(E_1-E_0)\overline{A_0A_1}`;
* goal cell: :math:`\nabla F = M\overline{M'} = (1-|c|^2)w^2 H/|D|^4` with
  :math:`D = w - \bar c s` and :math:`G = (\operatorname{Re} H, \operatorname{Im} H)`,
  :math:`H = (s - cw)D`;
* then :math:`X_{grad} = -D\varphi^T\nabla\gamma_d = Z\,N`, :math:`N = -M^TG` (polynomial),
  :math:`Z = \kappa/(\lambda Q) > 0`.  The ``unit`` field is :math:`\mu N/|N|` with
  :math:`\mu = 1` (outlet) or the goal shaping :math:`S = D_g^2/(D_g^2 + a)`; ``speed``
  multiplies by the speed profile (constant or :class:`potnav.speed.CornerSlowdown`;
  the envelope profile has no closed form and is refused).

Derivatives are exact (sympy, never finite differences).  The product :math:`DX\,v`
needs only the directional derivative :math:`P = \partial_v N`:
:math:`\partial_v(N/|N|) = c\,(N_2, -N_1)/|N|^3` with :math:`c = N_2P_1 - N_1P_2`.
Text size is kept in check by printing through named intermediates (``rho``, ``w``,
:math:`\nabla\tilde\beta`, ``N``, ``P``, ...) whose text is inlined (SpaceEx has no
let-binding), chosen so that each is a short polynomial in ``w``; long sums and
products are printed as balanced parenthesised groups, so that the nesting depth of the
text stays logarithmic in its length.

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
import sympy as sp
from sympy.printing.precedence import PRECEDENCE
from sympy.printing.str import StrPrinter

from potnav.errors import InputError
from potnav.speed import ConstantSpeed, CornerSlowdown

__all__ = [
    "MAX_FACE_LINES", "PIECES", "SpaceExPrinter", "CellForms", "cell_forms", "closed_form_refusal", "piece_condition",
    "spaceex_number",
]

#: Pieces of a cell: outside and inside the centre blend radius.
PIECES = ("outer", "centre")

_x, _y, _vx, _vy = sp.symbols("x y vx vy", real=True)
_STATE = (_x, _y, _vx, _vy)
_GROUP = 12
_POW = PRECEDENCE["Pow"]


def spaceex_number(v) -> str:
    """Return a float as exact SpaceEx text (``repr``; negative numbers in parentheses).

    Parameters
    ----------
    v : float
        A finite float.

    Examples
    --------
    >>> spaceex_number(0.1), spaceex_number(-2.0)
    ('0.1', '(-2.0)')
    """
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"cannot write the non-finite number {f!r}")
    return repr(f) if f >= 0 else f"({f!r})"


class SpaceExPrinter(StrPrinter):
    r"""sympy printer for SpaceEx syntax: ``^``, ``sqrt``, ``repr`` floats, inlined named symbols.

    Parameters
    ----------
    texts : dict, optional
        Symbol -> SpaceEx text printed (in parentheses) in place of the symbol.

    Examples
    --------
    >>> a = sp.Symbol("a")
    >>> SpaceExPrinter({a: "x + 1"}).doprint(sp.sqrt(a) / 3 + _x**2 - sp.Rational(1, 4))
    '-0.25 + x^2 + sqrt((x + 1))/3'
    """

    printmethod = "_spaceex"

    def __init__(self, texts: dict | None = None) -> None:
        super().__init__({"order": "none"})
        self.texts = {} if texts is None else texts

    def _print_Symbol(self, expr):
        t = self.texts.get(expr)
        if t is None:
            return expr.name
        return t if _atomic(t) else f"({t})"

    def _print_Float(self, expr):
        return repr(float(expr))

    def _print_Rational(self, expr):
        return repr(float(expr)) if expr.q != 1 else str(expr.p)

    def _print_Integer(self, expr):
        return str(expr.p)

    def _print_Pow(self, expr, rational=False):
        b, e = expr.as_base_exp()
        if e == sp.Rational(1, 2):
            return f"sqrt({self._print(b)})"
        if e == -sp.Rational(1, 2):
            return f"1/sqrt({self._print(b)})"
        if e.is_Integer and e < 0:
            inner = self._print(sp.Pow(b, -e, evaluate=False)) if e != -1 else self.parenthesize(b, _POW)
            return f"1/{inner}" if _atomic(inner) or e == -1 else f"1/({inner})"
        if e.is_Rational and not e.is_Integer:
            return f"{self.parenthesize(b, _POW)}^({float(e)!r})"
        return f"{self.parenthesize(b, _POW)}^{self._print(e)}"

    def _print_Add(self, expr, order=None):
        args = list(expr.args)
        if len(args) > _GROUP:
            half = len(args) // 2
            return f"({self._print(sp.Add(*args[:half], evaluate=False))}) + " \
                   f"({self._print(sp.Add(*args[half:], evaluate=False))})"
        return super()._print_Add(expr, order=order)

    def _print_Mul(self, expr):
        args = list(expr.args)
        if len(args) > _GROUP:
            half = len(args) // 2
            return f"({self._print(sp.Mul(*args[:half], evaluate=False))})*" \
                   f"({self._print(sp.Mul(*args[half:], evaluate=False))})"
        return super()._print_Mul(expr)


def _atomic(text: str) -> bool:
    return all(ch.isalnum() or ch in "._" for ch in text)


def _F(v) -> sp.Float:
    return sp.Float(float(v))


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
        The cell (its centre and blend radius).
    piece : str
        One of :data:`PIECES` (``"outer"`` or ``"centre"``).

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
    return f"({_shift('x', cx)})^2 + ({_shift('y', cy)})^2 {rel} {spaceex_number(e2)}"


def _shift(v: str, c: float) -> str:
    return f"{v} - {c!r}" if c >= 0 else f"{v} + {-c!r}"


class _Builder:
    """Named intermediates with their text and their directional derivative along ``v``."""

    def __init__(self) -> None:
        self.texts: dict = {}
        self.dirs: dict = {}
        self.printer = SpaceExPrinter(self.texts)

    def name(self, label: str, expr, d=None) -> sp.Symbol:
        s = sp.Symbol(f"{label}_{len(self.texts)}")
        self.texts[s] = self.printer.doprint(expr)
        if d is not None:
            self.dirs[s] = d
        return s

    def dir(self, expr):
        r"""Directional derivative :math:`\partial_v` of an expression in ``x, y`` and named symbols."""
        out = sp.diff(expr, _x) * _vx + sp.diff(expr, _y) * _vy
        for s in expr.free_symbols & set(self.dirs):
            out = out + sp.diff(expr, s) * self.dirs[s]
        return out

    def text(self, expr) -> str:
        return self.printer.doprint(expr)


#: Most face lines of a cell whose field is written out: the expressions (with ``D_qX v``) grow
#: with the product of the face distances: one 24-line cell took 18 s and 15 MB, a 512-line one minutes.
MAX_FACE_LINES = 16


def closed_form_refusal(cell, kind: str, *, max_lines: int = MAX_FACE_LINES) -> str | None:
    """Why a cell's field of this kind has no closed form (one line), or ``None``.

    A cell with more than ``max_lines`` face lines is refused too (its expressions would be
    too large to write or to read).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell.
    kind : {"gradient", "unit", "speed"}
        Field variant.
    max_lines : int, keyword-only
        Most face lines a cell may have.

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


def _speed_factor(cell, kind: str, b: _Builder):
    """Return the multiplier ``m`` of the ``speed`` kind (1 otherwise), as an expression in ``x, y``."""
    why = closed_form_refusal(cell, kind)
    if why is not None:
        raise InputError(why)
    if kind != "speed":
        return sp.Integer(1)
    prof = cell.speed_profile
    if isinstance(prof, ConstantSpeed):
        return _F(prof.v)
    r2 = _F(prof.radius**2)
    m = _F(prof.v_max)
    for vx_, vy_ in prof.vertices.tolist():
        d2 = (_x - _F(vx_)) ** 2 + (_y - _F(vy_)) ** 2
        m = m * d2 / (d2 + r2)
    return m


def _horner(poly: sp.Poly, gens):
    """Return a polynomial in nested (Horner) form, each generator written as few times as possible."""
    return sp.polys.polyfuncs.horner(poly.as_expr(), *gens) if not poly.is_zero else sp.Integer(0)


def _map_parts(cell, piece: str, b: _Builder):
    """Named ``w``, ``grad w`` and the disk point ``p = phi(q)`` with ``dir p = (D phi) v`` (module notes)."""
    dm = cell.diskmap
    cx, cy = (float(c) for c in dm.center)
    rx, ry = _x - _F(cx), _y - _F(cy)
    (r00, r01), (r10, r11) = dm.rotation.tolist()
    m = dm.normals / dm.center_distances[:, None]
    g = math.exp(float(np.mean(np.log(dm.center_distances))))
    beta = _F(g) * sp.Mul(*[1 + _F(a) * rx + _F(c) * ry for a, c in m.tolist()])
    grad = (sp.diff(beta, _x), sp.diff(beta, _y))
    B = [b.name("B", grad[k], sp.diff(grad[k], _x) * _vx + sp.diff(grad[k], _y) * _vy) for k in range(2)]
    e = float(dm.epsilon)
    rv = rx * _vx + ry * _vy
    if piece == "outer":
        rho = b.name("rho", sp.sqrt(rx**2 + ry**2))
        b.dirs[rho] = rv / rho
        grad_rho = (rx / rho, ry / rho)
        hv = (_vx / rho - rx * rv / rho**3, _vy / rho - ry * rv / rho**3)
    else:
        u = rx**2 + ry**2
        a = _F(1.5 / e) - u * _F(0.5 / e**3)
        rho = u * (_F(0.75 / e) - u * _F(0.125 / e**3)) + _F(0.375 * e)
        grad_rho = (a * rx, a * ry)
        hv = (a * _vx - _F(1.0 / e**3) * rx * rv, a * _vy - _F(1.0 / e**3) * ry * rv)
    W = [b.name("W", grad_rho[k] + B[k], hv[k] + b.dirs[B[k]]) for k in range(2)]
    w = b.name("w", rho + beta, b.dir(rho) + B[0] * _vx + B[1] * _vy)
    R = ((_F(r00), _F(r01)), (_F(r10), _F(r11)))
    s = [b.name("s", sp.expand(R[k][0] * rx + R[k][1] * ry), R[k][0] * _vx + R[k][1] * _vy) for k in range(2)]
    p = [b.name("p", s[k] / w) for k in range(2)]
    Wv = W[0] * _vx + W[1] * _vy
    for k in range(2):
        b.dirs[p[k]] = b.name("jv", (R[k][0] * _vx + R[k][1] * _vy - p[k] * Wv) / w)
    return w, W, p, R, s


def _complex_mul(a, c):
    return (a[0] * c[0] - a[1] * c[1], a[0] * c[1] + a[1] * c[0])


def _disk_gradient(cell, p):
    """``G(p)`` (two polynomials in ``p``), ``Q(p) > 0`` and ``kappa > 0``: grad gamma_d = kappa G/Q."""
    if cell.is_goal:
        c = [float(v) for v in cell.disk_potential.c]
        D = (1 - _F(c[0]) * p[0] - _F(c[1]) * p[1], _F(c[1]) * p[0] - _F(c[0]) * p[1])  # 1 - conj(c) p
        G = _complex_mul((p[0] - _F(c[0]), p[1] - _F(c[1])), D)
        return G, (D[0] ** 2 + D[1] ** 2) ** 2, 1.0 - (c[0] ** 2 + c[1] ** 2)
    a0, a1 = cell.alpha
    E = [(_F(math.cos(a)), _F(math.sin(a))) for a in (a0, a1)]
    A = _complex_mul((E[0][0] - p[0], E[0][1] - p[1]), (E[1][0] - p[0], E[1][1] - p[1]))
    F = _complex_mul((E[1][0] - E[0][0], E[1][1] - E[0][1]), (A[0], -A[1]))  # (E1 - E0) conj(A)
    return (F[1], F[0]), A[0] ** 2 + A[1] ** 2, cell.V_b / math.pi


def _homogeneous_parts(poly: sp.Poly, s) -> dict:
    """``{j: part of total degree j}`` of a polynomial in ``p``, written in ``s`` (Horner)."""
    parts: dict = {}
    for (a, c), coeff in poly.terms():
        parts.setdefault(a + c, []).append(_F(coeff) * s[0] ** a * s[1] ** c)
    return {j: _horner(sp.Poly(sp.Add(*t), *s), s) for j, t in parts.items()}


def _direction(cell, piece: str, b: _Builder):
    """Named ``N`` and ``P = dir N`` with :math:`X_{grad} = Z N`, and the expression ``Z``.

    ``N = w^3 (W (p.G) - R^T G)`` with ``p = s/w`` written homogeneously in ``(s, w)``,
    Horner in ``w``: ``N = sum_k w^(3-j) (W C_j(s) - D_j(s))`` over the parts of degree ``j``
    of ``C = p.G`` and ``D = R^T G``; ``w`` is written three times, ``s`` is short.
    """
    w, W, p, R, s = _map_parts(cell, piece, b)
    G, Q, kappa = _disk_gradient(cell, p)
    C = _homogeneous_parts(sp.Poly(sp.expand(p[0] * G[0] + p[1] * G[1]), *p), s)
    N, P = [], []
    for i in range(2):
        D = _homogeneous_parts(sp.Poly(sp.expand(R[0][i] * G[0] + R[1][i] * G[1]), *p), s)
        Ni = sp.Integer(0)
        for j in range(4):  # Horner in w, highest power of w (lowest degree j in s) outermost
            Ni = Ni * w + W[i] * C.get(j, 0) - D.get(j, 0)
        N.append(b.name("N", Ni))
        P.append(b.name("P", b.dir(Ni)))
    Qp = sp.Poly(sp.expand(Q), *p)
    Qs = b.name("Q", _horner(Qp, p), sum(_horner(Qp.diff(pk), p) * b.dirs[pk] for pk in p))
    Zexpr = _F(kappa) / (w**4 * Qs)
    return N, P, Zexpr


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
    b = _Builder()
    N, P, Zexpr = _direction(cell, piece, b)
    v = (_vx, _vy)
    if kind == "gradient":
        Z = b.name("Z", Zexpr)
        dZ = b.name("dZ", b.dir(Zexpr))
        X = [Z * N[i] for i in range(2)]
        DXv = [P[i] * Z + N[i] * dZ for i in range(2)]
        num, den = [N[0], N[1]], 1 / Z
        norm2 = None
    else:
        mexpr = _speed_factor(cell, kind, b)
        if cell.is_goal:
            gx, gy = (float(c) for c in cell.goal)
            d2 = (_x - _F(gx)) ** 2 + (_y - _F(gy)) ** 2
            mexpr = mexpr * d2 / (d2 + _F(cell.goal_a))
        mu = b.name("mu", mexpr) if mexpr.free_symbols else mexpr
        dmu = b.name("dmu", b.dir(mexpr)) if mexpr.free_symbols else sp.Integer(0)
        n = b.name("n", sp.sqrt(N[0] ** 2 + N[1] ** 2))
        c = N[1] * P[0] - N[0] * P[1]
        nu = (N[1], -N[0])
        X = [mu * N[i] / n for i in range(2)]
        DXv = [dmu * N[i] / n + mu * c * nu[i] / n**3 for i in range(2)]
        num, den = [mu * N[0], mu * N[1]], n
        # |u|^2 in the orthonormal frame (N/n, nu/n): tangential and normal components
        tang = _F(K) * (mu - (_vx * N[0] + _vy * N[1]) / n) + dmu
        norm = mu * c / n**2 - _F(K) * (_vx * N[1] - _vy * N[0]) / n
        norm2 = tang**2 + norm**2
    u_nom = [_F(K) * (X[i] - v[i]) + DXv[i] for i in range(2)]
    if norm2 is None:
        norm2 = u_nom[0] ** 2 + u_nom[1] ** 2
    if U_max is None:
        u_int = (None, None)
    else:
        e = [num[i] - den * v[i] for i in range(2)]
        en = sp.sqrt(e[0] ** 2 + e[1] ** 2)
        u_int = tuple(b.text(_F(U_max) * e[i] / en) for i in range(2))
    return CellForms(
        piece, kind, piece_condition(cell, piece), tuple(b.text(t) for t in X), tuple(b.text(t) for t in DXv),
        tuple(b.text(t) for t in u_nom), b.text(norm2), u_int,
    )
