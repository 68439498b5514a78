r"""The map figures of a certificate: ``decomposition.png``, ``cell_status.png`` and, on a large map, their tiles.

Drawn from the document alone (plain data), each layer one collection (:mod:`reports.cellmap`);
on a map too large for its ids the tiles of :mod:`reports.tiles` name every cell.

Notation
--------
============  ==========================================================
``doc``       the certificate (``certificate.json`` parsed)
``P, C, A``   padded cells ``(m, n, 2)``, centroids ``(m, 2)``, areas ``(m,)`` (m, m^2)
``Pfar``      the cells not connected to the goal (padded) or ``None``
============  ==========================================================
"""

from __future__ import annotations

from pathlib import Path

from reports.cellmap import centroids, draw_arrows, draw_cells, draw_segments, padded
from reports.text import STATUS_COLORS
from reports.tiles import draw_overview, draw_tiles, tile_grid
from reports.verdict import verdict

__all__ = ["RENDERED_FIGURES", "TILE_STEM", "map_tiles", "render_figures"]


def _map_layers(doc: dict):
    cells = doc["cells"]
    P = padded([c["vertices"] for c in cells])
    C, A = centroids(P)
    ids = [c["id"] for c in cells]
    far = doc.get("unreachable_cells") or []
    Pfar = padded([c["vertices"] for c in far]) if far else None
    return P, C, A, ids, Pfar


#: Inches beside the map of :data:`RENDERED_FIGURES` for their legends.
_LEGEND_INCHES = 2.6


#: Stem of the tiles of a large map (``figures/tiles/cells_r{row}c{col}.png``): each tile shows
#: both figures' layers (status colours, outlets, order) and names its cells.
TILE_STEM = "cells"


def map_tiles(doc: dict):
    """Return the tiles of the document's map (:class:`reports.tiles.TileGrid`), or ``None`` when the figures hold every id.

    Parameters
    ----------
    doc : dict
        The certificate document.

    Examples
    --------
    >>> map_tiles({"cells": []}) is None
    True
    """
    if not doc["cells"]:
        return None
    P, C, A, ids, _ = _map_layers(doc)
    return tile_grid(P, C, A, ids, extra_width=_LEGEND_INCHES)


def _far_layer(ax, Pfar, handles: list) -> None:
    """Draw the cells not connected to the goal, hatched (and add their legend entry)."""
    if Pfar is not None:
        from matplotlib.patches import Patch

        draw_cells(ax, Pfar, facecolors="0.92", edgecolor="0.6", hatch="//")
        handles.append(Patch(facecolor="0.92", edgecolor="0.6", hatch="//", label="unreachable cell"))


def _status_colors(doc: dict):
    """Return each cell's status colour and the legend entries of the statuses (with their counts)."""
    from matplotlib.patches import Patch

    st = verdict(doc)["cells"]
    n = {s: sum(1 for c in st if c["status"] == s) for s in STATUS_COLORS}
    return ([STATUS_COLORS[c["status"]] for c in st],
            [Patch(facecolor=col, edgecolor="0.35", label=f"{s} ({n[s]})") for s, col in STATUS_COLORS.items()])


def _decomposition_draw(doc: dict, P, C, Pfar, *, status: bool = False):
    """Return ``draw(ax, sel)`` for :mod:`reports.tiles`: cells, outlet faces, order arrows, goal.

    With ``status`` the cells are filled with their status colour (the tiles: both figures in one).
    """
    import numpy as np
    from matplotlib.lines import Line2D

    cells = doc["cells"]
    idx = {c["id"]: k for k, c in enumerate(cells)}
    tgt = np.array([idx.get(c["target"], -1) if c["target"] is not None else -1 for c in cells])
    colors, st_handles = _status_colors(doc) if status else (None, [])

    def draw(ax, sel):
        draw_cells(ax, P[sel], facecolors="white" if colors is None else [colors[k] for k in sel.tolist()],
                   edgecolor="0.45")
        segs = [[cells[k]["vertices"][f], cells[k]["vertices"][(f + 1) % len(cells[k]["vertices"])]]
                for k in sel.tolist() if (f := cells[k]["outlet"]) is not None]
        if segs:
            draw_segments(ax, segs, color="tab:red", lw=2.0)
        src = sel[tgt[sel] >= 0]
        if len(src):  # shortened so that the ids at both ends stay clear
            s0, d0 = C[src], C[tgt[src]]
            draw_arrows(ax, s0 + 0.18 * (d0 - s0), s0 + 0.82 * (d0 - s0))
        g = doc["inputs"].get("goal")
        if g is not None:
            ax.plot([g[0]], [g[1]], "x", color="k", ms=10, mew=2.2, zorder=7)
        handles = st_handles + [Line2D([], [], color="tab:red", lw=2, label="outlet face"),
                                Line2D([], [], color="tab:blue", lw=1, marker=">", label="order: cell -> target"),
                                Line2D([], [], color="k", ls="none", marker="x", ms=8, mew=2, label="goal"),
                                Line2D([], [], color="0.8", ls="none", marker="s", ms=10, label="obstacle")]
        _far_layer(ax, Pfar, handles)
        return handles, {"title": "worst check"} if status else {}, None

    return draw


def _status_draw(doc: dict, P, Pfar):
    """Return ``draw(ax, sel)`` for :mod:`reports.tiles`: cells coloured by their worst check."""
    colors, st_handles = _status_colors(doc)

    def draw(ax, sel):
        draw_cells(ax, P[sel], facecolors=[colors[k] for k in sel.tolist()], edgecolor="0.35")
        handles = list(st_handles)
        _far_layer(ax, Pfar, handles)
        return handles, {"title": "worst check"}, None

    return draw


def render_figures(doc: dict, out: Path, *, progress=None) -> list[Path]:
    """``decomposition.png`` (cell ids, order arrows, outlet faces) and ``cell_status.png``, and tiles.

    On a map too large for its ids (:func:`map_tiles`), the tiles
    ``figures/tiles/cells_r{row}c{col}.png`` show both figures' layers and name every cell.

    Parameters
    ----------
    doc : dict
        The certificate document.
    out : path-like
        The report's folder.
    progress : callable, optional, keyword-only
        ``progress(done, total, name)`` after each file.
    """
    out = Path(out)
    if not doc["cells"]:
        if progress is not None:
            progress(len(RENDERED_FIGURES), len(RENDERED_FIGURES), RENDERED_FIGURES[-1])
        return []
    P, C, A, ids, Pfar = _map_layers(doc)
    grid = map_tiles(doc)
    total = len(RENDERED_FIGURES) + (len(grid.tiles) if grid is not None else 0)
    paths: list[Path] = []

    def step(name):
        if progress is not None:
            progress(len(paths) + (name.startswith(TILE_STEM + "_")), total, name)

    for name, draw, title in ((RENDERED_FIGURES[0], _decomposition_draw(doc, P, C, Pfar), "cells, order and outlets"),
                              (RENDERED_FIGURES[1], _status_draw(doc, P, Pfar), "per-cell status")):
        paths.append(draw_overview(P, C, A, ids, draw, path=out / name, title=title, extra_width=_LEGEND_INCHES,
                                   grid=grid))
        step(name)
    paths += draw_tiles(C, A, ids, _decomposition_draw(doc, P, C, Pfar, status=True), out=out, stem=TILE_STEM,
                        title="cells: status, outlets, order (legends: decomposition.png, cell_status.png)", grid=grid, progress=step)
    return paths


#: The figures that :func:`render_figures` draws from the document alone.
RENDERED_FIGURES = ("decomposition.png", "cell_status.png")
