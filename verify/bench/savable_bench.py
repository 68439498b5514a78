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
from dataclasses import replace

import numpy as np

from potnav.errors import InputError
from verify.recheck.base import Geo
from verify.recheck.sos import sos_verdicts
from verify.savable.estimate import estimate_savable, fit_savable_sos, validate_estimate
from verify.savable.labels import label_by_simulation, label_closed_form, sample_states

__all__ = ["bench_savable", "format_bench", "SOLVER_VARIANTS", "compare_solvers", "solver_rows",
           "format_solver_table", "SOLVER_PROGRAMS", "QUICK_SOLVER_PROGRAMS"]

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


#: Solver settings compared by :func:`compare_solvers`: ``(label, solver, solver options)``.  SCS at its
#: default accuracy (``eps_abs = eps_rel = 1e-4``) cannot meet the Gram recheck's ``res_tol = 1e-6``, so it
#: is also timed at a tightened accuracy (``1e-7``; at ``1e-9`` it mostly stops at its iteration limit).
SOLVER_VARIANTS = (("CLARABEL", "CLARABEL", None), ("SCS", "SCS", None),
                   ("SCS eps 1e-7", "SCS", {"eps_abs": 1e-7, "eps_rel": 1e-7}))


def _exact_recheck(cell, report, est) -> str:
    """Verdict of the exact Gram recheck (:mod:`verify.recheck.sos`) on ``est``'s certificate entry."""
    if not est.certified:
        return "-"
    val = validate_estimate(est, cell, U_max=report.U_max, n=100, rng=np.random.default_rng(0))
    doc = {"cells": [{"vertices": np.asarray(cell.vertices).tolist(),
                      "savable": replace(report, estimate=est, validation=val).entry()}]}
    return sos_verdicts(doc, Geo(doc))[0].verdict


def compare_solvers(cell, *, U_max: float, V_max: float, degree: int = 4, n_train: int = 600,
                    label_margin: float = 0.2, margin: float = 0.1, seed: int = 0,
                    variants=SOLVER_VARIANTS) -> list[dict]:
    r"""Solve one cell's SOS program (as ``certify`` builds it) with every solver setting; CPU time each.

    The training samples and labels are drawn once (:func:`verify.savable.estimate.estimate_savable`
    with ``certify``'s sampling); the same program is then solved by each of ``variants``.

    Parameters
    ----------
    cell : Cell
    U_max, V_max : float, keyword-only
    degree, n_train : int, keyword-only
    label_margin : float, keyword-only
    margin : float, keyword-only
        As in :func:`verify.savable.estimate.estimate_savable` (its default, which ``certify`` uses).
    seed : int, keyword-only
    variants : sequence of (str, str, dict or None), keyword-only
        ``(label, solver, solver options)``, the first is the baseline of the ratios.

    Returns
    -------
    list of dict
        One per variant: ``label``, ``solver``, ``cpu_seconds`` (``time.process_time``, model
        building included), ``solver_status``, ``status`` (:class:`verify.savable.estimate.SOSEstimate`),
        ``objective`` (:math:`\sum_{\text{savable}} \min(p, 0)`, ``None`` without a solution),
        ``inside`` (fraction of the savable training states in :math:`\{p \ge 0\}`), ``recheck``
        (exact verdict of :mod:`verify.recheck.sos`, ``"-"`` if not certified) and ``ratio``
        (CPU seconds over the first variant's).
    """
    rep = estimate_savable(cell, U_max=U_max, V_max=V_max, degree=degree, n_train=n_train, n_fresh=100,
                           label_margin=label_margin, margin=margin, seed=seed, solver=variants[0][1])
    lab = np.asarray(rep.labels)
    rows = []
    for label, solver, options in variants:
        t0 = time.process_time()
        est = fit_savable_sos(cell, rep.q, rep.qdot, lab, V_max=V_max, degree=degree, margin=margin,
                              solver=solver, solver_options=options)
        cpu = time.process_time() - t0
        pv = None if est.coefficients is None else est.value(rep.q, rep.qdot)[lab]
        rows.append({"label": label, "solver": solver, "cpu_seconds": cpu, "solver_status": est.solver_status,
                     "status": est.status, "objective": None if pv is None else float(np.minimum(pv, 0).sum()),
                     "inside": None if pv is None else float((pv >= 0).mean()),
                     "recheck": _exact_recheck(cell, rep, est)})
    for r in rows:
        r["ratio"] = r["cpu_seconds"] / max(rows[0]["cpu_seconds"], 1e-12)
    return rows


#: The programs of :func:`solver_rows`: ``(example, cell indices)`` with ``certify``'s limits
#: ``--V-max 1.5 --U-max 40`` (the maze; ``arena-merged.mesh`` with the goal in cell 31).
SOLVER_PROGRAMS = {"maze": (0, 1), "arena-merged": (3, 10, 31)}
QUICK_SOLVER_PROGRAMS = {"arena-merged": (3,)}


def _example_deployment(name: str):
    from potnav.deployment import deploy
    from potnav.examples import data_path, maze
    from potnav.geometry import FreeSpace

    if name == "maze":
        ex = maze()
        return deploy(ex.free_space, ex.goal)
    return deploy(FreeSpace.from_mesh(data_path(f"{name}.mesh")), (40.5, 25.5))


def solver_rows(*, quick: bool = False, U_max: float = 40.0, V_max: float = 1.5) -> list[dict]:
    """``potnav bench`` rows: per SOS program, each solver setting's CPU seconds over Clarabel's.

    Parameters
    ----------
    quick : bool, keyword-only
        One arena cell instead of :data:`SOLVER_PROGRAMS`.
    U_max, V_max : float, keyword-only

    Returns
    -------
    list of dict
        Rows in :func:`verify.bench.bench.run_bench`'s format (``name``, ``seconds``, ``baseline``,
        ``baseline_seconds``, ``ratio``, ``target``, ``met``) plus ``program`` and ``solvers``
        (the rows of :func:`compare_solvers`).
    """
    out = []
    for name, cells in (QUICK_SOLVER_PROGRAMS if quick else SOLVER_PROGRAMS).items():
        dep = _example_deployment(name)
        for i in cells:
            rows = compare_solvers(dep.cells[i], U_max=U_max, V_max=V_max)
            base = rows[0]
            for r in rows[1:]:
                out.append({
                    "name": (f"savable SOS {name} cell {i}: {r['label']} ({r['solver_status']}, {r['status']}, "
                             f"recheck {r['recheck']})"),
                    "seconds": r["cpu_seconds"], "baseline_seconds": base["cpu_seconds"],
                    "baseline": (f"{base['label']} CPU s ({base['solver_status']}, {base['status']}, recheck "
                                 f"{base['recheck']}); ratio = this / {base['label']}"),
                    "ratio": r["ratio"], "target": "solver order by measurement", "met": None,
                    "program": f"{name} cell {i}", "solvers": rows})
    return out


def format_solver_table(rows: list[dict]) -> str:
    """Markdown table (program, solver, CPU s, ratio, status, objective, recheck) of :func:`compare_solvers` rows.

    Parameters
    ----------
    rows : list of dict
        Each with a ``program`` name added to :func:`compare_solvers`' keys.

    Examples
    --------
    >>> r = {"program": "maze cell 1", "label": "SCS", "cpu_seconds": 2.0, "ratio": 0.5,
    ...      "solver_status": "optimal", "status": "uncertified", "objective": -1.25, "recheck": "-"}
    >>> format_solver_table([r]).splitlines()[-1]
    '| maze cell 1 | SCS | 2.00 | 0.50 | optimal | uncertified | -1.25 | - |'
    """
    lines = ["| program | solver | CPU s | ratio | solver status | SOS status | objective | exact recheck |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        obj = "-" if r["objective"] is None else f"{r['objective']:.6g}"
        lines.append(f"| {r['program']} | {r['label']} | {r['cpu_seconds']:.2f} | {r['ratio']:.2f} | "
                     f"{r['solver_status']} | {r['status']} | {obj} | {r['recheck']} |")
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
