r"""Benchmark of :func:`verify.gain.bound.gain_bound`: seconds per cell at a fixed relative gap.

Notation
--------
==============  ==================================================================
symbol          meaning
==============  ==================================================================
``eta_u``       :math:`\sin^2\vartheta`, ``A, B``: :math:`\dot\eta_u = A - KB`
``theta``       orientation error; the domain's range is ``[theta_lo, theta_hi]``
``K_min``       certified bound of :math:`\sup_\Omega A/B`; ``K_found`` the falsifier's value
``Omega``       cell minus ``delta``-balls at the vertices (and the ``goal_delta``-ball
                at the goal), orientation and speed ranges
``delta``       ``delta_frac`` times the cell's shortest edge; ``goal_delta = delta``
==============  ==================================================================

Run ``python -m verify.bench.gain_bench`` (minutes; not part of the test suite).  The default
domain is :data:`verify.certify.driver.GAIN_DEFAULTS`; the sympy derivation (once per process)
is done before the clock starts.  Each row is one cell; the summary gives the per-cell time
distribution (median, p90, max), the fraction of cells whose gap reached ``rtol`` and
totals.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from potnav.examples import data_path
from potnav.polygon import shortest_face
from verify.gain.bound import DEFAULT_MAX_BOXES, gain_bound

__all__ = ["bench_cells", "bench_deployment", "gain_rows", "one_box_at_a_time", "summarize", "main"]

logger = logging.getLogger(__name__)

ARENA = data_path("arena.mesh")
ARENA_SCEN = data_path("arena.scen")


def bench_cells(cells, *, delta_frac: float = 0.1, theta_lo: float = 0.1, theta_hi: float = 1.5,
                speed_ratio=(0.5, 2.0), kind: str = "gradient", rtol: float = 0.05,
                max_boxes: int = DEFAULT_MAX_BOXES, indices=None) -> list[dict]:
    r"""Run :func:`gain_bound` on cells (the goal cell too, with ``goal_delta = delta``).

    Parameters
    ----------
    cells : sequence of potnav.cell.Cell
    delta_frac : float, keyword-only
        ``delta`` as a fraction of each cell's shortest edge.
    theta_lo, theta_hi, speed_ratio, kind, rtol, max_boxes : keyword-only
        Passed to :func:`gain_bound`.
    indices : sequence of int or None, keyword-only
        Cells to run (default: every cell).

    Returns
    -------
    list of dict
        ``GainBound.to_dict()`` of each cell, plus ``cpu_seconds`` (process CPU time: the
        one-core cost, whatever else the machine runs).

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
        v = cell.vertices
        edge = shortest_face(v)
        cpu = time.process_time()
        g = gain_bound(cell, delta=delta_frac * edge, theta_lo=theta_lo, theta_hi=theta_hi,
                       speed_ratio=speed_ratio, kind=kind, rtol=rtol, max_boxes=max_boxes,
                       falsifier_starts=6, falsifier_maxiter=30, cell_index=int(i))
        rows.append({**g.to_dict(), "cpu_seconds": time.process_time() - cpu})
        logger.info("cell %d: %s %.6g %.6g gap %.3f %.2f s", i, g.status, g.K_min, g.K_found, g.gap, g.seconds)
    return rows


def summarize(rows, *, rtol: float = 0.05) -> dict:
    """Per-cell seconds (median, p90, max, total; wall and CPU), boxes, and the fraction of cells whose gap reached ``rtol``.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`bench_cells` (``seconds``, ``cpu_seconds``, ``gap``, ``status``, ``boxes``).
    rtol : float, keyword-only
        Target relative gap.

    Examples
    --------
    >>> s = summarize([{"seconds": 1.0, "cpu_seconds": 0.9, "gap": 0.01, "status": "proven", "boxes": 10},
    ...                {"seconds": 3.0, "cpu_seconds": 2.5, "gap": 0.2, "status": "unknown", "boxes": 30}])
    >>> s["cells"], s["median_s"], s["max_s"], s["cpu_max_s"], s["gap_reached"]
    (2, 2.0, 3.0, 2.5, 0.5)
    """
    secs = np.array([r["seconds"] for r in rows], dtype=float)
    cpu = np.array([r.get("cpu_seconds", np.nan) for r in rows], dtype=float)
    gaps = np.array([r["gap"] for r in rows], dtype=float)
    return {
        "cells": len(rows),
        "median_s": float(np.median(secs)),
        "p90_s": float(np.percentile(secs, 90)),
        "max_s": float(secs.max()),
        "total_s": float(secs.sum()),
        "cpu_median_s": float(np.median(cpu)),
        "cpu_p90_s": float(np.percentile(cpu, 90)),
        "cpu_max_s": float(cpu.max()),
        "cpu_total_s": float(cpu.sum()),
        "gap_reached": float(np.mean(gaps <= rtol * (1 + 1e-9))),
        "boxes_median": float(np.median([r["boxes"] for r in rows])),
        "boxes_max": int(max(r["boxes"] for r in rows)),
        "proven": int(sum(r["status"] == "proven" for r in rows)),
        "failed": int(sum(r["status"] == "failed" for r in rows)),
    }


def _arena_goal() -> np.ndarray:
    """Return the goal of the first scenario of ``arena.scen`` (grid-cell centre)."""
    line = ARENA_SCEN.read_text().splitlines()[1].split("\t")
    return np.array([float(line[6]), float(line[7])]) + 0.5


def bench_deployment(name: str, *, max_cells: int | None = None, seed: int = 0, delta_frac: float = 0.1,
                     theta_lo: float = 0.1, theta_hi: float = 1.5, speed_ratio=(0.5, 2.0), kind: str = "gradient",
                     rtol: float = 0.05, max_boxes: int = DEFAULT_MAX_BOXES) -> dict:
    """Benchmark the maze (``"maze"``) or the arena mesh (``"arena"``); a summary dict with the rows.

    Parameters
    ----------
    name : {"maze", "arena"}
        The built-in maze (:func:`potnav.examples.maze`) or the arena mesh, deployed toward
        its first scenario's goal.
    max_cells : int or None, keyword-only
        Run a fixed random subset of this many cells (the goal cell always included);
        default every cell.
    seed : int, keyword-only
        Seed of that subset.
    delta_frac, theta_lo, theta_hi, speed_ratio, kind, rtol, max_boxes : keyword-only
        The domain and the search of every cell, as in :func:`bench_cells`.

    Returns
    -------
    dict
        ``name``, ``of_cells`` (cells of the deployment), the :func:`summarize` fields,
        ``wall_s`` and ``rows`` (one :func:`bench_cells` row per cell run).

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
        cells = dep.cells
    else:
        cells = _arena_cells()
    idx = list(range(len(cells)))
    if max_cells is not None and max_cells < len(idx):
        goal = [i for i in idx if cells[i].is_goal]
        rest = [i for i in idx if not cells[i].is_goal]
        pick = np.random.default_rng(seed).choice(len(rest), size=max_cells - len(goal), replace=False)
        idx = sorted(goal + [rest[j] for j in pick])
    t0 = time.perf_counter()
    rows = bench_cells(cells, indices=idx, delta_frac=delta_frac, theta_lo=theta_lo, theta_hi=theta_hi,
                       speed_ratio=speed_ratio, kind=kind, rtol=rtol, max_boxes=max_boxes)
    out = {"name": name, "of_cells": len(cells), **summarize(rows, rtol=rtol)}
    out["wall_s"] = time.perf_counter() - t0
    out["rows"] = rows
    return out


def one_box_at_a_time(cell, row: dict, *, n: int = 24) -> tuple[float, float, bool]:
    """CPU seconds per box of the vectorized bound and of a Python loop bounding one box per call.

    Both bound the first ``n`` leaves of the row's recorded tree (:func:`verify.gain.boxes.decode_boxes`)
    with the row's domain; the loop is the baseline the vectorized evaluation replaces.

    Parameters
    ----------
    cell : potnav.cell.Cell
    row : dict
        A :func:`bench_cells` row (``tree``, ``domain``, ``field``).
    n : int, keyword-only
        Leaves timed.

    Returns
    -------
    (float, float, bool)
        Vectorized and one-at-a-time CPU seconds per box, and whether both gave the same floats.
    """
    from verify.gain.boxes import BoxSearch, decode_boxes

    d = row["domain"]
    leaves = decode_boxes(row["tree"])["leaves"][:n]
    search = BoxSearch(cell, row["field"], d["speed_ratio"][0], d["speed_ratio"][1], d["delta"], 16, d.get("goal_delta"))
    t0 = time.process_time()
    ub, _ = search.bound(*leaves.T)
    t1 = time.process_time()
    one = np.concatenate([search.bound(*b[:, None])[0] for b in leaves])
    t2 = time.process_time()
    m = max(len(leaves), 1)
    return (t1 - t0) / m, (t2 - t1) / m, bool(np.array_equal(ub, one))


def gain_rows(*, quick: bool = False) -> list[dict]:
    """Return the ``gain`` rows of ``potnav bench``: the sound K_min search per arena cell, CPU seconds.

    A fixed subset of the arena's cells (24; 4 with ``quick``), the certify defaults
    (:data:`verify.certify.cells.GAIN_DEFAULTS`), kind ``gradient``.  Baseline: the same
    leaves bounded one box per call (:func:`one_box_at_a_time`, scaled to each cell's boxes).

    Parameters
    ----------
    quick : bool, keyword-only
        Four cells.

    Returns
    -------
    list of dict
        One row (``seconds`` the median CPU seconds per cell; ``cpu_max_s``, ``boxes_median``,
        ``boxes_max``, ``proven``, ``cells``; ``ratio`` = baseline / ours).
    """
    from verify.certify.cells import GAIN_DEFAULTS
    from verify.gain.symbolic import derivation

    derivation()
    opts = {k: GAIN_DEFAULTS[k] for k in ("delta_frac", "theta_lo", "theta_hi", "rtol", "max_boxes")}
    out = bench_deployment("arena", max_cells=4 if quick else 24, kind="gradient",
                           speed_ratio=tuple(GAIN_DEFAULTS["speed_ratio"]), **opts)
    cells = _arena_cells()
    r = out["rows"][len(out["rows"]) // 2]
    vec, loop, same = one_box_at_a_time(cells[r["cell"]], r)
    base = float(np.median([loop * row["boxes"] for row in out["rows"]]))
    med = out["cpu_median_s"]
    return [{"name": "gain bound (sound K_min search), arena cells", "seconds": med, "cpu_max_s": out["cpu_max_s"],
             "boxes_median": out["boxes_median"], "boxes_max": out["boxes_max"], "cells": out["cells"],
             "proven": out["proven"], "vectorized_s_per_box": vec, "one_box_s_per_box": loop, "same_floats": same,
             "baseline_seconds_scaled": base,
             "baseline": "the same boxes bounded one per call (a Python loop over boxes), median CPU s per cell",
             "ratio": base / med if med > 0 else float("inf"),
             "target": "median <= 0.3 s CPU per cell, every cell proven",
             "met": bool(med <= 0.3 and out["proven"] == out["cells"] and same)}]


def _arena_cells():
    """Return the cells of the arena deployment of :func:`bench_deployment`."""
    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace

    return deploy(FreeSpace.from_mesh(ARENA), _arena_goal()).cells


def main(argv=None) -> None:  # pragma: no cover - manual benchmark
    """Print the maze and arena benchmark summaries for kinds unit and gradient.

    ``python -m verify.bench.gain_bench [ARENA_CELLS]`` (default 24: a fixed random subset).

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``): ``[ARENA_CELLS]``.
    """
    import sys

    from verify.certify.cells import GAIN_DEFAULTS
    from verify.gain.symbolic import derivation

    argv = sys.argv[1:] if argv is None else argv
    n_arena = int(argv[0]) if argv else 24
    derivation()  # once per process, outside the clock
    opts = {k: GAIN_DEFAULTS[k] for k in ("delta_frac", "theta_lo", "theta_hi", "speed_ratio", "rtol", "max_boxes")}
    opts["speed_ratio"] = tuple(opts["speed_ratio"])
    for kind in ("unit", "gradient"):
        for name, m in (("maze", None), ("arena", n_arena)):
            out = bench_deployment(name, max_cells=m, kind=kind, **opts)
            print(kind, {k: (round(v, 3) if isinstance(v, float) else v) for k, v in out.items() if k != "rows"},
                  flush=True)
            for r in out["rows"]:
                print("   cell", r["cell"], r["status"], f"K_min={r['K_min']:.6g}", f"K_found={r['K_found']:.6g}",
                      f"gap={r['gap']:.4f}", f"{r['seconds']:.2f}s", f"cpu={r['cpu_seconds']:.2f}s",
                      f"boxes={r['boxes']}", flush=True)


if __name__ == "__main__":  # pragma: no cover
    main()
