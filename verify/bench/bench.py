r"""``potnav bench``: speed measured as ratios against baselines run alongside.

Three benchmarks (issue targets in brackets):

1. field ``X`` and Jacobian ``DX`` at ``10^6`` points of one cell, vectorized,
   against a pointwise Python loop [under 1 s];
2. batched simulation of ``10^4`` trajectories against
   ``scipy.integrate.solve_ivp`` (RK45, same tolerances, terminal face events)
   per trajectory, with the agreement of the arrival times reported [>= 50x];
3. decomposition (CDT + Hertel-Mehlhorn) of a ``10^4``-vertex free space with
   holes, against the bare constrained Delaunay triangulation [under 2 s];
4. growth: decomposition plus the deployment-time checks
   (:func:`potnav.deployment.connect_cells`, centroids, Dijkstra order) at
   ``10^3, 10^4, 10^5, 2 10^5`` vertices, CPU seconds (``time.process_time``) against
   the bare triangulation at each size, and the growth exponent fitted by least squares
   on log-log [2 10^5 vertices under 60 s; exponent near 1].

The baselines of 1 and 2 are timed on a sample and scaled to the full size
(stated in the output).

Notation
--------
=========  ==========================================
``M``      number of trajectories
``n``      number of field evaluation points
=========  ==========================================
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import shapely
from scipy.integrate import solve_ivp

from potnav.decomposition import decompose
from potnav.deployment import connect_cells, deploy, order_toward
from potnav.examples import maze
from potnav.geometry import FreeSpace
from potnav.polygon import face_frame
from potnav.simulation import simulate
from reports.io import atomic_write_text

__all__ = ["run_bench", "bench_field", "bench_simulation", "bench_decomposition", "bench_growth",
           "growth_exponent", "holey_free_space", "solve_ivp_trajectory"]


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def bench_field(n: int = 1_000_000, n_loop: int = 2000, *, seed: int = 0) -> dict:
    """Vectorized ``field_and_jacobian`` at ``n`` points vs a per-point loop.

    Parameters
    ----------
    n : int
        Points of the vectorized call.
    n_loop : int
        Points of the per-point loop (the baseline).
    seed : int, keyword-only
        Seed of the points.
    """
    dep = deploy(maze().free_space, maze().goal)
    i = max(range(len(dep.cells)), key=lambda k: (len(dep.cells[k].vertices), -k) if k != dep.goal_cell else (-1, 0))
    cell = dep.cells[i]
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(len(cell.vertices)), size=n)
    q = w @ cell.vertices
    t_vec = _best(lambda: cell.field_and_jacobian(q, kind="gradient"))
    qs = q[:n_loop]

    def loop():
        for p in qs:
            cell.field_and_jacobian(p, kind="gradient")

    t_loop = _best(loop, repeat=1) * (n / n_loop)
    return {"name": "field X+DX", "points": n, "cell_vertices": len(cell.vertices), "seconds": t_vec,
            "baseline_seconds_scaled": t_loop, "baseline": f"Python loop over {n_loop} points, scaled",
            "ratio": t_loop / t_vec, "target": "under 1 s", "met": t_vec < 1.0}


def solve_ivp_trajectory(dep, q0, *, kind: str, rtol: float, atol: float, t_max: float,
                         max_switches: int = 10_000) -> tuple[str, float]:
    """One kinematic trajectory with ``solve_ivp`` and terminal face/goal events.

    Returns the status and the end time (the reference for the batched run).

    Parameters
    ----------
    dep : potnav.deployment.Deployment
        The deployment.
    q0 : array_like, shape (2,)
        Start position, map units.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant.
    rtol, atol : float, keyword-only
        Error tolerances of ``solve_ivp`` (RK45).
    t_max : float, keyword-only
        Time limit, seconds.
    max_switches : int, keyword-only
        Most cell switches before giving up.
    """
    q = np.asarray(q0, dtype=float)
    c = int(dep.locate(q))
    t = 0.0
    goal, r = np.asarray(dep.goal), dep.goal_radius
    extent = float(np.ptp(np.concatenate([cc.vertices for cc in dep.cells]), axis=0).max())
    etol = 1e-10 * extent
    for _ in range(max_switches):
        cell = dep.cells[c]
        n, o, _, _ = face_frame(cell.vertices)

        def f(_t, y, cell=cell):
            return cell.field(y, kind=kind)

        events = []
        for k in range(len(o)):
            def ev(_t, y, k=k, n=n, o=o):
                return n[k] @ y - o[k] + etol
            ev.terminal, ev.direction = True, -1
            events.append(ev)
        if c == dep.goal_cell:
            def evg(_t, y):
                return np.hypot(*(y - goal)) - r
            evg.terminal, evg.direction = True, -1
            events.append(evg)
        sol = solve_ivp(f, (t, t_max), q, method="RK45", rtol=rtol, atol=atol, events=events)
        t, q = float(sol.t[-1]), sol.y[:, -1]
        if sol.status == 0:
            return "timed_out", t
        if c == dep.goal_cell and len(sol.t_events[-1]):
            return "reached_goal", t
        k = int(np.argmin(n @ q - o))
        j = int(dep.neighbor[c][k])
        if j < 0:
            return "left_free_space", t
        c = j
    return "timed_out", t


def bench_simulation(M: int = 10_000, n_ref: int = 20, *, rtol: float = 1e-6, atol: float = 1e-9,
                     seed: int = 0) -> dict:
    """Batched kinematic simulation of ``M`` trajectories vs per-trajectory ``solve_ivp``.

    Parameters
    ----------
    M : int
        Trajectories of the batched run.
    n_ref : int
        Trajectories run one by one with ``solve_ivp`` (the baseline).
    rtol, atol : float, keyword-only
        Error tolerances of both integrators.
    seed : int, keyword-only
        Seed of the starts.
    """
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    rng = np.random.default_rng(seed)
    starts = []
    per = int(np.ceil(M / len(dep.cells)))
    for c in dep.cells:
        starts.append(rng.dirichlet(np.ones(len(c.vertices)), size=per) @ c.vertices)
    starts = np.concatenate(starts)[:M]
    t_max = 200.0
    t0 = time.process_time()
    res = simulate(dep, starts, kind="unit", rtol=rtol, atol=atol, t_max=t_max, record=False)
    t_batch = time.process_time() - t0
    ref_idx = rng.choice(M, size=min(n_ref, M), replace=False)
    t0 = time.process_time()
    ref = [solve_ivp_trajectory(dep, starts[k], kind="unit", rtol=rtol, atol=atol, t_max=t_max) for k in ref_idx]
    t_ref = (time.process_time() - t0) * (M / len(ref_idx))
    # accuracy: both against a tight-tolerance reference (not timed)
    exact = [solve_ivp_trajectory(dep, starts[k], kind="unit", rtol=1e-11, atol=1e-13, t_max=t_max)[1]
             for k in ref_idx]
    agree = [s == res.status[k] for (s, _), k in zip(ref, ref_idx)]
    dt = [abs(tt - res.time[k]) / max(tt, 1e-12) for (_, tt), k in zip(ref, ref_idx)]
    err_batch = max(abs(res.time[k] - te) / te for k, te in zip(ref_idx, exact))
    err_ivp = max(abs(tt - te) / te for (_, tt), te in zip(ref, exact))
    return {"name": "batched simulation", "trajectories": M, "seconds": t_batch,
            "baseline_seconds_scaled": t_ref,
            "baseline": f"solve_ivp RK45 per trajectory on {len(ref_idx)} trajectories, scaled",
            "ratio": t_ref / t_batch, "status_agreement": float(np.mean(agree)),
            "max_rel_arrival_time_difference": float(np.max(dt)), "counts": res.counts(),
            "max_rel_error_batched": float(err_batch), "max_rel_error_solve_ivp": float(err_ivp),
            "target": ">= 50x", "met": t_ref / t_batch >= 50}


def holey_free_space(n_vertices: int = 10_000, *, n_holes: int = 48, seed: int = 0) -> FreeSpace:
    """Return a wiggly star-shaped outer boundary with a grid of polygonal holes, ``n_vertices`` in all.

    Parameters
    ----------
    n_vertices : int
        Vertices in all (outer boundary and holes).
    n_holes : int, keyword-only
        Number of holes, 12 vertices each.
    seed : int, keyword-only
        Seed of the boundary's wiggle.
    """
    rng = np.random.default_rng(seed)
    per_hole = 12
    n_outer = n_vertices - n_holes * per_hole
    ang = np.linspace(0, 2 * np.pi, n_outer, endpoint=False)
    rad = 100 * (1 + 0.03 * np.sin(7 * ang) + 0.01 * rng.standard_normal(n_outer).clip(-2, 2))
    shell = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
    holes = []
    side = int(np.ceil(np.sqrt(n_holes)))
    xs = np.linspace(-55, 55, side)
    a = np.linspace(0, 2 * np.pi, per_hole, endpoint=False)
    for k in range(n_holes):
        cx, cy = xs[k % side], xs[k // side]
        r = 4 * (1 + 0.2 * rng.random(per_hole))
        holes.append(np.c_[cx + r * np.cos(a), cy + r * np.sin(a)][::-1])
    return FreeSpace.from_vertices(shell, holes=holes)


def bench_decomposition(n_vertices: int = 10_000) -> dict:
    """CDT + Hertel-Mehlhorn on ``n_vertices`` vertices with holes vs the bare CDT.

    Parameters
    ----------
    n_vertices : int
        Vertices of the free space (:func:`holey_free_space`).
    """
    fs = holey_free_space(n_vertices)
    t_hm = _best(lambda: decompose(fs.geometry, method="hm"), repeat=2)
    t_cdt = _best(lambda: shapely.constrained_delaunay_triangles(fs.geometry), repeat=2)
    cells = decompose(fs.geometry, method="hm")
    return {"name": "decomposition", "vertices": n_vertices, "holes": len(fs.geometry.interiors),
            "cells": len(cells), "seconds": t_hm, "baseline_seconds_scaled": t_cdt,
            "baseline": "shapely constrained_delaunay_triangles alone (ratio = our time / baseline)",
            "ratio": t_hm / t_cdt,
            "target": "under 2 s", "met": t_hm < 2.0}


def growth_exponent(sizes, seconds) -> float:
    """Least-squares slope of ``log(seconds)`` against ``log(sizes)``.

    Parameters
    ----------
    sizes : sequence of float
        Problem sizes.
    seconds : sequence of float
        CPU seconds per size.

    Examples
    --------
    >>> round(growth_exponent([1e3, 1e4, 1e5], [0.01, 0.1, 1.0]), 6)
    1.0
    """
    return float(np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(seconds, float)), 1)[0])


def _decompose_and_check(fs: FreeSpace) -> int:
    """Decomposition and the deployment-time checks of :func:`deploy` (no cell is built)."""
    raw = decompose(fs.geometry, method="hm")
    polys, neighbor, _ = connect_cells(fs, raw, split=False)
    owner = np.repeat(np.arange(len(polys)), [len(p) for p in polys])
    rings = shapely.linearrings(np.concatenate(polys), indices=owner)
    centroids = shapely.get_coordinates(shapely.centroid(shapely.polygons(rings)))
    mids = [0.5 * (p + np.roll(p, -1, axis=0)) for p in polys]
    order_toward(0, neighbor, centroids, mids)
    return len(polys)


def _cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def bench_growth(sizes=(1_000, 10_000, 100_000, 200_000)) -> dict:
    """CPU seconds of decomposition + deployment checks per size, and the fitted growth exponent.

    Parameters
    ----------
    sizes : sequence of int
        Vertex counts of the free spaces timed.
    """
    rows = []
    for n in sizes:
        fs = holey_free_space(n)
        cells = _decompose_and_check(fs)
        seconds = _cpu(lambda: _decompose_and_check(fs))
        base = _cpu(lambda: shapely.constrained_delaunay_triangles(fs.geometry))
        rows.append({"vertices": n, "cells": cells, "seconds": seconds, "cdt_seconds": base})
    ours = growth_exponent(sizes, [r["seconds"] for r in rows])
    cdt = growth_exponent(sizes, [r["cdt_seconds"] for r in rows])
    last = rows[-1]
    return {"name": "decomposition + checks growth", "sizes": rows, "seconds": last["seconds"],
            "baseline_seconds_scaled": last["cdt_seconds"],
            "baseline": f"bare CDT at {last['vertices']} vertices, CPU s (ratio = our time / baseline)",
            "ratio": last["seconds"] / last["cdt_seconds"], "exponent": ours, "cdt_exponent": cdt,
            "target": f"{last['vertices']} vertices under 60 s, exponent below 1.3",
            "met": last["seconds"] < 60.0 and ours < 1.3}


SUITES = ("core", "maps", "scale", "controller", "savable", "gain")


def _suite_results(suite: str, quick: bool) -> list[dict]:
    """Return the result rows of one suite (imported on use: each suite has its own cost)."""
    if suite == "core":
        if quick:
            return [bench_field(20_000, 200), bench_simulation(200, 4), bench_decomposition(2_000),
                    bench_growth((1_000, 3_000, 10_000))]
        return [bench_field(), bench_simulation(), bench_decomposition(), bench_growth()]
    if suite == "maps":
        from verify.bench.maps import map_rows
        return map_rows(quick=quick)
    if suite == "scale":
        from verify.bench.scale import QUICK_SIZES, SIZES, bench_certify_scale, bench_scale
        sizes = QUICK_SIZES if quick else SIZES
        return [bench_scale(sizes), bench_certify_scale(sizes)]
    if suite == "savable":
        from verify.bench.savable_bench import solver_rows
        return solver_rows(quick=quick)
    if suite == "gain":
        from verify.bench.gain_bench import gain_rows
        return gain_rows(quick=quick)
    from verify.bench.controller import run_bench_controller
    return run_bench_controller(quick=quick)


def _verdict(r: dict, quick: bool) -> str:
    if r.get("met") is None:
        return "n/a"
    if quick:
        return "not judged (--quick: reduced sizes)"
    return "met" if r["met"] else "NOT met"


def _line(r: dict, quick: bool) -> str:
    """One printed line of a result row."""
    if "median_us" in r or "rows" in r:
        from verify.bench.controller import format_row
        return format_row(r)
    extra = ""
    if "max_rel_arrival_time_difference" in r:
        extra = (f"; status agreement {r['status_agreement']:.0%}; arrival-time error vs a 1e-11 "
                 f"reference: batched {r['max_rel_error_batched']:.1e}, solve_ivp "
                 f"{r['max_rel_error_solve_ivp']:.1e}")
    if "exponent" in r:
        per = ", ".join(f"{x['vertices']}: {x['seconds']:.2f} s (CDT {x['cdt_seconds']:.2f} s)" for x in r["sizes"])
        extra = (f"; CPU s per size {per}; fitted growth exponent {r['exponent']:.2f} "
                 f"(bare CDT {r['cdt_exponent']:.2f})")
    if "boxes_median" in r:
        extra = (f"; max {r['cpu_max_s']:.2f} s per cell; boxes median {r['boxes_median']:.0f}, max {r['boxes_max']}; "
                 f"{r['proven']}/{r['cells']} cells proven; one-box bounds the same floats: {r['same_floats']}")
    if "exponents" in r:
        extra = "; exponents " + ", ".join(f"{k} {v:.2f}" for k, v in r["exponents"].items())
    if "baseline_seconds_scaled" in r:
        base = f"; baseline {r['baseline_seconds_scaled']:.3f} s ({r['baseline']}); ratio {r['ratio']:.1f}"
    elif "baseline_seconds" in r:
        base = f"; baseline {r['baseline_seconds']:.3f} s ({r['baseline']}); ratio {r['ratio']:.1f}"
    else:
        base = ""
    return f"{r['name']}: {r['seconds']:.3f} s{base}; target {r['target']}: {_verdict(r, quick)}{extra}"


def run_bench(*, quick: bool = False, out: Path | None = None, shown: Path | None = None,
              suites=SUITES) -> int:
    """Run the benchmark suites, print one line per result, optionally write ``bench.json`` into ``out``.

    Parameters
    ----------
    quick : bool, keyword-only
        Reduced sizes; targets are then not judged.
    out, shown : Path, optional, keyword-only
        Folder for ``bench.json`` and the folder named in the printed line (default ``out``).
    suites : sequence of str, keyword-only
        Among :data:`SUITES`: ``core`` (field, simulation, decomposition, growth), ``maps``
        (occupancy tracing, a SLAM map certified), ``scale`` (generated maps, per-phase growth),
        ``controller`` (latency, loop agreement, sampled data), ``savable`` (SOS solvers timed
        against Clarabel on certify's programs), ``gain`` (the sound K_min search per arena
        cell, against bounding its boxes one per call).

    Returns
    -------
    int
        0, or 1 when a full run misses a target.
    """
    results = []
    for suite in suites:
        rows = _suite_results(suite, quick)
        for r in rows:
            print(_line(r, quick), flush=True)
        results.extend(rows)
    if out is not None:
        atomic_write_text(Path(out) / "bench.json", json.dumps(results, indent=1, sort_keys=True, default=float) + "\n")
        print(f"wrote {Path(out if shown is None else shown) / 'bench.json'}")
    return 1 if not quick and any(r.get("met") is False for r in results) else 0
