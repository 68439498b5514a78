r"""Render a certificate document (plain data) to Markdown, HTML and figures.

Only the document is read: a certificate made elsewhere renders the same.

Notation
--------
============  ===================================================
``doc``       the certificate (``certificate.json`` parsed)
``status``    proven / estimated / falsified / failed / unknown
============  ===================================================
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
from matplotlib.patches import FancyArrowPatch, Polygon

from reports.figures import new_figure, save_png
from reports.io import atomic_write_text

__all__ = ["render_markdown", "render_html", "render_figures", "render_all", "STATUS_COLORS", "RENDERED_FIGURES",
           "linked_figures", "without_figures"]

STATUS_COLORS = {"proven": "#4daf4a", "estimated": "#a6d96a", "falsified": "#e41a1c", "failed": "#984ea3",
                 "unknown": "#bdbdbd"}
_RANK = {"falsified": 0, "failed": 1, "unknown": 2, "estimated": 3, "proven": 4}


def _cell_status(cell: dict) -> str:
    checks = cell.get("checks", [])
    if not checks:
        return "unknown"
    return min((c["status"] for c in checks), key=_RANK.__getitem__)


def _num(x, fmt: str = ".3g") -> str:
    """A number of the document (non-finite ones are strings there; ``None`` is a dash)."""
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    return format(x, fmt)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _state(s) -> str:
    if not s:
        return "-"
    q, v = s["q"], s["qdot"]
    return f"q=({q[0]:.4g}, {q[1]:.4g}) qdot=({v[0]:.4g}, {v[1]:.4g})"


_SAVABLE_HEAD = ("cell", "status", "savable (labels)", "exact braking", "set B", "SOS degree", "solver / status",
                 "tolerances (eig / res)", "min Gram eig", "max residual", "covered", "false pos. / inside",
                 "FP bound")


def _finite(values) -> list:
    return [v for v in values if not isinstance(v, str)]


def _savable_row(cell: dict, sv: dict) -> tuple:
    """A cell's ``savable`` entry as strings, in :data:`_SAVABLE_HEAD` order."""
    eigs, res = _finite(sv["min_eigs"]), _finite(sv["residuals"])
    fp = "-" if sv["false_positives"] is None else f"{sv['false_positives']} / {sv['n_inside']}"
    bound = "-" if sv["fp_upper"] is None else f"{_num(sv['fp_upper'])} ({_pct(sv['confidence'])})"
    return (str(cell["id"]), sv["status"], _pct(sv["savable_fraction"]), _pct(sv["exact_fraction"]),
            _pct(sv["braking_fraction"]), str(sv["degree"]), f"{sv['solver']} / {sv['solver_status']} "
            f"({sv['sos_status']})", f"{_num(sv['eig_tol'])} / {_num(sv['res_tol'])}",
            _num(min(eigs)) if eigs else "nan", _num(max(res)) if res else "nan",
            _pct(sv["coverage"]), fp, bound)


def _rows(doc: dict, key: str, row) -> list[tuple]:
    """``row(cell, entry)`` for every cell with an entry ``key``."""
    return [row(cell, cell[key]) for cell in doc["cells"] if cell.get(key) is not None]


_HANDOFF_HEAD = ("cell -> target", "face", "status", "save", "intermediate", "nominal", "landing (none / save / "
                 "intermediate / nominal)", "miss bound (S)", "failing state (not in S)")


def _handoff_row(cell: dict, h: dict) -> tuple:
    """An outlet cell's ``handoff`` entry as strings, in :data:`_HANDOFF_HEAD` order."""
    d, land = h["domains"], h["landing"]
    dom = [f"{d[k]['status']} ({d[k]['hits']}/{d[k]['hits'] + d[k]['misses']})"
           for k in ("save", "intermediate", "nominal")]
    return (f"{cell['id']} -> {h['target']}", str(h["face"]), h["status"], *dom,
            " / ".join(str(land[k]) for k in ("none", "save", "intermediate", "nominal")),
            f"{_num(h['miss_upper'])} ({_pct(h['confidence'])})", _state(h["state"]))


def _limits_intro(lim: dict) -> str:
    return (f"V_max = {lim['V_max']:g}, U_max = {lim['U_max']:g}, K = {lim['K']:g}, field `{lim['field_kind']}`. "
            "Per cell: the savable fraction of the training samples (labels at the training deceleration), of the "
            "exact braking savable set and of the MATH §5 set B (at U_max); the SOS inner estimate {p >= level} "
            "(containment proven when the solver is optimal and every Gram matrix rechecks: smallest eigenvalue "
            ">= -eig tol, coefficient residual <= res tol); its coverage of the savable fresh samples and its false "
            "positives with a Clopper-Pearson bound. Per outlet: where the exit states land among the target's "
            "domains (save = braking set S only, intermediate = S and |v| <= V_max, nominal = that and "
            "|u_nom| <= U_max); the hand-off holds when they land in S. Save and intermediate are proven where the "
            "separable worst case over outlet x direction arc x speed holds, else sampled; nominal is only sampled. "
            "Every sampled count carries a Clopper-Pearson bound on the miss rate; JSON holds the per-constraint "
            "Gram eigenvalues and residuals and a state for every falsified domain.")


def _markdown_limits(doc: dict) -> list[str]:
    lim = doc.get("limits")
    if lim is None:
        return []
    lines = ["## Speed and acceleration limits", "", _limits_intro(lim), "", "### Savable sets per cell", ""]
    lines += _md_table(_SAVABLE_HEAD, _rows(doc, "savable", _savable_row))
    lines += ["", "### Hand-offs per outlet", ""]
    lines += _md_table(_HANDOFF_HEAD, _rows(doc, "handoff", _handoff_row))
    lines += ["", "### Savable-set slices", "", lim["figures_note"] + ".", ""]
    for cell in doc["cells"]:
        fig = cell.get("savable", {}).get("figure")
        if fig:
            lines += [f"![cell {cell['id']} savable-set slices]({fig})", ""]
    if lim.get("hybrid_figure"):
        lines += ["### The hybrid automaton from random starts", "", _HYBRID_NOTE, "",
                  f"![hybrid runs]({lim['hybrid_figure']})", ""]
    return lines


_HYBRID_NOTE = ("Check hybrid.runs: the whole deployment simulated under the limits (Save, intermediate and "
                "nominal modes; switches only up a cell's order; hand-offs into the target's highest mode), "
                "coloured by the mode in force; ends other than reaching the goal are marked with their status.")


def _md_table(head, rows) -> list[str]:
    return ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"] + [
        "| " + " | ".join(r) + " |" for r in rows]


def _html_table(head, rows, status_col: int | None = None) -> str:
    e = html.escape

    def td(i, x):
        style = f" style='background:{STATUS_COLORS[x]}'" if i == status_col and x in STATUS_COLORS else ""
        return f"<td{style}>{e(x)}</td>"

    return ("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"
            + "".join("<tr>" + "".join(td(i, x) for i, x in enumerate(r)) + "</tr>" for r in rows) + "</table>\n")


def _html_limits(doc: dict) -> str:
    lim = doc.get("limits")
    if lim is None:
        return ""
    e = html.escape
    figs = "".join(f"<img src='{e(c['savable']['figure'])}' alt='cell {c['id']} savable-set slices'>\n"
                   for c in doc["cells"] if c.get("savable", {}).get("figure"))
    return ("<h2>Speed and acceleration limits</h2>\n" f"<p>{e(_limits_intro(lim))}</p>\n"
            "<h3>Savable sets per cell</h3>\n" + _html_table(_SAVABLE_HEAD, _rows(doc, "savable", _savable_row), 1)
            + "<h3>Hand-offs per outlet</h3>\n" + _html_table(_HANDOFF_HEAD, _rows(doc, "handoff", _handoff_row), 2)
            + f"<h3>Savable-set slices</h3>\n<p>{e(lim['figures_note'])}.</p>\n" + figs
            + (f"<h3>The hybrid automaton from random starts</h3>\n<p>{e(_HYBRID_NOTE)}</p>\n"
               f"<img src='{e(lim['hybrid_figure'])}' alt='hybrid runs'>\n" if lim.get("hybrid_figure") else ""))


def _component_rows(doc: dict) -> list[tuple]:
    """One row per part of the free space: id, status, area, cells (deployed or unreachable ids)."""
    return [(str(c["component"]), c["status"], _num(c["area"], ".6g"),
             ", ".join(str(i) for i in c["cells"] + c["unreachable_cells"]) or "-")
            for c in doc.get("components", [])]


_COMPONENT_HEAD = ("component", "status", "area", "cells")
_COMPONENT_NOTE = ("Parts of the free space: the goal's is certified; the others are not connected to it "
                   "(no chain of cells leads to the goal), so they are unreachable and not certified. "
                   "The verdict is about the goal's part.")


def _verdict(doc: dict) -> str:
    s = doc["summary"]
    return s.get("message") or ("every check holds" if s["holds"] else "NOT every check holds")


def _markdown_components(doc: dict) -> list[str]:
    rows = _component_rows(doc)
    if len(rows) < 2:
        return []
    return ["## Components", "", _COMPONENT_NOTE, ""] + _md_table(_COMPONENT_HEAD, rows) + [""]


def _html_components(doc: dict) -> str:
    rows = _component_rows(doc)
    if len(rows) < 2:
        return ""
    return f"<h2>Components</h2>\n<p>{html.escape(_COMPONENT_NOTE)}</p>\n" + _html_table(_COMPONENT_HEAD, rows)


def render_markdown(doc: dict) -> str:
    """The certificate as Markdown (checks table, per-cell table, figures).

    Examples
    --------
    >>> doc = {"inputs": {"path": "m.wkt", "sha256": "ab", "kind": "free space"}, "parameters": {},
    ...        "cells": [], "goal_cell": 0, "checks": [], "summary": {"holds": True, "counts": {}}}
    >>> render_markdown(doc).splitlines()[0]
    '# potnav certificate: m.wkt'
    """
    inp = doc["inputs"]
    lines = [f"# potnav certificate: {inp['path']}", ""]
    verdict = _verdict(doc)
    lines += [f"**Verdict: {verdict}.** Input `{inp['path']}` ({inp['kind']}), sha256 `{inp['sha256']}`.", ""]
    counts = doc["summary"].get("counts", {})
    if counts:
        lines += ["Statuses: " + ", ".join(f"{k} {counts[k]}" for k in STATUS_COLORS if counts.get(k)), ""]
    if doc.get("parameters"):
        lines += ["Parameters: " + ", ".join(f"{k} = {v:g}" for k, v in sorted(doc["parameters"].items())), ""]
    lines += ["## Checks", "", "| check | status | method | result |", "| --- | --- | --- | --- |"]
    for c in doc["checks"]:
        lines.append(f"| `{c['name']}` | **{c['status']}** | {c['method']} | {c['message']} |")
    lines += ["", "Statuses: *proven* = a sound computation; *estimated* = supported by samples, not proven; "
              "*falsified* = a counterexample is in the evidence of `certificate.json`.", ""]
    lines += ["## Cells", "", "| cell | vertices | target | outlet | status |", "| --- | --- | --- | --- | --- |"]
    for cell in doc["cells"]:
        tgt = "goal" if cell["id"] == doc["goal_cell"] else cell["target"]
        lines.append(f"| {cell['id']} | {len(cell['vertices'])} | {tgt} | {cell['outlet']} | {_cell_status(cell)} |")
    lines += [""] + _markdown_components(doc) + _markdown_limits(doc)
    lines += ["## Figures", "", "![decomposition and order](decomposition.png)", "",
              "![per-cell status](cell_status.png)", ""]
    return "\n".join(lines)


def render_html(doc: dict) -> str:
    """The certificate as a standalone HTML page."""
    e = html.escape
    inp = doc["inputs"]
    verdict = _verdict(doc)
    rows = "".join(
        f"<tr><td><code>{e(c['name'])}</code></td><td style='background:{STATUS_COLORS[c['status']]}'>"
        f"{e(c['status'])}</td><td>{e(c['method'])}</td><td>{e(c['message'])}</td></tr>"
        for c in doc["checks"])
    cells = "".join(
        f"<tr><td>{cell['id']}</td><td>{len(cell['vertices'])}</td>"
        f"<td>{'goal' if cell['id'] == doc['goal_cell'] else cell['target']}</td><td>{cell['outlet']}</td>"
        f"<td style='background:{STATUS_COLORS[_cell_status(cell)]}'>{_cell_status(cell)}</td></tr>"
        for cell in doc["cells"])
    return (
        "<!DOCTYPE html>\n<html><head><meta charset='utf-8'>"
        f"<title>potnav certificate: {e(inp['path'])}</title>"
        "<style>body{font-family:sans-serif;max-width:70em;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #999;padding:2px 6px}</style></head><body>\n"
        f"<h1>potnav certificate: {e(inp['path'])}</h1>\n<p><b>Verdict: {e(verdict)}.</b> "
        f"Input <code>{e(inp['path'])}</code> ({e(inp['kind'])}), sha256 <code>{e(inp['sha256'])}</code>.</p>\n"
        "<h2>Checks</h2>\n<table><tr><th>check</th><th>status</th><th>method</th><th>result</th></tr>"
        f"{rows}</table>\n<h2>Cells</h2>\n<table><tr><th>cell</th><th>vertices</th><th>target</th>"
        f"<th>outlet</th><th>status</th></tr>{cells}</table>\n{_html_components(doc)}{_html_limits(doc)}"
        "<h2>Figures</h2>\n"
        "<img src='decomposition.png' alt='decomposition and order'>\n"
        "<img src='cell_status.png' alt='per-cell status'>\n</body></html>\n"
    )


def _cells_axes(doc, ax, *, colors=None):
    for cell in doc["cells"]:
        v = np.asarray(cell["vertices"], dtype=float)
        fc = "none" if colors is None else colors[cell["id"]]
        ax.add_patch(Polygon(v, closed=True, facecolor=fc, edgecolor="0.4", lw=0.6, alpha=0.85))
    far = doc.get("unreachable_cells", [])
    for cell in far:  # cells of components not connected to the goal: hatched grey
        ax.add_patch(Polygon(np.asarray(cell["vertices"], float), closed=True, facecolor="0.92", edgecolor="0.6",
                             hatch="//", lw=0.6))
    allv = np.concatenate([np.asarray(c["vertices"], float) for c in doc["cells"] + far])
    lo, hi = allv.min(0), allv.max(0)
    pad = 0.03 * float((hi - lo).max())
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")


def render_figures(doc: dict, out: Path) -> list[Path]:
    """``decomposition.png`` (order arrows, outlet faces) and ``cell_status.png``."""
    out = Path(out)
    paths = []
    fig, (ax,) = new_figure(1, size=(7.0, 6.0))
    _cells_axes(doc, ax)
    cents = {c["id"]: np.asarray(c["vertices"], float).mean(axis=0) for c in doc["cells"]}
    for cell in doc["cells"]:
        v = np.asarray(cell["vertices"], dtype=float)
        if cell["outlet"] is not None:
            f = cell["outlet"]
            a, b = v[f], v[(f + 1) % len(v)]
            ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:red", lw=2.0)
        if cell["target"] is not None and cell["target"] in cents:
            ax.add_patch(FancyArrowPatch(cents[cell["id"]], cents[cell["target"]], arrowstyle="-|>",
                                         mutation_scale=8, color="tab:blue", lw=0.8))
    g = doc["inputs"].get("goal")
    if g is not None:
        ax.plot([g[0]], [g[1]], "x", color="k", ms=9, mew=2)
    ax.set_title("cells, order (arrows to targets) and outlet faces (red)"
                 + ("; unreachable cells hatched" if doc.get("unreachable_cells") else ""))
    save_png(fig, out / RENDERED_FIGURES[0])
    paths.append(out / RENDERED_FIGURES[0])
    fig, (ax,) = new_figure(1, size=(7.0, 6.0))
    _cells_axes(doc, ax, colors={c["id"]: STATUS_COLORS[_cell_status(c)] for c in doc["cells"]})
    ax.set_title("per-cell status (worst check of the cell)")
    for s, col in STATUS_COLORS.items():
        ax.plot([], [], "s", color=col, label=s)
    ax.legend(loc="upper right", fontsize=8)
    save_png(fig, out / RENDERED_FIGURES[1])
    paths.append(out / RENDERED_FIGURES[1])
    return paths


#: The figures that :func:`render_figures` draws from the document alone.
RENDERED_FIGURES = ("decomposition.png", "cell_status.png")


def linked_figures(doc: dict) -> list[str]:
    """The figures the report links but cannot draw from the document (drawn by the run that made it).

    The savable-set slices of every cell and the hybrid-runs figure, in the report's order.

    Examples
    --------
    >>> linked_figures({"cells": [{"savable": {"figure": "savable_cell0.png"}}, {}],
    ...                 "limits": {"hybrid_figure": "hybrid_runs.png"}})
    ['savable_cell0.png', 'hybrid_runs.png']
    """
    names = [c["savable"]["figure"] for c in doc["cells"] if (c.get("savable") or {}).get("figure")]
    lim = doc.get("limits") or {}
    if lim.get("hybrid_figure"):
        names.append(lim["hybrid_figure"])
    return names


def without_figures(doc: dict, names) -> dict:
    """A copy of ``doc`` whose report does not link the figures ``names`` (``doc`` is unchanged).

    Examples
    --------
    >>> d = {"cells": [{"savable": {"figure": "s.png"}}], "limits": {"hybrid_figure": "h.png", "figures": ["s.png"]}}
    >>> linked_figures(without_figures(d, ["s.png"])), d["cells"][0]["savable"]["figure"]
    (['h.png'], 's.png')
    """
    drop = set(names)
    doc = dict(doc)
    doc["cells"] = [dict(c) for c in doc["cells"]]
    for c in doc["cells"]:
        if (c.get("savable") or {}).get("figure") in drop:
            c["savable"] = {k: v for k, v in c["savable"].items() if k != "figure"}
    if doc.get("limits"):
        lim = doc["limits"] = dict(doc["limits"])
        if lim.get("hybrid_figure") in drop:
            del lim["hybrid_figure"]
        lim["figures"] = [f for f in lim.get("figures", []) if f not in drop]
    return doc


def render_all(doc: dict, out: Path) -> list[Path]:
    """Write ``report.md``, ``report.html`` and the figures into ``out``."""
    out = Path(out)
    files = [atomic_write_text(out / "report.md", render_markdown(doc)),
             atomic_write_text(out / "report.html", render_html(doc))]
    return files + render_figures(doc, out)
