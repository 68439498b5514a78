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
from matplotlib.patches import Polygon

from reports.figures import new_figure, save_png
from reports.io import atomic_write_text

__all__ = ["render_kbounds_markdown", "render_edecay_markdown", "render_kbounds", "plot_gain_map", "plot_kmin_cells",
           "plot_gain_curves", "plot_edecay"]


def _num(v) -> str:
    return v if isinstance(v, str) else f"{v:.6g}"


def _short_method(g: dict) -> str:
    m = g.get("method", "")
    name = "interval B&B" if "branch and bound" in m else (m.split(",")[0][:40] or "?")
    return f"{name}, {g['boxes']} boxes" if "boxes" in g else name


def render_kbounds_markdown(doc: dict) -> str:
    """Per-cell table: K_min, falsifier value, gap, domain, method, status, time.

    Examples
    --------
    >>> doc = {"inputs": {"path": "m.wkt"}, "cells": [{"id": 0, "gain": {"K_min": 2.0, "K_found": 1.9,
    ...        "gap": 0.05, "field": "unit", "status": "proven", "method": "bb", "seconds": 1.0,
    ...        "domain": {"delta": 0.1, "theta_lo": 0.1, "theta_hi": 1.5, "speed_ratio": [0.5, 2]}}}]}
    >>> "| 0 | 2 | 1.9 | 5.00% |" in render_kbounds_markdown(doc)
    True
    """
    lines = [f"# Minimum gain K per cell: {doc['inputs']['path']}", "",
             "K_min is a sound upper bound on the supremum of A/B (eta_u_dot = A - K B) over the stated "
             "domain Omega: for K > K_min the orientation error decreases at every state of Omega. "
             "K_found is the largest value a falsifier found; it can never exceed K_min.", "",
             "| cell | K_min | K_found | gap | status | field | delta | theta (rad) | speed ratio | method | seconds |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for cell in doc["cells"]:
        g = cell.get("gain")
        if g is None:
            lines.append(f"| {cell['id']} | not covered | | | | | | | | | |")
            continue
        d = g["domain"]
        sr = d.get("speed_ratio", d.get("speed"))
        gap = g["gap"] if isinstance(g["gap"], str) else f"{g['gap']:.2%}"
        ident = f"{cell['id']} (goal)" if cell["id"] == doc.get("goal_cell") else f"{cell['id']}"
        dl = f"{d['delta']:.4g}" + (f"; goal ball {d['goal_delta']:.4g}" if "goal_delta" in d else "")
        lines.append(f"| {ident} | {_num(g['K_min'])} | {_num(g['K_found'])} | {gap} | {g['status']} | "
                     f"{g['field']} | {dl} | [{d['theta_lo']:.3g}, {d['theta_hi']:.3g}] | "
                     f"[{sr[0]:g}, {sr[1]:g}] | {_short_method(g)} | {g['seconds']:.2f} |")
    methods = sorted({c["gain"]["method"] for c in doc["cells"] if c.get("gain")})
    lines += ["", *(f"Method: {m}" for m in methods or ["none"]), "",
              "![K_min per cell](kmin_cells.png)", ""]
    return "\n".join(lines)


def _pct(v) -> str:
    return "" if v is None else f"{100 * v:.1f}%"


def render_edecay_markdown(doc: dict) -> str:
    """Section comparing the two routes to Lemma 3.4 (velocity-error decay vs orientation error), per cell.

    Examples
    --------
    >>> e = {"status": "proven", "K": 20.0, "gap": 0.05, "m_lo": [2.0, 1.0], "m_found": [2.1, 1.05],
    ...      "domain": {"delta_e": 0.01, "levels": [0.3, 0.6], "V_b": 1.0}, "seconds": 1.0,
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
    lines = ["", "## Lemma 3.4 by the velocity-error route (MATH section 5)", "",
             "With e = q_dot - X, e decays as exp(-Kt) and gamma(q(t)) <= gamma(q0) + |e0|^2/(8K). "
             "(a) exit: if that bound stays below V_b the trajectory never reaches an inlet face, so it "
             "leaves only through the outlet. (b) aligned: if |e0| < m_lo(gamma(q0)), a sound lower bound "
             "of |X| on the sublevel set, then q_dot.X > 0 up to the exit, for every K. "
             "The orientation route (Lemma 3.3 above) certifies a state in Omega once K > K_min, and only "
             "while the state stays in Omega.", "",
             f"Fractions of {first.get('comparison', {}).get('states', {}).get('n', '?')} random states per cell "
             "(estimates) at the deployment's gain K:", "",
             "| cell | status | m_lo (bounds of \\|X\\|) | gap | (a) exit | (b) aligned | aligned after t* | "
             "orientation route | seconds |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in cells:
        e = c["edecay"]
        rows = e.get("comparison", {}).get("rows", [])
        row = next((r for r in rows if r["K"] == e["K"]), rows[0] if rows else None)
        m = [v for v in e["m_lo"] if isinstance(v, (int, float))]
        mr = f"{_num(min(m))} .. {_num(max(m))}" if m else "none"
        gap = e["gap"] if isinstance(e["gap"], str) else f"{e['gap']:.2%}"
        if row is None:
            cols = "| | | |"
        else:
            orient = "" if row.get("orientation") is None else f"{_pct(row['orientation'])} (K_min {_num(row['K_min'])})"
            cols = f"| {_pct(row['exit'])} | {_pct(row['aligned'])} | {_pct(row['aligned_after'])} | {orient} |"
        lines.append(f"| {c['id']} | {e['status']} | {mr} | {gap} {cols} {e['seconds']:.2f} |")
    lines += ["", "Not covered by this route: " + ", ".join(first.get("not_covered", [])) + "." if first.get(
        "not_covered") else "", "", "![the two routes](edecay_routes.png)", ""]
    return "\n".join(lines)


def plot_edecay(doc: dict, path, *, max_cells: int = 8) -> None:
    """Left: m_lo(c) and m_found(c) per cell; right: certified fractions against K for the cell of largest K_min."""
    cells = [c for c in doc["cells"] if c.get("edecay")]
    fig, (a1, a2) = new_figure(2, size=(5.4, 4.2))
    for c in cells[:max_cells]:
        e = c["edecay"]
        lv = np.asarray(e["domain"]["levels"], float) / float(e["domain"].get("V_b", 1.0))
        lo = np.asarray([v if isinstance(v, (int, float)) else np.nan for v in e["m_lo"]], float)
        hi = np.asarray([v if isinstance(v, (int, float)) else np.nan for v in e["m_found"]], float)
        (ln,) = a1.semilogy(lv, lo, "-", lw=1.2, label=f"cell {c['id']}")
        a1.semilogy(lv, hi, ":", lw=1.0, color=ln.get_color())
    a1.set_xlabel("level c / V_b")
    a1.set_ylabel("|X| bound on {gamma <= c}")
    a1.set_title("m_lo (solid, sound) and m_found (dotted)", fontsize=9)
    if cells:
        a1.legend(fontsize=6)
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
        a2.set_title(f"cell {c['id']}: fraction of sampled states certified", fontsize=9)
        a2.set_xlabel("K")
        a2.legend(fontsize=6)
    save_png(fig, path)


def plot_kmin_cells(doc: dict, path) -> None:
    """Cells coloured by K_min (log scale); cells without a numeric bound hatched."""
    fig, (ax,) = new_figure(1, size=(7.0, 6.0))
    vals = [c["gain"]["K_min"] for c in doc["cells"] if c.get("gain") and isinstance(c["gain"]["K_min"], float)]
    norm = LogNorm(vmin=max(min(vals), 1e-12), vmax=max(max(vals), min(vals) * 1.0001)) if vals else None
    import matplotlib as mpl

    cmap = mpl.colormaps["magma_r"]
    for cell in doc["cells"]:
        v = np.asarray(cell["vertices"], float)
        g = cell.get("gain")
        if g and isinstance(g["K_min"], float) and norm is not None:
            ax.add_patch(Polygon(v, closed=True, facecolor=cmap(norm(g["K_min"])), edgecolor="0.3", lw=0.5))
        else:
            ax.add_patch(Polygon(v, closed=True, facecolor="white", edgecolor="0.3", lw=0.5, hatch="//"))
    allv = np.concatenate([np.asarray(c["vertices"], float) for c in doc["cells"]])
    ax.set_xlim(allv[:, 0].min(), allv[:, 0].max())
    ax.set_ylim(allv[:, 1].min(), allv[:, 1].max())
    ax.set_aspect("equal")
    if norm is not None:
        sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
        fig.colorbar(sm, ax=ax, label="K_min (log scale)")
    ax.set_title("sound minimum gain per cell (hatched: not covered)")
    save_png(fig, path)


def plot_gain_map(vertices, x, y, K, *, worst=None, path, title: str = "") -> None:
    """Heat map of the pointwise required gain (an estimate) over one cell, with the worst state."""
    fig, (ax,) = new_figure(1, size=(6.4, 5.4))
    Km = np.ma.masked_invalid(np.asarray(K, float))
    pos = Km.compressed()
    norm = LogNorm(vmin=max(float(pos[pos > 0].min()), 1e-12), vmax=float(pos.max())) if np.any(pos > 0) else None
    im = ax.pcolormesh(x, y, Km, shading="auto", norm=norm, cmap="magma_r")
    fig.colorbar(im, ax=ax, label="required K (sampled estimate)")
    v = np.asarray(vertices, float)
    vv = np.vstack([v, v[:1]])
    ax.plot(vv[:, 0], vv[:, 1], "k-", lw=1)
    if worst is not None:
        q, qd = np.asarray(worst[0], float), np.asarray(worst[1], float)
        ax.plot([q[0]], [q[1]], "o", color="tab:cyan", ms=6)
        scale = 0.1 * float(np.ptp(v, axis=0).max()) / max(float(np.hypot(*qd)), 1e-300)
        ax.annotate("", xy=q + scale * qd, xytext=q, arrowprops={"arrowstyle": "->", "color": "tab:cyan"})
    ax.set_aspect("equal")
    ax.set_title(title or "pointwise required gain")
    save_png(fig, path)


def plot_gain_curves(curves: list, *, path, title: str = "") -> None:
    """``K_min`` (and ``K_found``) against each shrinking domain limit, log-log, with the fitted rate.

    ``curves`` is a list of dicts ``{limit, values, K_min, K_found, rate, unbounded}``.
    """
    fig, axes = new_figure(len(curves), size=(5.0, 4.2))
    for ax, c in zip(axes, curves):
        x = np.asarray(c["values"], float)
        ax.loglog(x, np.asarray(c["K_min"], float), "o-", color="tab:red", label="K_min (sound bound)")
        ax.loglog(x, np.asarray(c["K_found"], float), "s--", color="tab:blue", label="K_found (falsifier)")
        verdict = "grows without bound" if c["unbounded"] else "bounded so far"
        ax.set_title(f"{c['limit']}: rate {c['rate']:.2f} ({verdict})", fontsize=9)
        ax.set_xlabel(c["limit"])
        ax.set_ylabel("K")
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    save_png(fig, path)


def render_kbounds(doc: dict, out: Path, *, gain_maps=(), curves=()) -> list[Path]:
    """Write ``kbounds.md``, ``kmin_cells.png``, one heat map per entry of ``gain_maps`` and one curve figure per ``curves``.

    ``gain_maps`` are dicts with ``cell, vertices, x, y, K, worst, title``; ``curves`` dicts with
    ``cell, title, curves`` (see :func:`plot_gain_curves`).  Figures are named
    ``gain_map_c{cell}.png`` and ``gain_curves_c{cell}.png``.
    """
    out = Path(out)
    md = render_kbounds_markdown(doc)
    n_gain = sum(1 for c in doc["cells"] if c.get("gain"))
    paths = []
    if gain_maps:
        md += "\n## Required gain over each cell\n\n"
        md += ("Heat maps of the pointwise required gain (the largest A/B over the orientation and speed "
               "ranges at each grid point: a sampled estimate, below K_min), with the falsifier's worst state "
               "(dot and velocity arrow)")
        md += (f"; the {len(gain_maps)} cells with the largest K_min of {n_gain}.\n\n"
               if len(gain_maps) < n_gain else ".\n\n")
        for m in gain_maps:
            name = f"gain_map_c{m['cell']}.png"
            md += f"![cell {m['cell']}]({name})\n"
            plot_gain_map(m["vertices"], m["x"], m["y"], m["K"], worst=m["worst"], path=out / name, title=m["title"])
            paths.append(out / name)
    if curves:
        md += "\n## K_min as a domain limit shrinks\n\n"
        for cc in curves:
            md += f"### cell {cc['cell']}\n\n"
            for c in cc["curves"]:
                vals = ", ".join(f"{v:.4g}: {k:.4g}" for v, k in zip(c["values"], c["K_min"]))
                md += (f"- {c['limit']} -> K_min: {vals}; fitted rate {c['rate']:.2f} "
                       f"({'grows without bound' if c['unbounded'] else 'bounded so far'})\n")
            name = f"gain_curves_c{cc['cell']}.png"
            md += f"\n![K_min curves, cell {cc['cell']}]({name})\n\n"
            plot_gain_curves(cc["curves"], path=out / name, title=cc.get("title", ""))
            paths.append(out / name)
    ed = render_edecay_markdown(doc)
    if ed:
        md += ed
        plot_edecay(doc, out / "edecay_routes.png")
        paths.append(out / "edecay_routes.png")
    paths.insert(0, atomic_write_text(out / "kbounds.md", md))
    plot_kmin_cells(doc, out / "kmin_cells.png")
    paths.append(out / "kmin_cells.png")
    return paths
