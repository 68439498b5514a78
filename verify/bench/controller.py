r"""Benchmarks of :class:`potnav.Controller`: per-call latency, agreement, sampled data and noise.

1. **Latency** of ``Controller.step`` for one robot (per call: wall time ``time.perf_counter_ns``,
   which depends on the machine's load, recorded, and CPU time ``time.thread_time_ns``; median
   and p99 over a zero-order-hold run), on the maze (11 cells) and on a 1,024-cell map
   (:func:`grid_map`), against one point's field and Jacobian in floats
   (:class:`potnav.pointfield.PointField`, what ``step`` calls) and in arrays
   (``Cell.field_and_jacobian``), and ``Deployment.locate`` (shapely STRtree) against the
   controller's :class:`potnav.cellindex.CellIndex` [target: under 50 µs median on 1,000 cells];
2. **agreement** with :func:`potnav.hybrid.simulate_hybrid`: the controller in a loop at small
   ``dt`` from the maze's starts (largest distance between the paths, arrival times, the same
   mode sequence);
3. **sampled data and noise**: the controller under zero-order hold at rates 5-200 Hz with and
   without bounded measurement noise (``noise_q`` in position, ``noise_v`` in velocity, uniform
   in disks), on the maze and the arena: success rate (reached the goal and never left the
   free space), worst excursion outside the free space and outside the controller's cell (and
   its successor), checked on the exact hold trajectory at 4 points per sample; the rate below
   which runs start to fail.  The continuous-time certificates do not cover this: it is a
   measurement.

Run: ``python -m verify.bench.controller [--quick] [--out DIR] [--figure docs/sampled_data.png]``.

Notation
--------
=========  ==================================================
``dt``     sample period, ``1/rate``
``M``      robots run at once
``e_fs``   distance outside the free space (0 inside)
``e_cell`` distance outside the controller's cell and its successor
=========  ==================================================
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import shapely

from potnav import Controller, FreeSpace, deploy, simulate_hybrid
from potnav.cellindex import CellIndex
from potnav.controller import EVENTS
from potnav.examples import data_path, maze
from potnav.pointfield import PointField
from potnav.sampled import run_sampled

__all__ = ["grid_map", "bench_latency", "bench_agreement", "bench_sampled", "excursions", "min_ok_rate",
           "run_bench_controller", "format_row", "main"]

#: limits and gain of the runs (the maze values of :mod:`potnav.hybrid`'s notes)
LIMITS = {"K": 5.0, "U_max": 20.0, "V_max": 1.5}
RATES = (2, 3, 5, 10, 20, 50, 100, 200)


def grid_map(n: int = 32):
    """Return an ``n x n`` room of unit-square cells (``n^2`` cells, given), goal in a corner: ``(deployment, starts)``.

    Parameters
    ----------
    n : int
        Cells along each side; the room is the square ``[0, n]^2`` (unit length cells).

    Returns
    -------
    deployment : potnav.deployment.Deployment
        The ``n^2`` squares as given cells (``method="given"``), goal ``(0.5, 0.5)``.
    starts : numpy.ndarray, shape (3, 2)
        Centres of the three other corner squares.
    """
    sq = tuple(np.array([[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]], dtype=float)
               for i in range(n) for j in range(n))
    dep = deploy(FreeSpace(shapely.box(0, 0, n, n), cells=sq), (0.5, 0.5), method="given")
    return dep, np.array([[n - 0.5, n - 0.5], [n - 0.5, 0.5], [0.5, n - 0.5]])


def _arena(n: int = 8, *, seed: int = 0):
    """Return the arena mesh, a central goal and ``n`` random free starts 6-15 units from it (deterministic)."""
    dep = deploy(FreeSpace.from_mesh(data_path("arena.mesh")), (24.5, 24.5))
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 49, size=(4000, 2))
    d = np.hypot(*(p - dep.goal).T)
    p = p[(d > 6) & (d < 15) & shapely.contains_xy(dep.free_space.geometry, p[:, 0], p[:, 1])]
    return dep, p[dep.locate(p) >= 0][:n]


def _percentiles(ns) -> tuple[float, float]:
    us = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(us)), float(np.percentile(us, 99))


def bench_latency(dep, start, *, n: int = 2000, dt: float = 0.01, name: str = "") -> dict:
    """Latency of ``step`` for one robot along a zero-order-hold run from ``start``, and the baselines.

    Each call is timed by ``time.perf_counter_ns`` (wall: what a control loop sees, so it depends on
    the machine's load, recorded as ``load_average``) and ``time.thread_time_ns`` (CPU).

    Parameters
    ----------
    dep : potnav.deployment.Deployment
        The deployment the :class:`potnav.Controller` runs on (gains and limits :data:`LIMITS`).
    start : array_like, shape (2,)
        The robot's start, at rest, in the free space.
    n : int, keyword-only
        Calls of ``step`` timed (one per sample of the run).
    dt : float, keyword-only
        Sample period of the zero-order-hold run, seconds.
    name : str, keyword-only
        Label of the map in the row's ``name``.

    Returns
    -------
    dict
        Median and p99 wall and CPU microseconds per call, those of one point's field and
        Jacobian (floats and arrays) and of ``locate`` (STRtree and :class:`CellIndex`, one
        point and per point of a batch of 10^5), the load average, the target and ``met``
        (``None`` below 1,000 cells).
    """
    ctrl = Controller(dep, **LIMITS)
    q, v = np.asarray(start, dtype=float), np.zeros(2)
    wall, cpu, pts = [], [], []
    for _ in range(n):
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        u = ctrl.step(q, v)
        c1, w1 = time.thread_time_ns(), time.perf_counter_ns()
        wall.append(w1 - w0), cpu.append(c1 - c0)
        pts.append((q.copy(), int(ctrl.cell)))
        q, v = q + dt * v + 0.5 * dt * dt * u, v + dt * u
    field, point, loc_tree, loc_grid = [], [], [], []
    index = CellIndex(dep.cells)
    for p, c in pts[:: max(1, n // 500)]:
        pf = PointField(dep.cells[c])
        x, y = p.tolist()
        t0 = time.thread_time_ns()
        dep.cells[c].field_and_jacobian(p, kind="unit")
        t1 = time.thread_time_ns()
        pf.field_and_jacobian(x, y, "unit")
        t2 = time.thread_time_ns()
        dep.locate(p)
        t3 = time.thread_time_ns()
        index.locate_point(x, y)
        t4 = time.thread_time_ns()
        field.append(t1 - t0), point.append(t2 - t1), loc_tree.append(t3 - t2), loc_grid.append(t4 - t3)
    med, p99 = _percentiles(wall)
    c_med, c_p99 = _percentiles(cpu)
    f_med, _ = _percentiles(field)
    x0, y0, x1, y1 = dep.free_space.geometry.bounds
    batch = np.random.default_rng(0).uniform([x0, y0], [x1, y1], size=(100_000, 2))
    t0 = time.process_time()
    index.locate(batch)
    t1 = time.process_time()
    dep.locate(batch)
    t2 = time.process_time()
    return {"name": f"Controller.step latency ({name})", "cells": len(dep.cells), "calls": n,
            "median_us": med, "p99_us": p99, "cpu_median_us": c_med, "cpu_p99_us": c_p99,
            "load_average": os.getloadavg()[0], "cpus": os.cpu_count(),
            "field_and_jacobian_median_us": f_med, "point_field_median_us": _percentiles(point)[0],
            "ratio_to_field": c_med / f_med,
            "locate_strtree_median_us": _percentiles(loc_tree)[0], "locate_index_median_us": _percentiles(loc_grid)[0],
            "locate_batch_us_per_point": {"index": (t1 - t0) * 10.0, "strtree": (t2 - t1) * 10.0},
            "target": "under 50 us median on 1,000 cells", "met": bool(med < 50.0) if len(dep.cells) >= 1000 else None}


def bench_agreement(dts=(1e-2, 2.5e-3)) -> dict:
    """Return the maze's starts: controller loop at each ``dt`` against ``simulate_hybrid``.

    Parameters
    ----------
    dts : sequence of float
        Sample periods of the controller loop (zero-order hold), seconds.

    Returns
    -------
    dict
        ``name``, ``starts``, ``hybrid_reached`` and ``rows``: per ``dt`` the largest distance
        between the two paths (length units), the largest arrival-time difference (seconds),
        the starts reached and the starts with the same mode sequence.
    """
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    res = simulate_hybrid(dep, ex.starts, **LIMITS)
    want = [[(c, p) for c, p, _ in s] for s in res.switches]
    rows = []
    for dt in dts:
        ctrl = Controller(dep, **LIMITS)
        run = run_sampled(ctrl, ex.starts, dt=dt, t_max=float(res.time.max()) + 5.0, record_modes=True)
        dev = []
        for m in range(len(ex.starts)):
            tq, qq = res.t[m], res.states[m][:, :2]
            keep = tq <= run.t[-1]
            qi = np.stack([np.interp(tq[keep], run.t, run.q[:, m, j]) for j in range(2)], axis=-1)
            dev.append(float(np.max(np.hypot(*(qi - qq[keep]).T))))
        rows.append({"dt": dt, "max_path_distance": max(dev), "max_arrival_difference":
                     float(np.nanmax(np.abs(run.arrival - res.time))), "reached": int(run.reached.sum()),
                     "same_modes": [_dedupe(run.modes[:, m]) == want[m] for m in range(len(ex.starts))].count(True)})
    return {"name": "Controller loop vs simulate_hybrid (maze)", "starts": len(ex.starts),
            "hybrid_reached": int(np.sum(res.status == "reached_goal")), "rows": rows}


def _dedupe(ids) -> list:
    out = []
    for s in ids:
        if s and (not out or out[-1] != s):
            out.append(s)
    return [(int(s.split(".")[0][1:]), s.split(".")[1]) for s in out]


def excursions(dep, run, *, sub: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Worst ``e_fs`` and ``e_cell`` per robot over the exact hold trajectory, ``sub`` points per sample.

    Parameters
    ----------
    dep : potnav.deployment.Deployment
        The deployment the run's controller ran on (its free space, cells and successors).
    run : potnav.sampled.SampledRun
        The recorded run of ``M`` robots (:func:`potnav.sampled.run_sampled`).
    sub : int, keyword-only
        Points per sample period at which the exact hold trajectory (constant command from each
        sample to the next) is checked, the sample itself included.

    Returns
    -------
    e_fs : numpy.ndarray, shape (M,)
        Largest distance outside the free space (length units, 0 inside).
    e_cell : numpy.ndarray, shape (M,)
        Largest distance outside the controller's cell and its successor.
    """
    geom = dep.free_space.geometry
    index = CellIndex(dep.cells)
    succ = np.array([-1 if s is None else s for s in dep.successor])
    k, M, _ = run.q.shape
    u = np.nan_to_num(run.u[:-1]) if k > 1 else np.zeros((0, M, 2))
    s = (np.arange(sub) / sub * run.dt)[:, None, None, None]
    if run.kinematic:
        q = run.q[:-1][None] + s * u[None]
    else:
        q = run.q[:-1][None] + s * run.qdot[:-1][None] + 0.5 * s * s * u[None]
    q = np.concatenate([q.reshape(-1, M, 2), run.q[-1:]], axis=0)
    cells = np.concatenate([np.broadcast_to(run.cell[:-1][None], (sub, k - 1, M)).reshape(-1, M), run.cell[-1:]])
    flat, cf = q.reshape(-1, 2), cells.reshape(-1)
    e_fs = np.zeros(len(flat))
    out = ~shapely.contains_xy(geom, flat[:, 0], flat[:, 1])
    e_fs[out] = shapely.distance(geom, shapely.points(flat[out]))
    m = index.margin(flat, cf)
    ns = succ[cf]
    m = np.where(ns >= 0, np.maximum(m, index.margin(flat, np.maximum(ns, 0))), m)
    e_cell = np.maximum(-m, 0.0)
    return e_fs.reshape(-1, M).max(axis=0), e_cell.reshape(-1, M).max(axis=0)


def bench_sampled(dep, starts, *, rates=RATES, noise=((0.0, 0.0), (0.02, 0.05)), seeds: int = 2,
                  t_max: float = 60.0, name: str = "") -> dict:
    """Success and worst excursions against the control rate, per noise level.

    Parameters
    ----------
    dep : potnav.deployment.Deployment
        The map's deployment.
    starts : array_like, shape (m, 2)
        Start points, at rest.
    rates : sequence of int, keyword-only
        Control rates, Hz (sample period ``1/rate`` seconds).
    noise : sequence of (float, float), keyword-only
        Noise levels ``(noise_q, noise_v)``: radii of the uniform disk noise on the measured
        position (length units) and velocity (length per second).
    seeds : int, keyword-only
        Runs per start (each start repeated ``seeds`` times, noise seeded by the rate).
    t_max : float, keyword-only
        Length of each run, seconds.
    name : str, keyword-only
        Label of the map.

    Returns
    -------
    dict
        ``rows``: per noise level and rate the success rate (reached the goal, never outside the
        free space), the worst excursions (:func:`excursions`), ``left_domain`` events, median
        arrival and CPU seconds; ``min_ok_rate`` per noise level (:func:`min_ok_rate`).
    """
    rows = []
    q0 = np.repeat(np.asarray(starts, dtype=float), seeds, axis=0)
    for nq, nv in noise:
        for rate in rates:
            t0 = time.process_time()
            run = run_sampled(Controller(dep, **LIMITS), q0, dt=1.0 / rate, t_max=t_max, noise_q=nq, noise_v=nv,
                              seed=int(rate))
            e_fs, e_cell = excursions(dep, run)
            ok = run.reached & (e_fs <= 0.0)
            rows.append({"rate_hz": rate, "noise_q": nq, "noise_v": nv, "runs": len(q0),
                         "success_rate": float(ok.mean()), "reached": int(run.reached.sum()),
                         "worst_outside_free_space": float(e_fs.max()), "worst_outside_cell": float(e_cell.max()),
                         "left_domain_events": int(run.counts[:, EVENTS.index("left_domain")].sum()),
                         "median_arrival": float(np.nanmedian(run.arrival)) if run.reached.any() else None,
                         "cpu_seconds": time.process_time() - t0})
    return {"name": f"sampled data and noise ({name})", "map": name, "cells": len(dep.cells),
            "limits": LIMITS, "rows": rows,
            "min_ok_rate": {f"{nq:g},{nv:g}": min_ok_rate([r for r in rows if (r["noise_q"], r["noise_v"]) == (nq, nv)])
                            for nq, nv in noise}}


def min_ok_rate(rows) -> float | None:
    """Return the lowest rate at and above which every run succeeded (``None`` if the highest rate fails).

    Parameters
    ----------
    rows : iterable of dict
        Rows of one noise level of :func:`bench_sampled`, each with ``rate_hz`` (Hz) and
        ``success_rate`` (fraction in [0, 1]).

    Returns
    -------
    int or float or None
        The ``rate_hz`` of that row.

    Examples
    --------
    >>> min_ok_rate([{"rate_hz": 5, "success_rate": 0.5}, {"rate_hz": 10, "success_rate": 1.0},
    ...              {"rate_hz": 20, "success_rate": 1.0}])
    10
    """
    best = None
    for r in sorted(rows, key=lambda r: -r["rate_hz"]):
        if r["success_rate"] < 1.0:
            break
        best = r["rate_hz"]
    return best


def run_bench_controller(*, quick: bool = False) -> list[dict]:
    """Every benchmark of this module, as plain dicts (the quick run: fewer calls and rates).

    Parameters
    ----------
    quick : bool, keyword-only
        Fewer calls (300 instead of 2,000), one ``dt``, rates 5, 20 and 100 Hz, one seed, three
        arena starts.

    Returns
    -------
    list of dict
        Latency (maze, 32 x 32 grid), agreement, and sampled data on the maze and the arena.
    """
    ex = maze()
    mdep = deploy(ex.free_space, ex.goal)
    gdep, gstarts = grid_map(32)
    n = 300 if quick else 2000
    out = [bench_latency(mdep, ex.starts[0], n=n, name="maze"), bench_latency(gdep, gstarts[0], n=n, name="grid 32x32")]
    out.append(bench_agreement((1e-2,) if quick else (1e-2, 2.5e-3)))
    rates = (5, 20, 100) if quick else RATES
    out.append(bench_sampled(mdep, ex.starts, rates=rates, seeds=1 if quick else 2, name="maze"))
    adep, astarts = _arena()
    out.append(bench_sampled(adep, astarts[:3] if quick else astarts, rates=rates, seeds=1, name="arena"))
    return out


def format_row(r: dict) -> str:
    """Return the printed text of one result of :func:`run_bench_controller` (lines joined).

    Parameters
    ----------
    r : dict
        One result: of :func:`bench_latency`, :func:`bench_agreement` or :func:`bench_sampled`
        (told apart by their keys).

    Returns
    -------
    str
    """
    if "median_us" in r:
        met = {True: "met", False: "NOT met", None: "n/a"}[r["met"]]
        return (f"{r['name']}: {r['cells']} cells, median {r['median_us']:.0f} us, p99 {r['p99_us']:.0f} us per call "
                f"(wall, load average {r['load_average']:.1f} on {r['cpus']} CPUs; CPU median {r['cpu_median_us']:.0f} us, "
                f"p99 {r['cpu_p99_us']:.0f} us); one point's field and Jacobian: floats "
                f"{r['point_field_median_us']:.0f} us, arrays {r['field_and_jacobian_median_us']:.0f} us; locate one "
                f"point: CellIndex {r['locate_index_median_us']:.1f} us vs STRtree {r['locate_strtree_median_us']:.0f} us "
                f"(10^5 points: {r['locate_batch_us_per_point']['index']:.2f} vs "
                f"{r['locate_batch_us_per_point']['strtree']:.2f} us each); target {r['target']}: {met}")
    if "hybrid_reached" in r:
        return "\n".join(f"{r['name']}: dt {x['dt']:g}: max path distance {x['max_path_distance']:.2e}, max "
                         f"arrival difference {x['max_arrival_difference']:.2e} s, same modes "
                         f"{x['same_modes']}/{r['starts']}" for x in r["rows"])
    lines = [f"{r['name']}: {x['rate_hz']:>3} Hz noise ({x['noise_q']:g}, {x['noise_v']:g}): success "
             f"{x['success_rate']:.0%} ({x['runs']} runs), worst outside free space "
             f"{x['worst_outside_free_space']:.2e}, outside cell {x['worst_outside_cell']:.2e}, "
             f"left_domain {x['left_domain_events']}" for x in r["rows"]]
    return "\n".join([*lines, f"{r['name']}: lowest rate with every run succeeding: {r['min_ok_rate']}"])


def main(argv=None) -> int:
    """``python -m verify.bench.controller``: print the results; ``--out`` writes JSON, ``--figure`` the curve.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (``--quick``, ``--out DIR``, ``--figure PNG``); ``None``:
        ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit status, 0.
    """
    p = argparse.ArgumentParser(prog="python -m verify.bench.controller")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=None, help="write bench_controller.json into this folder")
    p.add_argument("--figure", type=Path, default=None, help="write the sampled-data curve (PNG)")
    args = p.parse_args(argv)
    results = run_bench_controller(quick=args.quick)
    for r in results:
        print(format_row(r))
    if args.out is not None:
        from reports.io import atomic_write_text

        atomic_write_text(args.out / "bench_controller.json", json.dumps(results, indent=1, sort_keys=True) + "\n")
    if args.figure is not None:
        from reports.sampled import plot_sampled

        plot_sampled([r for r in results if "min_ok_rate" in r], path=args.figure)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
