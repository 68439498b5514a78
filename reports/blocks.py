r"""One document, two renderings: a list of blocks written as Markdown or as a standalone HTML page.

Both renderings carry the same content (headings, paragraphs, tables, images, links), so the
HTML page has everything the Markdown has.

Notation
--------
=============  ============================================================
``block``      a tuple: ``("h1"|"h2"|"h3", text)``, ``("p", text)``,
               ``("strong", text)`` (a bold paragraph), ``("table", head, rows,
               status_cols)``, ``("img", src, alt)``, ``("links", [(href, text)])``,
               ``("linktable", head, rows)`` (a table whose cells are text or
               ``(href, text)`` links)
=============  ============================================================
"""

from __future__ import annotations

import html
import re

from reports.text import html_table, md_table

__all__ = ["PAGE_CSS", "markdown_blocks", "to_html", "to_markdown"]

#: Images never wider than the page; wide tables scroll inside their box.
PAGE_CSS = ("body{font-family:sans-serif;max-width:80em;margin:auto;padding:0 1em;line-height:1.35}"
            "img{max-width:100%;height:auto;display:block;margin:0.5em 0}"
            ".tw{overflow-x:auto;max-width:100%}table{border-collapse:collapse;margin:0.5em 0}"
            "td,th{border:1px solid #999;padding:2px 6px;vertical-align:top}th{background:#eee}"
            "code{background:#f4f4f4}.verdict{font-size:1.1em}")


def _md_link_text(text: str) -> str:
    return text.replace("[", "\\[").replace("]", "\\]")


def _md_cell(x) -> str:
    return f"[{_md_link_text(x[1])}]({x[0]})" if isinstance(x, tuple) else x


def _html_cell(x) -> str:
    e = html.escape
    return f"<td><a href='{e(x[0])}'>{e(x[1])}</a></td>" if isinstance(x, tuple) else f"<td>{e(x)}</td>"


def to_markdown(blocks) -> str:
    r"""Return the blocks as Markdown (tables escaped; see :func:`reports.text.md_table`).

    Parameters
    ----------
    blocks : list of tuple
        The document (the module's Notation lists the kinds of block).

    Returns
    -------
    str
        The Markdown text, ending in a newline.

    Examples
    --------
    >>> print(to_markdown([("h1", "T"), ("table", ("a", "b"), [("1", "2 | 3")], ())]))
    # T
    <BLANKLINE>
    | a | b |
    | --- | --- |
    | 1 | 2 \| 3 |
    <BLANKLINE>
    """
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out += ["#" * int(kind[1]) + " " + b[1], ""]
        elif kind == "p":
            out += [b[1], ""]
        elif kind == "strong":
            out += [f"**{b[1]}**", ""]
        elif kind == "table":
            out += md_table(b[1], b[2]) + [""]
        elif kind == "linktable":
            out += md_table(b[1], [[_md_cell(x) for x in r] for r in b[2]]) + [""]
        elif kind == "img":
            out += [f"![{_md_link_text(b[2])}]({b[1]})", ""]
        elif kind == "links":
            out += [f"- [{_md_link_text(text)}]({href})" for href, text in b[1]] + [""]
        else:
            raise ValueError(f"unknown block {kind!r}")
    return "\n".join(out)


def to_html(blocks, *, title: str) -> str:
    """Return the blocks as a standalone HTML page (images scaled to the page width).

    Parameters
    ----------
    blocks : list of tuple
        The document (the module's Notation lists the kinds of block).
    title : str, keyword-only
        The page's ``<title>``.

    Returns
    -------
    str
        The HTML page (with :data:`PAGE_CSS`).

    Examples
    --------
    >>> page = to_html([("img", "a.png", "a figure")], title="t")
    >>> "max-width:100%" in page and "<img src='a.png' alt='a figure'" in page
    True
    """
    e = html.escape
    body: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            body.append(f"<{kind}>{e(b[1])}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{e(b[1])}</p>")
        elif kind == "strong":
            body.append(f"<p class='verdict'><b>{e(b[1])}</b></p>")
        elif kind == "table":
            body.append("<div class='tw'>" + html_table(b[1], b[2], status_cols=b[3]) + "</div>")
        elif kind == "linktable":
            body.append("<div class='tw'><table><tr>" + "".join(f"<th>{e(h)}</th>" for h in b[1]) + "</tr>\n"
                        + "".join("<tr>" + "".join(_html_cell(x) for x in r) + "</tr>\n" for r in b[2])
                        + "</table></div>")
        elif kind == "img":
            body.append(f"<img src='{e(b[1])}' alt='{e(b[2])}' style='max-width:100%;height:auto'>")
        elif kind == "links":
            body.append("<ul>" + "".join(f"<li><a href='{e(h)}'>{e(t)}</a></li>" for h, t in b[1]) + "</ul>")
        else:
            raise ValueError(f"unknown block {kind!r}")
    return ("<!DOCTYPE html>\n<html><head><meta charset='utf-8'>"
            "<meta name='viewport' content='width=device-width, initial-scale=1'>"
            f"<title>{e(title)}</title><style>{PAGE_CSS}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


_LINK = re.compile(r"^\[(.*)\]\(([^()\s]+)\)$")
_IMG = re.compile(r"^!\[(.*)\]\(([^()\s]+)\)$")


def _md_cells(line: str) -> list:
    """Return the cells of a Markdown table row: split on unescaped ``|``, unescaped, links as ``(href, text)``."""
    cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
    return [(m.group(2), m.group(1).replace("\\[", "[").replace("\\]", "]")) if (m := _LINK.match(c)) else c
            for c in cells]


def _md_table(lines: list[str]) -> tuple:
    head = tuple(_md_cells(lines[0]))
    rows = [_md_cells(x) for x in lines[2:]]
    if any(isinstance(x, tuple) for r in rows for x in r):
        return ("linktable", head, rows)
    return ("table", head, rows, tuple(i for i, h in enumerate(head) if h == "status"))


def markdown_blocks(md: str) -> list[tuple]:
    r"""Return the blocks of Markdown written by :func:`to_markdown` or alike (the kbounds report), for :func:`to_html`.

    Headings, bold paragraphs, tables (a column named ``status`` coloured), images, list items
    (links, or paragraphs) and paragraphs (consecutive lines joined; a blank line ends one).

    Parameters
    ----------
    md : str
        The Markdown.

    Examples
    --------
    >>> markdown_blocks("# T\n\n**yes**\n\n| a | status |\n| --- | --- |\n| 1 \\| 2 | proven |\n\n![f](f.png)\n")
    [('h1', 'T'), ('strong', 'yes'), ('table', ('a', 'status'), [['1 | 2', 'proven']], (1,)), ('img', 'f.png', 'f')]
    >>> markdown_blocks("one\ntwo\n\nthree")
    [('p', 'one two'), ('p', 'three')]
    """
    out: list[tuple] = []
    lines = md.split("\n")
    k = 0
    while k < len(lines):
        line = lines[k].rstrip()
        if not line:  # a paragraph ends here
            out.append(("sep",))
            k += 1
        elif line.startswith("|"):
            j = k
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            out.append(_md_table(lines[k:j]))
            k = j
        else:
            out.append(_md_line(line, out))
            k += 1
    return [b for b in out if b is not None and b[0] != "sep"]


def _md_line(line: str, out: list) -> tuple | None:
    """Return one line that is not a table row as a block (``None`` when it continues the paragraph before it)."""
    heading = re.match(r"^(#{1,3}) (.*)$", line)
    if heading:
        return (f"h{len(heading.group(1))}", heading.group(2))
    if line.startswith("**") and line.endswith("**") and len(line) > 4:
        return ("strong", line[2:-2])
    if (m := _IMG.match(line)):
        return ("img", m.group(2), m.group(1))
    if line.startswith("- "):
        m = _LINK.match(line[2:])
        if m:
            if out and out[-1][0] == "links":
                out[-1][1].append((m.group(2), m.group(1)))
                return None
            return ("links", [(m.group(2), m.group(1))])
        return ("p", line[2:])
    if out and out[-1][0] == "p":
        out[-1] = ("p", out[-1][1] + " " + line)
        return None
    return ("p", line)
