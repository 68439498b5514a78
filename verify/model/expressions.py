r"""The expression grammar of the hybrid automaton: tokens, parser, evaluation, linear forms.

Expressions over the state ``x, y, vx, vy`` with ``+ - * / ^``, ``sqrt``, ``abs`` and the cell
functions ``X1 .. DX22``; conditions are comparisons joined by ``&``.  Parsed to small trees
(never evaluated as Python code), evaluated on arrays of states.

Notation as in :mod:`verify.model.automaton`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import operator
import re
from typing import Any

import numpy as np

from potnav.errors import FormatError, InputError

__all__ = ['BUILTINS', 'CELL_FUNCTIONS', 'evaluate_condition', 'evaluate_expression', 'linear_of', 'MAX_EXPRESSION_DEPTH', 'parse_condition', 'parse_expression', 'relation_holds', 'RELATIONS', 'VARIABLES']


#: State variables, in the order of :attr:`Linear.coeffs`.
VARIABLES = ("x", "y", "vx", "vy")


#: Relations of a comparison, ``lhs REL rhs``.
RELATIONS = (">=", ">", "==", "<=", "<")


#: Cell functions of the grammar (two arguments ``x, y``).
CELL_FUNCTIONS = ("X1", "X2", "DX11", "DX12", "DX21", "DX22")


BUILTINS = ("sqrt", "abs")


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
                if val not in CELL_FUNCTIONS + BUILTINS:
                    raise FormatError(f"unknown function {val!r} in {self.text[:60]!r}")
                self.take("(")
                args = [self.expr()]
                while self.peek() == ("op", ","):
                    self.take()
                    args.append(self.expr())
                self.take(")")
                arity = 1 if val in BUILTINS else 2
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

    Parameters
    ----------
    text : str
        The condition.
    max_depth : int, keyword-only
        Deepest nesting allowed in each comparison.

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


_BUILTIN_CALLS = {"sqrt": np.sqrt, "abs": np.abs}
_BINARY_OPS = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": np.divide}  # else "^": np.power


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
        if node[1] in _BUILTIN_CALLS:
            return _BUILTIN_CALLS[node[1]](args[0])
        if node[1] not in fns:
            raise InputError(f"cell function {node[1]} needs functions= (see cell_functions)")
        return fns[node[1]](*args)
    a, b = _eval(node[2], env, fns), _eval(node[3], env, fns)
    return _BINARY_OPS.get(node[1], np.power)(a, b)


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

    Parameters
    ----------
    text : str
        A condition (comparisons joined by ``&``) in the grammar.
    state : array_like, shape (..., 4)
        States ``(x, y, vx, vy)``.
    functions : dict or None, keyword-only
        Cell functions by name (:func:`cell_functions`), needed only if used.
    tol : float, keyword-only
        Slack of every comparison.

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
            ok &= relation_holds(d, rel, tol)
    return ok


def relation_holds(d, rel: str, tol: float):
    """Return whether ``d REL 0`` holds up to ``tol`` (in the lenient direction), elementwise.

    Parameters
    ----------
    d : array_like
        Left-hand sides minus right-hand sides.
    rel : str
        One of ``>=``, ``>``, ``==``, ``<=``, ``<``.
    tol : float
        Allowed violation.
    """
    if rel == ">=":
        return d >= -tol
    if rel == ">":
        return d > -tol
    if rel == "==":
        return np.abs(d) <= tol
    if rel == "<=":
        return d <= tol
    return d < tol


def linear_of(node):
    """(coeffs dict, const) if ``node`` is affine in the variables, else None.

    Parameters
    ----------
    node : tuple
        A parsed expression tree (:func:`parse_expression`).
    """
    tag = node[0]
    if tag == "num":
        return {}, node[1]
    if tag == "var":
        return {node[1]: 1.0}, 0.0
    if tag == "neg":
        r = linear_of(node[1])
        return None if r is None else ({k: -v for k, v in r[0].items()}, -r[1])
    if tag == "bin" and node[1] in "+-*":
        a, b = linear_of(node[2]), linear_of(node[3])
        if a is None or b is None:
            return None
        return _linear_product(a, b) if node[1] == "*" else _linear_sum(a, b, 1.0 if node[1] == "+" else -1.0)
    return None


def _linear_sum(a, b, s: float):
    """Return ``a + s b`` of two affine forms ``(coeffs, const)``."""
    co = dict(a[0])
    for k, v in b[0].items():
        co[k] = co[k] + s * v if k in co else s * v
    return co, a[1] + s * b[1]


def _linear_product(a, b):
    """Return ``a b`` of two affine forms if one is a constant, else None."""
    if not a[0]:
        return {k: a[1] * v for k, v in b[0].items()}, a[1] * b[1]
    if not b[0]:
        return {k: b[1] * v for k, v in a[0].items()}, a[1] * b[1]
    return None
