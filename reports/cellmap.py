r"""Maps of many cells drawn with collections: one artist per layer, not one per cell.

The figure grows with the map (capped), and cell ids are drawn only where they are legible
(a cell at least :data:`ID_MIN_PX` pixels across, at most :data:`ID_MAX` ids).

Notation
--------
============  ==========================================================
``cells``     convex cells, a list of ``(n_i, 2)`` vertex arrays (map units, m)
``ids``       the cells' ids, ``(m,)`` ints
``C``         cell centroids ``(m, 2)``
============  ==========================================================
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection

from reports.figures import new_figure

__all__ = [
    "ID_MAX",
    "ID_MIN_PX",
    "MAX_INCHES",
    "centroids",
    "draw_arrows",
    "draw_cells",
    "draw_ids",
    "draw_segments",
    "id_need_px",
    "label_axes",
    "map_extent",
    "map_figure",
    "overview_scale",
    "padded",
    "px_per_unit",
]

#: A cell id is drawn when the cell's inscribed size is at least this many pixels.
ID_MIN_PX = 16.0
#: At most this many ids are drawn (the largest cells first).
ID_MAX = 25000
#: The longest side of a map figure, inches (at 100 dpi: pixels / 100).
MAX_INCHES = 14.0


def padded(cells) -> np.ndarray:
    """Return the cells as one ``(m, n_max, 2)`` array, each padded by repeating its last vertex.

    Parameters
    ----------
    cells : sequence of array_like, each of shape (n_k, 2)
        The cells' vertices.

    Returns
    -------
    numpy.ndarray, shape (m, n_max, 2)
        The cells (shape (0, 1, 2) without cells).

    Examples
    --------
    >>> padded([[[0, 0], [1, 0], [0, 1]], [[0, 0], [1, 0], [1, 1], [0, 1]]])[0].tolist()
    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]
    """
    arrs = [np.asarray(c, dtype=float).reshape(-1, 2) for c in cells]
    if not arrs:
        return np.zeros((0, 1, 2))
    n = max(len(a) for a in arrs)
    if all(len(a) == n for a in arrs):
        return np.stack(arrs)
    return np.stack([np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)]) for a in arrs])


def centroids(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area centroids ``(m, 2)`` and areas ``(m,)`` of padded cells ``(m, n, 2)`` (shoelace).

    Parameters
    ----------
    P : numpy.ndarray, shape (m, n, 2)
        Padded cells (:func:`padded`).

    Returns
    -------
    C : numpy.ndarray, shape (m, 2)
        Area centroids (the vertex mean of a cell of zero area).
    A : numpy.ndarray, shape (m,)
        Signed areas (positive for counter-clockwise cells).

    Examples
    --------
    >>> C, A = centroids(padded([[[0, 0], [2, 0], [2, 2], [0, 2]]]))
    >>> C.tolist(), A.tolist()
    ([[1.0, 1.0]], [4.0])
    """
    Q = np.roll(P, -1, axis=1)
    cross = P[..., 0] * Q[..., 1] - Q[..., 0] * P[..., 1]
    A = 0.5 * cross.sum(axis=1)
    safe = np.where(np.abs(A) > 0, A, 1.0)
    C = ((P + Q) * cross[..., None]).sum(axis=1) / (6.0 * safe[:, None])
    C = np.where(np.abs(A)[:, None] > 0, C, P.mean(axis=1))
    return C, np.abs(A)


def map_extent(P: np.ndarray, *, pad_frac: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """Return the padded lower-left and upper-right corners ``(2,)`` of the map.

    Parameters
    ----------
    P : numpy.ndarray, shape (m, n, 2)
        Padded cells (:func:`padded`).
    pad_frac : float, keyword-only, optional
        Margin on every side, a fraction of the larger side of the bounding box (default 0.03).

    Returns
    -------
    lo, hi : numpy.ndarray, shape (2,)
        The corners.
    """
    flat = P.reshape(-1, 2)
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    pad = pad_frac * float((hi - lo).max() or 1.0)
    return lo - pad, hi + pad


def _map_inches(P: np.ndarray, *, base: float, extra_width: float) -> tuple[float, float]:
    """Return the size (inches) of the map figure of :func:`map_figure`."""
    lo, hi = map_extent(P)
    w, h = hi - lo
    aspect = float(np.clip(w / max(h, 1e-300), 0.25, 4.0))
    side = float(np.clip(base * np.sqrt(max(len(P), 1) / 40.0), base, MAX_INCHES))
    fw, fh = (side, side / aspect) if aspect >= 1 else (side * aspect, side)
    fw, fh = max(fw, 4.0), max(fh, 3.2)
    return min(fw + extra_width, MAX_INCHES + extra_width), fh + 0.6


def overview_scale(P: np.ndarray, *, base: float = 6.5, extra_width: float = 0.0, dpi: float = 100.0) -> float:
    """Return about how many pixels a map unit spans on the figure of :func:`map_figure` (labels and title aside).

    Parameters
    ----------
    P : ndarray (m, n, 2)
        Padded cells.
    base, extra_width : float, keyword-only
        As :func:`map_figure`.
    dpi : float, keyword-only
        Pixels per inch.

    Examples
    --------
    >>> P = padded([[[0, 0], [10, 0], [10, 10], [0, 10]]])
    >>> 40 < overview_scale(P) < 60
    True
    """
    fw, fh = _map_inches(P, base=base, extra_width=extra_width)
    lo, hi = map_extent(P)
    w, h = hi - lo
    return float(min((fw - extra_width - 1.2) * dpi / w, (fh - 1.1) * dpi / h))


def map_figure(P: np.ndarray, *, base: float = 6.5, extra_width: float = 0.0):
    """Return a constrained-layout figure for the map of padded cells ``P``, sized to the map.

    The map area grows as the square root of the cell count over 40 cells (so each cell keeps
    roughly its size on the page), capped at :data:`MAX_INCHES`; ``extra_width`` inches are
    added for a legend or colour bar beside the axes.

    Parameters
    ----------
    P : ndarray (m, n, 2)
        Padded cells (:func:`padded`).
    base : float, keyword-only
        Longest side of the map area of a map of at most 40 cells, inches.
    extra_width : float, keyword-only
        Inches added beside the map.
    """
    lo, hi = map_extent(P)
    fig, (ax,) = new_figure(1, size=_map_inches(P, base=base, extra_width=extra_width), layout="constrained")
    fig.get_layout_engine().set(w_pad=0.3, h_pad=0.1)  # inches around the axes: labels never touch the edge
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    return fig, ax


def label_axes(ax, unit: str = "m") -> None:
    """Axis labels with the map unit.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    unit : str, optional
        The map unit (default ``"m"``).
    """
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")


def draw_cells(ax, P: np.ndarray, *, facecolors="none", edgecolor="0.4", lw: float = 0.6, hatch=None,
               zorder: float = 1.0, alpha=None) -> PolyCollection:
    """All cells as one :class:`~matplotlib.collections.PolyCollection`.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    P : numpy.ndarray, shape (m, n, 2)
        Padded cells (:func:`padded`).
    facecolors : color or sequence of colors, keyword-only, optional
        Fill, one colour or one a cell (default ``"none"``).
    edgecolor : color, keyword-only, optional
        Edge colour (default ``"0.4"``).
    lw : float, keyword-only, optional
        Edge width, points (default 0.6).
    hatch : str, keyword-only, optional
        Matplotlib hatch pattern (default: none).
    zorder : float, keyword-only, optional
        Drawing order (default 1).
    alpha : float, keyword-only, optional
        Opacity (default: opaque).

    Returns
    -------
    matplotlib.collections.PolyCollection
        The cells, added to ``ax``.
    """
    pc = PolyCollection(P, closed=True, facecolors=facecolors, edgecolors=edgecolor, linewidths=lw,
                        hatch=hatch, zorder=zorder, alpha=alpha)
    ax.add_collection(pc)
    return pc


def draw_segments(ax, segs, *, color, lw: float, zorder: float = 2.0, label=None) -> LineCollection:
    """Segments ``(k, 2, 2)`` as one :class:`~matplotlib.collections.LineCollection`.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    segs : array_like, shape (k, 2, 2)
        Segments, each two points in map units.
    color : color, keyword-only
        Matplotlib colour.
    lw : float, keyword-only
        Line width, points.
    zorder : float, keyword-only, optional
        Drawing order (default 2).
    label : str, keyword-only, optional
        Legend label (default: none).

    Returns
    -------
    matplotlib.collections.LineCollection
        The segments, added to ``ax``.
    """
    lc = LineCollection(np.asarray(segs, dtype=float).reshape(-1, 2, 2), colors=color, linewidths=lw,
                        zorder=zorder, label=label)
    ax.add_collection(lc)
    return lc


def draw_arrows(ax, start, end, *, color="tab:blue", zorder: float = 3.0, label=None):
    """Arrows from ``start`` to ``end`` (both ``(k, 2)``) as one quiver.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    start, end : array_like, shape (k, 2)
        Tails and heads of the arrows, map units.
    color : color, keyword-only, optional
        Matplotlib colour (default ``"tab:blue"``).
    zorder : float, keyword-only, optional
        Drawing order (default 3).
    label : str, keyword-only, optional
        Legend label (default: none).

    Returns
    -------
    matplotlib.quiver.Quiver
        The arrows.
    """
    s, e = np.asarray(start, float).reshape(-1, 2), np.asarray(end, float).reshape(-1, 2)
    d = e - s
    return ax.quiver(s[:, 0], s[:, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy", scale=1.0, color=color,
                     width=0.0025, headwidth=4, headlength=4.5, headaxislength=4, zorder=zorder, label=label)


def px_per_unit(ax) -> float:
    """Return the pixels a map unit spans on ``ax`` (the smaller of its two axes).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes with their limits set (before a constrained layout runs: its first guess).
    """
    fig = ax.figure
    bbox = ax.get_position()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    w_px = bbox.width * fig.get_figwidth() * fig.dpi
    h_px = bbox.height * fig.get_figheight() * fig.dpi
    return float(min(w_px / abs(x1 - x0), h_px / abs(y1 - y0)))


def _digit_paths(size: float) -> list:
    """Return the glyphs ``0``..``9`` as paths in points, each starting at x = 0 on the baseline."""
    from matplotlib.textpath import TextPath

    return [TextPath((0.0, 0.0), str(d), size=size) for d in range(10)]


def id_paths(ids, *, fontsize: float):
    """One centred path (points) per id, composed from cached digit glyphs (no text artist per cell).

    Examples
    --------
    >>> [len(p.vertices) > 0 for p in id_paths([7, 12], fontsize=10.0)]
    [True, True]
    """
    from matplotlib.path import Path as MPath

    glyphs = _digit_paths(fontsize)
    adv, height = 0.636 * fontsize, 0.729 * fontsize  # DejaVu Sans: digits share one advance width
    out = []
    for i in ids:
        s = str(int(i))
        x0 = -0.5 * adv * len(s)
        verts = [glyphs[int(ch)].vertices + (x0 + k * adv, -0.5 * height) for k, ch in enumerate(s)]
        codes = [glyphs[int(ch)].codes for ch in s]
        out.append(MPath(np.concatenate(verts), np.concatenate(codes)))
    return out


def id_need_px(ids, *, fontsize: float = 10.0, min_px: float = ID_MIN_PX, dpi: float = 100.0) -> np.ndarray:
    """Return the pixels ``(m,)`` a cell must span (square root of its area) to hold its id.

    Parameters
    ----------
    ids : array_like (m,)
        Cell ids (their digits set the width).
    fontsize : float, keyword-only
        Points.
    min_px : float, keyword-only
        Never less than this.
    dpi : float, keyword-only
        Pixels per inch.

    Examples
    --------
    >>> id_need_px([7, 1234]).round(1).tolist()
    [16.0, 39.3]
    """
    digits = np.char.str_len(np.asarray(ids).astype(str))
    return np.maximum(min_px, 0.636 * fontsize * digits * dpi / 72.0 + 4.0)


def draw_ids(ax, C, areas, ids, *, fontsize: float = 10.0, min_px: float = ID_MIN_PX, max_ids: int = ID_MAX,
             color="k", dark=None) -> int:
    """Write cell ids at the centroids ``C`` of the cells large enough to hold them; return how many.

    A cell holds its id when ``sqrt(area)`` spans at least ``min_px`` pixels and the id's width;
    at most ``max_ids`` ids, largest cells first.  The ids are two path collections (a white halo,
    then the glyphs), not a text artist per cell.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    C : array_like (m, 2)
        Where the ids go (cell centroids), map units.
    areas : array_like (m,)
        Cell areas.
    ids : array_like (m,)
        The ids.
    fontsize : float, keyword-only
        Points.
    min_px : float, keyword-only
        Smallest cell (square root of its area, pixels) that gets its id.
    max_ids : int, keyword-only
        At most this many ids.
    color : matplotlib colour, keyword-only
        Of the glyphs.
    dark : array_like (m,) of bool, optional, keyword-only
        Cells with a dark fill: their ids are white on a black halo.
    """
    from matplotlib.collections import PathCollection
    from matplotlib.transforms import Affine2D

    ids = np.asarray(ids)
    if len(ids) == 0:
        return 0
    px = np.sqrt(np.asarray(areas, float)) * px_per_unit(ax)
    ok = np.flatnonzero(px >= id_need_px(ids, fontsize=fontsize, min_px=min_px, dpi=ax.figure.dpi))
    ok = ok[np.argsort(-px[ok], kind="stable")][:max_ids]
    ok.sort()
    if len(ok) == 0:
        return 0
    paths = id_paths(ids[ok], fontsize=fontsize)
    pts = Affine2D().scale(ax.figure.dpi / 72.0)
    on_dark = np.zeros(len(ok), bool) if dark is None else np.asarray(dark, bool)[ok]
    for group, halo, glyph in ((~on_dark, "white", color), (on_dark, "black", "white")):
        if not group.any():
            continue
        for fc, ec, lw, z in ((halo, halo, 2.4, 6.0), (glyph, "none", 0.0, 6.1)):
            pc = PathCollection([paths[k] for k in np.flatnonzero(group)], offsets=np.asarray(C, float)[ok[group]],
                                offset_transform=ax.transData, facecolors=fc, edgecolors=ec, linewidths=lw, zorder=z)
            pc.set_transform(pts)
            ax.add_collection(pc, autolim=False)
    return len(ok)
