r"""Benchmark of :func:`verify.gain.gain_bound`: seconds per cell at a fixed relative gap.

Notation
--------
==========  ==================================================================
symbol      meaning
==========  ==================================================================
``eta_u``   :math:`\sin^2\vartheta`, ``A, B``: :math:`\dot\eta_u = A - KB`
``theta``   orientation error; the domain's range is ``[theta_lo, theta_hi]``
``K_min``   certified bound of :math:`\sup_\Omega A/B`; ``K_found`` the falsifier's value
``Omega``   cell minus ``delta``-balls at the vertices, orientation and speed ranges
``delta``   ``delta_frac`` times the cell's shortest edge
==========  ==================================================================

Run ``python -m verify.gain_bench`` (minutes; not part of the test suite).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from verify.gain import gain_bound

__all__ = ["bench_cells", "bench_deployment", "main"]

logger = logging.getLogger(__name__)

ARENA = Path("/work/shared/data/polyanya/arena.mesh")


def bench_cells(cells, *, delta_frac: float = 0.1, theta_lo: float = 0.1, theta_hi: float = 1.5,
                speed_ratio=(0.5, 2.0), kind: str = "gradient", rtol: float = 0.05,
                max_seconds: float = 30.0, indices=None) -> list[dict]:
    r"""Run :func:`gain_bound` on outlet cells and collect the numbers.

    Parameters
    ----------
    cells : sequence of potnav.cell.Cell
    delta_frac : float, keyword-only
        ``delta`` as a fraction of each cell's shortest edge.
    theta_lo, theta_hi, speed_ratio, kind, rtol, max_seconds : keyword-only
        Passed to :func:`gain_bound`.
    indices : sequence of int or None, keyword-only
        Cells to run (default: every outlet cell).

    Returns
    -------
    list of dict
        ``GainBound.to_dict()`` of each cell.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> rows = bench_cells([Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)],
    ...                    theta_lo=0.5, theta_hi=1.0, speed_ratio=(1.0, 1.0), rtol=0.2)
    >>> rows[0]["status"]
    'proven'
    """
    rows = []
    idx = range(len(cells)) if indices is None else indices
    for i in idx:
        cell = cells[i]
        if cell.is_goal:
            continue
        v = cell.vertices
        edge = float(np.min(np.hypot(*(np.roll(v, -1, axis=0) - v).T)))
        g = gain_bound(cell, delta=delta_frac * edge, theta_lo=theta_lo, theta_hi=theta_hi,
                       speed_ratio=speed_ratio, kind=kind, rtol=rtol, max_seconds=max_seconds,
                       falsifier_starts=6, falsifier_maxiter=30, cell_index=int(i))
        rows.append(g.to_dict())
        logger.info("cell %d: %s %.6g %.6g gap %.3f %.2f s", i, g.status, g.K_min, g.K_found, g.gap, g.seconds)
    return rows


def bench_deployment(name: str, *, max_cells: int | None = None, **options) -> dict:
    """Benchmark the maze (``"maze"``) or the arena mesh (``"arena"``); a summary dict.

    Examples
    --------
    >>> callable(bench_deployment)
    True
    """
    from potnav.deployment import deploy

    if name == "maze":
        from potnav.examples import maze

        ex = maze()
        dep = deploy(ex.free_space, ex.goal)
    else:
        from potnav.geometry import FreeSpace

        dep = deploy(FreeSpace.from_mesh(ARENA), (24.5, 24.5))
    outlet = [i for i, c in enumerate(dep.cells) if not c.is_goal]
    if max_cells is not None:
        outlet = outlet[:: max(1, len(outlet) // max_cells)][:max_cells]
    t0 = time.perf_counter()
    rows = bench_cells(dep.cells, indices=outlet, **options)
    secs = np.array([r["seconds"] for r in rows])
    return {
        "name": name,
        "cells": len(rows),
        "proven": sum(r["status"] == "proven" for r in rows),
        "seconds_mean": float(secs.mean()),
        "seconds_max": float(secs.max()),
        "total_seconds": time.perf_counter() - t0,
        "rows": rows,
    }


def main() -> None:  # pragma: no cover - manual benchmark
    """Print the maze and arena benchmark summaries."""
    for name, m in (("maze", None), ("arena", 12)):
        out = bench_deployment(name, max_cells=m)
        print({k: v for k, v in out.items() if k != "rows"})
        for r in out["rows"]:
            print(r["cell"], r["status"], r["K_min"], r["K_found"], r["gap"], round(r["seconds"], 2), r["boxes"])


if __name__ == "__main__":  # pragma: no cover
    main()
