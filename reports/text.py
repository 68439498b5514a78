r"""Text helpers of the reports: numbers with units, escaped Markdown, HTML tables.

Nothing here imports potnav or verify.

Notation
--------
=========  ==========================================================
``x``      a number of the document (non-finite ones are strings there)
``unit``   a unit appended after a space (``"m"``, ``"m/s"``, ``"s"``)
=========  ==========================================================
"""

from __future__ import annotations

import html
import math

__all__ = [
    "STATUS_COLORS",
    "STATUS_RANK",
    "html_table",
    "md_escape",
    "md_table",
    "num",
    "pct",
    "plural",
    "point",
    "worst_status",
]

STATUS_COLORS = {"proven": "#4daf4a", "estimated": "#a6d96a", "falsified": "#e41a1c", "failed": "#984ea3",
                 "unknown": "#bdbdbd"}
#: Worst first: a cell's status is the lowest-ranked status of its checks.
STATUS_RANK = {"falsified": 0, "failed": 1, "unknown": 2, "estimated": 3, "proven": 4}


def worst_status(statuses, *, empty: str = "unknown") -> str:
    """Return the worst of ``statuses`` (``empty`` when there is none).

    Parameters
    ----------
    statuses : iterable of str
        Statuses of :data:`STATUS_RANK`.
    empty : str, keyword-only, optional
        The result without statuses (default ``"unknown"``).

    Returns
    -------
    str
        The worst status.

    Examples
    --------
    >>> worst_status(["proven", "estimated"]), worst_status([])
    ('estimated', 'unknown')
    """
    statuses = list(statuses)
    return min(statuses, key=STATUS_RANK.__getitem__) if statuses else empty


def num(x, unit: str = "", *, digits: int = 4) -> str:
    """``x`` with ``digits`` significant digits and its unit; ``None`` is a dash.

    Parameters
    ----------
    x : float, int, bool, str or None
        The value (a string is shown as it is, a bool as yes/no).
    unit : str, optional
        Appended after a space (default: none).
    digits : int, keyword-only, optional
        Significant digits (default 4).

    Returns
    -------
    str
        The text.

    Examples
    --------
    >>> num(1763.3259094253222), num(0.1, "m"), num(None), num("inf", "m/s"), num(3, "s")
    ('1763', '0.1 m', '-', 'inf m/s', '3 s')
    """
    if x is None:
        return "-"
    if isinstance(x, str):
        s = x
    elif isinstance(x, bool):
        s = "yes" if x else "no"
    elif isinstance(x, int):
        s = str(x)
    else:
        xf = float(x)
        s = format(xf, f".{digits}g") if math.isfinite(xf) else str(xf)
    return f"{s} {unit}" if unit else s


def plural(n: int, noun: str, *, every: bool = False) -> str:
    """Return ``n noun`` with the noun's plural when ``n != 1`` (``every``: "all n nouns" / "the one noun").

    Parameters
    ----------
    n : int
        How many.
    noun : str
        Singular; its plural adds an ``s``.
    every : bool, keyword-only
        Say "all" (or "the one").

    Examples
    --------
    >>> plural(1, "cell"), plural(3, "cell"), plural(1, "cell", every=True), plural(2, "cell", every=True)
    ('1 cell', '3 cells', 'the one cell', 'all 2 cells')
    """
    if every:
        return f"the one {noun}" if n == 1 else f"all {n} {noun}s"
    return f"{n} {noun}" + ("" if n == 1 else "s")


def pct(x) -> str:
    """Return a fraction as a percentage with one decimal; ``None`` is a dash.

    Parameters
    ----------
    x : float, str or None
        A fraction (a string or ``None`` is a dash).

    Returns
    -------
    str
        The percentage.

    Examples
    --------
    >>> pct(0.05), pct(None)
    ('5.0%', '-')
    """
    return "-" if x is None or isinstance(x, str) else f"{100 * x:.1f}%"


def point(p, unit: str = "m") -> str:
    """Return a point ``(x, y)`` with 4 significant digits.

    Parameters
    ----------
    p : array_like, shape (2,), or None
        The point.
    unit : str, optional
        Appended after a space (default ``"m"``; empty for none).

    Returns
    -------
    str
        ``(x, y) unit``, or a dash for ``None``.

    Examples
    --------
    >>> point([3.5, 0.5])
    '(3.5, 0.5) m'
    """
    return "-" if p is None else f"({num(p[0])}, {num(p[1])})" + (f" {unit}" if unit else "")


def md_escape(text) -> str:
    r"""``text`` safe inside a Markdown table cell: ``|`` escaped, line breaks as spaces.

    Parameters
    ----------
    text : object
        The cell's content (converted with ``str``).

    Returns
    -------
    str
        The escaped text.

    Examples
    --------
    >>> md_escape("a | b\nc")
    'a \\| b c'
    """
    return str(text).replace("\\|", "|").replace("|", "\\|").replace("\r", " ").replace("\n", " ")


def md_table(head, rows) -> list[str]:
    r"""Return a Markdown table, every cell escaped (the same column count on every row).

    Parameters
    ----------
    head : sequence of str
        Column names.
    rows : iterable of sequence
        The rows, each as many cells as ``head`` (``ValueError`` otherwise).

    Returns
    -------
    list of str
        The table's lines.

    Examples
    --------
    >>> md_table(("a", "b"), [("1", "x | y")])
    ['| a | b |', '| --- | --- |', '| 1 | x \\| y |']
    """
    head = tuple(head)
    lines = ["| " + " | ".join(md_escape(h) for h in head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for r in rows:
        r = tuple(r)
        if len(r) != len(head):
            raise ValueError(f"table row of {len(r)} cells under {len(head)} columns")
        lines.append("| " + " | ".join(md_escape(x) for x in r) + " |")
    return lines


def html_table(head, rows, *, status_cols=()) -> str:
    """Return an HTML table; the cells of ``status_cols`` are coloured by their status.

    Parameters
    ----------
    head : sequence of str
        Column names.
    rows : iterable of sequence
        The rows, each as many cells as ``head``.
    status_cols : iterable of int, keyword-only, optional
        Columns whose cells are statuses, coloured (default: none).

    Returns
    -------
    str
        The ``<table>`` element.

    Examples
    --------
    >>> html_table(("a",), [("proven",)], status_cols=(0,)).count("background:#4daf4a")
    1
    """
    e = html.escape
    cols = set(status_cols)

    def td(i, x):
        style = f" style='background:{STATUS_COLORS[x]}'" if i in cols and x in STATUS_COLORS else ""
        return f"<td{style}>{e(str(x))}</td>"

    return ("<table><tr>" + "".join(f"<th>{e(str(h))}</th>" for h in head) + "</tr>\n"
            + "".join("<tr>" + "".join(td(i, x) for i, x in enumerate(r)) + "</tr>\n" for r in rows)
            + "</table>\n")
