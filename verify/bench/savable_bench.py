r"""Benchmark of the savable-set estimator: labelling rates and SOS time per cell and degree.

Notation
--------
==========  ===================================================================
``U_max``   acceleration limit of the Save policy
``V_max``   speed limit (states are sampled in the cell times the speed disk)
``p``       the SOS inner-estimate polynomial, of degree ``d``
``g_i``     face functions of the SOS program (:mod:`verify.savable.estimate`)
``Q``       Gram matrices (one per face line, plus the speed disk)
==========  ===================================================================

Measured: states labelled per second by the closed form and by batched simulation
(:func:`verify.savable.estimate.label_by_simulation`), and for every cell of a deployment the time
of the SOS step at each degree, with its status and fresh-sample numbers.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from potnav.errors import InputError
from verify.savable.estimate import estimate_savable
from verify.savable.labels import label_by_simulation, label_closed_form, sample_states

__all__ = ["bench_savable", "format_bench"]

log = logging.getLogger(__name__)


def bench_savable(deployment, *, U_max: float, V_max: float, degrees=(4, 6), n_label: int = 20000,
                  n_simulate: int = 200, n_train: int = 1000, n_fresh: int = 4000, seed: int = 0,
                  solver: str = "CLARABEL", label_margin: float = 0.0, cells=None) -> dict:
    r"""Time the estimator on the cells of ``deployment``.

    Parameters
    ----------
    deployment : Deployment
    U_max, V_max : float, keyword-only
    degrees : sequence of int, keyword-only
        SOS degrees to time.
    n_label, n_simulate : int, keyword-only
        States labelled by the closed form and by simulation (first cell only).
    n_train, n_fresh : int, keyword-only
        Per SOS fit (:func:`verify.savable.estimate.estimate_savable`).
    seed : int, keyword-only
    solver : str, keyword-only
    label_margin : float, keyword-only
        Training-label buffer (:func:`verify.savable.estimate.estimate_savable`).
    cells : sequence of int, optional, keyword-only
        Cells to fit (default all).

    Returns
    -------
    dict
        ``closed_form_per_s``, ``simulation_per_s`` and ``sos``: a list of
        ``{cell, degree, status, seconds, fp_upper, coverage, false_positives}``.

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> dep = deploy(FreeSpace.from_vertices([[0, 0], [1, 0], [1, 1], [0, 1]]), (0.5, 0.5))
    >>> out = bench_savable(dep, U_max=1.0, V_max=1.0, degrees=(2,), n_label=1000, n_simulate=10,
    ...                     n_train=50, n_fresh=200)
    >>> out["sos"][0]["status"], out["closed_form_per_s"] > 0
    ('certified', True)
    """
    if not len(deployment.cells):
        raise InputError("the deployment has no cells")
    rng = np.random.default_rng(seed)
    cell0 = deployment.cells[0]
    q, v = sample_states(cell0, n_label, V_max=V_max, rng=rng)
    t0 = time.process_time()
    label_closed_form(cell0, q, v, U_max=U_max)
    cf = n_label / max(time.process_time() - t0, 1e-12)
    q, v = sample_states(cell0, n_simulate, V_max=V_max, rng=rng)
    t0 = time.process_time()
    label_by_simulation(cell0, q, v, U_max=U_max)
    sim = n_simulate / max(time.process_time() - t0, 1e-12)
    rows = []
    idx = range(len(deployment.cells)) if cells is None else cells
    for i in idx:
        for d in degrees:
            rep = estimate_savable(deployment.cells[i], U_max=U_max, V_max=V_max, degree=int(d),
                                   n_train=n_train, n_fresh=n_fresh, seed=seed + int(i), solver=solver,
                                   label_margin=label_margin)
            val = rep.validation
            rows.append({
                "cell": int(i), "degree": int(d), "status": rep.estimate.status,
                "solver_status": rep.estimate.solver_status, "seconds": rep.estimate.seconds,
                "false_positives": None if val is None else val.false_positives,
                "fp_upper": None if val is None else val.fp_upper,
                "coverage": None if val is None else val.coverage,
            })
            log.info("cell %d degree %d: %s in %.2f s", i, d, rep.estimate.status, rep.estimate.seconds)
    return {"closed_form_per_s": cf, "simulation_per_s": sim, "sos": rows}


def format_bench(out: dict, *, U_max: float, V_max: float, n_train: int) -> str:
    """Return the benchmark as a Markdown section (rates, then per degree the SOS time per cell and outcomes).

    Parameters
    ----------
    out : dict
        The result of :func:`bench_savable`.
    U_max : float, keyword-only
        Acceleration limit used, map units/s^2.
    V_max : float, keyword-only
        Speed limit used, map units/s.
    n_train : int, keyword-only
        Training samples per cell used.

    Examples
    --------
    >>> out = {"closed_form_per_s": 2e6, "simulation_per_s": 150.0, "sos": [
    ...     {"cell": 0, "degree": 4, "status": "certified", "seconds": 1.5, "false_positives": 0}]}
    >>> format_bench(out, U_max=2.0, V_max=1.0, n_train=600).splitlines()[-1]
    '| 4 | 1.50 | 1.50 | 1.50 | 1/1 | 0 |'
    """
    rows = out["sos"]
    lines = [f"Savable-set estimator ({len({r['cell'] for r in rows})} cells, U_max = {U_max:g}, "
             f"V_max = {V_max:g}, {n_train} training samples per cell):", "",
             f"- closed-form braking labels: {out['closed_form_per_s']:.3g} states/s",
             f"- simulated labels (batched Save-policy simulation): {out['simulation_per_s']:.3g} states/s", "",
             "| degree | SOS s/cell (mean) | min | max | certified | fresh false positives (total) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for d in sorted({r["degree"] for r in rows}):
        rs = [r for r in rows if r["degree"] == d]
        t = np.array([r["seconds"] for r in rs])
        fp = sum(r["false_positives"] or 0 for r in rs)
        lines.append(f"| {d} | {t.mean():.2f} | {t.min():.2f} | {t.max():.2f} | "
                     f"{sum(r['status'] == 'certified' for r in rs)}/{len(rs)} | {fp} |")
    return "\n".join(lines)


def main() -> None:  # pragma: no cover - manual benchmark
    """Print the maze benchmark (``python -m verify.bench.savable_bench``) as a Markdown section."""
    from potnav.deployment import deploy
    from potnav.examples import maze

    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    opts = {"U_max": 2.0, "V_max": 1.0, "n_train": 600}
    out = bench_savable(dep, degrees=(4, 6), n_label=100000, n_simulate=400, n_fresh=2000, label_margin=0.2,
                        **opts)
    for r in out["sos"]:
        print(r)
    print(format_bench(out, **opts))


if __name__ == "__main__":  # pragma: no cover
    main()
