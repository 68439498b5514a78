r"""``potnav demo``: the built-in maze end to end, with the paper's Figs. 2-4.

Notation
--------
=========  ===============================================
``dep``    the deployment of the maze
``K``      velocity-regulation gain of the dynamic runs
=========  ===============================================
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from potnav.cell import Cell
from potnav.deployment import deploy
from potnav.examples import maze
from potnav.simulation import simulate
from reports.figures import plot_cell_levels, plot_paths
from reports.io import atomic_write_text
from verify.progress import Progress
from verify.render import free_space_rings

__all__ = ["run_demo", "figure2_data", "demo_initial_velocities", "PENTAGON"]

#: The regression pentagon of MATH §2 (CCW); its outlet is face 3, (3, 2.5) -> (0, 2).
PENTAGON = ((0.0, 0.0), (2.5, -0.5), (4.0, 1.0), (3.0, 2.5), (0.0, 2.0))


def figure2_data(cell, *, n: int = 160):
    """Grids for paper Fig. 2: the pulled-back potential on ``cell`` and ``gamma_d`` on the disk.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell.
    n : int, keyword-only, optional
        Grid points a side (default 160).

    Returns
    -------
    tuple
        ``(gx, gy, gamma, dx, dy, gamma_d)``, each ``(n, n)``, NaN outside.
    """
    v = cell.vertices
    lo, hi = v.min(0), v.max(0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
    q = np.stack([gx, gy], axis=-1)
    inside = cell.contains(q) & (np.min(cell.distances(q), axis=-1) > 1e-9 * float((hi - lo).max()))
    gamma = np.full(gx.shape, np.nan)
    gamma[inside] = cell.potential(q[inside])
    dx, dy = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    p = np.stack([dx, dy], axis=-1)
    disk = np.hypot(dx, dy) < 1 - 1e-9
    gamma_d = np.full(dx.shape, np.nan)
    gamma_d[disk] = cell.disk_potential.value(p[disk])
    return gx, gy, gamma, dx, dy, gamma_d


def demo_initial_velocities(dep, starts, *, speed: float = 0.8, angles=(0.0, 0.6, -0.6, 1.0, -1.0)):
    r"""Return the initial velocities for Fig. 4: the field direction turned by ``angles`` (radians).

    Every one has :math:`\dot q^T X > 0` (angles below :math:`\pi/2`), the
    hypothesis of Lemmas 3.3 and 3.4.

    Parameters
    ----------
    dep : potnav.deployment.Deployment
        The deployment.
    starts : numpy.ndarray, shape (k, 2)
        Start positions.
    speed : float, keyword-only, optional
        Speed of every initial velocity, map units/s (default 0.8).
    angles : sequence of float, keyword-only, optional
        Turn of the field direction at each start, radians, used in turn (default
        ``(0, 0.6, -0.6, 1, -1)``).

    Returns
    -------
    numpy.ndarray, shape (k, 2)
        The initial velocities.
    """
    out = np.zeros_like(starts)
    cells = dep.locate(starts)
    for k, (q, c) in enumerate(zip(starts, cells)):
        X = dep.cells[int(c)].field(q, kind="unit")
        a = angles[k % len(angles)]
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        out[k] = speed * (R @ X)
    return out


def _seeds(dep, per_cell: int = 3) -> np.ndarray:
    rng = np.random.default_rng(7)
    pts = []
    for c in dep.cells:
        v = c.vertices
        w = rng.dirichlet(np.ones(len(v)), size=per_cell)
        pts.append(w @ v)
    return np.concatenate(pts)


def run_demo(*, out: Path, K: float = 20.0, shown: Path | None = None, progress=None) -> int:
    """Deploy the maze, simulate, write figures and ``summary.json`` to ``out``.

    Parameters
    ----------
    out : path-like, keyword-only
        Folder of the figures and ``summary.json``.
    K : float, keyword-only
        Velocity-regulation gain of the dynamic runs.
    shown : path-like, optional, keyword-only
        The folder named in the printed lines (default ``out``; the CLI writes into a
        temporary folder that becomes ``shown``).
    progress : callable, optional, keyword-only
        ``progress(label, total)`` makes the progress bar of each simulation (a
        :class:`verify.progress.Progress` or alike; default ``Progress(label, total=total)``).
    """
    bar_of = progress or (lambda label, total: Progress(label, total=total))
    out = Path(out)
    shown = out if shown is None else Path(shown)
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    comps = free_space_rings(ex.free_space)
    polys = [c.vertices for c in dep.cells]
    print(f"maze: {len(dep.cells)} convex cells ({dep.method}), goal cell {dep.goal_cell}")

    # Fig. 2 on the pentagon of MATH §2 (the paper shows a pentagon too)
    cell = Cell.build(PENTAGON, outlet=3)
    plot_cell_levels(cell.vertices, *figure2_data(cell), outlet=cell.outlet, path=out / "fig2_cell_potential.png",
                     title="pentagon, outlet (3, 2.5)-(0, 2): pullback of the disk potential")

    with bar_of("kinematic", 1) as bar:
        kin = simulate(dep, ex.starts[:1], kind="unit", progress=bar.update)
    plot_paths(comps, polys, [kin.states[0]], starts=ex.starts[:1], goal=ex.goal,
               path=out / "fig3_kinematic.png", title="kinematic path (unit field)")

    vel = demo_initial_velocities(dep, ex.starts)
    seeds = _seeds(dep)
    with bar_of("integral curves", len(seeds)) as bar:
        bg = simulate(dep, seeds, kind="unit", progress=bar.update)
    with bar_of("dynamic", len(ex.starts)) as bar:
        dyn = simulate(dep, ex.starts, velocities=vel, dynamic=True, K=K, kind="unit", progress=bar.update)
    plot_paths(comps, polys, [s[:, :2] for s in dyn.states], starts=ex.starts, goal=ex.goal,
               background=[s for s in bg.states], path=out / "fig4_dynamic.png",
               title=f"dynamic system under eq. (3), K = {K:g}")

    summary = {
        "example": ex.name,
        "cells": len(dep.cells),
        "method": dep.method,
        "goal": ex.goal.tolist(),
        "goal_cell": dep.goal_cell,
        "successor": list(dep.successor),
        "kinematic": {"status": kin.status.tolist(), "time": kin.time.tolist(), "cells": [list(c) for c in kin.cells]},
        "integral_curves": kin_counts(bg),
        "dynamic": {
            "K": K,
            "status": dyn.status.tolist(),
            "time": dyn.time.tolist(),
            "initial_velocity": vel.tolist(),
        },
        "figures": ["fig2_cell_potential.png", "fig3_kinematic.png", "fig4_dynamic.png"],
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    print(f"kinematic: {kin.status[0]} at t={kin.time[0]:.3f} through {len(kin.cells[0])} cells")
    print(f"integral curves: {kin_counts(bg)}")
    print(f"dynamic (K={K:g}): " + ", ".join(f"{s} t={t:.2f}" for s, t in zip(dyn.status, dyn.time)))
    print(f"wrote {shown}/fig2_cell_potential.png, fig3_kinematic.png, fig4_dynamic.png, summary.json")
    ok = np.all(kin.status == "reached_goal") and np.all(dyn.status == "reached_goal") and np.all(
        bg.status == "reached_goal")
    return 0 if ok else 1


def kin_counts(res) -> dict:
    """Status counts of a simulation result, only the non-zero ones."""
    return {k: v for k, v in res.counts().items() if v}
