r"""The hybrid automaton of a deployment (MATH §5) and its JSON export.

One *mode* per (cell, policy).  Within a cell the policies form a chain (the
cell's partial order), lowest first:

=================  ==========================================================
rank               policy
=================  ==========================================================
0                  ``save``: full braking :math:`u = -U_{max} v/|v|`
1                  ``intermediate``: full acceleration toward the reference
                   velocity, :math:`u = U_{max}(X - v)/|X - v|`
2                  ``nominal`` (paper eq. 3), or ``goal`` in the goal cell
=================  ==========================================================

**Choice (documented):** limits ``V_max`` and ``U_max`` are given together or
not at all.  Without limits (both ``None``) every cell has one mode only, its
nominal (or goal) policy with rank 0 and domain ``true``: Save and the
intermediate policies need ``U_max``.  With limits every cell, the goal cell
included, has the three modes above; the goal cell's Save and intermediate
modes keep the robot in the goal cell (it has no outlet).

Domains nest by construction, :math:`D(\text{nominal}) \subset
D(\text{intermediate}) \subset S` (the braking savable set):

* ``save``: :math:`S = \{d_l(q) + \tfrac{|v|}{2U_{max}} n_l^T v \ge 0\}` for every
  *inlet line* ``l`` (a supporting line carrying a face other than the outlet;
  every line of the goal cell): the braking stopping point
  :math:`q + v|v|/(2U_{max})` stays behind that line;
* ``intermediate``: :math:`S` and :math:`|v|^2 \le V_{max}^2`;
* ``nominal``/``goal``: that and :math:`|u_{nom}|^2 \le U_{max}^2`.

Notation
--------
==================  ============================================================
``x, y, vx, vy``    the state: position ``q = (x, y)``, velocity ``v = (vx, vy)``
``X1, X2``          the mode's cell field :math:`X(q)` (``kind = field_kind``)
``DX11 .. DX22``    its Jacobian, ``DXij`` :math:`= \partial X_i/\partial q_j`
``d_l(q)``          :math:`n_l^T q - o_l`, inward unit normal ``n_l``, offset ``o_l``
``Linear``          ``a . (x, y, vx, vy) + c  REL  0``, ``REL`` in ``>= > == <= <``
==================  ============================================================

Flows are :math:`\dot q = v`, :math:`\dot v = u_{mode}`; invariants are
:math:`q \in \overline{P}` (the cell's linear inequalities) together with the
domain condition.  Guards on the outlet face: ``q`` on the outlet segment (one
equality, two bounds) and :math:`n_{out}^T v < 0` (inward normals: leaving means
:math:`n^T v < 0`), identity reset, into *each* mode of the target cell, the
target's domain in the guard, listed highest rank first.  In-cell guards switch
*up* the chain when the state enters a higher domain.  **Semantics:** the
transitions leaving a mode are listed in priority order; the first enabled one
is taken.  A state leaving through an outlet that lies in no domain of the
target blocks the automaton: that is the hand-off condition to be certified.

Expression grammar (flows, domains, guards): no ``eval``; a recursive-descent
parser (:func:`parse_expression`, :func:`parse_condition`)::

    condition  := "true" | comparison ("&" comparison)*
    comparison := expr ("<=" | ">=" | "==" | "<" | ">") expr
    expr       := term (("+" | "-") term)*
    term       := factor (("*" | "/") factor)*
    factor     := "-" factor | atom ("^" factor)?
    atom       := NUMBER | VAR | FUNC "(" expr ("," expr)* ")" | "(" expr ")"

``VAR`` is one of ``x y vx vy``; ``FUNC`` is ``sqrt``, ``abs`` (one argument) or a
cell function ``X1 X2 DX11 DX12 DX21 DX22`` (arguments ``x, y``) bound to the
mode's cell (of the *target* cell in a guard's domain).  Numbers are written
with ``repr`` so that text round-trips exactly.

Flow classes and the analyses they admit: the potential fields are nonlinear
(disk map and outlet/goal potentials: analytic, not polynomial), hence
``transcendental``; the Save flow :math:`-U_{max}v/|v|` is ``algebraic``.  Neither
is admitted by linear reachability (SpaceEx LGG/supp, PHAVer); see
:data:`FLOW_ANALYSES`.

Examples
--------
>>> from potnav.geometry import FreeSpace
>>> from potnav.deployment import deploy
>>> fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
>>> A = build_automaton(deploy(fs, (0.5, 2.5)), K=5.0, V_max=1.0, U_max=2.0)
>>> [m.id for m in A.modes_of(1)]
['c1.save', 'c1.intermediate', 'c1.nominal']
>>> automaton_from_json(automaton_to_json(A)) == A
True
"""

from __future__ import annotations

import json
import logging
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from reports.io import atomic_write_text
from potnav.errors import FormatError, InputError
from potnav.policies import FIELD_KINDS
from potnav.textio import parse_json
from verify.model.schema import validate

__all__ = [
    "VARIABLES",
    "POLICIES",
    "RELATIONS",
    "FLOW_ANALYSES",
    "CELL_FUNCTIONS",
    "AUTOMATON_SCHEMA",
    "Linear",
    "Mode",
    "Transition",
    "Automaton",
    "build_automaton",
    "automaton_to_json",
    "automaton_from_json",
    "schema_json",
    "write_schema",
    "check_automaton",
    "parse_expression",
    "MAX_EXPRESSION_DEPTH",
    "parse_condition",
    "evaluate_expression",
    "evaluate_condition",
    "linear_from_text",
    "cell_functions",
    "policy_flow_class",
]

log = logging.getLogger(__name__)

#: State variables, in the order of :attr:`Linear.coeffs`.
VARIABLES = ("x", "y", "vx", "vy")
#: Policy names; ``nominal`` and ``goal`` are the top of their cell's chain.
POLICIES = ("save", "intermediate", "nominal", "goal")
#: Relations of a comparison, ``lhs REL rhs``.
RELATIONS = (">=", ">", "==", "<=", "<")
#: Cell functions of the grammar (two arguments ``x, y``).
CELL_FUNCTIONS = ("X1", "X2", "DX11", "DX12", "DX21", "DX22")
_BUILTINS = ("sqrt", "abs")
#: Flow class -> analyses that admit it.
FLOW_ANALYSES = {
    "linear": ("spaceex-lgg", "spaceex-supp", "phaver", "simulation", "interval"),
    "polynomial": ("flowstar", "sos", "simulation", "interval"),
    "algebraic": ("simulation", "interval"),
    "transcendental": ("simulation", "interval"),
}
_POLICY_ORDER = {"save": 0, "intermediate": 1, "nominal": 2, "goal": 2}
_ID = re.compile(r"c(0|[1-9][0-9]*)\.(save|intermediate|nominal|goal)")


def policy_flow_class(policy: str) -> str:
    """Flow class of a policy's closed loop (see :data:`FLOW_ANALYSES`).

    Examples
    --------
    >>> policy_flow_class("save"), policy_flow_class("nominal")
    ('algebraic', 'transcendental')
    """
    if policy not in POLICIES:
        raise InputError(f"unknown policy {policy!r}; expected one of {POLICIES}")
    return "algebraic" if policy == "save" else "transcendental"


# ----------------------------------------------------------------- grammar
_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>>=|<=|==|[-+*/^(),<>&]))"
)


def _tokens(text: str) -> list[tuple[str, Any]]:
    if not isinstance(text, str):
        raise FormatError(f"expression must be a string, got {type(text).__name__}")
    out, pos = [], 0
    text = text.rstrip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise FormatError(f"unexpected character {text[pos:pos + 1]!r} at {pos} in {text[:60]!r}")
        pos = m.end()
        kind = m.lastgroup
        out.append((kind, float(m.group(kind)) if kind == "num" else m.group(kind)))
    return out


#: Default limit of :func:`parse_expression` and :func:`parse_condition` on the nesting depth
#: of an expression: parentheses, unary minus, powers and calls while parsing, and the depth of
#: the resulting tree (a long chain ``a + b + ...`` is as deep as it is long).
MAX_EXPRESSION_DEPTH = 100


def _tree_depth(node) -> int:
    """Depth of a nested-tuple AST, without recursion."""
    deepest, stack = 0, [(node, 1)]
    while stack:
        n, d = stack.pop()
        deepest = max(deepest, d)
        tag = n[0]
        if tag == "neg":
            stack.append((n[1], d + 1))
        elif tag == "bin":
            stack += [(n[2], d + 1), (n[3], d + 1)]
        elif tag == "call":
            stack += [(a, d + 1) for a in n[2]]
        elif tag == "cmp":
            stack += [(n[2], d + 1), (n[3], d + 1)]
    return deepest


class _Parser:
    def __init__(self, text: str, *, max_depth: int = MAX_EXPRESSION_DEPTH) -> None:
        self.text = text
        self.toks = _tokens(text)
        self.i = 0
        self.depth = 0
        self.max_depth = int(max_depth)

    def _too_deep(self) -> FormatError:
        return FormatError(f"expression nested deeper than {self.max_depth} levels in {self.text[:60]!r}")

    def checked(self, node):
        """``node`` if its tree is at most ``max_depth`` deep."""
        if _tree_depth(node) > self.max_depth:
            raise self._too_deep()
        return node

    def peek(self):
        return self.toks[self.i] if self.i < len(self.toks) else ("end", None)

    def take(self, value=None):
        tok = self.peek()
        if tok[0] == "end" or (value is not None and tok[1] != value):
            want = repr(value) if value is not None else "a token"
            raise FormatError(f"expected {want}, got {tok[1]!r} in {self.text[:60]!r}")
        self.i += 1
        return tok

    def done(self) -> None:
        if self.i != len(self.toks):
            raise FormatError(f"unexpected {self.peek()[1]!r} in {self.text[:60]!r}")

    def expr(self):
        node = self.term()
        while self.peek() in (("op", "+"), ("op", "-")):
            op = self.take()[1]
            node = ("bin", op, node, self.term())
        return node

    def term(self):
        node = self.factor()
        while self.peek() in (("op", "*"), ("op", "/")):
            op = self.take()[1]
            node = ("bin", op, node, self.factor())
        return node

    def factor(self):
        self.depth += 1  # every nesting (parentheses, unary minus, power, call) passes here
        if self.depth > self.max_depth:
            raise self._too_deep()
        try:
            return self._factor()
        finally:
            self.depth -= 1

    def _factor(self):
        if self.peek() == ("op", "-"):
            self.take()
            return ("neg", self.factor())
        node = self.atom()
        if self.peek() == ("op", "^"):
            self.take()
            node = ("bin", "^", node, self.factor())
        return node

    def atom(self):
        kind, val = self.take()
        if kind == "num":
            return ("num", val)
        if kind == "op" and val == "(":
            node = self.expr()
            self.take(")")
            return node
        if kind == "name":
            if self.peek() == ("op", "("):
                if val not in CELL_FUNCTIONS + _BUILTINS:
                    raise FormatError(f"unknown function {val!r} in {self.text[:60]!r}")
                self.take("(")
                args = [self.expr()]
                while self.peek() == ("op", ","):
                    self.take()
                    args.append(self.expr())
                self.take(")")
                arity = 1 if val in _BUILTINS else 2
                if len(args) != arity:
                    raise FormatError(f"{val} takes {arity} argument(s), got {len(args)}")
                return ("call", val, tuple(args))
            if val not in VARIABLES:
                raise FormatError(f"unknown variable {val!r} in {self.text[:60]!r}")
            return ("var", val)
        raise FormatError(f"unexpected {val!r} in {self.text[:60]!r}")

    def comparison(self):
        lhs = self.expr()
        kind, rel = self.take()
        if kind != "op" or rel not in RELATIONS:
            raise FormatError(f"expected a relation, got {rel!r} in {self.text[:60]!r}")
        return ("cmp", rel, lhs, self.expr())


def parse_expression(text: str, *, max_depth: int = MAX_EXPRESSION_DEPTH) -> tuple:
    """Parse an expression of the module's grammar into a nested-tuple AST.

    The text is never evaluated as code: a tokenizer and a recursive-descent parser
    whose recursion is bounded by ``max_depth``.

    Parameters
    ----------
    text : str
    max_depth : int, keyword-only
        Largest nesting depth accepted, both while parsing and of the resulting tree
        (:data:`MAX_EXPRESSION_DEPTH`).

    Returns
    -------
    tuple
        ``("num", v)``, ``("var", name)``, ``("neg", a)``, ``("bin", op, a, b)``
        or ``("call", f, args)``.

    Raises
    ------
    FormatError
        Text outside the grammar, or nested deeper than ``max_depth`` (one line).

    Examples
    --------
    >>> parse_expression("-2.0*vx")
    ('bin', '*', ('neg', ('num', 2.0)), ('var', 'vx'))
    >>> parse_expression("vz + 1")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: unknown variable 'vz' in 'vz + 1'
    >>> parse_expression("(" * 500 + "x" + ")" * 500)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: expression nested deeper than 100 levels in '((((...
    """
    p = _Parser(text, max_depth=max_depth)
    node = p.expr()
    p.done()
    return p.checked(node)


def parse_condition(text: str, *, max_depth: int = MAX_EXPRESSION_DEPTH) -> tuple:
    """Parse a condition (conjunction of comparisons) into a tuple of ``("cmp", rel, lhs, rhs)``.

    ``"true"`` gives the empty tuple; ``max_depth`` bounds each comparison as in
    :func:`parse_expression`.

    Examples
    --------
    >>> len(parse_condition("x >= 0 & y < 1.5"))
    2
    >>> parse_condition("true")
    ()
    """
    if text.strip() == "true":
        return ()
    p = _Parser(text, max_depth=max_depth)
    out = [p.checked(p.comparison())]
    while p.peek() == ("op", "&"):
        p.take()
        out.append(p.checked(p.comparison()))
    p.done()
    return tuple(out)


def _state_dict(state) -> dict:
    s = np.asarray(state, dtype=float)
    if s.shape[-1:] != (4,):
        raise InputError(f"state must have shape (..., 4), got {s.shape}")
    return {v: s[..., k] for k, v in enumerate(VARIABLES)}


def _eval(node, env: dict, fns: dict):
    tag = node[0]
    if tag == "num":
        return node[1]
    if tag == "var":
        return env[node[1]]
    if tag == "neg":
        return -_eval(node[1], env, fns)
    if tag == "call":
        args = [_eval(a, env, fns) for a in node[2]]
        if node[1] == "sqrt":
            return np.sqrt(args[0])
        if node[1] == "abs":
            return np.abs(args[0])
        if node[1] not in fns:
            raise InputError(f"cell function {node[1]} needs functions= (see cell_functions)")
        return fns[node[1]](*args)
    a, b = _eval(node[2], env, fns), _eval(node[3], env, fns)
    op = node[1]
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        return np.divide(a, b)
    return np.power(a, b)


def evaluate_expression(text: str, state, *, functions: dict | None = None) -> np.ndarray:
    """Evaluate an expression at states ``(..., 4)`` = ``(x, y, vx, vy)``; shape ``(...,)``.

    Parameters
    ----------
    text : str
    state : array_like (..., 4)
    functions : dict, keyword-only
        Cell functions by name (:func:`cell_functions`), needed only if used.

    Examples
    --------
    >>> float(evaluate_expression("2.0*vx^2 - x", [1.0, 0.0, 3.0, 0.0]))
    17.0
    """
    env = _state_dict(state)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(_eval(parse_expression(text), env, functions or {}), dtype=float) + 0 * env["x"]


def evaluate_condition(text: str, state, *, functions: dict | None = None, tol: float = 0.0) -> np.ndarray:
    """Whether a condition holds at states ``(..., 4)``; bool array ``(...,)``.

    Each comparison ``lhs REL rhs`` is tested as ``lhs - rhs REL 0`` relaxed by
    ``tol`` (``>=``: ``>= -tol``; ``==``: ``|.| <= tol``; ...).  NaN fails.

    Examples
    --------
    >>> evaluate_condition("x >= 0 & vy < 1", [[1, 0, 0, 0], [-1, 0, 0, 0]]).tolist()
    [True, False]
    """
    env = _state_dict(state)
    ok = np.ones(env["x"].shape, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _, rel, lhs, rhs in parse_condition(text):
            d = np.asarray(_eval(lhs, env, functions or {}) - _eval(rhs, env, functions or {}), dtype=float)
            ok &= _relation(d, rel, tol)
    return ok


def _relation(d, rel: str, tol: float):
    if rel == ">=":
        return d >= -tol
    if rel == ">":
        return d > -tol
    if rel == "==":
        return np.abs(d) <= tol
    if rel == "<=":
        return d <= tol
    return d < tol


def _linear_of(node):
    """(coeffs dict, const) if ``node`` is affine in the variables, else None."""
    tag = node[0]
    if tag == "num":
        return {}, node[1]
    if tag == "var":
        return {node[1]: 1.0}, 0.0
    if tag == "neg":
        r = _linear_of(node[1])
        return None if r is None else ({k: -v for k, v in r[0].items()}, -r[1])
    if tag == "bin" and node[1] in "+-":
        a, b = _linear_of(node[2]), _linear_of(node[3])
        if a is None or b is None:
            return None
        s = 1.0 if node[1] == "+" else -1.0
        co = dict(a[0])
        for k, v in b[0].items():
            co[k] = co[k] + s * v if k in co else s * v
        return co, a[1] + s * b[1]
    if tag == "bin" and node[1] == "*":
        a, b = _linear_of(node[2]), _linear_of(node[3])
        if a is None or b is None:
            return None
        if not a[0]:
            return {k: a[1] * v for k, v in b[0].items()}, a[1] * b[1]
        if not b[0]:
            return {k: b[1] * v for k, v in a[0].items()}, a[1] * b[1]
    return None


# ----------------------------------------------------------------- data model
def _num(v: float) -> str:
    return repr(float(v))


@dataclass(frozen=True)
class Linear:
    r"""A linear constraint ``coeffs . (x, y, vx, vy) + const  REL  0``.

    Attributes
    ----------
    coeffs : tuple of 4 float
    const : float
    rel : {">=", ">", "==", "<=", "<"}

    Examples
    --------
    >>> c = Linear((1.0, 0.0, 0.0, -2.0), 0.5, ">=")
    >>> c.text()
    '1.0*x + -2.0*vy + 0.5 >= 0'
    >>> linear_from_text(c.text()) == c
    True
    >>> c.holds([[0, 0, 0, 0], [0, 0, 0, 1]]).tolist()
    [True, False]
    """

    coeffs: tuple
    const: float
    rel: str

    def __post_init__(self) -> None:
        co = tuple(float(c) for c in self.coeffs)
        if len(co) != 4 or not all(math.isfinite(c) for c in co) or not math.isfinite(float(self.const)):
            raise InputError(f"Linear needs 4 finite coefficients and a finite constant, got {self.coeffs}")
        if self.rel not in RELATIONS:
            raise InputError(f"rel must be one of {RELATIONS}, got {self.rel!r}")
        object.__setattr__(self, "coeffs", co)
        object.__setattr__(self, "const", float(self.const))

    def text(self) -> str:
        """The constraint in the module's grammar (exact, ``repr`` floats)."""
        terms = [f"{_num(c)}*{v}" for c, v in zip(self.coeffs, VARIABLES) if c != 0.0]
        if self.const != 0.0 or not terms:
            terms.append(_num(self.const))
        return f"{' + '.join(terms)} {self.rel} 0"

    def value(self, state) -> np.ndarray:
        """``coeffs . s + const`` at states ``(..., 4)``; shape ``(...,)``."""
        return np.asarray(state, dtype=float) @ np.asarray(self.coeffs) + self.const

    def holds(self, state, *, tol: float = 0.0) -> np.ndarray:
        """Whether the constraint holds (relaxed by ``tol``) at states ``(..., 4)``."""
        return _relation(self.value(state), self.rel, tol)


def linear_from_text(text: str) -> Linear | None:
    """The :class:`Linear` a comparison denotes, or ``None`` if it is not affine.

    The relation is kept and the comparison rewritten as ``lhs - rhs REL 0``;
    text written by :meth:`Linear.text` comes back exactly.

    Examples
    --------
    >>> linear_from_text("2.0*x + -1.0 >= 0").coeffs
    (2.0, 0.0, 0.0, 0.0)
    >>> linear_from_text("vx^2 <= 1.0") is None
    True
    """
    comps = parse_condition(text)
    if len(comps) != 1:
        return None
    _, rel, lhs, rhs = comps[0]
    if rhs != ("num", 0.0):
        rhs_lin = _linear_of(rhs)
        lhs = ("bin", "-", lhs, rhs)
    else:
        rhs_lin = ({}, 0.0)
    lin = _linear_of(lhs)
    if lin is None or rhs_lin is None:
        return None
    return Linear(tuple(lin[0].get(v, 0.0) for v in VARIABLES), lin[1], rel)


def _all_hold(linears, condition: str, state, *, functions: dict | None, tol: float) -> np.ndarray:
    """Every linear constraint and the condition text at states ``(..., 4)``."""
    ok = evaluate_condition(condition, state, functions=functions, tol=tol)
    for c in linears:
        ok &= c.holds(state, tol=tol)
    return ok


@dataclass(frozen=True)
class Mode:
    r"""One (cell, policy) mode.

    Attributes
    ----------
    id : str
        ``"c<cell>.<policy>"``.
    cell : int
    policy : {"save", "intermediate", "nominal", "goal"}
    rank : int
        Position in the cell's chain, 0 = lowest.
    flow : tuple of 4 str
        Right-hand sides of ``x' , y', vx', vy'``.
    invariant : tuple of Linear
        ``n_l . q - o_l >= 0`` for every supporting line of the cell (closure).
    domain : str
        The policy's domain as a condition (``"true"`` without limits).
    flow_class : {"linear", "polynomial", "algebraic", "transcendental"}
    analyses : tuple of str
        Analyses admitting the flow (:data:`FLOW_ANALYSES`).
    """

    id: str
    cell: int
    policy: str
    rank: int
    flow: tuple
    invariant: tuple
    domain: str
    flow_class: str
    analyses: tuple

    def holds(self, state, *, functions: dict | None = None, tol: float = 0.0) -> np.ndarray:
        """Invariant and domain at states ``(..., 4)``; bool ``(...,)``."""
        return _all_hold(self.invariant, self.domain, state, functions=functions, tol=tol)


@dataclass(frozen=True)
class Transition:
    r"""A guarded jump with identity reset.

    Attributes
    ----------
    source, target : str
        Mode ids.
    guard : tuple of Linear
        Outlet jumps: ``q`` on the outlet line (``==``), two bounds along it,
        and ``n_out . v < 0``; empty for in-cell switches.
    guard_domain : str
        The target mode's domain (``"true"`` without limits).
    reset : str
        Always ``"identity"``.
    """

    source: str
    target: str
    guard: tuple
    guard_domain: str
    reset: str = "identity"

    @property
    def kind(self) -> str:
        """``"outlet"`` between cells, ``"switch"`` inside one."""
        return "outlet" if self.source.split(".")[0] != self.target.split(".")[0] else "switch"

    @property
    def label(self) -> str:
        """Synchronisation label, e.g. ``"c3_nominal__c5_save"``."""
        return f"{self.source.replace('.', '_')}__{self.target.replace('.', '_')}"

    def segment(self) -> np.ndarray:
        """Endpoints ``(2, 2)`` of an outlet guard's segment (from its constraints)."""
        eq = [c for c in self.guard if c.rel == "=="]
        bounds = [c for c in self.guard if c.rel == ">=" and c.coeffs[2:] == (0.0, 0.0)]
        if self.kind != "outlet" or len(eq) != 1 or len(bounds) != 2:
            raise InputError(f"transition {self.label} has no outlet segment")
        n = np.array(eq[0].coeffs[:2])
        base = -eq[0].const * n
        t = np.array(bounds[0].coeffs[:2])
        return np.stack([base - bounds[0].const * t, base + bounds[1].const * t])

    def holds(self, state, *, functions: dict | None = None, tol: float = 0.0) -> np.ndarray:
        """Guard (linear part and target domain) at states ``(..., 4)``."""
        return _all_hold(self.guard, self.guard_domain, state, functions=functions, tol=tol)


@dataclass(frozen=True)
class Automaton:
    r"""The hybrid automaton of a deployment.

    Attributes
    ----------
    name : str
    field_kind : {"gradient", "unit", "speed"}
    K : float
    V_max, U_max : float or None
    V_b : float or None
        Inlet value of the outlet potentials the fields were built with.
    goal : tuple of 2 float
    goal_radius : float
    goal_cell : int
    n_cells : int
    modes : tuple of Mode
        Sorted by cell, then rank.
    transitions : tuple of Transition
        Grouped by source mode; within a source, in priority order.
    """

    name: str
    field_kind: str
    K: float
    V_max: float | None
    U_max: float | None
    V_b: float | None
    goal: tuple
    goal_radius: float
    goal_cell: int
    n_cells: int
    modes: tuple
    transitions: tuple

    def mode(self, mode_id: str) -> Mode:
        """The mode with this id (``InputError`` if none)."""
        for m in self.modes:
            if m.id == mode_id:
                return m
        raise InputError(f"no mode {mode_id!r}")

    def modes_of(self, cell: int) -> tuple:
        """Modes of one cell, lowest rank first."""
        return tuple(sorted((m for m in self.modes if m.cell == cell), key=lambda m: m.rank))

    def transitions_from(self, mode_id: str) -> tuple:
        """Transitions leaving a mode, in priority order."""
        return tuple(t for t in self.transitions if t.source == mode_id)

    @property
    def flow_classes(self) -> tuple:
        """Sorted distinct flow classes of the modes."""
        return tuple(sorted({m.flow_class for m in self.modes}))

    @property
    def analyses(self) -> tuple:
        """Analyses admitting every mode's flow (sorted)."""
        sets = [set(m.analyses) for m in self.modes]
        return tuple(sorted(set.intersection(*sets))) if sets else ()


# ----------------------------------------------------------------- build
def _positive(name: str, v, *, allow_none: bool) -> float | None:
    if v is None and allow_none:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive finite number, got {v!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"{name} must be a positive finite number, got {v!r}")
    return f


def _lin_q(n, c) -> str:
    return Linear((n[0], n[1], 0.0, 0.0), c, ">=").text()[: -len(" >= 0")]


def _lin_v(n) -> str:
    return Linear((0.0, 0.0, n[0], n[1]), 0.0, ">=").text()[: -len(" >= 0")]


def _u_nominal(K: float) -> tuple[str, str]:
    k = _num(K)
    return (
        f"{k}*(X1(x, y) - vx) + DX11(x, y)*vx + DX12(x, y)*vy",
        f"{k}*(X2(x, y) - vy) + DX21(x, y)*vx + DX22(x, y)*vy",
    )


def _flows(policy: str, K: float, U: float | None) -> tuple:
    if policy == "save":
        u = _num(U)
        return ("vx", "vy", f"-{u}*vx/sqrt(vx^2 + vy^2)", f"-{u}*vy/sqrt(vx^2 + vy^2)")
    if policy == "intermediate":
        u, r = _num(U), "sqrt((X1(x, y) - vx)^2 + (X2(x, y) - vy)^2)"
        return ("vx", "vy", f"{u}*(X1(x, y) - vx)/{r}", f"{u}*(X2(x, y) - vy)/{r}")
    u1, u2 = _u_nominal(K)
    return ("vx", "vy", u1, u2)


def _inlet_lines(cell) -> list[int]:
    fl = [int(l) for l in cell.face_line]
    return sorted({fl[f] for f in range(len(fl)) if f != cell.outlet})


def _domains(cell, K: float, V: float | None, U: float | None) -> dict:
    top = "goal" if cell.is_goal else "nominal"
    if U is None:
        return {top: "true"}
    N, O = np.asarray(cell.normals, dtype=float), np.asarray(cell.offsets, dtype=float)
    half = _num(2.0 * U)
    save = " & ".join(
        f"{_lin_q(N[l], -O[l])} + sqrt(vx^2 + vy^2)*({_lin_v(N[l])})/{half} >= 0" for l in _inlet_lines(cell)
    )
    inter = f"{save} & vx^2 + vy^2 <= {_num(V * V)}"
    u1, u2 = _u_nominal(K)
    return {"save": save, "intermediate": inter, top: f"{inter} & ({u1})^2 + ({u2})^2 <= {_num(U * U)}"}


def build_automaton(
    deployment,
    *,
    K: float,
    V_max: float | None = None,
    U_max: float | None = None,
    V_b: float | None = None,
    field_kind: str = "unit",
    name: str = "potnav",
) -> Automaton:
    r"""The hybrid automaton of a deployment (MATH §5).

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
    K : float, keyword-only
        Gain of the nominal/goal policies, positive.
    V_max, U_max : float or None, keyword-only
        Speed and acceleration limits, both given or both ``None`` (see the
        module docstring for the modes each choice gives).
    V_b : float or None, keyword-only
        Inlet potential value; defaults to the deployment's, must equal it if given.
    field_kind : {"gradient", "unit", "speed"}, keyword-only
        Field the cell functions ``X1, X2, DX..`` stand for.
    name : str, keyword-only
        Identifier-like name (also the SpaceEx component id).

    Returns
    -------
    Automaton

    Raises
    ------
    InputError
        Non-positive gain or limits, only one limit, unknown field kind, a
        ``V_b`` different from the deployment's, a bad name.

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    >>> dep = deploy(fs, (0.5, 2.5))
    >>> A = build_automaton(dep, K=5.0)
    >>> [(m.id, m.rank) for m in A.modes]
    [('c0.goal', 0), ('c1.nominal', 0)]
    >>> [t.kind for t in A.transitions]
    ['outlet']
    >>> build_automaton(dep, K=5.0, V_max=1.0)
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: V_max and U_max must be given together (got V_max=1.0, U_max=None)
    """
    K = _positive("K", K, allow_none=False)
    V = _positive("V_max", V_max, allow_none=True)
    U = _positive("U_max", U_max, allow_none=True)
    if (V is None) != (U is None):
        raise InputError(f"V_max and U_max must be given together (got V_max={V_max}, U_max={U_max})")
    if field_kind not in FIELD_KINDS:
        raise InputError(f"field_kind must be one of {FIELD_KINDS}, got {field_kind!r}")
    if not (isinstance(name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name)):
        raise InputError(f"name must be an identifier, got {name!r}")
    dep_vb = deployment.parameters.get("V_b")
    if V_b is not None and dep_vb is not None and float(V_b) != float(dep_vb):
        raise InputError(f"V_b={V_b} differs from the deployment's V_b={dep_vb}")
    vb = float(V_b) if V_b is not None else (None if dep_vb is None else float(dep_vb))

    modes, by_cell = [], {}
    for i, cell in enumerate(deployment.cells):
        doms = _domains(cell, K, V, U)
        chain = sorted(doms, key=_POLICY_ORDER.__getitem__)
        N, O = np.asarray(cell.normals, dtype=float), np.asarray(cell.offsets, dtype=float)
        inv = tuple(Linear((N[l, 0], N[l, 1], 0.0, 0.0), -O[l], ">=") for l in range(len(O)))
        by_cell[i] = []
        for rank, pol in enumerate(chain):
            fc = policy_flow_class(pol)
            m = Mode(f"c{i}.{pol}", i, pol, rank, _flows(pol, K, U), inv, doms[pol], fc, FLOW_ANALYSES[fc])
            modes.append(m)
            by_cell[i].append(m)

    transitions = []
    for i, cell in enumerate(deployment.cells):
        out = []
        if cell.outlet is not None:
            j = deployment.successor[i]
            a, b = np.asarray(deployment.outlet_segment(i), dtype=float)
            line = int(cell.face_line[cell.outlet])
            n, o = np.asarray(cell.normals[line], dtype=float), float(cell.offsets[line])
            t = (b - a) / np.linalg.norm(b - a)
            out = [
                Linear((n[0], n[1], 0.0, 0.0), -o, "=="),
                Linear((t[0], t[1], 0.0, 0.0), -float(t @ a), ">="),
                Linear((-t[0], -t[1], 0.0, 0.0), float(t @ b), ">="),
                Linear((0.0, 0.0, n[0], n[1]), 0.0, "<"),
            ]
        for src in by_cell[i]:
            for dst in reversed(by_cell[i]):
                if dst.rank > src.rank:
                    transitions.append(Transition(src.id, dst.id, (), dst.domain))
            if cell.outlet is not None:
                for dst in reversed(by_cell[j]):
                    transitions.append(Transition(src.id, dst.id, tuple(out), dst.domain))

    g = np.asarray(deployment.goal, dtype=float)
    A = Automaton(
        name, field_kind, K, V, U, vb, (float(g[0]), float(g[1])), float(deployment.goal_radius),
        int(deployment.goal_cell), len(deployment.cells), tuple(modes), tuple(transitions),
    )
    log.debug("automaton %s: %d modes, %d transitions", name, len(modes), len(transitions))
    return A


def cell_functions(cell, *, kind: str = "unit") -> dict[str, Callable]:
    """The grammar's cell functions ``X1 .. DX22`` of one cell, as callables ``f(x, y)``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    kind : str, keyword-only
        Field kind (the automaton's ``field_kind``).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> f = cell_functions(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2))
    >>> bool(f["X2"](0.5, 0.5) > 0)
    True
    """

    def make(k: int, jac: bool):
        def fn(x, y):
            q = np.stack(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float)), axis=-1)
            X, DX = cell.field_and_jacobian(q, kind=kind)
            return DX[..., k // 2, k % 2] if jac else X[..., k]

        return fn

    out = {"X1": make(0, False), "X2": make(1, False)}
    for k, nm in enumerate(("DX11", "DX12", "DX21", "DX22")):
        out[nm] = make(k, True)
    return out


# ----------------------------------------------------------------- JSON
_NUM = {"type": "number"}
_POS = {"type": "number", "exclusiveMinimum": 0}
_POS_OR_NULL = {"type": ["number", "null"], "exclusiveMinimum": 0}
_NAT = {"type": "integer", "minimum": 0}

#: JSON Schema (draft 2020-12) of ``automaton.json``.
AUTOMATON_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://potnav.invalid/schema/automaton.json",
    "title": "potnav hybrid automaton",
    "description": "Hybrid automaton of a potential-field deployment (MATH §5); see verify.model.automaton.",
    "type": "object",
    "required": [
        "format", "version", "name", "field_kind", "K", "V_max", "U_max", "V_b", "goal", "goal_radius",
        "goal_cell", "n_cells", "variables", "modes", "transitions",
    ],
    "additionalProperties": False,
    "properties": {
        "format": {"const": "potnav.automaton"},
        "version": {"const": 1},
        "name": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$"},
        "field_kind": {"enum": list(FIELD_KINDS)},
        "K": _POS,
        "V_max": _POS_OR_NULL,
        "U_max": _POS_OR_NULL,
        "V_b": {"type": ["number", "null"]},
        "goal": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
        "goal_radius": _POS,
        "goal_cell": _NAT,
        "n_cells": {"type": "integer", "minimum": 1},
        "variables": {"const": list(VARIABLES)},
        "modes": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/mode"}},
        "transitions": {"type": "array", "items": {"$ref": "#/$defs/transition"}},
    },
    "$defs": {
        "linear": {
            "description": "coeffs . (x, y, vx, vy) + const REL 0",
            "type": "object",
            "required": ["coeffs", "const", "rel"],
            "additionalProperties": False,
            "properties": {
                "coeffs": {"type": "array", "items": _NUM, "minItems": 4, "maxItems": 4},
                "const": _NUM,
                "rel": {"enum": list(RELATIONS)},
            },
        },
        "mode_id": {"type": "string", "pattern": r"^c(0|[1-9][0-9]*)\.(save|intermediate|nominal|goal)$"},
        "mode": {
            "type": "object",
            "required": ["id", "cell", "policy", "rank", "flow", "invariant", "domain", "flow_class", "analyses"],
            "additionalProperties": False,
            "properties": {
                "id": {"$ref": "#/$defs/mode_id"},
                "cell": _NAT,
                "policy": {"enum": list(POLICIES)},
                "rank": _NAT,
                "flow": {"type": "array", "items": {"type": "string", "minLength": 1}, "minItems": 4, "maxItems": 4},
                "invariant": {"type": "array", "items": {"$ref": "#/$defs/linear"}},
                "domain": {"type": "string", "minLength": 1},
                "flow_class": {"enum": list(FLOW_ANALYSES)},
                "analyses": {"type": "array", "items": {"type": "string", "minLength": 1}},
            },
        },
        "transition": {
            "type": "object",
            "required": ["source", "target", "guard", "guard_domain", "reset"],
            "additionalProperties": False,
            "properties": {
                "source": {"$ref": "#/$defs/mode_id"},
                "target": {"$ref": "#/$defs/mode_id"},
                "guard": {"type": "array", "items": {"$ref": "#/$defs/linear"}},
                "guard_domain": {"type": "string", "minLength": 1},
                "reset": {"const": "identity"},
            },
        },
    },
}


def _lin_doc(c: Linear) -> dict:
    return {"coeffs": list(c.coeffs), "const": c.const, "rel": c.rel}


def _to_doc(A: Automaton) -> dict:
    return {
        "format": "potnav.automaton",
        "version": 1,
        "name": A.name,
        "field_kind": A.field_kind,
        "K": A.K,
        "V_max": A.V_max,
        "U_max": A.U_max,
        "V_b": A.V_b,
        "goal": list(A.goal),
        "goal_radius": A.goal_radius,
        "goal_cell": A.goal_cell,
        "n_cells": A.n_cells,
        "variables": list(VARIABLES),
        "modes": [
            {
                "id": m.id, "cell": m.cell, "policy": m.policy, "rank": m.rank, "flow": list(m.flow),
                "invariant": [_lin_doc(c) for c in m.invariant], "domain": m.domain,
                "flow_class": m.flow_class, "analyses": list(m.analyses),
            }
            for m in A.modes
        ],
        "transitions": [
            {
                "source": t.source, "target": t.target, "guard": [_lin_doc(c) for c in t.guard],
                "guard_domain": t.guard_domain, "reset": t.reset,
            }
            for t in A.transitions
        ],
    }


def automaton_to_json(automaton: Automaton) -> str:
    """Deterministic JSON text (sorted keys, indent 2, ``repr`` floats, final newline).

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> text = automaton_to_json(build_automaton(deploy(fs, (1.0, 0.5)), K=3.0))
    >>> json.loads(text)["format"]
    'potnav.automaton'
    """
    return json.dumps(_to_doc(automaton), indent=2, sort_keys=True, allow_nan=False) + "\n"


def _f(v) -> float | None:
    return None if v is None else float(v)


def _lin_from(d: dict) -> Linear:
    return Linear(tuple(float(c) for c in d["coeffs"]), float(d["const"]), d["rel"])


def automaton_from_json(text: str) -> Automaton:
    """Load and validate an automaton written by :func:`automaton_to_json`.

    Parameters
    ----------
    text : str

    Returns
    -------
    Automaton
        ``automaton_from_json(automaton_to_json(A)) == A``.

    Raises
    ------
    FormatError
        Not JSON; a schema violation (``"automaton.json: $.K: -1.0 is not > 0"``);
        a semantic error (unknown mode reference, duplicate id, bad expression, ...).

    Examples
    --------
    >>> automaton_from_json('{"format": "potnav.automaton"}')
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: automaton.json: $: missing required key 'version'
    """
    if not isinstance(text, str):
        raise FormatError(f"automaton.json: not JSON: expected text, got {type(text).__name__}")
    doc = parse_json(text, source="automaton.json")
    validate(doc, AUTOMATON_SCHEMA, name="automaton.json")
    modes = tuple(
        Mode(
            m["id"], m["cell"], m["policy"], m["rank"], tuple(m["flow"]),
            tuple(_lin_from(c) for c in m["invariant"]), m["domain"], m["flow_class"], tuple(m["analyses"]),
        )
        for m in doc["modes"]
    )
    trans = tuple(
        Transition(t["source"], t["target"], tuple(_lin_from(c) for c in t["guard"]), t["guard_domain"], t["reset"])
        for t in doc["transitions"]
    )
    A = Automaton(
        doc["name"], doc["field_kind"], float(doc["K"]), _f(doc["V_max"]), _f(doc["U_max"]), _f(doc["V_b"]),
        tuple(float(g) for g in doc["goal"]), float(doc["goal_radius"]), doc["goal_cell"], doc["n_cells"],
        modes, trans,
    )
    check_automaton(A, name="automaton.json")
    return A


def check_automaton(automaton: Automaton, *, name: str = "automaton") -> None:
    """Semantic checks beyond the schema; raise :class:`FormatError` on the first failure.

    Checks: an identifier name, a known field kind, positive ``K``,
    ``goal_radius`` and limits; ``goal_cell < n_cells``; limits both given or both absent; mode ids
    unique and equal to ``c<cell>.<policy>``; cells in range; each cell's ranks
    are ``0..k-1`` with policies in chain order and one top policy (``goal``
    exactly in the goal cell); transitions reference existing modes; switches go
    up the order; every expression and condition parses.

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> check_automaton(build_automaton(deploy(fs, (1.0, 0.5)), K=3.0))
    """

    def fail(msg: str) -> None:
        raise FormatError(f"{name}: {msg}")

    A = automaton
    if not (isinstance(A.name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", A.name)):
        fail(f"name must be an identifier, got {A.name!r}")
    if A.field_kind not in FIELD_KINDS:
        fail(f"field_kind must be one of {FIELD_KINDS}, got {A.field_kind!r}")
    for key in ("K", "V_max", "U_max", "goal_radius"):
        v = getattr(A, key)
        if not (v is None and key in ("V_max", "U_max")) and not (
            isinstance(v, float) and math.isfinite(v) and v > 0
        ):
            fail(f"{key} must be a positive finite number, got {v!r}")
    if not 0 <= A.goal_cell < A.n_cells:
        fail(f"goal_cell {A.goal_cell} is not a cell index (n_cells={A.n_cells})")
    if (A.V_max is None) != (A.U_max is None):
        fail("V_max and U_max must both be numbers or both be null")
    by_id: dict[str, Mode] = {}
    for k, m in enumerate(A.modes):
        if m.id in by_id:
            fail(f"modes[{k}]: duplicate mode id {m.id!r}")
        by_id[m.id] = m
        if m.id != f"c{m.cell}.{m.policy}":
            fail(f"modes[{k}]: id {m.id!r} does not match cell {m.cell} and policy {m.policy!r}")
        if not 0 <= m.cell < A.n_cells:
            fail(f"modes[{k}]: cell {m.cell} out of range (n_cells={A.n_cells})")
        if m.flow_class not in FLOW_ANALYSES:
            fail(f"modes[{k}]: unknown flow_class {m.flow_class!r}")
        for e in m.flow:
            parse_expression(e)
        parse_condition(m.domain)
    for cell in range(A.n_cells):
        chain = [m for m in A.modes if m.cell == cell]
        if not chain:
            fail(f"cell {cell} has no mode")
        ranks = sorted(m.rank for m in chain)
        if ranks != list(range(len(chain))):
            fail(f"cell {cell}: ranks {ranks} are not 0..{len(chain) - 1}")
        pols = [m.policy for m in sorted(chain, key=lambda m: m.rank)]
        if [_POLICY_ORDER[p] for p in pols] != sorted(_POLICY_ORDER[p] for p in pols) or len(set(
            _POLICY_ORDER[p] for p in pols
        )) != len(pols):
            fail(f"cell {cell}: policies {pols} are not in chain order save < intermediate < nominal/goal")
        top = "goal" if cell == A.goal_cell else "nominal"
        if pols[-1] != top:
            fail(f"cell {cell}: highest mode must be {top!r}, got {pols[-1]!r}")
    for k, t in enumerate(A.transitions):
        for role in ("source", "target"):
            ref = getattr(t, role)
            if ref not in by_id:
                fail(f"transitions[{k}]: {role} {ref!r} is not a mode")
        if t.reset != "identity":
            fail(f"transitions[{k}]: reset must be 'identity', got {t.reset!r}")
        if t.kind == "switch" and by_id[t.target].rank <= by_id[t.source].rank:
            fail(f"transitions[{k}]: switch {t.source} -> {t.target} does not go up the order")
        parse_condition(t.guard_domain)


def schema_json() -> str:
    """:data:`AUTOMATON_SCHEMA` as deterministic JSON text.

    Examples
    --------
    >>> json.loads(schema_json())["$schema"]
    'https://json-schema.org/draft/2020-12/schema'
    """
    return json.dumps(AUTOMATON_SCHEMA, indent=2, sort_keys=True) + "\n"


def write_schema(path) -> Path:
    """Write :func:`schema_json` to ``path``; returns the path.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_schema(os.path.join(d, "automaton.schema.json"))
    ...     p.read_text() == schema_json()
    True
    """
    return atomic_write_text(path, schema_json())
