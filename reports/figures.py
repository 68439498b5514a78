r"""Figures rendered from plain data (arrays and lists), in the spirit of the paper.

Nothing here imports potnav or verify: callers pass arrays.

Notation
--------
============  ==========================================================
``comps``     free-space components, each ``[exterior, *holes]`` rings ``(k, 2)``
``cells``     convex cells, list of ``(n, 2)`` arrays
``paths``     trajectories, list of ``(k, 2)`` arrays
``gamma``     potential sampled on a grid ``(ny, nx)`` (NaN outside)
``slices``    savable-set slices at fixed velocity: bool/float grids ``(ny, nx)``
============  ==========================================================
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

from reports.io import atomic_write_bytes

__all__ = [
    "MODE_COLORS",
    "MODE_NAMES",
    "draw_free_space",
    "new_figure",
    "plot_cell_levels",
    "plot_mode_paths",
    "plot_paths",
    "plot_savable_slices",
    "save_png",
]

_PNG_META = {"Software": None}
_EXACT_CMAP = ListedColormap(["white", "#c7e9c0"])


def new_figure(ncols: int = 1, *, nrows: int = 1, size=(6.4, 4.8), layout=None):
    """Return a figure and its axes (row by row, a flat list), without pyplot's global state.

    ``size`` is per subplot; the DPI is fixed (100) so that the bytes do not depend on
    the machine; ``layout`` is matplotlib's (``"constrained"`` keeps labels, legends and
    colour bars placed outside the axes inside the figure).

    Parameters
    ----------
    ncols : int, optional
        Subplot columns (default 1).
    nrows : int, keyword-only, optional
        Subplot rows (default 1).
    size : tuple of float, keyword-only, optional
        Width and height of one subplot, inches (default (6.4, 4.8)).
    layout : str, keyword-only, optional
        Matplotlib layout engine, e.g. ``"constrained"`` (default: none).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure, with an Agg canvas.
    axes : list of matplotlib.axes.Axes
        Its axes, row by row.
    """
    fig = Figure(figsize=(size[0] * ncols, size[1] * nrows), dpi=100, layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, [ax for row in axes for ax in row]


def save_png(fig, path) -> None:
    """Render ``fig`` to PNG bytes (no timestamp) and write them atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : path-like
        The PNG file written.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata=_PNG_META)
    atomic_write_bytes(path, buf.getvalue())


def draw_free_space(ax, components, cells=(), *, cell_style=":", obstacle_color="0.25") -> None:
    """Obstacles dark, free space white, cell edges dotted (paper Fig. 3).

    ``components`` is a list of polygons, each a list ``[exterior, *holes]``
    of ``(k, 2)`` rings.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    components : list of list of array_like
        The free space's polygons, each ``[exterior, *holes]`` of rings of shape (k, 2).
    cells : sequence of array_like, each of shape (n, 2), optional
        Cells whose edges are drawn (default: none).
    cell_style : str, keyword-only, optional
        Line style of the cell edges (default ``":"``).
    obstacle_color : color, keyword-only, optional
        Colour of the obstacles (default ``"0.25"``).
    """
    comps = [[np.asarray(r, dtype=float) for r in comp] for comp in components]
    allv = np.concatenate([c[0] for c in comps])
    lo, hi = allv.min(0), allv.max(0)
    pad = 0.03 * float((hi - lo).max())
    ax.add_patch(Polygon([[lo[0] - pad, lo[1] - pad], [hi[0] + pad, lo[1] - pad],
                          [hi[0] + pad, hi[1] + pad], [lo[0] - pad, hi[1] + pad]],
                         closed=True, color=obstacle_color, zorder=0))
    for comp in comps:
        ax.add_patch(Polygon(comp[0], closed=True, facecolor="white", edgecolor="none", zorder=0.5))
        for hole in comp[1:]:
            ax.add_patch(Polygon(hole, closed=True, facecolor=obstacle_color, edgecolor="none", zorder=0.6))
    rings = [np.asarray(c, dtype=float) for c in cells]
    if rings:  # every cell edge in one collection
        segs = np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], axis=1) for r in rings])
        ax.add_collection(LineCollection(segs, colors="0.45", linewidths=0.8, linestyles=cell_style, zorder=1))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_cell_levels(vertices, grid_x, grid_y, gamma, disk_x, disk_y, gamma_d, *, outlet, path,
                     levels: int = 20, title: str = "") -> None:
    r"""Paper Fig. 2: level sets of :math:`\gamma_d\circ\varphi` on a cell beside :math:`\gamma_d`.

    Parameters
    ----------
    vertices : array_like (n, 2)
    grid_x, grid_y, gamma : ndarray (ny, nx)
        Grid over the cell and the pulled-back potential (NaN outside).
    disk_x, disk_y, gamma_d : ndarray (my, mx)
        Grid over the disk and the disk potential (NaN outside).
    outlet : int
        Outlet face index (drawn thick).
    path : path-like
        PNG output.
    levels : int, keyword-only
        Number of level sets, shared by both panels.
    title : str, keyword-only
        Figure title (none if empty).
    """
    v = np.asarray(vertices, dtype=float)
    fig, (a0, a1) = new_figure(2, size=(5.0, 4.6), layout="constrained")
    vv = np.vstack([v, v[:1]])
    finite = np.concatenate([np.asarray(g, float)[np.isfinite(g)] for g in (gamma, gamma_d)])
    lv = np.linspace(float(finite.min()), float(finite.max()), levels) if finite.size else levels
    cs = a0.contour(grid_x, grid_y, gamma, levels=lv, cmap="viridis", linewidths=0.9)
    a0.plot(vv[:, 0], vv[:, 1], "k-", lw=1.2)
    o = [v[outlet], v[(outlet + 1) % len(v)]]
    a0.plot([o[0][0], o[1][0]], [o[0][1], o[1][1]], "-", color="tab:red", lw=3, label="outlet")
    a0.legend(loc="best", fontsize=8)
    lo, hi = v.min(axis=0), v.max(axis=0)
    pad = 0.06 * float((hi - lo).max())  # explicit: the contours' sticky edges would hide the cell's outline
    a0.set_xlim(lo[0] - pad, hi[0] + pad)
    a0.set_ylim(lo[1] - pad, hi[1] + pad)
    a0.set_aspect("equal")
    a0.set_title(r"$\gamma_d\circ\varphi$ on the cell")
    a0.set_xlabel("x (m)")
    a0.set_ylabel("y (m)")
    a1.contour(disk_x, disk_y, gamma_d, levels=lv, cmap="viridis", linewidths=0.9)
    a1.add_patch(Circle((0, 0), 1.0, fill=False, color="k", lw=1.2))
    a1.set_xlim(-1.08, 1.08)
    a1.set_ylim(-1.08, 1.08)
    a1.set_aspect("equal")
    a1.set_title(r"$\gamma_d$ on the unit disk")
    a1.set_xlabel("disk x (unitless)")
    a1.set_ylabel("disk y (unitless)")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    fig.colorbar(ScalarMappable(norm=Normalize(float(cs.levels[0]), float(cs.levels[-1])), cmap="viridis"),
                 ax=[a0, a1], label=r"potential level ($V_b$ on the inlets, 0 on the outlet)", shrink=0.85)
    if title:
        fig.suptitle(title)
    save_png(fig, path)


def plot_paths(components, cells, paths, *, starts=(), goal=None, background=(), path, title: str = "",
               path_color="k", background_color="0.75") -> None:
    """Paper Figs. 3 and 4: trajectories over the decomposition.

    Parameters
    ----------
    components : list of list of (k, 2) arrays
        Per free-space component, its exterior ring then its holes.
    cells : list of (n, 2) arrays
    paths : list of (k, 2) arrays
        Dark trajectories.
    starts : (m, 2) array_like
        Marked "o".
    goal : (2,) array_like, optional
        Marked "x".
    background : list of (k, 2) arrays
        Light curves (integral curves of the field).
    path : path-like, keyword-only
        PNG output.
    title : str, keyword-only
        Axes title (none if empty).
    path_color, background_color : matplotlib colour, keyword-only
        Colours of ``paths`` and of ``background``.
    """
    fig, (ax,) = new_figure(1, size=_paths_size(components), layout="constrained")
    draw_free_space(ax, components, cells)
    bg = [np.asarray(b, float)[:, :2] for b in background if len(b) > 1]
    if bg:
        ax.add_collection(LineCollection(bg, colors=background_color, linewidths=0.6, zorder=2,
                                         label="integral curves of the field"))
    ps = [np.asarray(p, float)[:, :2] for p in paths if len(p) > 1]
    if ps:
        ax.add_collection(LineCollection(ps, colors=path_color, linewidths=1.6, zorder=3, label="trajectories"))
    _starts_goal(ax, starts, goal)
    _outside_legend(ax)
    _wrapped_title(ax, title)
    save_png(fig, path)


#: Height of the map in the trajectory figures, inches; room for the legend beside it.
_PATHS_MAP_INCHES, _PATHS_LEGEND_INCHES = 5.0, 2.5


def _paths_size(components) -> tuple[float, float]:
    """Return the size (inches) of a trajectory figure: the map at its own aspect, labels and the legend beside it."""
    allv = np.concatenate([np.asarray(c[0], dtype=float) for c in components])
    w, h = np.ptp(allv, axis=0)
    aspect = float(np.clip(w / max(h, 1e-300), 0.5, 3.0))
    mw = min(_PATHS_MAP_INCHES * aspect, 10.0)
    return mw + 1.0 + _PATHS_LEGEND_INCHES, mw / aspect + 1.1


def _wrapped_title(ax, title: str) -> None:
    """Set a title wrapped to the width of the axes (12 pt: about 7 characters an inch)."""
    if title:
        import textwrap

        fig = ax.figure
        width = max(fig.get_figwidth() - 1.0 - _PATHS_LEGEND_INCHES, 3.0)
        ax.set_title("\n".join(textwrap.wrap(title, width=max(int(7.0 * width), 20))))


def _starts_goal(ax, starts, goal) -> None:
    st = np.asarray(starts, dtype=float).reshape(-1, 2)
    if len(st):
        few = len(st) <= 20
        ax.plot(st[:, 0], st[:, 1], "o", mfc="none", mec="tab:blue", ms=8 if few else 4, mew=1.6 if few else 0.8,
                zorder=4, ls="none", label=f"starts ({len(st)})")
    if goal is not None:
        ax.plot([goal[0]], [goal[1]], "x", color="tab:red", ms=10, mew=2.2, zorder=4, ls="none", label="goal")


def _outside_legend(ax, handles=None, **kw) -> None:
    """Draw a legend beside the axes (never over the map), with the free space's own entries."""
    from matplotlib.patches import Patch

    h, _ = ax.get_legend_handles_labels()
    h = list(handles or []) + h + [Patch(facecolor="0.25", label="obstacle"),
                                   Line2D([], [], color="0.45", ls=":", label="cell edges")]
    ax.figure.legend(handles=h, loc="outside right upper", **kw)


#: Colours of the hybrid modes by rank: Save, intermediate, nominal (goal in the goal cell).
MODE_COLORS = ("tab:red", "tab:orange", "tab:green")
MODE_NAMES = ("save", "intermediate", "nominal / goal")


def plot_mode_paths(components, cells, paths, ranks, *, statuses=(), starts=(), goal=None, path,
                    title: str = "") -> None:
    """Trajectories of the hybrid automaton, each piece coloured by the mode's rank in force.

    Parameters
    ----------
    components, cells : as :func:`plot_paths`
    paths : list of (k, 2) arrays
    ranks : list of (k,) int arrays
        Rank of the mode at each recorded point (0 Save, 1 intermediate, 2 nominal/goal);
        segment ``i`` takes the rank of its end point ``i + 1``.
    statuses : list of str
        End status per trajectory; ends other than ``reached_goal`` are marked and labelled.
    starts, goal, path, title : as :func:`plot_paths`
    """
    fig, (ax,) = new_figure(1, size=_paths_size(components), layout="constrained")
    draw_free_space(ax, components, cells)
    segs, cols = [], []
    for p, r in zip(paths, ranks):
        p, r = np.asarray(p, dtype=float)[:, :2], np.asarray(r, dtype=int)
        if len(p) >= 2:
            segs.append(np.stack([p[:-1], p[1:]], axis=1))
            cols.append(np.clip(r[1:], 0, 2))
    if segs:  # every run in one collection, thin and translucent so that 200 runs stay readable
        colors = np.asarray(MODE_COLORS, dtype=object)[np.concatenate(cols)]
        ax.add_collection(LineCollection(np.concatenate(segs), colors=list(colors), linewidths=0.9, alpha=0.6,
                                         zorder=3))
    ends = {}
    for p, st in zip(paths, statuses):
        p = np.asarray(p, dtype=float)
        if len(p) and st != "reached_goal":
            ends.setdefault(st, []).append(p[-1, :2])
    markers = "sDv^P*"
    for k, (st, pts) in enumerate(sorted(ends.items())):
        pts = np.asarray(pts)
        ax.plot(pts[:, 0], pts[:, 1], markers[k % len(markers)], color="k", mfc="yellow", ms=7, ls="none",
                zorder=5, label=f"end: {st} ({len(pts)})")
    _starts_goal(ax, starts, goal)
    modes = [Line2D([0], [0], color=c, lw=2, label=f"mode: {n}") for c, n in zip(MODE_COLORS, MODE_NAMES)]
    _outside_legend(ax, modes)
    _wrapped_title(ax, title)
    save_png(fig, path)


def plot_savable_slices(vertices, outlet, slices: dict, *, path, title: str = "") -> None:
    r"""Savable-set slices at fixed velocity over a cell: exact set, sampled labels, SOS estimate.

    One subplot per panel, a row per heading and a column per speed.  Light green (grid
    cells, clipped to the polygon): the exact braking savable set; white: the cell outside it;
    dashed grey: the boundary of the MATH §5 set ``B`` (zero of its margin); black: the
    zero contour of the SOS estimate (:math:`p - \mathrm{level}`, if certified); dots: the
    training samples near the slice (filled savable, ``x`` unsavable); the arrow is the slice
    velocity's direction.

    Parameters
    ----------
    vertices : array_like (n, 2)
    outlet : int or None
        Outlet face (drawn red).
    slices : dict
        ``grid_x``, ``grid_y``, ``inside`` ``(ny, nx)``; ``V_max``; ``panels``, each a dict
        with ``speed``, ``heading`` (radians), ``exact`` (bool ``(ny, nx)``), ``braking`` (the
        margin of ``B``, float ``(ny, nx)``), ``sos`` (float ``(ny, nx)`` or ``None``), ``dots``
        ``(k, 2)``, ``dot_savable`` ``(k,)`` bool.
    path : path-like
        PNG output.
    title : str, keyword-only
    """
    v = np.asarray(vertices, dtype=float)
    panels = slices["panels"]
    heads = sorted({p["heading"] for p in panels}, key=[p["heading"] for p in panels].index)
    ncols = len(panels) // len(heads)
    fig, axes = new_figure(ncols, nrows=len(heads), size=_slices_size(v, ncols, len(heads)), layout="constrained")
    gx, gy = np.asarray(slices["grid_x"]), np.asarray(slices["grid_y"])
    inside = np.asarray(slices["inside"], dtype=bool)
    vv = np.vstack([v, v[:1]])
    span = float(np.ptp(v, axis=0).max())
    centre = v.mean(axis=0)
    for ax, p in zip(axes, panels):
        ex = np.ma.masked_invalid(np.where(inside, np.asarray(p["exact"], dtype=float), np.nan))
        mesh = ax.pcolormesh(gx, gy, ex, shading="nearest", cmap=_EXACT_CMAP, vmin=0.0, vmax=1.0)
        clip = Polygon(v, closed=True, transform=ax.transData)
        mesh.set_clip_path(clip)
        br = np.asarray(p["braking"], dtype=float)
        if np.nanmax(br) > 0 > np.nanmin(br):
            ax.contour(gx, gy, br, levels=[0.0], colors=["0.35"], linestyles="dashed",
                       linewidths=0.9).set_clip_path(clip)
        if p["sos"] is not None:
            z = np.asarray(p["sos"], dtype=float)
            if np.nanmax(z) > 0 > np.nanmin(z):
                ax.contour(gx, gy, z, levels=[0.0], colors=["k"], linewidths=1.2)
        ax.plot(vv[:, 0], vv[:, 1], "-", color="0.3", lw=1.0)
        if outlet is not None:
            a, b = v[outlet], v[(outlet + 1) % len(v)]
            ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:red", lw=2.5)
        d = np.asarray(p["dots"], dtype=float).reshape(-1, 2)
        lab = np.asarray(p["dot_savable"], dtype=bool)
        ax.plot(d[lab, 0], d[lab, 1], "o", ms=3, color="tab:green", mec="k", mew=0.3)
        ax.plot(d[~lab, 0], d[~lab, 1], "x", ms=4, color="tab:red", mew=1.0)
        w = 0.18 * span * np.array([np.cos(p["heading"]), np.sin(p["heading"])])
        ax.quiver([centre[0]], [centre[1]], [w[0]], [w[1]], angles="xy", scale_units="xy", scale=1.0,
                  color="tab:blue", units="inches", width=0.025, headwidth=3.5, headlength=4, headaxislength=3.5,
                  zorder=6)
        ax.set_title(f"|v| = {p['speed']:.3g} m/s\n({p['speed'] / slices['V_max']:.2g} V_max)", fontsize=9)
        ax.set_aspect("equal")
        ax.margins(0.04)
        ax.tick_params(labelsize=8)
    for ax in axes[-ncols:]:
        ax.set_xlabel("x (m)", fontsize=9)
    for ax, hd in zip(axes[::ncols], heads):
        ax.set_ylabel(f"heading {np.degrees(hd):.0f}\u00b0\ny (m)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    if all(p["sos"] is None for p in panels):
        axes[0].text(0.02, 0.02, "SOS estimate not certified:\nno contour", transform=axes[0].transAxes,
                     fontsize=8, color="tab:red")
    fig.legend(handles=_slice_legend(), loc="outside lower center", ncols=_legend_columns(fig.get_figwidth()),
               fontsize=9)
    save_png(fig, path)


def _legend_columns(width: float) -> int:
    """Columns of the slice legend in a figure ``width`` inches wide."""
    return 4 if width >= 10 else (2 if width >= 5.5 else 1)


def _slices_size(v: np.ndarray, ncols: int, nrows: int) -> tuple[float, float]:
    """Return the size (inches) of one subplot of the slice figure of the cell ``v`` ``(n, 2)``.

    The map follows the cell's shape inside a 2.6 x 2.4 in box (smaller when ``ncols`` of them
    would be wider than :data:`SLICES_MAX_INCHES`); around it, fixed room for the two-line
    title, the ticks and labels, and a share of the suptitle and the legend (whose rows depend
    on the figure's width).
    """
    ext = np.ptp(v, axis=0)
    aspect = float(np.clip(ext[0] / max(ext[1], 1e-300), 0.1, 6.0))
    map_w = min(2.6, 2.4 * aspect)
    map_w = min(map_w, SLICES_MAX_INCHES / ncols - 0.75)  # bounded width
    w = max(1.45, map_w + 0.75)
    legend_rows = -(-len(_slice_legend()) // _legend_columns(w * ncols))
    return w, map_w / aspect + 1.05 + (0.4 + 0.22 * legend_rows) / nrows


#: The widest savable-slice figure, inches (pixels / 100).
SLICES_MAX_INCHES = 13.0


def _slice_legend() -> list:
    from matplotlib.patches import Patch

    return [Patch(facecolor=_EXACT_CMAP(1.0), edgecolor="0.5", label="exact braking savable set"),
            Line2D([], [], color="0.35", ls="--", label="boundary of set B"),
            Line2D([], [], color="k", lw=1.2, label="SOS estimate {p >= level}"),
            Line2D([], [], color="tab:red", lw=2.5, label="outlet face"),
            Line2D([], [], color="tab:green", marker="o", mec="k", ls="none", label="training: savable"),
            Line2D([], [], color="tab:red", marker="x", ls="none", label="training: unsavable"),
            Line2D([], [], color="tab:blue", marker=">", label="heading of the slice velocity")]
