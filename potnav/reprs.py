"""Short ``repr`` texts for the objects that hold arrays (cells, deployments, results).

A default dataclass ``repr`` prints every array in full: ``print(deployment)`` of a maze
filled screens.  These helpers print what identifies an object instead: sizes, a few
scalars, arrays by their shape.

Notation
--------
=========  ==========================================================
``value``  any attribute value; arrays are shown as ``<array (n, 2)>``
=========  ==========================================================
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

__all__ = ["brief", "brief_repr", "point_text"]

#: Sequences longer than this (or holding arrays) are shown by their length.
_SHORT = 4


def point_text(p) -> str:
    """Return a point ``(2,)`` as ``(x, y)`` with 6 significant digits.

    Parameters
    ----------
    p : array_like, shape (2,)
        The point.

    Returns
    -------
    str
        ``(x, y)``, each with ``.6g``.

    Examples
    --------
    >>> point_text([9.0, 7.123456789])
    '(9, 7.12346)'
    """
    x, y = np.asarray(p, dtype=float).reshape(2).tolist()
    return f"({x:.6g}, {y:.6g})"


def brief(value) -> str:
    """Return a short text of ``value``: scalars rounded, arrays and long sequences by their size.

    Parameters
    ----------
    value : object
        Any attribute value: arrays by their shape (a 0-d array by its value), booleans,
        integers, floats to 6 significant digits, strings up to 40 characters, short tuples
        and lists item by item, longer ones (or holding arrays) by their length, mappings by
        their size, anything else by its type.

    Returns
    -------
    str
        The text.

    Examples
    --------
    >>> brief(np.zeros((63, 2))), brief(0.1 + 0.2), brief((1, None)), brief(tuple(range(9)))
    ('<array (63, 2)>', '0.3', '(1, None)', '<9 items>')
    >>> brief({"V_b": 1.0})
    '<dict of 1>'
    """
    if isinstance(value, np.ndarray):
        if value.ndim == 0:
            return brief(value.item())
        return f"<array {value.shape}>"
    if isinstance(value, (bool, np.bool_)) or value is None:
        return repr(bool(value)) if value is not None else "None"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}" if math.isfinite(value) else repr(float(value))
    if isinstance(value, str):
        return repr(value) if len(value) <= 40 else repr(value[:37] + "...")
    if isinstance(value, (tuple, list)):
        if len(value) > _SHORT or any(isinstance(v, (np.ndarray, tuple, list)) for v in value):
            return f"<{len(value)} items>"
        inner = ", ".join(brief(v) for v in value)
        return f"({inner}{',' if len(value) == 1 else ''})"
    if isinstance(value, Mapping):
        return f"<dict of {len(value)}>"
    return f"<{type(value).__name__}>"


def brief_repr(obj, names=None, *, extra=None) -> str:
    """Return ``Name(a=..., b=...)`` from the attributes ``names`` of ``obj``, then the items of ``extra``.

    Used as a dataclass's ``__repr__`` (``__repr__ = brief_repr``): every field, each by
    :func:`brief`.

    Parameters
    ----------
    obj : object
        The object; its type's name starts the text.
    names : sequence of str, optional
        The attributes shown, in order (default: every dataclass field with ``repr=True``).
    extra : mapping of str to object, keyword-only, optional
        More ``name=value`` items shown after the attributes: a string as it is (pre-formatted),
        any other value through :func:`brief` (default: none).

    Returns
    -------
    str
        The text, one line.

    Examples
    --------
    >>> @dataclasses.dataclass(eq=False)
    ... class R:
    ...     status: np.ndarray
    ...     K: float = 20.0
    ...     __repr__ = brief_repr
    >>> R(np.array(["reached_goal"] * 100))
    R(status=<array (100,)>, K=20)
    >>> brief_repr(R(np.zeros(3)), ["K"], extra={"trajectories": 3, "note": "ok"})
    'R(K=20, trajectories=3, note=ok)'
    """
    if names is None:
        names = [f.name for f in dataclasses.fields(obj) if f.repr]
    parts = [f"{n}={brief(getattr(obj, n))}" for n in names]
    parts += [f"{k}={v if isinstance(v, str) else brief(v)}" for k, v in (extra or {}).items()]
    return f"{type(obj).__name__}({', '.join(parts)})"
