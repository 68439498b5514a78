r"""Scale benchmark of the potnav side: generated maps of ``10^3 ... 2 10^4`` cells, CPU seconds.

For each size ``N`` (maps of :mod:`potnav.examples`, deterministic): the maze generation,
the decomposition (:func:`potnav.decompose.decompose`, CDT + Hertel-Mehlhorn) and the whole
:func:`potnav.deployment.deploy` of a :func:`~potnav.examples.grid_maze` of about ``N`` cells,
split into its phases (decomposition, the deployment checks and order, building the cells,
timed through deploy's ``progress`` callback), and the deploy of a
:func:`~potnav.examples.corridor` of ``N`` squares with the goal in the first square (the
deepest order).  Every time is ``time.process_time`` (CPU seconds of this process, one
core); the triangulation inside the decomposition (GEOS's constrained Delaunay, not ours) is
timed apart (``cdt_s``, and ``hm_s`` the rest).  The growth exponent of each phase is the
least-squares slope on log-log over the sizes (as ``verify.bench.growth_exponent``); the
target is exponent <= 1.1 (issue 16).

Rows are plain dicts like those of :mod:`verify.bench` (``name``, ``seconds``, ``target``,
``met``, ...), for ``potnav bench`` to print.  Run alone: ``python -m verify.bench.scale``
(``--quick``: sizes 300, 1000, 3000).

Notation
--------
=========  ==========================================================
``N``      cells asked of the generated map
``cells``  cells the deployment has
=========  ==========================================================
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import shapely

from potnav.decomposition import decompose
from potnav.deployment import deploy
from potnav.examples import corridor, grid_maze

__all__ = ["QUICK_SIZES", "SIZES", "bench_scale", "fit_exponent", "scale_rows"]

#: Sizes of the full run and of ``--quick``.
SIZES = (1_000, 5_000, 20_000)
QUICK_SIZES = (300, 1_000, 3_000)
#: Largest growth exponent counted as linear.
MAX_EXPONENT = 1.1


def fit_exponent(sizes, seconds) -> float:
    """Least-squares slope of ``log(seconds)`` against ``log(sizes)``.

    Examples
    --------
    >>> round(fit_exponent([1e3, 1e4], [0.5, 5.0]), 6)
    1.0
    """
    s = np.maximum(np.asarray(seconds, float), 1e-6)  # a phase below the clock's resolution
    return float(np.polyfit(np.log(np.asarray(sizes, float)), np.log(s), 1)[0])


def _cpu(fn):
    t0 = time.process_time()
    out = fn()
    return out, time.process_time() - t0


def _deploy_phases(fs, goal) -> dict:
    """CPU seconds of ``deploy`` and of its cell-building phase (from its progress callback)."""
    marks = {}

    def progress(done, total):
        if done == 0:
            marks["start"] = time.process_time()
        if done == total:
            marks["end"] = time.process_time()

    dep, total = _cpu(lambda: deploy(fs, goal, progress=progress))
    return {"cells": len(dep.cells), "deploy": total, "build_cells": marks["end"] - marks["start"]}


def scale_rows(sizes=SIZES, *, seed: int = 0) -> list[dict]:
    """One dict per size: CPU seconds of each phase on the maze and of the corridor deploy.

    Examples
    --------
    >>> row = scale_rows([30])[0]
    >>> row["N"], row["maze_cells"] > 20, row["corridor_cells"], sorted(k for k in row if k.endswith("_s"))[:3]
    (30, True, 30, ['build_cells_s', 'cdt_s', 'checks_order_s'])
    """
    rows = []
    for n in sizes:
        ex, t_gen = _cpu(lambda n=n: grid_maze(n, seed=seed))
        geometry = ex.free_space.geometry
        _, t_dec = _cpu(lambda g=geometry: decompose(g))
        _, t_cdt = _cpu(lambda g=geometry: shapely.constrained_delaunay_triangles(g))
        maze = _deploy_phases(ex.free_space, ex.goal)
        line = corridor(n, goal="first")
        corr = _deploy_phases(line.free_space, line.goal)
        rows.append({
            "N": int(n), "maze": ex.name, "maze_cells": maze["cells"], "corridor_cells": corr["cells"],
            "generate_s": t_gen, "decompose_s": t_dec, "cdt_s": t_cdt,
            "hm_s": max(t_dec - t_cdt, 0.0),  # decomposition less GEOS's triangulation: ours
            "deploy_s": maze["deploy"],
            "build_cells_s": maze["build_cells"],
            # deploy's other phases: its own decomposition, T-junctions, adjacency, gaps, order
            "checks_order_s": max(maze["deploy"] - maze["build_cells"] - t_dec, 0.0),
            "corridor_deploy_s": corr["deploy"], "corridor_build_cells_s": corr["build_cells"],
            "ms_per_cell": 1e3 * maze["deploy"] / maze["cells"],
        })
    return rows


def bench_scale(sizes=SIZES, *, seed: int = 0) -> dict:
    """Return the scale benchmark as one row: the largest size's deploy, every phase's exponent.

    Returns
    -------
    dict
        ``name``, ``sizes`` (the rows of :func:`scale_rows`), ``seconds`` (deploy of the
        largest maze, CPU s), ``exponents`` (per phase), ``target``, ``met``.
    """
    rows = scale_rows(sizes, seed=seed)
    ns = [r["maze_cells"] for r in rows]
    phases = ("cdt_s", "hm_s", "decompose_s", "checks_order_s", "build_cells_s", "deploy_s")
    exponents = {p: fit_exponent(ns, [r[p] for r in rows]) for p in phases}
    exponents["corridor_deploy_s"] = fit_exponent([r["corridor_cells"] for r in rows],
                                                  [r["corridor_deploy_s"] for r in rows])
    last = rows[-1]
    worst = max(v for k, v in exponents.items() if k not in ("cdt_s", "decompose_s"))  # GEOS's CDT is not ours
    return {"name": "generated maps: decomposition + deploy growth", "sizes": rows,
            "seconds": last["deploy_s"], "cells": last["maze_cells"], "exponents": exponents,
            "clock": "time.process_time (CPU s, one core)",
            "target": f"every potnav phase linear over {sizes[0]}...{sizes[-1]} cells (exponent <= {MAX_EXPONENT}; "
                      "GEOS's triangulation, in decompose_s, reported apart)",
            "met": worst <= MAX_EXPONENT}


def main(argv=None) -> int:
    """Print the benchmark as JSON (``--quick`` for small sizes); exit 1 when the target is not met."""
    argv = sys.argv[1:] if argv is None else argv
    out = bench_scale(QUICK_SIZES if "--quick" in argv else SIZES)
    print(json.dumps(out, indent=2, default=float))
    return 0 if out["met"] else 1


if __name__ == "__main__":
    sys.exit(main())
