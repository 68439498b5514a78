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
(``--quick``: sizes 300, 1000, 3000; ``--certify``: the whole ``certify`` of those mazes,
:func:`bench_certify_scale`: CPU seconds per phase, memory, folder size (subfolders included),
``--jobs 2``; ``--cluster``: also through a dask LocalCluster of two workers).

Notation
--------
=========  ==========================================================
``N``      cells asked of the generated map
``cells``  cells the deployment has
=========  ==========================================================
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

from potnav.decomposition import decompose
from potnav.deployment import deploy
from potnav.examples import corridor, grid_maze

__all__ = ["QUICK_SIZES", "SIZES", "bench_certify_scale", "bench_scale", "certify_rows", "certify_run", "fit_exponent",
           "scale_rows"]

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


#: Targets of the certify benchmark (issue 16): CPU seconds and peak memory of the largest map,
#: and the per-cell phase's two-job rate over the one-job rate.
CERTIFY_MAX_CPU = 60.0
CERTIFY_MAX_MB = 1024.0
MIN_JOBS_SPEEDUP = 1.7


def _cpu_all() -> float:
    """CPU seconds of this process and its waited-for children (the pool's workers once joined)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def certify_run(n: int, *, seed: int = 0, jobs: int = 1, figures: bool = True, cluster: bool = False) -> dict:
    """Certify (plain checks) a :func:`~potnav.examples.grid_maze` of about ``n`` cells into a folder, CPU s per phase.

    The phases are those of :func:`verify.certify.certify` (its ``phase`` callback), then
    ``figures and reports`` (:func:`reports.certificate.render_all`, as ``potnav certify``
    writes them).  ``cluster``: the cells through a ``dask.distributed`` ``LocalCluster`` of
    ``jobs`` worker processes.  Run it in a fresh process for its memory peak (:func:`certify_rows`).

    Parameters
    ----------
    n : int
        Cells asked of the maze.
    seed : int, keyword-only
        The maze's seed.
    jobs : int, keyword-only
        Worker processes (1: this process).
    figures : bool, keyword-only
        Draw the figures.
    cluster : bool, keyword-only
        Through a ``dask.distributed`` LocalCluster of ``jobs`` workers.
    """
    from reports.certificate import render_all
    from reports.io import atomic_write_text
    from verify.certify import certify

    ex = grid_maze(n, seed=seed)
    marks = []

    def phase(name, total=1):
        marks.append((name, _cpu_all(), time.process_time(), time.perf_counter()))

    with tempfile.TemporaryDirectory() as tmp:
        src = atomic_write_text(Path(tmp) / "maze.wkt", shapely.to_wkt(ex.free_space.geometry) + "\n")
        out = Path(tmp) / "out"
        out.mkdir()
        with _cell_executor(cluster, jobs) as executor:
            t0, w0 = _cpu_all(), time.perf_counter()
            doc = certify(src, goal=ex.goal, out=out, jobs=jobs, executor=executor, figures=figures, phase=phase)
            phase("figures and reports")
            render_all(doc, out, figures=figures, artefacts="all")
            phase("end")
        files = {f.relative_to(out).as_posix(): f.stat().st_size for f in sorted(out.rglob("*")) if f.is_file()}
        size = sum(files.values())  # the figures' tiles (figures/tiles/) included
    seconds, own, wall = {}, {}, {}
    for (name, c, p, w), (_, c1, p1, w1) in zip(marks, marks[1:]):
        seconds[name] = seconds.get(name, 0.0) + c1 - c
        own[name] = own.get(name, 0.0) + p1 - p
        wall[name] = wall.get(name, 0.0) + w1 - w
    return {"N": int(n), "cells": len(doc["cells"]), "jobs": jobs, "cluster": cluster, "holds": doc["summary"]["holds"],
            "cpu_s": marks[-1][1] - t0, "wall_s": marks[-1][3] - w0, "phases_cpu_s": seconds, "phases_wall_s": wall,
            "cells_parent_cpu_s": own.get("cells", 0.0),
            "max_rss_mb": _max_rss_mb(), "folder_mb": size / 2**20, "files": files,
            "sha256": hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest(),
            "loadavg": os.getloadavg()[0]}


@contextlib.contextmanager
def _cell_executor(cluster: bool, jobs: int):
    """``None`` (certify's own pool), or a ``dask.distributed`` LocalCluster's executor with ``jobs`` workers."""
    if not cluster:
        yield None
        return
    from dask.distributed import Client, LocalCluster
    # the dashboard on a free port (None still binds 8787, which another run may hold)
    with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=":0") as lc, \
            Client(lc) as client:
        yield client.get_executor()


def _max_rss_mb() -> float:
    """Peak resident memory of this process and of its largest waited-for child, MiB."""
    import resource

    return max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024


def certify_rows(sizes=SIZES, *, seed: int = 0, jobs: int = 1, figures: bool = True, cluster: bool = False) -> list[dict]:
    """Return :func:`certify_run` for each size, each in a fresh Python process (its own memory peak).

    Parameters
    ----------
    sizes : sequence of int
    seed, jobs, figures, cluster : keyword-only
        As :func:`certify_run`.
    """
    rows = []
    for n in sizes:
        code = (f"import json; from verify.bench.scale import certify_run; "
                f"print(json.dumps(certify_run({int(n)}, seed={int(seed)}, jobs={int(jobs)}, figures={bool(figures)}, "
                f"cluster={bool(cluster)})))")
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return rows


def bench_certify_scale(sizes=SIZES, *, seed: int = 0, cluster: bool = False) -> dict:
    """Certify mazes of ``sizes`` cells (one job, figures on): CPU s, memory, folder size, exponent per phase.

    The largest size is also certified with two jobs: the per-cell phase's rate (CPU-time based:
    the one-job phase's CPU seconds over the two-job phase's own plus half its workers', i.e. the
    time two equally loaded cores need) is compared with the one-job rate.

    Parameters
    ----------
    sizes : sequence of int
        Cells asked of the mazes.
    seed : int, keyword-only
        The mazes' seed.
    cluster : bool, keyword-only
        Also certify the largest size through a ``dask.distributed`` LocalCluster of two workers
        (``dask``: its CPU and wall seconds, and whether its certificate is the process pool's).
    """
    rows = certify_rows(sizes, seed=seed)
    ns = [r["cells"] for r in rows]
    names = list(rows[-1]["phases_cpu_s"])
    exponents = {p: fit_exponent(ns, [r["phases_cpu_s"].get(p, 0.0) for r in rows]) for p in names}
    exponents["total"] = fit_exponent(ns, [r["cpu_s"] for r in rows])
    last = rows[-1]
    two = certify_rows([sizes[-1]], seed=seed, jobs=2)[0]
    speedup = _jobs_speedup(last, two)
    dask = certify_rows([sizes[-1]], seed=seed, jobs=2, cluster=True)[0] if cluster else None
    met = (last["cpu_s"] <= CERTIFY_MAX_CPU and last["max_rss_mb"] <= CERTIFY_MAX_MB
           and max(exponents.values()) <= MAX_EXPONENT and speedup >= MIN_JOBS_SPEEDUP and last["holds"])
    return {"name": "generated maze certified (plain checks, figures on)", "sizes": rows, "jobs2": two,
            "seconds": last["cpu_s"], "cells": last["cells"], "exponents": exponents, "max_rss_mb": last["max_rss_mb"],
            "folder_mb": last["folder_mb"], "jobs2_speedup": speedup, "same_bytes_jobs2": two["sha256"] == last["sha256"],
            **({"dask": dask, "same_bytes_dask": dask["sha256"] == two["sha256"]} if dask else {}),
            "clock": "CPU s (os.times of the process and its joined workers)",
            "target": f"{sizes[-1]} cells in <= {CERTIFY_MAX_CPU:g} CPU s and <= {CERTIFY_MAX_MB:g} MiB, every phase "
                      f"exponent <= {MAX_EXPONENT}, --jobs 2 >= {MIN_JOBS_SPEEDUP}x on the per-cell phase",
            "met": bool(met)}


def _jobs_speedup(one: dict, two: dict) -> float:
    """Per-cell phase: one job's CPU s over two jobs' (the parent's share plus half the workers', balanced chunks)."""
    t1 = one["phases_cpu_s"]["cells"]
    t2 = two["phases_cpu_s"]["cells"]
    parent = two.get("cells_parent_cpu_s", 0.0)
    return t1 / max(parent + (t2 - parent) / 2, 1e-9)


def main(argv=None) -> int:
    """Print the benchmark as JSON (``--quick``: small sizes; ``--certify``: :func:`bench_certify_scale`); exit 1 when not met."""
    argv = sys.argv[1:] if argv is None else argv
    if "-h" in argv or "--help" in argv:
        print("usage: python -m verify.bench.scale [--quick] [--certify [--cluster]]\n\n" + __doc__.split("\n\n")[0])
        return 0
    sizes = QUICK_SIZES if "--quick" in argv else SIZES
    out = bench_certify_scale(sizes, cluster="--cluster" in argv) if "--certify" in argv else bench_scale(sizes)
    print(json.dumps(out, indent=2, default=float))
    return 0 if out["met"] else 1


if __name__ == "__main__":
    sys.exit(main())
