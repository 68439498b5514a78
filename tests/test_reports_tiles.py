"""Large maps: an overview plus tiles on which every cell id is legible (a 5,000-cell synthetic maze)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from potnav.examples import grid_maze
from reports.cellmap import centroids, draw_ids, id_need_px, padded, px_per_unit
from reports.certificate import TILE_STEM, map_tiles, render_all, render_html, render_markdown
from reports.kbounds import KMIN_TILE_STEM, render_kbounds
from reports.tiles import TILE_DIR, TILE_MAX, TILE_PX, TileGrid, draw_tiles, tile_grid
from tests.test_reports_render import MAX_PNG_WIDTH, check_markdown, png_size


def _maze_doc(n: int = 5000) -> dict:
    """A certificate-shaped document of the given squares of ``grid_maze(n)``, each pointing at its left neighbour."""
    ex = grid_maze(n, seed=0, given_cells=True)
    sq = [np.asarray(c, float) for c in ex.free_space.cells]
    cells = [{"id": k, "vertices": c.tolist(), "checks": [{"name": "field.x", "status": "estimated"}],
              "outlet": None if k == 0 else 3, "target": None if k == 0 else k - 1} for k, c in enumerate(sq)]
    return {"inputs": {"path": f"{ex.name}.wkt", "sha256": "0", "kind": "free space", "goal": ex.goal.tolist()},
            "parameters": {}, "cells": cells, "goal_cell": 0, "checks": [], "summary": {"holds": True, "counts": {}}}


BIG = _maze_doc()


def _layout(doc):
    P = padded([c["vertices"] for c in doc["cells"]])
    C, A = centroids(P)
    return P, C, A, np.array([c["id"] for c in doc["cells"]])


def test_a_5000_cell_map_gets_tiles_that_name_every_cell_once_legibly():
    P, C, A, ids = _layout(BIG)
    assert len(ids) > 4900
    grid = map_tiles(BIG)
    assert grid is not None and 1 < len(grid.tiles) <= grid.rows * grid.cols <= TILE_MAX
    own = np.concatenate([t.own for t in grid.tiles])
    assert np.array_equal(np.sort(own), np.arange(len(ids)))  # every cell named, on exactly one tile
    need = id_need_px(ids)
    assert np.all(grid.scale * np.sqrt(A) >= need)  # at the tiles' scale every id holds in its cell
    assert np.all(grid.size * grid.scale <= np.array(TILE_PX) + 1e-6)
    for t in grid.tiles:
        lo, hi = t.lo, t.hi
        assert np.all((C[t.own] >= lo - 1e-9) & (C[t.own] <= hi + 1e-9))  # a tile names the cells centred in it
        bmin, bmax = P[t.cells].min(axis=1), P[t.cells].max(axis=1)
        assert np.all((bmin < hi) & (bmax > lo))  # and draws only the cells it meets
        assert set(t.own.tolist()) <= set(t.cells.tolist())


def test_no_tiles_where_the_overview_names_every_cell_or_the_tiles_would_name_few():
    assert map_tiles(_maze_doc(40)) is None
    assert map_tiles({"cells": []}) is None
    P, C, A, ids = _layout(BIG)
    assert tile_grid(P, C, A, ids, max_tiles=TILE_MAX) is not None
    few = tile_grid(P, C, A, ids, max_tiles=12, min_named=0.0)  # 12 tiles: the scale too small for most ids
    assert few is not None and np.mean(few.scale * np.sqrt(A) >= id_need_px(ids)) < 0.5
    assert tile_grid(P, C, A, ids, max_tiles=12) is None


def test_a_tile_is_drawn_at_its_scale_and_fits_a_laptop_screen(tmp_path):
    P, C, A, ids = _layout(BIG)
    grid = map_tiles(BIG)
    t = max(grid.tiles, key=lambda t: len(t.own))
    seen = {}

    def draw(ax, sel):
        seen["px"], seen["sel"] = px_per_unit(ax), sel
        return [], {}, None

    one = TileGrid(grid.rows, grid.cols, grid.lo, grid.size, grid.scale, (t,))
    (path,) = draw_tiles(C, A, ids, draw, out=tmp_path, stem="x", title="t", grid=one)
    assert path == tmp_path / TILE_DIR / f"x_r{t.row}c{t.col}.png"
    assert np.array_equal(seen["sel"], t.cells)
    assert seen["px"] == pytest.approx(grid.scale, rel=1e-6)
    assert np.all(seen["px"] * np.sqrt(A[t.own]) >= id_need_px(ids[t.own]))
    w, h = png_size(path)
    assert w <= 1366 and h <= 1000, (w, h)


def test_the_reports_link_every_tile_in_a_table():
    grid = map_tiles(BIG)
    md = render_markdown(BIG)
    check_markdown(md)
    links = re.findall(r"\]\((figures/tiles/[^)]+)\)", md)
    assert sorted(links) == sorted(f"{TILE_DIR}/{t.name(TILE_STEM)}" for t in grid.tiles)
    page = render_html(BIG)
    assert sorted(re.findall(r"<a href='(figures/tiles/[^']+)'", page)) == sorted(links)
    assert "figures/tiles" not in render_markdown(BIG, figures=False)


@pytest.mark.slow
def test_every_tile_is_written_and_figures_stay_bounded(tmp_path):
    """The whole 5,000-cell report with its tiles, and the K_min map's (about 12 s CPU)."""
    written = render_all(BIG, tmp_path)
    md = (tmp_path / "report.md").read_text()
    for link in re.findall(r"\]\(([^)]+\.png)\)", md):
        assert (tmp_path / link).is_file(), link
    tiles = sorted((tmp_path / TILE_DIR).iterdir())
    assert len(tiles) == len(map_tiles(BIG).tiles) and set(tiles) <= set(written)
    for p in [tmp_path / "decomposition.png", tmp_path / "cell_status.png", *tiles]:
        w, h = png_size(p)
        assert w <= MAX_PNG_WIDTH and h <= 1300, (p.name, w, h)
    gain = {"K_min": 50.0, "K_found": 48.0, "gap": 0.04, "field": "gradient", "status": "proven", "method": "bb",
            "seconds": 0.1, "domain": {"delta": 0.1, "theta_lo": 0.1, "theta_hi": 1.5, "speed_ratio": [0.5, 2.0]}}
    kdoc = dict(BIG, cells=[dict(c, gain=dict(gain, K_min=10.0 + c["id"] % 90)) for c in BIG["cells"]])
    out = render_kbounds(kdoc, tmp_path / "k", K=20.0, field_kind="gradient")
    kmd = (tmp_path / "k" / "kbounds.md").read_text()
    check_markdown(kmd)
    ktiles = re.findall(r"\]\((figures/tiles/[^)]+)\)", kmd)
    assert ktiles and all(Path(t).name.startswith(KMIN_TILE_STEM + "_r") for t in ktiles)
    assert {tmp_path / "k" / t for t in ktiles} <= set(out)
    assert all((tmp_path / "k" / t).is_file() for t in ktiles)


def test_tiles_are_capped_and_skip_empty_parts_of_the_map():
    # two far-apart blocks of 30 x 30 unit squares: the empty middle gets no tile
    sq = [[[i + dx, j], [i + dx + 1, j], [i + dx + 1, j + 1], [i + dx, j + 1]]
          for dx in (0, 300) for i in range(30) for j in range(30)]
    P = padded(sq)
    C, A = centroids(P)
    grid = tile_grid(P, C, A, np.arange(len(sq)), max_tiles=12, min_named=0.0)
    assert grid is not None and grid.rows * grid.cols <= 12
    assert len(grid.tiles) < grid.rows * grid.cols  # the gap between the blocks
    assert sum(len(t.own) for t in grid.tiles) == len(sq)


def test_ids_on_dark_cells_are_white_on_a_black_halo():
    from matplotlib.collections import PathCollection
    from matplotlib.colors import to_hex

    from reports.figures import new_figure

    fig, (ax,) = new_figure(1, size=(4, 4))
    ax.set_xlim(0, 2)
    ax.set_ylim(0, 1)
    C, A = np.array([[0.5, 0.5], [1.5, 0.5]]), np.array([1.0, 1.0])
    assert draw_ids(ax, C, A, [0, 1], dark=[False, True]) == 2
    glyphs = {to_hex(pc.get_facecolor()[0]): pc.get_offsets().tolist() for pc in ax.collections
              if isinstance(pc, PathCollection) and pc.get_zorder() > 6.05}
    assert glyphs == {"#000000": [[0.5, 0.5]], "#ffffff": [[1.5, 0.5]]}
