r"""Fuzz reports from plain data: ``fuzz.json``, ``fuzz.md`` and a figure per counterexample.

Nothing here imports potnav or verify: callers pass dictionaries and lists.

Notation
--------
===============  =============================================================
``entry``        one claim's report: ``id``, ``statement``, ``falsified``,
                 ``examples``, ``counterexample`` (``vertices`` ``(n, 2)``,
                 ``outlet``), ``numbers``, ``trace``
``trace``        ``path`` ``(k, 2)`` positions; optional ``x``/``y`` series with
                 ``xlabel``/``ylabel``; optional ``arrows`` ``[[point, vector], ...]``
===============  =============================================================
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.patches import Polygon

from reports.figures import new_figure, save_png
from reports.io import atomic_write_text

__all__ = ["fuzz_markdown", "render_counterexample", "write_fuzz_report"]


def render_counterexample(entry: dict, path) -> None:
    r"""Figure of a counterexample: the cell, outlet, path/arrows, and the failing series.

    Parameters
    ----------
    entry : dict
        See the module notation; ``entry["counterexample"]`` must hold ``vertices``.
    path : path-like
        PNG to write (atomically).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> e = {"id": "x", "counterexample": {"vertices": [[0, 0], [1, 0], [0, 1]], "outlet": 1},
    ...      "trace": {"path": [[0.2, 0.2], [0.4, 0.4]], "x": [0, 1], "y": [0, 1],
    ...                "xlabel": "t", "ylabel": "theta"}}
    >>> render_counterexample(e, d / "x.png")
    >>> (d / "x.png").read_bytes()[:4]
    b'\x89PNG'
    """
    ce = entry["counterexample"]
    tr = entry.get("trace") or {}
    v = np.asarray(ce["vertices"], dtype=float)
    o = int(ce["outlet"])
    series = "x" in tr and "y" in tr
    fig, axes = new_figure(2 if series else 1)
    ax = axes[0]
    ax.add_patch(Polygon(v, closed=True, facecolor="0.95", edgecolor="0.2"))
    seg = np.stack([v[o], v[(o + 1) % len(v)]])
    ax.plot(seg[:, 0], seg[:, 1], color="tab:green", lw=3, label="outlet")
    p = np.asarray(tr.get("path", []), dtype=float).reshape(-1, 2)
    if len(p) > 1:
        ax.plot(p[:, 0], p[:, 1], color="k", lw=1.2, label="trajectory")
    if len(p):
        ax.plot(p[:1, 0], p[:1, 1], "o", color="tab:red", label="start")
    for pt, vec in tr.get("arrows", []):
        ax.annotate("", xy=(pt[0] + vec[0], pt[1] + vec[1]), xytext=(pt[0], pt[1]),
                    arrowprops={"arrowstyle": "->", "color": "tab:blue"})
    ext = np.ptp(v, axis=0)
    thin = float(ext.min()) < 0.1 * float(ext.max())
    if not thin:
        ax.set_aspect("equal")  # slivers are stretched so that the trajectory can be seen
    ax.autoscale_view()
    ax.legend(loc="best", fontsize=7)
    ax.set_title(f"{entry['id']}: counterexample" + (" (axes not to scale)" if thin else ""), fontsize=9)
    if series:
        a2 = axes[1]
        a2.plot(np.asarray(tr["x"], float), np.asarray(tr["y"], float), color="tab:red")
        a2.set_xlabel(tr.get("xlabel", ""))
        a2.set_ylabel(tr.get("ylabel", ""))
        a2.grid(True, lw=0.3)
    save_png(fig, path)


def _fmt(x) -> str:
    """Return a value of a fuzz entry as text: 4 significant digits, lists bracketed, dicts as ``k = v``.

    Examples
    --------
    >>> _fmt({"theta": 0.123456789, "ok": True, "none": None, "p": [1.0, 2.5]})
    'theta = 0.1235, ok = yes, none = -, p = (1, 2.5)'
    """
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, (list, tuple)):
        return "(" + ", ".join(_fmt(y) for y in x) + ")"
    if isinstance(x, dict):
        return ", ".join(f"{k} = {_fmt(v)}" for k, v in x.items()) or "-"
    return str(x)


def fuzz_markdown(report: dict) -> str:
    """Return the Markdown text of a fuzz report ``{"command", "seed", "claims": [entry, ...]}``.

    Parameters
    ----------
    report : dict
        The fuzz report: ``command``, ``seed`` and ``claims``, one entry a claim (``id``,
        ``statement``, ``falsified``, ``examples``, ``counterexample``, ...).

    Returns
    -------
    str
        The Markdown text.

    Examples
    --------
    >>> md = fuzz_markdown({"command": "potnav fuzz", "seed": 0, "claims": [
    ...     {"id": "a", "statement": "s", "falsified": False, "examples": 3}]})
    >>> "no counterexample in 3 examples" in md
    True
    """
    lines = ["# potnav fuzz report", "", f"Command: `{report.get('command', '')}`  ", f"Seed: {_fmt(report.get('seed'))}",
             ""]
    for e in report["claims"]:
        lines.append(f"## {e['id']}")
        lines.append("")
        lines.append(e.get("statement", ""))
        lines.append("")
        if not e["falsified"]:
            lines.append(f"**no counterexample in {e['examples']} examples** "
                         f"({e.get('inconclusive', 0)} inconclusive cases skipped)")
        else:
            tag = " (expected for this variant)" if e.get("expected_to_fail") else ""
            lines.append(f"**FALSIFIED**{tag} after {e['examples']} examples.")
            lines.append("")
            ce = e["counterexample"]
            lines.append(f"- cell vertices (m): {_fmt(ce['vertices'])}, outlet face {ce['outlet']}")
            lines.append(f"- case: point {_fmt(ce.get('point'))} m, velocity {_fmt(ce.get('velocity'))}, "
                         f"k {_fmt(ce.get('k'))}; {_fmt(ce.get('extra'))}")
            for k, val in (e.get("numbers") or {}).items():
                lines.append(f"- {k}: {_fmt(val)}")
            if e.get("figure"):
                lines.append("")
                lines.append(f"![{e['id']}]({e['figure']})")
        lines.append("")
    return "\n".join(lines)


def write_fuzz_report(report: dict, out_dir) -> dict:
    """Write ``fuzz.json``, ``fuzz.md`` and ``fuzz-<id>.png`` per counterexample into ``out_dir``.

    The figure names are recorded in each entry (``figure``); the traces are kept out of
    the JSON to keep it small.  Output bytes depend only on ``report``.

    Parameters
    ----------
    report : dict
        The fuzz report (as :func:`fuzz_markdown` takes it).
    out_dir : path-like
        The folder the files are written into.

    Returns
    -------
    dict
        ``{"json": Path, "md": Path, "figures": [Path, ...]}``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> out = write_fuzz_report({"seed": 0, "claims": []}, d)
    >>> sorted(p.name for p in d.iterdir())
    ['fuzz.json', 'fuzz.md']
    """
    out_dir = Path(out_dir)
    figs = []
    entries = []
    for e in report["claims"]:
        e = dict(e)
        if e.get("falsified") and e.get("counterexample"):
            name = f"fuzz-{e['id']}.png"
            render_counterexample(e, out_dir / name)
            figs.append(out_dir / name)
            e["figure"] = name
        e.pop("trace", None)
        entries.append(e)
    data = dict(report, claims=entries)
    j = atomic_write_text(out_dir / "fuzz.json", json.dumps(data, indent=2, sort_keys=True) + "\n")
    m = atomic_write_text(out_dir / "fuzz.md", fuzz_markdown(data) + "\n")
    return {"json": j, "md": m, "figures": figs}
