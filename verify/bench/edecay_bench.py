r"""Benchmark of :func:`verify.edecay.certificate.edecay_certificate`: seconds per cell on the built-in maze.

Notation
--------
===========  ==================================================================
symbol       meaning
===========  ==================================================================
``m_lo``     certified lower bound of :math:`\inf\{|X| : \gamma \le c\}` per level
``m_found``  falsifier value (smallest :math:`|X|` found), ``>= m_lo``
``gap``      largest :math:`1 - m_{lo}/m_{found}` over the levels
===========  ==================================================================

Run ``python -m verify.bench.edecay_bench`` (a minute or so; not part of the test suite).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from verify.edecay.certificate import edecay_certificate

__all__ = ["bench_maze", "main"]

logger = logging.getLogger(__name__)


def bench_maze(*, max_cells: int | None = None, levels: int = 32, rtol: float = 0.1, max_boxes: int = 400_000,
               falsifier_starts: int = 1) -> dict:
    """Certify every outlet cell of the deployed maze; a summary dict with one row per cell.

    The options are passed to :func:`verify.edecay.certificate.edecay_certificate` (the
    defaults are its own).

    Parameters
    ----------
    max_cells : int or None, keyword-only
        Only the first ``max_cells`` outlet cells.
    levels : int, keyword-only
        Number of potential levels certified per cell.
    rtol : float, keyword-only
        Relative gap at which a box is final.
    max_boxes : int, keyword-only
        Work budget of each cell's branch and bound, in boxes.
    falsifier_starts : int, keyword-only
        Local searches of the falsifier per cell (``0``: none).

    Returns
    -------
    dict
        ``cells``, ``proven``, ``converged``, ``seconds_mean``, ``seconds_max``,
        ``gap_max``, ``rows`` (cell, status, converged, seconds, boxes, gap, m_lo range).

    Examples
    --------
    >>> out = bench_maze(max_cells=1, levels=4, rtol=0.3, falsifier_starts=0)
    >>> out["cells"], out["proven"]
    (1, 1)
    """
    from potnav.deployment import deploy
    from potnav.examples import maze

    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    idx = [i for i, c in enumerate(dep.cells) if not c.is_goal][:max_cells]
    rows = []
    t0 = time.process_time()
    for i in idx:
        c = edecay_certificate(dep.cells[i], cell_index=i, levels=levels, rtol=rtol, max_boxes=max_boxes,
                               falsifier_starts=falsifier_starts)
        rows.append({"cell": i, "status": c.status, "converged": c.converged, "seconds": c.seconds,
                     "boxes": c.boxes, "gap": c.gap, "m_lo_top": float(c.m_lo[-1]), "m_lo_bottom": float(c.m_lo[0])})
        logger.info("cell %d: %s %.2f s gap %.3f", i, c.status, c.seconds, c.gap)
    secs = np.array([r["seconds"] for r in rows])
    return {"cells": len(rows), "proven": sum(r["status"] == "proven" for r in rows),
            "converged": sum(r["converged"] for r in rows), "seconds_mean": float(secs.mean()),
            "seconds_max": float(secs.max()), "gap_max": float(max(r["gap"] for r in rows)),
            "total_seconds": time.process_time() - t0, "rows": rows}


def main() -> None:  # pragma: no cover - manual benchmark
    """Print the maze benchmark: one line per cell, then the summary line."""
    out = bench_maze()
    for r in out["rows"]:
        print(r)
    print({k: v for k, v in out.items() if k != "rows"})


if __name__ == "__main__":  # pragma: no cover
    main()
