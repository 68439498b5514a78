r"""Large maps: an overview plus tiles on which every cell id is legible.

A map figure is capped in size (:data:`reports.cellmap.MAX_INCHES`), so on a map of thousands
of cells its ids would be a few pixels high and are left out.  :func:`tile_grid` then cuts the
map into a grid of tiles, each drawn at a scale where the ids hold in their cells (at most
:data:`TILE_MAX` tiles, each at most :data:`TILE_PX` pixels of map); a tile without a cell
centroid is not drawn.  :func:`draw_overview` draws the whole map (the tile grid outlined and
labelled), :func:`draw_tiles` every tile, each layer one collection over the cells the tile
meets.  Tiles are named ``{stem}_r{row}c{col}.png`` in :data:`TILE_DIR`, row 0 at the top.

Notation
--------
============  ==========================================================
``P``         padded cells ``(m, n, 2)`` (map units, m)
``C, A``      centroids ``(m, 2)`` and areas ``(m,)``
``ids``       cell ids ``(m,)``
``s``         a tile's scale, pixels per map unit
``sel``       indices ``(k,)`` of the cells a figure draws
============  ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reports.cellmap import (
    ID_MIN_PX,
    draw_ids,
    id_need_px,
    label_axes,
    map_extent,
    map_figure,
    overview_scale,
)
from reports.figures import new_figure, save_png

__all__ = ["TILE_DIR", "TILE_MAX", "TILE_PX", "Tile", "TileGrid", "draw_overview", "draw_tiles", "tile_grid",
           "tile_links"]

#: Largest map area of a tile, pixels (width, height) at 100 dpi.
TILE_PX = (1200.0, 800.0)
#: At most this many tiles per figure (empty ones included in the count).
TILE_MAX = 64
#: Folder of the tiles, relative to the report.
TILE_DIR = "figures/tiles"

_DPI = 100.0
_MARGIN = (0.85, 0.25, 0.65, 0.45)  # inches: left, right, bottom, top


@dataclass(frozen=True, eq=False)
class Tile:
    """One tile: its place in the grid, its extent ``lo, hi`` ``(2,)``, the cells it meets and those it names."""

    row: int
    col: int
    lo: np.ndarray
    hi: np.ndarray
    cells: np.ndarray
    own: np.ndarray

    def name(self, stem: str) -> str:
        """Return the tile's file name for the figure ``stem``, e.g. ``cells_r0c1.png``.

        Parameters
        ----------
        stem : str
            The figure's name without ``.png``.
        """
        return f"{stem}_r{self.row}c{self.col}.png"


@dataclass(frozen=True, eq=False)
class TileGrid:
    """``rows x cols`` tiles of ``size`` ``(2,)`` map units from ``lo`` at ``scale`` pixels per unit (drawn ones only)."""

    rows: int
    cols: int
    lo: np.ndarray
    size: np.ndarray
    scale: float
    tiles: tuple


def _best_scale(W: float, H: float, *, tile_px, max_tiles: int) -> float:
    """Return the largest scale at which the ``W x H`` map needs at most ``max_tiles`` tiles."""
    tw, th = tile_px
    return max(min(nx * tw / W, (max_tiles // nx) * th / H) for nx in range(1, max_tiles + 1))


def tile_grid(P: np.ndarray, C: np.ndarray, A: np.ndarray, ids, *, extra_width: float = 0.0,
              fontsize: float = 10.0, min_px: float = ID_MIN_PX, tile_px=TILE_PX,
              max_tiles: int = TILE_MAX, min_named: float = 0.5) -> TileGrid | None:
    """Return the tiles on which more ids are legible than on the overview, or ``None``.

    The scale is the one at which every id holds in its cell, lowered until the map needs at
    most ``max_tiles`` tiles of at most ``tile_px`` pixels.  A tile keeps the cells whose
    bounding box meets it (drawn, clipped) and names those whose centroid lies in it.  No
    tiles when, at that scale, fewer than ``min_named`` of the ids would be legible (a map
    too large for ``max_tiles``: tens of drawings for a few ids are not worth their time).

    Parameters
    ----------
    P, C, A : ndarray
        Padded cells ``(m, n, 2)``, their centroids ``(m, 2)`` and areas ``(m,)``.
    ids : array_like (m,)
        Cell ids.
    extra_width : float, keyword-only
        Inches beside the overview's map (as given to :func:`reports.cellmap.map_figure`).
    fontsize, min_px : float, keyword-only
        As :func:`reports.cellmap.draw_ids`.
    tile_px : (float, float), keyword-only
        Largest map area of a tile, pixels.
    max_tiles : int, keyword-only
    min_named : float, keyword-only
        Smallest fraction of the ids the tiles must name legibly.

    Examples
    --------
    >>> from reports.cellmap import centroids, padded
    >>> sq = [[[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]] for i in range(80) for j in range(60)]
    >>> P = padded(sq)
    >>> g = tile_grid(P, *centroids(P), range(len(sq)))
    >>> (g.rows, g.cols, len(g.tiles)), sum(len(t.own) for t in g.tiles)
    ((4, 3, 12), 4800)
    >>> small = padded([[[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]] for i in range(6) for j in range(6)])
    >>> tile_grid(small, *centroids(small), range(36)) is None  # the overview names every cell
    True
    """
    ids = np.asarray(ids)
    if len(ids) == 0:
        return None
    lo, hi = map_extent(P)
    W, H = (float(v) for v in hi - lo)
    root = np.sqrt(np.maximum(np.asarray(A, float), 1e-300))
    need = id_need_px(ids, fontsize=fontsize, min_px=min_px, dpi=_DPI) / root  # pixels per unit per cell
    s = min(1.01 * float(need.max()), _best_scale(W, H, tile_px=tile_px, max_tiles=max_tiles))  # 1 %: roundoff
    legible = int(np.sum(need <= s))
    if legible <= np.sum(need <= overview_scale(P, extra_width=extra_width)) or legible < min_named * len(ids):
        return None  # the tiles would show no id more than the overview, or too few
    cols, rows = math.ceil(W * s / tile_px[0] - 1e-9), math.ceil(H * s / tile_px[1] - 1e-9)
    size = np.array([W / cols, H / rows])
    bmin, bmax = P.min(axis=1), P.max(axis=1)
    col = np.clip(((C[:, 0] - lo[0]) // size[0]).astype(int), 0, cols - 1)
    row = np.clip(((hi[1] - C[:, 1]) // size[1]).astype(int), 0, rows - 1)
    tiles = []
    for r in range(rows):
        for c in range(cols):
            own = np.flatnonzero((row == r) & (col == c))
            if len(own) == 0:
                continue
            t_lo = np.array([lo[0] + c * size[0], hi[1] - (r + 1) * size[1]])
            t_hi = t_lo + size
            meets = np.flatnonzero(np.all(bmin < t_hi, axis=1) & np.all(bmax > t_lo, axis=1))
            tiles.append(Tile(r, c, t_lo, t_hi, meets, own))
    return TileGrid(rows, cols, lo, size, float(s), tuple(tiles))


def tile_links(grid: TileGrid | None, stem: str) -> tuple[tuple, list[tuple]]:
    """Return the index of a figure's tiles as a table: a header and rows of ``(href, text)`` or ``"-"``.

    Parameters
    ----------
    grid : TileGrid or None
        From :func:`tile_grid` (``None``: an empty table).
    stem : str
        The tiles' file stem.

    Examples
    --------
    >>> t = Tile(0, 1, np.zeros(2), np.ones(2), np.arange(1), np.arange(1))
    >>> tile_links(TileGrid(1, 2, np.zeros(2), np.ones(2), 40.0, (t,)), "decomposition")
    (('row', 'c0', 'c1'), [('r0', '-', ('figures/tiles/decomposition_r0c1.png', 'r0c1'))])
    """
    if grid is None:
        return (), []
    at = {(t.row, t.col): t for t in grid.tiles}
    head = ("row", *(f"c{c}" for c in range(grid.cols)))
    rows = [(f"r{r}", *((f"{TILE_DIR}/{at[r, c].name(stem)}", f"r{r}c{c}") if (r, c) in at else "-"
                        for c in range(grid.cols))) for r in range(grid.rows)]
    return head, rows


def _tile_figure(t: Tile, s: float, *, colorbar: bool):
    """Return a figure whose axes show the tile ``t`` at ``s`` pixels per unit (a fixed layout)."""
    left, right, bottom, top = _MARGIN
    aw, ah = (t.hi - t.lo) * s / _DPI
    fw, fh = left + aw + right + (1.1 if colorbar else 0.0), max(bottom + ah + top, 2.0)
    fig, _ = new_figure(1, size=(fw, fh))
    fig.clear()
    ax = fig.add_axes((left / fw, bottom / fh, aw / fw, ah / fh))
    ax.set_xlim(t.lo[0], t.hi[0])
    ax.set_ylim(t.lo[1], t.hi[1])
    ax.set_aspect("equal")
    return fig, ax


def _outline_tiles(ax, grid: TileGrid) -> None:
    """Outline the tile grid on the overview: dashed lines and each drawn tile's label."""
    from matplotlib.collections import LineCollection

    x0, y1 = grid.lo[0], grid.lo[1] + grid.rows * grid.size[1]
    xs = x0 + grid.size[0] * np.arange(grid.cols + 1)
    ys = y1 - grid.size[1] * np.arange(grid.rows + 1)
    segs = [[(x, ys[-1]), (x, ys[0])] for x in xs] + [[(xs[0], y), (xs[-1], y)] for y in ys]
    ax.add_collection(LineCollection(segs, colors="tab:purple", linewidths=1.0, linestyles="dashed", zorder=8),
                      autolim=False)
    for t in grid.tiles:
        ax.text(t.lo[0] + 0.02 * grid.size[0], t.hi[1] - 0.02 * grid.size[1], f"r{t.row}c{t.col}", fontsize=9,
                color="tab:purple", ha="left", va="top", zorder=9,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})


def draw_overview(P, C, A, ids, draw, *, path, title: str, extra_width: float, grid: TileGrid | None = None,
                  facecolor="0.8") -> Path:
    """Draw the whole map into ``path`` (with ``grid``, the tiles outlined and labelled); return ``path``.

    Parameters
    ----------
    P, C, A, ids
        As :func:`tile_grid`.
    draw : callable
        ``draw(ax, sel)`` draws the layers of the cells ``sel`` ``(k,)`` (ids excepted) and
        returns ``(handles, legend_kw, colorbar)``: the legend entries, keywords of the legend
        and ``None`` or ``(mappable, label)``; or ``(handles, legend_kw, colorbar, dark)``
        with ``dark`` ``(m,)`` bool over all cells: those filled dark get white ids.
    path : path-like, keyword-only
        PNG output.
    title : str, keyword-only
        Axes title.
    extra_width : float, keyword-only
        Inches beside the map for the legend (and colour bar).
    grid : TileGrid, optional, keyword-only
        From :func:`tile_grid` (``None``: no tiles).
    facecolor : matplotlib colour, keyword-only
        Outside every cell (obstacles).
    """
    fig, ax = map_figure(P, extra_width=extra_width)
    return _finish(ax, draw, np.arange(len(P)), C, A, ids, title=title, facecolor=facecolor, grid=grid,
                   path=Path(path))


def draw_tiles(C, A, ids, draw, *, out, stem: str, title: str, grid: TileGrid | None, facecolor="0.8",
               colorbar: bool = False, progress=None) -> list[Path]:
    """Draw every tile of ``grid`` into ``out / TILE_DIR``; return the files written.

    A tile has no legend (the overview's holds for it), only a colour bar when ``draw`` gives one.

    Parameters
    ----------
    C, A, ids, draw, title, facecolor
        As :func:`draw_overview`.
    colorbar : bool, keyword-only
        Leave room for the colour bar ``draw`` returns.
    out : path-like, keyword-only
        The report's folder.
    stem : str, keyword-only
        Tiles are ``{stem}_r{row}c{col}.png``.
    grid : TileGrid or None, keyword-only
        ``None``: nothing is drawn.
    progress : callable, optional, keyword-only
        ``progress(name)`` after each tile.
    """
    written = []
    for t in (grid.tiles if grid is not None else ()):
        fig, ax = _tile_figure(t, grid.scale, colorbar=colorbar)
        name = t.name(stem)
        where = f"x {t.lo[0]:.4g} to {t.hi[0]:.4g} m, y {t.lo[1]:.4g} to {t.hi[1]:.4g} m"
        written.append(_finish(ax, draw, t.cells, C, A, ids, own=t.own, facecolor=facecolor,
                               title=f"{title}: tile r{t.row}c{t.col} ({where})", path=Path(out) / TILE_DIR / name))
        if progress is not None:
            progress(name)
    return written


def _tile_colorbar(ax, cbar) -> None:
    """Draw a tile's colour bar right of its axes (a fixed layout); its legend is the overview's."""
    if cbar is not None:
        fig = ax.figure
        pos = ax.get_position()
        fw = fig.get_figwidth()
        cax = fig.add_axes((pos.x1 + 0.2 / fw, pos.y0 + 0.25 * pos.height, 0.18 / fw, 0.5 * pos.height))
        fig.colorbar(cbar[0], cax=cax, label=cbar[1])


def _finish(ax, draw, sel, C, A, ids, *, title, facecolor, path: Path, own=None, grid=None) -> Path:
    """Draw the layers, the ids, the legend and colour bar and the title of one figure, and save it."""
    label_axes(ax)
    ax.set_facecolor(facecolor)
    handles, legend_kw, cbar, *dark = draw(ax, sel)
    own = sel if own is None else own
    shown = draw_ids(ax, C[own], A[own], np.asarray(ids)[own], dark=np.asarray(dark[0])[own] if dark else None)
    if grid is not None:
        _outline_tiles(ax, grid)
    note = "" if shown == len(own) else f" ({shown} of {len(own)} ids shown" + (
        "; the outlined tiles name every cell)" if grid is not None else ")")
    ax.set_title(title + note)
    fig = ax.figure
    if fig.get_layout_engine() is None:  # a tile
        _tile_colorbar(ax, cbar)
    else:
        if cbar is not None:
            fig.colorbar(cbar[0], ax=ax, label=cbar[1], shrink=0.8)
        if handles:
            fig.legend(handles=handles, **{"loc": "outside right upper", **legend_kw})
    save_png(fig, path)
    return path
