r"""Benchmarks of occupancy-grid maps (issue 15 targets), rows in the form of :mod:`verify.bench`.

1. :func:`bench_trace`: an ``n x n`` SLAM-style grid (:func:`potnav.synthmaps.slam_image`)
   traced to its exact free space (:func:`potnav.tracing.trace_free`), CPU seconds
   (``time.process_time``) [4000 x 4000 under 30 s]; baseline: the union of the
   free pixels' row runs as boxes (``shapely.union_all``), the shapely-only way, on an
   ``n_base x n_base`` crop, against the tracer on the same crop.
2. :func:`bench_slam_certify`: a 400 x 400 SLAM-style map (map_server YAML + PGM, 0.05 m
   pixels) read, traced, eroded for a robot radius, deployed and certified with the plain
   checks (:func:`verify.certify.certify`, no output folder: no report, figures or SpaceEx
   export) [under 60 s on 2 cores]; wall seconds, and CPU seconds of this process and its
   worker processes.

Notation
--------
=========  ==============================================
n          grid side, pixels
R          robot radius, metres
=========  ==============================================
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

from potnav.occupancy import OccupancyGrid
from potnav.synthmaps import FREE_VALUE, map_yaml_text, pgm_bytes, slam_image
from potnav.tracing import trace_free

__all__ = ["bench_slam_certify", "bench_trace", "map_rows", "row_run_union"]


def _cpu_all() -> float:
    """CPU seconds of this process and its waited-for children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def row_run_union(free: np.ndarray):
    r"""Baseline: the free pixels' horizontal runs as boxes, united by ``shapely.union_all``.

    Parameters
    ----------
    free : (H, W) bool array

    Returns
    -------
    shapely geometry
        The same point set as :func:`potnav.tracing.trace_free` (grid frame).

    Examples
    --------
    >>> F = np.array([[True, True, False], [False, True, True]])
    >>> bool(row_run_union(F).equals(trace_free(F)))
    True
    """
    H = free.shape[0]
    padded = np.pad(free, ((0, 0), (1, 1))).astype(np.int8)
    step = np.diff(padded, axis=1)
    r0, c0 = np.nonzero(step == 1)
    r1, c1 = np.nonzero(step == -1)  # row-major order pairs each run's start and end
    assert np.array_equal(r0, r1)
    return shapely.union_all(shapely.box(c0, H - r0 - 1, c1, H - r0))


def bench_trace(n: int = 4000, n_base: int = 1000, *, seed: int = 0) -> dict:
    """Trace an ``n x n`` SLAM-style grid; baseline: the row-run union on an ``n_base`` crop.

    Parameters
    ----------
    n : int
        Grid size, pixels per side.
    n_base : int
        Side of the crop the baseline runs on.
    seed : int, keyword-only
        Seed of the map.
    """
    free = slam_image(n, seed=seed) == FREE_VALUE
    t0 = time.process_time()
    g = trace_free(free)
    seconds = time.process_time() - t0
    crop = free[:n_base, :n_base]
    t0 = time.process_time()
    ours = trace_free(crop)
    t_ours = time.process_time() - t0
    t0 = time.process_time()
    base = row_run_union(crop)
    t_base = time.process_time() - t0
    same = bool(shapely.symmetric_difference(ours, base).area == 0)
    return {"name": "occupancy tracing", "pixels": f"{n} x {n}", "free_pixels": int(free.sum()),
            "vertices": int(shapely.get_num_coordinates(g)), "holes": int(sum(len(p.interiors) for p in
                                                                             shapely.get_parts(g))),
            "valid": bool(g.is_valid), "exact": bool(g.area == free.sum()), "seconds": seconds,
            "crop": f"{n_base} x {n_base}", "crop_seconds": t_ours, "baseline_seconds": t_base,
            "baseline": "shapely.union_all of the free row runs as boxes, same crop",
            "baseline_same_set": same, "ratio": t_base / max(t_ours, 1e-9),
            "target": "4000 x 4000 under 30 s (CPU)", "met": seconds < 30.0}


def bench_slam_certify(n: int = 400, *, robot_radius: float = 0.2, simplify: float | None = None,
                       seed: int = 0, jobs: int | None = 2) -> dict:
    """Read, trace, erode, deploy and certify (plain checks) an ``n x n`` SLAM-style map.

    Parameters
    ----------
    n : int
        Map size, pixels per side (20 map units across).
    robot_radius : float, keyword-only
        Disk robot radius, map units.
    simplify : float or None, keyword-only
        Simplification tolerance, map units (``None``: none).
    seed : int, keyword-only
        Seed of the map.
    jobs : int or None, keyword-only
        Worker processes of :func:`verify.certify.certify`.
    """
    from verify.certify import certify

    img = slam_image(n, seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        yaml = Path(tmp) / "map.yaml"
        (Path(tmp) / "map.pgm").write_bytes(pgm_bytes(img))
        yaml.write_text(map_yaml_text("map.pgm", resolution=20.0 / n))
        grid = OccupancyGrid(np.where(img == FREE_VALUE, 0, 100), resolution=20.0 / n, origin=(-10.0, -10.0, 0.0))
        room = max(shapely.get_parts(grid.free_space()), key=lambda p: p.area)
        goal = shapely.get_coordinates(room.buffer(-robot_radius - 20.0 / n).point_on_surface())[0]
        wall, cpu = time.perf_counter(), _cpu_all()
        doc = certify(yaml, goal=goal, jobs=jobs, map_options={"robot_radius": robot_radius, "simplify": simplify})
        wall, cpu = time.perf_counter() - wall, _cpu_all() - cpu
    return {"name": "SLAM map traced, deployed, certified", "pixels": f"{n} x {n}", "robot_radius": robot_radius,
            "simplify": simplify, "cells": len(doc["cells"]), "holds": bool(doc["summary"]["holds"]),
            "jobs": jobs, "seconds": wall, "cpu_seconds": cpu,
            "target": "400 x 400 certified (every check holds) under 60 s on 2 cores (wall)",
            "met": wall < 60.0 and bool(doc["summary"]["holds"])}


def map_rows(*, quick: bool = False) -> list[dict]:
    """Return the rows of both benchmarks (``quick``: 1000 x 1000 tracing, a 200 x 200 map), for ``potnav bench``.

    Parameters
    ----------
    quick : bool, keyword-only
        Smaller sizes (for ``potnav bench --quick``).
    """
    if quick:
        return [bench_trace(1000, 400), bench_slam_certify(200)]
    return [bench_trace(), bench_slam_certify(), bench_slam_certify(simplify=0.1)]
