r"""The per-cell phase of ``certify``: tasks in chunks through an executor, results merged per check.

Each :class:`~verify.certify.cells.CellTask` carries its cell as built once by the parent;
:func:`chunk_size` cells a task (one pickling and one scheduling round trip a chunk).
"""

from __future__ import annotations

from collections.abc import Mapping
from concurrent.futures import Executor

from verify.certify.cells import CellTask, edecay_check, gain_check, run_cell_chunk
from verify.result import CheckResult
from verify.workers import completed

__all__ = ["CHUNKS", "CHUNK_MAX", "chunk_size", "merge_cell_checks", "run_cells"]


#: Cells per task: about :data:`CHUNKS` tasks a run, at most :data:`CHUNK_MAX` cells each (one
#: pickling and one scheduling round trip a chunk, yet enough chunks to balance the workers).
CHUNKS = 64


CHUNK_MAX = 256


def chunk_size(n: int) -> int:
    """Return the cells per task for ``n`` cells: ``ceil(n / CHUNKS)`` within ``[1, CHUNK_MAX]``.

    Parameters
    ----------
    n : int
        Number of cells.

    Examples
    --------
    >>> chunk_size(10), chunk_size(1000), chunk_size(20000)
    (1, 16, 256)
    """
    return max(1, min(CHUNK_MAX, -(-int(n) // CHUNKS)))


def _cell_results(i: int, res: dict) -> list[CheckResult]:
    """Return cell ``i``'s check results from its task's plain-data result."""
    cs = [CheckResult(d["name"], d["status"], d["method"], d["message"], d["evidence"], cells=(i,))
          for d in res["checks"]]
    if res.get("gain") is not None:
        cs.append(gain_check(i, res["gain"]))
    if res.get("edecay") is not None:
        cs.append(edecay_check(res["edecay"], i))
    return cs


def run_cells(spec, dep, executor: Executor, *, progress=None, limits=None, gain=None, kind="unit", fields=True,
              slices=False, edecay=None, K=20.0, shared: bool = False):
    """Run the per-cell tasks through ``executor``, :func:`chunk_size` cells a task.

    Each task carries its cell as built once by the parent (``dep.cells[i]``, speed profile included).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data.
    dep : potnav.deployment.Deployment
        The deployment built from it (its cells go into the tasks).
    executor : concurrent.futures.Executor
        Runs :func:`verify.certify.cells.run_cell_chunk`.
    progress : callable, optional, keyword-only
        ``progress(done, total)`` as each chunk ends.
    limits : (float, float) or None, keyword-only
        ``(V_max, U_max)``: the savable-set checks.
    gain, edecay : dict or None, keyword-only
        Options of the gain and e-decay searches (None: not run).
    kind : str, keyword-only
        Field kind.
    fields : bool, keyword-only
        Run the sampled field checks.
    slices : bool, keyword-only
        Return the savable-set slices for the figures.
    K : float, keyword-only
        The deployment's gain (the e-decay comparison).
    shared : bool, keyword-only
        The executor's workers hold ``dep.cells`` (:func:`verify.workers.shared`, given once to
        each worker of certify's own pool): the tasks name their cell instead of carrying it.

    Returns
    -------
    tuple
        Checks per cell (:class:`~verify.result.CheckResult` lists), certificate-entry additions
        per cell (``gain``, ``savable``, ...), slice-figure data per cell (or ``None``).
    """
    goal, n = spec.goal.tolist(), len(spec.cells)
    tasks = [CellTask(c.tolist(), o, goal, spec.parameters, i, limits=limits, gain=gain, kind=kind, fields=fields,
                      slices=slices, edecay=edecay, K=K, cell=None if shared else dep.cells[i], shared_cell=shared)
             for i, (c, o) in enumerate(zip(spec.cells, spec.outlet))]
    step = chunk_size(n)
    futures = [executor.submit(run_cell_chunk, tasks[k:k + step]) for k in range(0, n, step)]
    start = {f: k * step for k, f in enumerate(futures)}
    results: list = [None] * n
    done = 0
    for f in completed(futures):  # progress as chunks end, whatever their order; results kept in cell order
        chunk = f.result()
        results[start[f]:start[f] + len(chunk)] = chunk
        done += len(chunk)
        if progress is not None:
            progress(done, n)
    checks = [_cell_results(i, res) for i, res in enumerate(results)]
    return checks, [res["entry"] for res in results], [res.get("slices") for res in results]


def _largest_K_min(r: CheckResult) -> float:
    """Return a per-cell result's proven ``K_min`` (0 when it has none): the worst cell of a gain check needs most."""
    k = r.evidence.get("K_min") if isinstance(r.evidence, Mapping) else None  # results hold a read-only mapping
    return float(k) if isinstance(k, (int, float)) and k == k else 0.0


def merge_cell_checks(per_cell: list[list[CheckResult]], *, stored_in: str = "checks") -> list[CheckResult]:
    """Return one result per check name over all cells: the worst status wins.

    The per-cell evidence is stored once, in each cell's entry (``cells[i].checks``, or
    ``cells[i].handoff`` for the hand-offs: ``stored_in``); the merged result's evidence
    names the cells, the failing ones and the worst, and points there.

    Parameters
    ----------
    per_cell : list of list of CheckResult
        Per cell, its results (each naming its cell in ``cells``).
    stored_in : str, keyword-only
        Where the per-cell results are stored (the merged evidence's ``stored_in``).

    Examples
    --------
    >>> rs = [[CheckResult("x", "proven", "m", "ok", {"v": 1}, cells=(0,))],
    ...       [CheckResult("x", "falsified", "m", "bad", {"v": 2}, cells=(1,))]]
    >>> r = merge_cell_checks(rs)[0]
    >>> r.status.value, dict(r.evidence)
    ('falsified', {'stored_in': 'cells[i].checks', 'n_cells': 2, 'failing': [1], 'worst_cell': 1})
    >>> gs = [[CheckResult("gain.orientation", "proven", "bb", f"K_min = {k}", {"K_min": k}, cells=(i,))]
    ...       for i, k in enumerate((200.5, 1763.3, 9.0))]
    >>> merge_cell_checks(gs)[0].message  # the cell that needs the largest gain is the worst
    'holds in every one of 3 cells; worst cell 1: K_min = 1763.3'
    """
    rank = {"falsified": 0, "failed": 1, "unknown": 2, "estimated": 3, "proven": 4}
    merged = []
    for name in sorted({r.name for rs in per_cell for r in rs}):
        rs = [r for rs_ in per_cell for r in rs_ if r.name == name]
        worst = min(rs, key=lambda r: (rank[r.status], -_largest_K_min(r)))
        bad = [r.cells[0] for r in rs if not r.holds]
        n = f"{len(rs)} cell{'s' if len(rs) != 1 else ''}"
        msg = (f"fails in {len(bad)} of {n}; worst cell {worst.cells[0]}: {worst.message}" if bad
               else f"holds in every one of {n}; worst cell {worst.cells[0]}: {worst.message}")
        merged.append(CheckResult(name, worst.status, rs[0].method, msg,
                                  {"stored_in": f"cells[i].{stored_in}", "n_cells": len(rs), "failing": bad,
                                   "worst_cell": worst.cells[0]},
                                  cells=bad))
    return merged
