"""Small certificates for the report tests (tests/fixtures/cert_*.json).

``cert_room_gain.json``: the L-room ``POLYGON ((0 0, 4 0, 4 1, 2 1, 2 3, 0 3, 0 0))``, goal 3.5,0.5,
``certify --gain --edecay`` (K_min 200.5 in cell 0, 1763 in the goal cell 1).
``cert_maze_limits.json``: ``certify --example --V-max 1.5 --U-max 40`` with the bulky evidence
(Gram matrices, hand-off proofs, per-cell evidence) dropped: ``savable.handoff`` falsified for cell 1.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reports.certificate import linked_figures, render_all, without_figures
from reports.figures import plot_mode_paths, plot_savable_slices

__all__ = ["FIX", "limits_run_folder", "load_fixture"]

FIX = Path(__file__).parent / "fixtures"


def load_fixture(name: str) -> dict:
    """A certificate of ``tests/fixtures`` parsed."""
    return json.loads((FIX / name).read_text())


def _slices(n_speeds: int = 4) -> dict:
    gx, gy = np.meshgrid(np.linspace(0, 4, 30), np.linspace(0, 1, 10))
    panels = [{"speed": s, "heading": h, "exact": gy < 0.5, "braking": 0.6 - gy, "sos": 0.4 - gy,
               "dots": [[1.0, 0.2], [2.0, 0.8]], "dot_savable": [True, False]}
              for h in (0.0, 1.5) for s in np.linspace(0.3, 1.5, n_speeds)]
    return {"grid_x": gx, "grid_y": gy, "inside": np.ones_like(gx, bool), "V_max": 1.5, "panels": panels}


def limits_run_folder(maze_limits: dict, tmp_path: Path) -> tuple[Path, dict]:
    """A run folder: the maze-with-limits report, its slices and hybrid-runs figures drawn from made-up data."""
    out = tmp_path / "lim"
    out.mkdir()
    rect = [[0, 0], [4, 0], [4, 1], [0, 1]]
    slices = [n for n in linked_figures(maze_limits) if n.startswith("savable_cell")]
    maze_limits = without_figures(maze_limits, slices[2:])  # two slice figures stand for all eleven
    for name in slices[:2]:
        plot_savable_slices(rect, 0, _slices(), path=out / name, title=f"{name}: savable-set slices")
    rng = np.random.default_rng(0)
    paths = [np.cumsum(rng.normal(0, 0.1, (40, 2)), axis=0) + [5, 4] for _ in range(60)]
    plot_mode_paths([[np.array([[0, 0], [10, 0], [10, 8], [0, 8]], float)]], [np.array(rect, float)], paths,
                    [np.minimum(np.arange(40) // 15, 2) for _ in paths], statuses=["reached_goal"] * 58 +
                    ["timed_out", "left_domain"], starts=[p[0] for p in paths], goal=(9, 7),
                    path=out / "hybrid_runs.png", title="hybrid runs")
    render_all(maze_limits, out)
    return out, maze_limits
