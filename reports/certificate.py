r"""Render a certificate document (plain data) to Markdown, HTML and figures.

Only the document is read: a certificate made elsewhere renders the same.  Every report
opens with the verdict (:func:`reports.verdict.verdict`), then the deployment's header
(goal, K, field, limits, input hash, units), the checks, the cells (each with its worst
check and its outlet), the limits' tables, the files beside the report and the figures.
Markdown and HTML are written from the same blocks (:mod:`reports.blocks`).

Notation
--------
============  ===================================================
``doc``       the certificate (``certificate.json`` parsed)
``status``    proven / estimated / falsified / failed / unknown
``K``         the deployment's gain (``limits.K`` when recorded, else given)
============  ===================================================

Units: lengths are in map units (written m), speeds m/s, accelerations m/s^2, times s.
"""

from __future__ import annotations

import fnmatch
from pathlib import Path

from reports.blocks import to_html, to_markdown
from reports.cellfigures import RENDERED_FIGURES, TILE_STEM, map_tiles, render_figures
from reports.io import atomic_write_text
from reports.text import STATUS_COLORS, num, pct, point
from reports.tiles import tile_links
from reports.verdict import verdict, verdict_lines

__all__ = [
    "ARTEFACT_PATTERNS",
    "RENDERED_FIGURES",
    "STATUS_COLORS",
    "TILE_STEM",
    "artefacts_in",
    "linked_figures",
    "render_all",
    "render_figures",
    "render_html",
    "render_markdown",
    "report_blocks",
    "map_tiles",
    "without_figures",
]


def _num(x, fmt: str = ".3g") -> str:
    """Return a number of the document (non-finite ones are strings there; ``None`` is a dash)."""
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    return format(x, fmt)


_pct = pct


def _state(s) -> str:
    if not s:
        return "-"
    q, v = s["q"], s["qdot"]
    return f"q = {point(q)}, q_dot = {point(v, 'm/s')}"


_SAVABLE_HEAD = ("cell", "status", "savable (labels)", "exact braking", "set B", "SOS degree", "solver / status",
                 "tolerances (eig / res)", "min Gram eig", "max residual", "covered", "false pos. / inside",
                 "FP bound")


def _finite(values) -> list:
    return [v for v in values if not isinstance(v, str)]


def _savable_row(cell: dict, sv: dict) -> tuple:
    """Return a cell's ``savable`` entry as strings, in :data:`_SAVABLE_HEAD` order."""
    eigs, res = _finite(sv["min_eigs"]), _finite(sv["residuals"])
    fp = "-" if sv["false_positives"] is None else f"{sv['false_positives']} / {sv['n_inside']}"
    bound = "-" if sv["fp_upper"] is None else f"{_num(sv['fp_upper'])} ({_pct(sv['confidence'])})"
    return (str(cell["id"]), sv["status"], _pct(sv["savable_fraction"]), _pct(sv["exact_fraction"]),
            _pct(sv["braking_fraction"]), str(sv["degree"]), (f"{sv['solver']} / {sv['solver_status']} "
            f"({sv['sos_status']})"), f"{_num(sv['eig_tol'])} / {_num(sv['res_tol'])}",
            _num(min(eigs)) if eigs else "nan", _num(max(res)) if res else "nan",
            _pct(sv["coverage"]), fp, bound)


def _rows(doc: dict, key: str, row) -> list[tuple]:
    """``row(cell, entry)`` for every cell with an entry ``key``."""
    return [row(cell, cell[key]) for cell in doc["cells"] if cell.get(key) is not None]


_HANDOFF_HEAD = ("cell -> target", "face", "status", "save", "intermediate", "nominal", ("landing (none / save / "
                 "intermediate / nominal)"), "miss bound (S)", "failing state (not in S)")


def _handoff_row(cell: dict, h: dict) -> tuple:
    """Return an outlet cell's ``handoff`` entry as strings, in :data:`_HANDOFF_HEAD` order."""
    d, land = h["domains"], h["landing"]
    dom = [f"{d[k]['status']} ({d[k]['hits']}/{d[k]['hits'] + d[k]['misses']})"
           for k in ("save", "intermediate", "nominal")]
    return (f"{cell['id']} -> {h['target']}", str(h["face"]), h["status"], *dom,
            " / ".join(str(land[k]) for k in ("none", "save", "intermediate", "nominal")),
            f"{_num(h['miss_upper'])} ({_pct(h['confidence'])})", _state(h["state"]))


def _limits_intro(lim: dict) -> str:
    return (f"V_max = {num(lim['V_max'], 'm/s')}, U_max = {num(lim['U_max'], 'm/s^2')}, K = {num(lim['K'])}, "
            f"field {lim['field_kind']}. "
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


_HYBRID_NOTE = ("Check hybrid.runs: the whole deployment simulated under the limits (Save, intermediate and "
                "nominal modes; switches only up a cell's order; hand-offs into the target's highest mode), "
                "coloured by the mode in force; ends other than reaching the goal are marked with their status.")


#: Units of the deployment parameters (``V_b`` is a level of the potential, ``eps_frac`` a fraction).
_PARAM_UNITS = {"goal_radius": "m", "goal_a": "m^2", "V_b": "", "eps_frac": ""}


def _outlet(cell: dict, goal_cell) -> str:
    """Return the outlet face described: index, end points and the cell it leads to."""
    if cell["id"] == goal_cell or cell["outlet"] is None:
        return "none (goal cell)"
    v, f = cell["vertices"], cell["outlet"]
    a, b = v[f], v[(f + 1) % len(v)]
    return f"face {f}: {point(a, '')} to {point(b, '')} -> cell {cell['target']}"


def _header_rows(doc: dict, v: dict) -> list[tuple]:
    inp = doc["inputs"]
    lim = v["limits"]
    rows = [("input", f"{inp['path']}: {inp['kind']}"), ("input sha256", inp["sha256"]),
            ("goal", point(inp.get("goal"))), ("goal cell", num(doc.get("goal_cell"))),
            ("cells", str(len(doc["cells"]))),
            ("K (velocity-regulation gain)", "not recorded in the certificate" if v["K"] is None else num(v["K"])),
            ("field of the nominal modes", v["field_kind"] or "not recorded in the certificate"),
            ("limits", "none" if lim is None else
             f"V_max = {num(lim['V_max'], 'm/s')}, U_max = {num(lim['U_max'], 'm/s^2')}")]
    for k, val in sorted(doc.get("parameters", {}).items()):
        rows.append((f"parameter {k}", num(val, _PARAM_UNITS.get(k, ""))))
    rows += [(f"field for {f['part']}", f"{f['field']} ({f['note']})") for f in v["fields"]
             if f["part"] != "deployment"]
    rows.append(("units", "lengths in map units (m), speeds m/s, accelerations m/s^2, times s"))
    return rows


_STATUS_NOTE = ("Statuses: proven = a sound computation; estimated = supported by samples, not proven; "
                "falsified = a counterexample is in the evidence of certificate.json; failed = the check could not "
                "run; unknown = not decided. A cell's status is the worst over all of its checks (its own, its "
                "hand-off and every deployment-level check that names it).")
_COMPONENT_HEAD = ("component", "status", "area (m^2)", "cells")
_COMPONENT_NOTE = ("Parts of the free space: the goal's is certified; the others are not connected to it "
                   "(no chain of cells leads to the goal), so they are unreachable and not certified. "
                   "The verdict is about the goal's part.")
_CELL_HEAD = ("cell", "vertices", "outlet (face: end points -> target)", "status", "worst check", "K_min",
              "K sufficient?")


def _cell_rows(doc: dict, v: dict) -> list[tuple]:
    per = {c["id"]: c for c in v["cells"]}
    rows = []
    for cell in doc["cells"]:
        c = per[cell["id"]]
        rows.append((str(cell["id"]), str(len(cell["vertices"])), _outlet(cell, doc.get("goal_cell")), c["status"],
                     c["worst_check"] or "-", num(c["K_min"]), c["gain"] or "-"))
    return rows


def _component_rows(doc: dict) -> list[tuple]:
    """One row per part of the free space: id, status, area, cells (deployed or unreachable ids)."""
    return [(str(c["component"]), c["status"], num(c["area"]),
             ", ".join(str(i) for i in c["cells"] + c["unreachable_cells"]) or "-")
            for c in doc.get("components", [])]


def _limits_blocks(doc: dict) -> list[tuple]:
    lim = doc.get("limits")
    if lim is None:
        return []
    out = [("h2", "Speed and acceleration limits"), ("p", _limits_intro(lim)), ("h3", "Savable sets per cell"),
           ("table", _SAVABLE_HEAD, _rows(doc, "savable", _savable_row), (1,)), ("h3", "Hand-offs per outlet"),
           ("table", _HANDOFF_HEAD, _rows(doc, "handoff", _handoff_row), (2,)), ("h3", "Savable-set slices"),
           ("p", lim["figures_note"] + ".")]
    out += [("img", c["savable"]["figure"], f"cell {c['id']} savable-set slices") for c in doc["cells"]
            if (c.get("savable") or {}).get("figure")]
    if lim.get("hybrid_figure"):
        out += [("h3", "The hybrid automaton from random starts"), ("p", _HYBRID_NOTE),
                ("img", lim["hybrid_figure"], "hybrid runs")]
    return out


#: Files a run may write beside the report, linked when present (shell patterns, in this order).
ARTEFACT_PATTERNS = (("certificate.json", "the certificate (JSON)"),
                     ("certificate.schema.json", "its JSON Schema"),
                     ("deployment.json", "the deployment (potnav certify reads it back)"),
                     ("report.md", "this report in Markdown"), ("report.html", "this report in HTML"),
                     ("kbounds.md", "minimum gain K per cell"), ("kbounds.html", "the same in HTML"),
                     ("kmin_cells.png", "K_min per cell (figure)"),
                     ("gain_map_c*.png", "required-gain heat map"), ("gain_curves_c*.png", "K_min curves"),
                     ("edecay_routes.png", "Lemma 3.4 routes (figure)"),
                     ("automaton.json", "the hybrid automaton (JSON)"),
                     ("automaton.json.gz", "the hybrid automaton (JSON, gzip)"),
                     ("automaton.schema.json", "its JSON Schema"), ("automaton.xml", "SpaceEx model"),
                     ("automaton.cfg", "SpaceEx configuration"), ("*.wkt", "the input map"))


def artefacts_in(folder, *, extra=()) -> list[str]:
    """Return the files of ``folder`` (plus the names ``extra``) that match :data:`ARTEFACT_PATTERNS`, in its order.

    Parameters
    ----------
    folder : path-like
        The folder (a missing folder has no files).
    extra : iterable of str, keyword-only, optional
        More file names, as if they were in ``folder`` (default: none).

    Returns
    -------
    list of str
        The matching names, in the order of :data:`ARTEFACT_PATTERNS`.
    """
    folder = Path(folder)
    names = sorted({p.name for p in folder.iterdir() if p.is_file()} | set(extra)) if folder.is_dir() else sorted(
        set(extra))
    out = []
    for pat, _ in ARTEFACT_PATTERNS:
        out += [n for n in names if fnmatch.fnmatchcase(n, pat) and n not in out]
    return out


def _artefact_links(names) -> list[tuple[str, str]]:
    def label(n):
        return next(f"{n}: {t}" for p, t in ARTEFACT_PATTERNS if fnmatch.fnmatchcase(n, p))

    return [(n, label(n)) for n in names if any(fnmatch.fnmatchcase(n, p) for p, _ in ARTEFACT_PATTERNS)]


def report_blocks(doc: dict, *, K: float | None = None, field_kind: str | None = None, artefacts=(),
                  figures: bool = True) -> list[tuple]:
    """Return the report's content as blocks (:mod:`reports.blocks`): verdict first, then the details.

    Parameters
    ----------
    doc : dict
        The certificate document (plain data).
    K, field_kind : float, str, optional, keyword-only
        The deployment's gain and field kind for the verdict (:func:`reports.verdict.verdict`);
        None: those the document records.
    artefacts : sequence of str, keyword-only
        File names beside the report to link (see :func:`artefacts_in`).
    figures : bool, keyword-only
        Whether :data:`RENDERED_FIGURES` are drawn (and linked).
    """
    v = verdict(doc, K=K, field_kind=field_kind)
    inp = doc["inputs"]
    lines = verdict_lines(v)
    counts = doc["summary"].get("counts", {})
    out = [("h1", f"potnav certificate: {inp['path']}"), ("strong", lines[0]), ("p", " ".join(lines[1:])),
           ("h2", "Deployment"), ("table", ("item", "value"), _header_rows(doc, v), ())]
    if counts:
        out.append(("p", "Checks by status: " + ", ".join(f"{k} {counts[k]}" for k in STATUS_COLORS
                                                        if counts.get(k)) + "."))
    out += [("h2", "Checks"), ("table", ("check", "status", "method", "result"),
                               [(c["name"], c["status"], c["method"], c["message"]) for c in doc["checks"]], (1,)),
            ("p", _STATUS_NOTE), ("h2", "Cells"), ("table", _CELL_HEAD, _cell_rows(doc, v), (3,))]
    comp = _component_rows(doc)
    if len(comp) >= 2:
        out += [("h2", "Components"), ("p", _COMPONENT_NOTE), ("table", _COMPONENT_HEAD, comp, ())]
    out += _limits_blocks(doc)
    links = _artefact_links(artefacts)
    if links:
        out += [("h2", "Files beside this report"), ("links", links)]
    if figures:
        out += [("h2", "Figures")] + _figure_blocks(doc)
    return out


def _figure_blocks(doc: dict) -> list[tuple]:
    """Return the two figures, then (on a map with tiles) the index of its tiles."""
    out = [("img", RENDERED_FIGURES[0], "decomposition: cell ids, order and outlets"),
           ("img", RENDERED_FIGURES[1], "per-cell status (worst check of the cell)")]
    head, rows = tile_links(map_tiles(doc), TILE_STEM)
    if rows:
        n = sum(1 for r in rows for x in r[1:] if x != "-")
        out += [("h3", "Tiles"),
                ("p", f"The map in {n} tiles, outlined on both figures above: each tile shows the cells' status "
                      "colours, outlets and order and names every cell whose centre lies in it (row r0 at the top; "
                      "a dash: no cell there)."),
                ("linktable", head, rows)]
    return out


def render_markdown(doc: dict, *, K: float | None = None, field_kind: str | None = None, artefacts=(),
                    figures: bool = True) -> str:
    """Return the certificate as Markdown.

    Parameters
    ----------
    doc, K, field_kind, artefacts, figures
        As :func:`report_blocks`.

    Examples
    --------
    >>> doc = {"inputs": {"path": "m.wkt", "sha256": "ab", "kind": "free space"}, "parameters": {},
    ...        "cells": [], "goal_cell": 0, "checks": [], "summary": {"holds": True, "counts": {}}}
    >>> render_markdown(doc).splitlines()[0]
    '# potnav certificate: m.wkt'
    """
    return to_markdown(report_blocks(doc, K=K, field_kind=field_kind, artefacts=artefacts, figures=figures))


def render_html(doc: dict, *, K: float | None = None, field_kind: str | None = None, artefacts=(),
                figures: bool = True) -> str:
    """Return the certificate as a standalone HTML page with everything the Markdown has.

    Parameters
    ----------
    doc, K, field_kind, artefacts, figures
        As :func:`report_blocks`.
    """
    blocks = report_blocks(doc, K=K, field_kind=field_kind, artefacts=artefacts, figures=figures)
    return to_html(blocks, title=f"potnav certificate: {doc['inputs']['path']}")


def linked_figures(doc: dict) -> list[str]:
    """Return the figures the report links but cannot draw from the document (drawn by the run that made it).

    The savable-set slices of every cell and the hybrid-runs figure, in the report's order.

    Parameters
    ----------
    doc : dict
        A certificate document.

    Returns
    -------
    list of str
        The figure file names.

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
    """Return a copy of ``doc`` whose report does not link the figures ``names`` (``doc`` is unchanged).

    Parameters
    ----------
    doc : dict
        A certificate document.
    names : iterable of str
        Figure file names the report must not link.

    Returns
    -------
    dict
        The copy (only the parts that change are copied).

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


def render_all(doc: dict, out: Path, *, figures: bool = True, progress=None, K: float | None = None,
               field_kind: str | None = None, artefacts=None) -> list[Path]:
    """Write ``report.md``, ``report.html`` and (with ``figures``) the figures into ``out``.

    Parameters
    ----------
    doc : dict
    out : path-like
    figures : bool, keyword-only
        Draw :data:`RENDERED_FIGURES` (``False``: the report links none of them).
    progress : callable, optional, keyword-only
        ``progress(done, total, name)`` after each figure.
    K, field_kind : optional, keyword-only
        The deployment's gain and field when the document does not record them.
    artefacts : list of str or "all", optional, keyword-only
        Files beside the report to link. Default: the two reports and ``certificate.json`` when
        it is in ``out`` (the same links wherever the certificate is re-rendered); ``"all"``:
        every file of ``out`` matching :data:`ARTEFACT_PATTERNS` (:func:`artefacts_in`).
    """
    out = Path(out)
    if artefacts == "all":
        artefacts = artefacts_in(out, extra=("report.md", "report.html"))
    elif artefacts is None:
        artefacts = [n for n in ("certificate.json", "report.md", "report.html")
                     if n != "certificate.json" or (out / n).is_file()]
    opts = {"K": K, "field_kind": field_kind, "artefacts": artefacts, "figures": figures}
    files = [atomic_write_text(out / "report.md", render_markdown(doc, **opts)),
             atomic_write_text(out / "report.html", render_html(doc, **opts))]
    return files + (render_figures(doc, out, progress=progress) if figures else [])
