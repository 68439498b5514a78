r"""Render the per-cell K-bounds report from certificate data (plain data only).

Notation
--------
===========  ===========================================================
``K_min``    sound upper bound on sup A/B over the cell's domain Omega
``K_found``  largest A/B a falsifier found (never above ``K_min``)
``gap``      ``(K_min - K_found) / K_found``
===========  ===========================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm

from reports.blocks import markdown_blocks, to_html, to_markdown
from reports.cellmap import centroids, draw_cells, label_axes, padded, px_per_unit
from reports.figures import new_figure, save_png
from reports.io import atomic_write_text
from reports.text import md_table, num, plural
from reports.tiles import draw_overview, draw_tiles, tile_grid, tile_links
from reports.verdict import verdict, verdict_lines

__all__ = [
    "KMIN_TILE_STEM",
    "plot_edecay",
    "plot_gain_curves",
    "plot_gain_map",
    "plot_kmin_cells",
    "render_edecay_markdown",
    "render_kbounds",
    "render_kbounds_markdown",
]


def _num(v) -> str:
    return num(v)


def _short_method(g: dict) -> str:
    m = g.get("method", "")
    name = "interval B&B" if "branch and bound" in m else (m.split(",")[0][:40] or "?")
    return f"{name}, {g['boxes']} boxes" if "boxes" in g else name


_GAIN_HEAD = ("cell", "K_min", "K_found", "gap", "status", "K sufficient?", "field", "delta (m)", "theta (rad)",
              "speed ratio", "method", "seconds")


def _gain_row(cell: dict, doc: dict, verdicts: dict) -> tuple:
    g = cell.get("gain")
    ident = f"{cell['id']} (goal)" if cell["id"] == doc.get("goal_cell") else f"{cell['id']}"
    if g is None:
        return (ident, "not covered", *("-" for _ in _GAIN_HEAD[2:]))
    d = g["domain"]
    sr = d.get("speed_ratio", d.get("speed"))
    gap = g["gap"] if isinstance(g["gap"], str) else f"{g['gap']:.2%}"
    dl = num(d["delta"]) + (f"; goal ball {num(d['goal_delta'])}" if "goal_delta" in d else "")
    return (ident, _num(g["K_min"]), _num(g["K_found"]), gap, g["status"], verdicts.get(cell["id"]) or "-",
            g["field"], dl, f"[{num(d['theta_lo'], digits=3)}, {num(d['theta_hi'], digits=3)}]",
            f"[{num(sr[0])}, {num(sr[1])}]", _short_method(g), f"{g['seconds']:.2f}")


def render_kbounds_markdown(doc: dict, *, K: float | None = None, field_kind: str | None = None) -> str:
    """Return the verdict, then a per-cell table: K_min, falsifier value, gap, K verdict, domain, method, time.

    Parameters
    ----------
    doc : dict
        The certificate document.
    K : float, keyword-only, optional
        The deployment's gain, when the document does not record it.
    field_kind : str, keyword-only, optional
        The field variant, when the document does not record it.

    Returns
    -------
    str
        The Markdown text.

    Examples
    --------
    >>> doc = {"inputs": {"path": "m.wkt"}, "summary": {"holds": True}, "checks": [], "cells": [{"id": 0,
    ...        "checks": [], "gain": {"K_min": 2.0, "K_found": 1.9, "gap": 0.05, "field": "unit",
    ...        "status": "proven", "method": "bb", "seconds": 1.0,
    ...        "domain": {"delta": 0.1, "theta_lo": 0.1, "theta_hi": 1.5, "speed_ratio": [0.5, 2]}}}]}
    >>> md = render_kbounds_markdown(doc, K=20.0)
    >>> "| 0 | 2 | 1.9 | 5.00% | proven | sufficient |" in md, md.splitlines()[2].startswith("**Verdict")
    (True, True)
    """
    v = verdict(doc, K=K, field_kind=field_kind)
    vl = verdict_lines(v)
    per = {c["id"]: c["gain"] for c in v["cells"]}
    lines = [f"# Minimum gain K per cell: {doc['inputs']['path']}", "", f"**{vl[0]}**", "", " ".join(vl[1:]), "",
             ("K_min is a sound upper bound on the supremum of A/B (eta_u_dot = A - K B) over the stated "
             "domain Omega: for K > K_min the orientation error decreases at every state of Omega. "
             "K_found is the largest value a falsifier found; it can never exceed K_min. "
             "K sufficient? compares the deployment's K with K_min."), ""]
    lines += md_table(_GAIN_HEAD, [_gain_row(c, doc, per) for c in doc["cells"]])
    methods = sorted({c["gain"]["method"] for c in doc["cells"] if c.get("gain")})
    lines += ["", *(f"Method: {m}" for m in methods or ["none"]), "",
              "![K_min per cell](kmin_cells.png)", ""]
    return "\n".join(lines)


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}%"


_EDECAY_HEAD = ("cell", "status", "m_lo (bounds of |X|)", "gap", "(a) exit", "(b) aligned",
                "aligned after t*", "orientation route", "seconds")


def _edecay_row(c: dict) -> tuple:
    e = c["edecay"]
    rows = e.get("comparison", {}).get("rows", [])
    row = next((r for r in rows if r["K"] == e["K"]), rows[0] if rows else None)
    m = [v for v in e["m_lo"] if isinstance(v, (int, float))]
    mr = f"{_num(min(m))} .. {_num(max(m))}" if m else "none"
    gap = e["gap"] if isinstance(e["gap"], str) else f"{e['gap']:.2%}"
    if row is None:
        cols = ("-", "-", "-", "-")
    else:
        orient = "-" if row.get("orientation") is None else f"{_pct(row['orientation'])} (K_min {_num(row['K_min'])})"
        cols = (_pct(row["exit"]), _pct(row["aligned"]), _pct(row["aligned_after"]), orient)
    return (str(c["id"]), e["status"], mr, gap, *cols, f"{e['seconds']:.2f}")


def render_edecay_markdown(doc: dict) -> str:
    """Section comparing the two routes to Lemma 3.4 (velocity-error decay vs orientation error), per cell.

    Parameters
    ----------
    doc : dict
        A certificate document whose cells may carry ``edecay`` entries.

    Returns
    -------
    str
        The Markdown section, or ``""`` when no cell has an e-decay entry.

    Examples
    --------
    >>> e = {"status": "proven", "K": 20.0, "gap": 0.05, "m_lo": [2.0, 1.0], "m_found": [2.1, 1.05],
    ...      "domain": {"delta_e": 0.01, "levels": [0.3, 0.6], "V_b": 1.0}, "seconds": 1.0, "field": "gradient",
    ...      "comparison": {"rows": [{"K": 20.0, "exit": 0.9, "aligned": 0.1, "aligned_after": 0.8,
    ...                               "orientation": 0.0, "K_min": 50.0}], "notes": []}}
    >>> "| 0 | proven | 1 .. 2 | 5.00% | 90.0% | 10.0% | 80.0% | 0.0% (K_min 50) |" in render_edecay_markdown(
    ...     {"cells": [{"id": 0, "edecay": e}]})
    True
    """
    cells = [c for c in doc["cells"] if c.get("edecay")]
    if not cells:
        return ""
    first = cells[0]["edecay"]
    kinds = sorted({c["edecay"].get("field") or "not recorded" for c in cells})
    lines = ["", "## Lemma 3.4 by the velocity-error route (MATH section 5)", "",
             (f"Computed on the {' / '.join(kinds)} field (whatever the deployment's field is). "
             "With e = q_dot - X, e decays as exp(-Kt) and gamma(q(t)) <= gamma(q0) + |e0|^2/(8K). "
             "(a) exit: if that bound stays below V_b the trajectory never reaches an inlet face, so it "
             "leaves only through the outlet. (b) aligned: if |e0| < m_lo(gamma(q0)), a sound lower bound "
             "of |X| on the sublevel set, then q_dot.X > 0 up to the exit, for every K. "
             "The orientation route (Lemma 3.3 above) certifies a state in Omega once K > K_min, and only "
             "while the state stays in Omega."), "",
             (f"Fractions of {first.get('comparison', {}).get('states', {}).get('n', '?')} random states per cell "
             f"(estimates) at the deployment's gain K = {num(first['K'])}:"), ""]
    lines += md_table(_EDECAY_HEAD, [_edecay_row(c) for c in cells])
    if first.get("not_covered"):
        lines += ["", "Not covered by this route: " + ", ".join(first["not_covered"]) + "."]
    lines += ["", "![the two routes](edecay_routes.png)", ""]
    return "\n".join(lines)


def plot_edecay(doc: dict, path, *, max_cells: int = 8) -> None:
    """Left: m_lo(c) and m_found(c) per cell; right: certified fractions against K for the cell of largest K_min.

    Parameters
    ----------
    doc : dict
        A certificate document whose cells carry ``edecay`` entries.
    path : path-like
        The PNG file written.
    max_cells : int, keyword-only, optional
        At most this many cells in the left panel (default 8).
    """
    cells = [c for c in doc["cells"] if c.get("edecay")]
    fig, (a1, a2) = new_figure(2, size=(6.0, 5.0), layout="constrained")
    for c in cells[:max_cells]:
        e = c["edecay"]
        lv = np.asarray(e["domain"]["levels"], float) / float(e["domain"].get("V_b", 1.0))
        lo = np.asarray([v if isinstance(v, (int, float)) else np.nan for v in e["m_lo"]], float)
        hi = np.asarray([v if isinstance(v, (int, float)) else np.nan for v in e["m_found"]], float)
        (ln,) = a1.semilogy(lv, lo, "-", lw=1.2, label=f"cell {c['id']}")
        a1.semilogy(lv, hi, ":", lw=1.0, color=ln.get_color())
    a1.set_xlabel("level c / V_b")
    a1.set_ylabel("|X| bound on {gamma <= c}")
    a1.set_title("m_lo (solid, sound) and m_found (dotted)")
    if cells:
        a1.legend(fontsize=9, ncols=2 if len(cells) > 4 else 1)
    with_cmp = [c for c in cells if c["edecay"].get("comparison", {}).get("rows")]
    if with_cmp:
        def kmin(c):
            v = c["edecay"]["comparison"]["rows"][0].get("K_min")
            return v if isinstance(v, (int, float)) else -1.0
        c = max(with_cmp, key=lambda c: (kmin(c), -c["id"]))
        rows = c["edecay"]["comparison"]["rows"]
        K = np.asarray([r["K"] for r in rows], float)
        for key, lab, sty in (("exit", "(a) exit through the outlet", "o-"), ("aligned", "(b) aligned throughout", "s-"),
                              ("aligned_after", "aligned after t*", "^--"), ("orientation", "orientation route", "d-")):
            if all(r.get(key) is not None for r in rows):
                a2.semilogx(K, [r[key] for r in rows], sty, ms=4, label=lab)
        a2.axvline(c["edecay"]["K"], color="0.5", lw=0.8, ls=":")
        a2.set_ylim(-0.02, 1.02)
        a2.set_title(f"cell {c['id']}: fraction of sampled states certified")
        a2.set_xlabel("K (log scale); dotted: the deployment's K")
        a2.set_ylabel("fraction certified")
        a2.legend(fontsize=9, loc="upper left", bbox_to_anchor=(0.0, -0.14), borderaxespad=0.0)
    save_png(fig, path)


def _kmin_layers(doc: dict):
    """Return the map of a K-bounds document: padded cells, centroids, areas, ids and the tiles (or ``None``)."""
    P = padded([c["vertices"] for c in doc["cells"]])
    C, A = centroids(P)
    ids = [c["id"] for c in doc["cells"]]
    return P, C, A, ids, tile_grid(P, C, A, ids, extra_width=_KMIN_INCHES)


#: Inches beside the map of ``kmin_cells.png`` for its colour bar; stem of its tiles.
_KMIN_INCHES, KMIN_TILE_STEM = 3.2, "kmin_cells"


def _kmin_draw(doc: dict, P, A, *, K: float | None):
    """Return ``draw(ax, sel)`` for :mod:`reports.tiles`: cells coloured by K_min, hatched without a bound."""
    import matplotlib as mpl
    from matplotlib.patches import Patch

    k = np.array([c["gain"]["K_min"] if c.get("gain") and isinstance(c["gain"]["K_min"], (int, float)) else np.nan
                  for c in doc["cells"]], dtype=float)
    ok = np.isfinite(k) & (k > 0)
    cmap = mpl.colormaps["magma_r"]
    norm = LogNorm(vmin=float(k[ok].min()), vmax=max(float(k[ok].max()), float(k[ok].min()) * 1.0001)) \
        if ok.any() else None
    bad = ok & (k >= K) if K is not None else np.zeros(len(k), bool)
    dark = np.zeros(len(k), bool)
    if norm is not None:  # luminance of the fill: white ids on the dark end of the map
        rgb = cmap(norm(np.where(ok, k, 1.0)))[:, :3]
        dark = ok & (rgb @ np.array([0.299, 0.587, 0.114]) < 0.45)
    handles = [Patch(facecolor="white", edgecolor="0.3", hatch="//", label="not covered")]
    if bad.any():
        handles.append(Patch(facecolor="none", edgecolor="tab:red", lw=2, label=f"K = {num(K)} <= K_min"))

    def draw(ax, sel):
        good, none, red = sel[ok[sel]], sel[~ok[sel]], sel[bad[sel]]
        if len(good):
            draw_cells(ax, P[good], facecolors=cmap(norm(k[good])), edgecolor="0.3", lw=0.5)
        if len(red):  # an outline a tenth of a cell wide at most: on a large map it must not hide the colours
            lw = float(np.clip(0.1 * np.sqrt(np.median(A[red])) * px_per_unit(ax), 0.5, 2.0))
            draw_cells(ax, P[red], facecolors="none", edgecolor="tab:red", lw=lw, zorder=2)
        if len(none):
            draw_cells(ax, P[none], facecolors="white", edgecolor="0.3", lw=0.5, hatch="//")
        cbar = None if norm is None else (mpl.cm.ScalarMappable(norm=norm, cmap=cmap), "K_min (log scale)")
        return handles, {"loc": "outside lower center", "ncols": len(handles)}, cbar, dark

    return draw


def plot_kmin_cells(doc: dict, path, *, K: float | None = None, tiles: bool = False) -> list[Path]:
    """Cells coloured by K_min (log scale) with their ids; hatched: no numeric bound; red outline: K <= K_min.

    Parameters
    ----------
    doc : dict
        A certificate document with ``gain`` entries.
    path : path-like
        PNG output.
    K : float, optional, keyword-only
        The deployment's gain: cells with ``K <= K_min`` are outlined red.
    tiles : bool, keyword-only
        On a map too large for its ids, also the tiles ``figures/tiles/kmin_cells_r{row}c{col}.png``
        beside ``path`` (:mod:`reports.tiles`).

    Returns
    -------
    list of Path
        The files written.
    """
    P, C, A, ids, grid = _kmin_layers(doc)
    draw = _kmin_draw(doc, P, A, K=K)
    out = [draw_overview(P, C, A, ids, draw, path=Path(path), title="sound minimum gain K_min per cell",
                         extra_width=_KMIN_INCHES, grid=grid if tiles else None)]
    if tiles:
        out += draw_tiles(C, A, ids, draw, out=Path(path).parent, stem=KMIN_TILE_STEM, grid=grid, colorbar=True,
                          title="K_min per cell (legend: kmin_cells.png)")
    return out


def plot_gain_map(vertices, x, y, K, *, worst=None, path, title: str = "") -> None:
    """Heat map of the pointwise required gain (an estimate) over one cell, with the worst state.

    The figure follows the cell's shape; the colour bar lies under a wide cell, beside a tall one.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        The cell.
    x, y : array_like, shape (m, k)
        The grid, map units.
    K : array_like, shape (m, k)
        The required gain at each grid point (NaN outside the domain).
    worst : array_like, shape (2,), keyword-only, optional
        The worst state's position, marked (default: none).
    path : path-like, keyword-only
        The PNG file written.
    title : str, keyword-only, optional
        The figure's title (default: none).
    """
    v = np.asarray(vertices, float)
    ext = np.ptp(v, axis=0)
    aspect = float(np.clip(ext[0] / max(ext[1], 1e-300), 0.3, 3.5))
    wide = aspect >= 1.2
    if wide:
        size = (7.5, 6.3 / aspect + 2.0)
    else:
        size = (max(4.0, 5.5 * aspect) + 1.8, 5.8)
    fig, (ax,) = new_figure(1, size=size, layout="constrained")
    Km = np.ma.masked_invalid(np.asarray(K, float))
    pos = Km.compressed()
    norm = LogNorm(vmin=max(float(pos[pos > 0].min()), 1e-12), vmax=float(pos.max())) if np.any(pos > 0) else None
    im = ax.pcolormesh(x, y, Km, shading="auto", norm=norm, cmap="magma_r")
    fig.colorbar(im, ax=ax, label="required K (sampled estimate)", location="bottom" if wide else "right",
                 shrink=0.8, aspect=30 if wide else 20)
    vv = np.vstack([v, v[:1]])
    ax.plot(vv[:, 0], vv[:, 1], "k-", lw=1)
    note = ""
    if worst is not None:
        q, qd = np.asarray(worst[0], float), np.asarray(worst[1], float)
        ax.plot([q[0]], [q[1]], "o", color="tab:cyan", ms=7, mec="k", mew=0.6)
        scale = 0.1 * float(np.ptp(v, axis=0).max()) / max(float(np.hypot(*qd)), 1e-300)
        ax.annotate("", xy=q + scale * qd, xytext=q, arrowprops={"arrowstyle": "->", "color": "tab:cyan", "lw": 1.5})
        note = "\ncyan dot and arrow: the falsifier's worst state and velocity"
    ax.set_aspect("equal")
    label_axes(ax)
    ax.set_title((title or "pointwise required gain") + note)
    save_png(fig, path)


def plot_gain_curves(curves: list, *, path, title: str = "") -> None:
    """``K_min`` (and ``K_found``) against each shrinking domain limit, log-log, with the fitted rate.

    ``curves`` is a list of dicts ``{limit, values, K_min, K_found, rate, unbounded}``.

    Parameters
    ----------
    curves : list of dict
        One curve a panel: ``limit``, ``values``, ``K_min``, ``K_found``, ``rate``, ``unbounded``.
    path : path-like, keyword-only
        The PNG file written.
    title : str, keyword-only, optional
        The figure's title (default: none).
    """
    fig, axes = new_figure(len(curves), size=(5.0, 4.4), layout="constrained")
    for ax, c in zip(axes, curves):
        x = np.asarray(c["values"], float)
        ax.loglog(x, np.asarray(c["K_min"], float), "o-", color="tab:red", label="K_min (sound bound)")
        ax.loglog(x, np.asarray(c["K_found"], float), "s--", color="tab:blue", label="K_found (falsifier)")
        verdict = "grows without bound" if c["unbounded"] else "bounded so far"
        ax.set_title(f"{c['limit']}: rate {c['rate']:.2f} ({verdict})")
        ax.set_xlabel(c["limit"] + (" (rad)" if c["limit"].startswith("theta") else
                                    " (m)" if "delta" in c["limit"] else ""))
        ax.set_ylabel("K")
        ax.legend(fontsize=9)
    if title:
        fig.suptitle(title)
    save_png(fig, path)


def _maps_markdown(gain_maps, n_gain: int) -> str:
    md = "\n## Required gain over each cell\n\n"
    md += ("Heat maps of the pointwise required gain (the largest A/B over the orientation and speed "
           "ranges at each grid point: a sampled estimate, below K_min), with the falsifier's worst state "
           "(dot and velocity arrow)")
    md += (f"; the {plural(len(gain_maps), 'cell')} with the largest K_min of {n_gain}.\n\n"
           if len(gain_maps) < n_gain else ".\n\n")
    return md + "".join(f"![cell {m['cell']}](gain_map_c{m['cell']}.png)\n" for m in gain_maps)


def _curves_markdown(curves) -> str:
    md = "\n## K_min as a domain limit shrinks\n\n"
    for cc in curves:
        md += f"### cell {cc['cell']}\n\n"
        for c in cc["curves"]:
            vals = ", ".join(f"{num(v)}: {num(k)}" for v, k in zip(c["values"], c["K_min"]))
            md += (f"- {c['limit']} -> K_min: {vals}; fitted rate {c['rate']:.2f} "
                   f"({'grows without bound' if c['unbounded'] else 'bounded so far'})\n")
        md += f"\n![K_min curves, cell {cc['cell']}](gain_curves_c{cc['cell']}.png)\n\n"
    return md


def render_kbounds(doc: dict, out: Path, *, gain_maps=(), curves=(), K: float | None = None,
                   field_kind: str | None = None, figures: bool = True, progress=None) -> list[Path]:
    """Write ``kbounds.md`` and ``kbounds.html`` (the same content, verdict first) and, with ``figures``, its figures.

    The figures: ``kmin_cells.png``, one heat map ``gain_map_c{cell}.png`` per entry of
    ``gain_maps`` (dicts with ``cell, vertices, x, y, K, worst, title``), one curve figure
    ``gain_curves_c{cell}.png`` per entry of ``curves`` (dicts with ``cell, title, curves``, see
    :func:`plot_gain_curves`) and ``edecay_routes.png`` with e-decay entries.  ``K`` and
    ``field_kind`` are the deployment's when the document does not record them;
    ``progress(done, total, name)`` is called after each figure.  Without ``figures`` the
    Markdown links none.

    Parameters
    ----------
    doc : dict
        The certificate document.
    out : pathlib.Path
        The folder written into.
    gain_maps : sequence of dict, keyword-only, optional
        Heat maps to draw (default: none).
    curves : sequence of dict, keyword-only, optional
        Curve figures to draw (default: none).
    K : float, keyword-only, optional
        The deployment's gain, when the document does not record it.
    field_kind : str, keyword-only, optional
        The field variant, when the document does not record it.
    figures : bool, keyword-only, optional
        Draw the figures (default True).
    progress : callable, keyword-only, optional
        ``progress(done, total, name)``, called after each figure (default: none).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out)
    md = render_kbounds_markdown(doc, K=K, field_kind=field_kind)
    n_gain = sum(1 for c in doc["cells"] if c.get("gain"))
    ed = render_edecay_markdown(doc)
    jobs = []
    if gain_maps:
        md += _maps_markdown(gain_maps, n_gain)
        jobs += [(f"gain_map_c{m['cell']}.png", lambda p, m=m: plot_gain_map(
            m["vertices"], m["x"], m["y"], m["K"], worst=m["worst"], path=p, title=m["title"])) for m in gain_maps]
    if curves:
        md += _curves_markdown(curves)
        jobs += [(f"gain_curves_c{cc['cell']}.png", lambda p, cc=cc: plot_gain_curves(
            cc["curves"], path=p, title=cc.get("title", ""))) for cc in curves]
    if ed:
        md += ed
        jobs.append(("edecay_routes.png", lambda p: plot_edecay(doc, p)))
    n_tiles = 0
    if doc["cells"] and figures:
        grid = _kmin_layers(doc)[4]
        head, rows = tile_links(grid, KMIN_TILE_STEM)
        if rows:
            n_tiles = len(grid.tiles)
            md += "\n" + to_markdown([
                ("h2", "Tiles of kmin_cells.png"),
                ("p", f"The map in {n_tiles} tiles, outlined on kmin_cells.png: each names every cell whose centre "
                      "lies in it (row r0 at the top; a dash: no cell there)."), ("linktable", head, rows)])
        jobs.append(("kmin_cells.png", lambda p: plot_kmin_cells(doc, p, K=verdict(doc, K=K)["K"], tiles=True)))
    if not figures:
        md = "\n".join(line for line in md.split("\n") if not line.startswith("!["))
        jobs = []
    paths = [atomic_write_text(out / "kbounds.md", md),
             atomic_write_text(out / "kbounds.html", to_html(markdown_blocks(md),
                                                               title=f"Minimum gain K per cell: {doc['inputs']['path']}"))]
    for k, (name, draw) in enumerate(jobs):
        written = draw(out / name)
        paths += written if isinstance(written, list) else [out / name]
        if progress is not None:
            progress(k + 1 + (n_tiles if name == "kmin_cells.png" else 0), len(jobs) + n_tiles, name)
    return paths
