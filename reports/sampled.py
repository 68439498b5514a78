r"""The sampled-data curve from plain data: success rate and worst excursion against the control rate.

Nothing here imports potnav or verify.  Each result is a dict with ``map`` and ``rows``, a row
``{"rate_hz", "noise_q", "noise_v", "success_rate", "worst_outside_free_space",
"worst_outside_cell"}`` (as :mod:`verify.bench.controller` returns them).
"""

from __future__ import annotations

import numpy as np

from reports.figures import new_figure, save_png

__all__ = ["plot_sampled"]


def plot_sampled(results, *, path, units: str = "map units") -> None:
    """Two panels against the rate (Hz, log axis): success rate (%) and worst excursions (log axis).

    Parameters
    ----------
    results : list of dict
        One entry a sampled run (its ``rows`` by rate and noise level).
    path : path-like, keyword-only
        The PNG file written.
    units : str, keyword-only, optional
        The map unit of the excursions (default ``"map units"``).
    """
    fig, (ax, bx) = new_figure(2, size=(5.4, 4.2))
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    n = 0
    floor = 1e-6
    for res in results:
        levels = sorted({(r["noise_q"], r["noise_v"]) for r in res["rows"]})
        for nq, nv in levels:
            rows = sorted((r for r in res["rows"] if (r["noise_q"], r["noise_v"]) == (nq, nv)),
                          key=lambda r: r["rate_hz"])
            rate = np.array([r["rate_hz"] for r in rows], dtype=float)
            noise = "no noise" if nq == nv == 0 else f"noise |dq| <= {nq:g}, |dv| <= {nv:g}"
            label = f"{res['map']}, {noise}"
            c = colors[n % len(colors)]
            ls = "-" if (nq, nv) == levels[0] else "--"
            ax.plot(rate, [100 * r["success_rate"] for r in rows], ls, marker="o", color=c, label=label)
            bx.plot(rate, [max(r["worst_outside_free_space"], floor) for r in rows], ls, marker="o", color=c,
                    label=f"{label}: outside free space")
            bx.plot(rate, [max(r["worst_outside_cell"], floor) for r in rows], ls, marker="x", color=c, alpha=0.5,
                    label=f"{label}: outside cell + successor")
            n += 1
    for a in (ax, bx):
        a.set_xscale("log")
        a.set_xlabel("control rate (Hz), zero-order hold")
        a.grid(True, which="both", alpha=0.3)
    ax.set_ylabel("runs reaching the goal inside the free space (%)")
    ax.set_ylim(-5, 105)
    ax.set_title("success rate against the control rate")
    ax.legend(fontsize=7, loc="lower right")
    bx.set_yscale("log")
    bx.set_ylabel(f"worst excursion ({units}; {floor:g} = none)")
    bx.set_title("worst excursion against the control rate")
    bx.legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    save_png(fig, path)
