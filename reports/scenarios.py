r"""Scenario-batch reports from plain data: a Markdown table and a figure.

Nothing here imports potnav or verify: callers pass the summary dict and per-problem lists.

Notation
--------
==============  ================================================================
``summary``     dict with ``problems``, ``reached``, ``success_rate``, ``goals``, ``mode``,
                ``counts`` (status -> number), ``time_median``/``time_max``,
                ``ratio_median``/``ratio_worst`` (``None`` where nothing reached the goal)
``rows``        per problem ``(bucket, start, goal, optimal, status, time, length, ratio)``,
                points as ``(x, y)``, numbers ``nan`` where not simulated
==============  ================================================================
"""

from __future__ import annotations

import math

import numpy as np

from reports.figures import new_figure, save_png

__all__ = ["scenario_markdown", "plot_scenarios"]


def _num(x, fmt: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, fmt)


def scenario_markdown(summary: dict, rows, *, title: str = "Scenario batch", units: str = "map units") -> str:
    """Return the summary and a per-problem table, as Markdown.

    Parameters
    ----------
    summary : dict
        The batch summary (``problems``, ``reached``, ``success_rate``, ``goals``, ``mode``,
        ``counts``, time and ratio statistics).
    rows : iterable of tuple
        One row a problem: bucket, start, goal, optimal length, status, time, length, ratio.
    title : str, keyword-only, optional
        The heading (default ``"Scenario batch"``).
    units : str, keyword-only, optional
        The map unit (default ``"map units"``).

    Returns
    -------
    str
        The Markdown text.

    Examples
    --------
    >>> s = {"problems": 1, "reached": 1, "success_rate": 1.0, "goals": 1, "mode": "kinematic",
    ...      "counts": {"reached_goal": 1}, "time_median": 2.0, "time_max": 2.0, "ratio_median": 1.1,
    ...      "ratio_worst": 1.1}
    >>> md = scenario_markdown(s, [(0, (0.5, 0.5), (2.5, 0.5), 2.0, "reached_goal", 2.0, 2.2, 1.1)])
    >>> md.splitlines()[-1]
    '| 1 | 0 | (0.5, 0.5) | (2.5, 0.5) | 2 | reached_goal | 2 | 2.2 | 1.100 |'
    """
    counts = ", ".join(f"{k} {v}" for k, v in summary["counts"].items())
    out = [
        f"# {title}", "",
        f"{summary['problems']} problems, {summary['goals']} goals (one deployment each), {summary['mode']} runs.",
        "", "| measure | value |", "| --- | --- |",
        f"| success rate | {summary['reached']}/{summary['problems']} ({100 * summary['success_rate']:.1f} %) |",
        f"| statuses | {counts} |",
        f"| arrival time, median / max (s) | {_num(summary['time_median'])} / {_num(summary['time_max'])} |",
        f"| path length / optimal length, median / worst | {_num(summary['ratio_median'])} / "
        f"{_num(summary['ratio_worst'])} |",
        "",
        f"Lengths in {units}; the optimal length is the file's (8-connected grid path), the path length the "
        "recorded chords of the run (any-angle, so a ratio below 1 is possible).",
        "", "| # | bucket | start | goal | optimal | status | time (s) | length | ratio |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for n, (b, s, g, opt, st, t, L, r) in enumerate(rows, start=1):
        out.append(f"| {n} | {b} | ({s[0]:g}, {s[1]:g}) | ({g[0]:g}, {g[1]:g}) | {_num(opt)} | {st} | {_num(t)} | "
                   f"{_num(L)} | {_num(r, '.3f') if math.isfinite(r) else '–'} |")
    return "\n".join(out) + "\n"


def plot_scenarios(optimal, length, status, time, *, path, title: str = "", units: str = "map units") -> None:
    """Two panels: path length against optimal length (reached runs), and the arrival times.

    Parameters
    ----------
    optimal, length, time : array_like (M,)
    status : sequence of str (M,)
    path : path-like, keyword-only
        PNG to write.
    title : str, keyword-only
        Figure title (none if empty).
    units : str, keyword-only
        Length unit in the axis labels.
    """
    optimal, length, time = (np.asarray(a, dtype=float) for a in (optimal, length, time))
    ok = np.array([s == "reached_goal" for s in status], dtype=bool)
    fig, (ax, bx) = new_figure(2, size=(5.2, 4.4))
    top = float(np.nanmax(np.r_[optimal, length[ok], 1.0]))
    ax.plot([0, top], [0, top], color="0.5", lw=1, ls="--", label="length = optimal")
    ax.scatter(optimal[ok], length[ok], s=12, color="tab:blue", label=f"reached goal ({int(ok.sum())})")
    if (~ok).any():
        ax.scatter(optimal[~ok], np.zeros(int((~ok).sum())), s=14, marker="x", color="tab:red",
                   label=f"failed ({int((~ok).sum())}), drawn at 0")
    ax.set_xlabel(f"optimal length L* ({units})")
    ax.set_ylabel(f"path length L ({units})")
    ax.set_title("path length against the optimal length")
    ax.legend(loc="upper left", fontsize=8)
    t = time[ok]
    if len(t):
        bx.hist(t, bins=min(30, max(5, len(t) // 4)), color="tab:blue")
    bx.set_xlabel("arrival time (s)")
    bx.set_ylabel("number of runs")
    bx.set_title("arrival times of the runs that reached the goal")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_png(fig, path)
