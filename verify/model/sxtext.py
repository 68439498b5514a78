r"""SpaceEx expression text built directly from numbers: sums, products, powers, polynomials.

A tiny text algebra for :mod:`verify.model.closed_form` (no computer algebra): each
:class:`Text` is an expression string with its precedence, so operators add the
parentheses they need and no others.  Numbers are written exactly and as short as Python's
``repr`` (the shortest text that reads back to the same float).  Polynomials in two
variables are dicts ``{(i, j): coefficient}`` printed in nested (Horner) form.

Notation
--------
=============  ===================================================
``Text``       an expression string and its precedence
``poly``       ``{(i, j): c}``: :math:`\sum c\, s_0^i s_1^j`
=============  ===================================================

Examples
--------
>>> x, y = Text("x"), Text("y")
>>> combine([(2.0, x), (-1.0, mul(x, y))], 0.5).text
'2.0*x - x*y + 0.5'
>>> div(number(1.0), combine([(1.0, x), (1.0, y)])).text
'1.0/(x + y)'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from potnav.errors import InputError

#: The documented API; the other functions (number, mul, div, power, sqrt, horner and the
#: polynomial helpers) are building blocks of :mod:`verify.model.closed_form`.
__all__ = ["Text", "spaceex_number", "combine"]

ADD, MUL, POW, ATOM = 1, 2, 3, 4


@dataclass(frozen=True)
class Text:
    """An expression's text and its precedence (``ADD < MUL < POW < ATOM``)."""

    text: str
    prec: int = ATOM
    neg: Text | None = None  # set when the text is ``-neg`` (a sum writes it as ``- neg``)

    def wrap(self, prec: int) -> str:
        """Return the text, in parentheses if it binds looser than ``prec``.

        Parameters
        ----------
        prec : int
            Precedence the context needs.
        """
        return self.text if self.prec >= prec else f"({self.text})"


def _finite(v) -> float:
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"cannot write the non-finite number {f!r}")
    return f


def spaceex_number(v) -> str:
    """Return a float as exact SpaceEx text (``repr``; negative numbers in parentheses).

    Parameters
    ----------
    v : float

    Examples
    --------
    >>> spaceex_number(0.1), spaceex_number(-2.0)
    ('0.1', '(-2.0)')
    """
    f = _finite(v)
    return repr(f) if f >= 0 else f"({f!r})"


def number(v) -> Text:
    """Return a number as text (negative numbers bind like a sum)."""
    f = _finite(v)
    return Text(repr(f)) if f >= 0 else Text(repr(f), ADD, Text(repr(-f)))


def combine(terms, const: float = 0.0) -> Text:
    """``sum c * t + const`` with zero terms dropped and unit coefficients written bare.

    Parameters
    ----------
    terms : iterable of (float, Text or None)
        Coefficients and expressions (``None`` entries are zero and dropped).
    const : float
    """
    live = [(-_finite(c), t.neg) if t.neg is not None else (_finite(c), t)
            for c, t in terms if t is not None and float(c) != 0.0]
    const = _finite(const)
    if not live:
        return number(const)
    if len(live) == 1 and const == 0.0 and live[0][0] == 1.0:
        return live[0][1]
    parts = []
    for c, t in live:
        if abs(c) == 1.0:
            body = t.text if (t.prec > ADD or (c > 0 and not t.text.startswith("-"))) else f"({t.text})"
        else:
            body = f"{abs(c)!r}*{t.wrap(MUL)}"
        parts.append(("-" if c < 0 else "+", body))
    if const != 0.0:
        parts.append(("-" if const < 0 else "+", repr(abs(const))))
    if len(parts) == 1:
        if parts[0][0] == "+":
            return Text(parts[0][1], MUL)
        return Text("-" + parts[0][1], ADD, Text(parts[0][1], MUL))
    return Text(("-" if parts[0][0] == "-" else "") + parts[0][1] + "".join(f" {s} {b}" for s, b in parts[1:]), ADD)


def mul(*factors) -> Text:
    """Product; ``None`` factors are 1."""
    fs = [f for f in factors if f is not None and f.text != "1.0"]
    if not fs:
        return Text("1.0")
    if len(fs) == 1:
        return fs[0]
    if fs[0].neg is not None:  # -a*b*... (a sum then writes "- a*b*...")
        body = mul(fs[0].neg, *fs[1:])
        return Text("-" + body.text, ADD, body)
    return Text("*".join(f.wrap(MUL) for f in fs), MUL)


def div(a: Text, b: Text) -> Text:
    """Quotient ``a / b``."""
    return Text(f"{a.wrap(MUL)}/{b.wrap(POW)}", MUL)


def power(a: Text, k: int) -> Text:
    """Integer power ``a ^ k`` (``k >= 1``)."""
    return a if k == 1 else Text(f"{a.wrap(ATOM)}^{int(k)}", POW)


def sqrt(a: Text) -> Text:
    """Square root."""
    return Text(f"sqrt({a.text})")


# ----------------------------------------------------------------- polynomials in two variables
def poly_add(*ps) -> dict:
    """Sum of polynomials."""
    out: dict = {}
    for p in ps:
        for k, c in p.items():
            out[k] = out.get(k, 0.0) + c
    return out


def poly_scale(p: dict, c: float) -> dict:
    """``c * p``."""
    return {k: c * v for k, v in p.items()}


def poly_mul(a: dict, b: dict) -> dict:
    """Product of polynomials."""
    out: dict = {}
    for (i, j), c in a.items():
        for (k, m), d in b.items():
            out[(i + k, j + m)] = out.get((i + k, j + m), 0.0) + c * d
    return out


def poly_diff(p: dict, var: int) -> dict:
    """Partial derivative in variable ``var`` (0 or 1)."""
    out: dict = {}
    for (i, j), c in p.items():
        e = (i, j)[var]
        if e:
            out[(i - 1, j) if var == 0 else (i, j - 1)] = c * e
    return out


def horner(coeffs: dict, t: Text) -> Text | None:
    """``sum_k coeffs[k] t^k`` in nested form (``coeffs``: power -> Text); ``None`` if empty."""
    live = {k: v for k, v in coeffs.items() if v is not None}
    if not live:
        return None
    acc, pending = None, 0
    for k in range(max(live), -1, -1):
        if acc is not None:
            pending += 1
        a = live.get(k)
        if a is not None:
            if acc is not None:
                acc = combine([(1.0, mul(acc, power(t, pending))), (1.0, a)])
                pending = 0
            else:
                acc = a
    return acc if pending == 0 else mul(acc, power(t, pending))


def poly_text(p: dict, s0: Text, s1: Text) -> Text | None:
    """Return a polynomial in ``(s0, s1)`` in nested form (Horner in ``s0``, then ``s1``); ``None`` if zero."""
    rows: dict = {}
    for (i, j), c in p.items():
        if c != 0.0:
            rows.setdefault(i, {})[j] = c
    return horner({i: _number_horner(r, s1) for i, r in rows.items()}, s0)


def _number_horner(coeffs: dict, t: Text) -> Text:
    """``sum_k coeffs[k] t^k`` (float coefficients, signs written as operators)."""
    top = max(coeffs)
    a, T, pending = coeffs[top], None, 0  # the value so far is a * T * t^pending

    def times_power(T, pending):
        return T if pending == 0 else (power(t, pending) if T is None else mul(T, power(t, pending)))

    for k in range(top - 1, -1, -1):
        pending += 1
        c = coeffs.get(k, 0.0)
        if c != 0.0:
            a, T, pending = 1.0, combine([(a, times_power(T, pending))], c), 0
    T = times_power(T, pending)
    return number(a) if T is None else combine([(a, T)])
