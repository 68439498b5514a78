r"""MovingAI scenario batches: read a ``.scen`` file, run every pair, compare with the optimal length.

The format (Sturtevant, *Benchmarks for Grid-Based Pathfinding*, 2012): a first line
``version 1`` (``version 1.0`` is accepted), then one problem a line, nine tab-separated
fields: bucket, map file, map width, map height, start x, start y, goal x, goal y, optimal
length.  Coordinates are integer grid cells, column ``x`` (``0 .. width-1``) and row ``y``
(``0 .. height-1``) with **row 0 at the top**: the MovingAI ``y`` axis grows downwards.  The
optimal length is that of the shortest 8-connected (octile) grid path; potnav's paths are
any-angle, so a ratio below 1 is possible.

Frames (how a grid cell maps to the map's coordinates, unit cell size):

============  ===============================================  ==================================
``frame``     point of cell ``(x, y)``                          for maps
============  ===============================================  ==================================
``"grid"``    :math:`(x + \tfrac12,\ y + \tfrac12)`             in MovingAI's own axes (``y`` down):
                                                               polyanya meshes (``arena.mesh``)
``"y-up"``    :math:`(x + \tfrac12,\ H - y - \tfrac12)`         whose ``y`` axis points up with the
                                                               grid's top row at ``y = H`` (height)
============  ===============================================  ==================================

A cell's corner is ``(x, y)``, so its centre is the ``+ 1/2``.

Notation
--------
==========  ============================================================
``M``       number of problems
``H``       map height (cells)
``L``       path length of a run (sum of the recorded chords, a lower estimate of the arc)
``L*``      the file's optimal length; ``ratio = L / L*``
==========  ============================================================
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

from potnav.arrays import readonly
from potnav.errors import DeploymentError, FormatError, InputError

__all__ = ["FRAMES", "Scenarios", "ScenarioRun", "parse_scenarios", "read_scenarios", "run_scenarios"]

FRAMES = ("grid", "y-up")
#: Statuses of a problem beyond the simulators' own.
EXTRA_STATUSES = ("start_blocked", "goal_blocked", "deploy_failed")


@dataclass(frozen=True, eq=False)
class Scenarios:
    """The problems of a ``.scen`` file.

    Attributes
    ----------
    bucket : ndarray (M,) int
    map_name : tuple of str
    size : ndarray (M, 2) int
        Map width and height.
    start, goal : ndarray (M, 2) int
        Grid cells ``(x, y)`` (corners; MovingAI axes).
    optimal : ndarray (M,)
        Optimal (octile) lengths.
    source : str
    """

    bucket: np.ndarray
    map_name: tuple
    size: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    optimal: np.ndarray
    source: str

    def __len__(self) -> int:
        """Return the number of entries, ``len(self.optimal)``."""
        return len(self.optimal)

    def points(self, *, frame: str = "grid") -> tuple[np.ndarray, np.ndarray]:
        r"""Start and goal points in the map's frame (cell centres), each ``(M, 2)``.

        Parameters
        ----------
        frame : {"grid", "y-up"}, keyword-only, optional
            ``grid``: ``(x + 0.5, y + 0.5)``, MovingAI axes (y down); ``y-up``: ``(x + 0.5, height - y - 0.5)``
            (default ``"grid"``).

        Returns
        -------
        starts, goals : numpy.ndarray, shape (M, 2)
            The points.

        Examples
        --------
        >>> sc = parse_scenarios("version 1\n0\tm.map\t4\t3\t0\t0\t3\t2\t3.4")
        >>> [p.tolist() for p in sc.points()]
        [[[0.5, 0.5]], [[3.5, 2.5]]]
        >>> [p.tolist() for p in sc.points(frame="y-up")]
        [[[0.5, 2.5]], [[3.5, 0.5]]]
        """
        if frame not in FRAMES:
            raise InputError(f"frame must be one of {FRAMES}, got {frame!r}")
        out = []
        for p in (self.start, self.goal):
            c = p.astype(float) + 0.5
            if frame == "y-up":
                c[:, 1] = self.size[:, 1] - c[:, 1]
            out.append(c)
        return out[0], out[1]

    def head(self, n: int) -> Scenarios:
        """Return the first ``n`` problems.

        Parameters
        ----------
        n : int
            How many problems (all when there are fewer).

        Returns
        -------
        Scenarios
            The first ``n``, same source.
        """
        return Scenarios(self.bucket[:n], self.map_name[:n], self.size[:n], self.start[:n], self.goal[:n],
                         self.optimal[:n], self.source)


def _fields(line: str, where: str) -> tuple:
    f = line.split("\t") if "\t" in line else line.split()
    if len(f) != 9:
        raise FormatError(f"{where}: expected 9 tab-separated fields (bucket, map, width, height, start x, "
                          f"start y, goal x, goal y, optimal length), got {len(f)}")
    try:
        ints = [int(x) for x in (f[0], *f[2:8])]
        opt = float(f[8])
    except ValueError:
        raise FormatError(f"{where}: bucket, width, height and the coordinates must be integers and the "
                          f"optimal length a number") from None
    b, w, h, sx, sy, gx, gy = ints
    if w <= 0 or h <= 0:
        raise FormatError(f"{where}: map width and height must be positive, got {w} x {h}")
    for name, x, y in (("start", sx, sy), ("goal", gx, gy)):
        if not (0 <= x < w and 0 <= y < h):
            raise FormatError(f"{where}: {name} ({x}, {y}) lies outside the {w} x {h} map")
    if not (math.isfinite(opt) and opt >= 0):
        raise FormatError(f"{where}: the optimal length must be finite and nonnegative, got {f[8]}")
    return b, f[1], w, h, sx, sy, gx, gy, opt


def parse_scenarios(text: str, *, source: str = "<scen>") -> Scenarios:
    r"""Parse the text of a MovingAI ``.scen`` file (module notes); blank lines are skipped.

    Parameters
    ----------
    text : str
        The file's text.
    source : str, keyword-only, optional
        Its name, for the error messages (default ``"<scen>"``).

    Returns
    -------
    Scenarios
        The problems.

    Raises
    ------
    FormatError
        One line naming the source and line number: a missing ``version 1`` header, a line
        of other than 9 fields, a non-integer coordinate, a point outside the map, a
        negative optimal length, no problem at all.

    Examples
    --------
    >>> sc = parse_scenarios("version 1\n0\tmaps/a.map\t49\t49\t1\t11\t1\t12\t1")
    >>> len(sc), sc.start.tolist(), sc.optimal.tolist()
    (1, [[1, 11]], [1.0])
    >>> parse_scenarios("version 2\n")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: <scen>:1: expected the header 'version 1', got 'version 2'
    """
    lines = text.splitlines()
    head = lines[0].strip() if lines else ""
    if head.split() not in (["version", "1"], ["version", "1.0"]):
        raise FormatError(f"{source}:1: expected the header 'version 1', got {head[:40]!r}")
    rows = [_fields(line, f"{source}:{n}") for n, line in enumerate(lines[1:], start=2) if line.strip()]
    if not rows:
        raise FormatError(f"{source}: no scenario lines after the header")
    cols = list(zip(*rows))
    return Scenarios(
        bucket=readonly(np.array(cols[0], dtype=np.int64)),
        map_name=tuple(cols[1]),
        size=readonly(np.array([cols[2], cols[3]], dtype=np.int64).T),
        start=readonly(np.array([cols[4], cols[5]], dtype=np.int64).T),
        goal=readonly(np.array([cols[6], cols[7]], dtype=np.int64).T),
        optimal=readonly(np.array(cols[8], dtype=float)),
        source=source,
    )


def read_scenarios(path: str | os.PathLike[str]) -> Scenarios:
    """Read a MovingAI ``.scen`` file (:func:`parse_scenarios`); unreadable files raise ``FormatError``.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.scen`` file.

    Returns
    -------
    Scenarios
        The problems.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise FormatError(f"{p}: not a text file") from None
    return parse_scenarios(text, source=str(p))


@dataclass(frozen=True, eq=False)
class ScenarioRun:
    """Outcome of :func:`run_scenarios`, one row per problem.

    Attributes
    ----------
    start, goal : ndarray (M, 2)
        Points in the map's frame.
    optimal : ndarray (M,)
    bucket : ndarray (M,) int
    status : ndarray (M,) of str
        The simulator's status, or ``start_blocked`` / ``goal_blocked`` (not in the open free
        space), ``deploy_failed``.
    time : ndarray (M,)
        Arrival (end) time, ``nan`` where not simulated.
    length : ndarray (M,)
        Path length ``L``, ``nan`` where not simulated.
    ratio : ndarray (M,)
        ``L / L*`` of the runs that reached the goal (``nan`` otherwise or where ``L* = 0``).
    n_goals : int
        Deployments made (one per distinct goal).
    mode : str
        ``kinematic``, ``dynamic`` or ``hybrid``.
    """

    start: np.ndarray
    goal: np.ndarray
    optimal: np.ndarray
    bucket: np.ndarray
    status: np.ndarray
    time: np.ndarray
    length: np.ndarray
    ratio: np.ndarray
    n_goals: int
    mode: str

    def __len__(self) -> int:
        """Return the number of entries, ``len(self.status)``."""
        return len(self.status)

    def summary(self) -> dict:
        """Plain numbers: counts, success rate, arrival time and length ratio (median, worst)."""
        ok = self.status == "reached_goal"
        r = self.ratio[ok & np.isfinite(self.ratio)]
        t = self.time[ok]
        counts = {str(s): int(np.sum(self.status == s)) for s in sorted(set(self.status.tolist()))}
        return {
            "problems": len(self), "reached": int(ok.sum()), "success_rate": float(ok.mean()) if len(self) else 0.0,
            "goals": self.n_goals, "mode": self.mode, "counts": counts,
            "time_median": float(np.median(t)) if len(t) else None, "time_max": float(t.max()) if len(t) else None,
            "ratio_median": float(np.median(r)) if len(r) else None, "ratio_worst": float(r.max()) if len(r) else None,
        }


def _path_length(states) -> float:
    q = np.asarray(states)[:, :2]
    return float(np.sum(np.hypot(*np.diff(q, axis=0).T))) if len(q) > 1 else 0.0


def _simulate(dep, starts, *, K, kind, dynamic, U_max, V_max, t_max):
    from potnav import simulate, simulate_hybrid

    if U_max is not None:
        return simulate_hybrid(dep, starts, K=K, U_max=U_max, V_max=V_max, kind=kind, t_max=t_max)
    return simulate(dep, starts, dynamic=dynamic, K=K, kind=kind, t_max=t_max)


def run_scenarios(free_space, scenarios: Scenarios, *, frame: str = "grid", K: float = 20.0, kind: str = "unit",
                  dynamic: bool = False, U_max: float | None = None, V_max: float | None = None,
                  method: str = "auto", t_max: float | None = None, progress=None) -> ScenarioRun:
    """Run every problem: one deployment per distinct goal, all its starts in one batched simulation.

    Parameters
    ----------
    free_space : FreeSpace
    scenarios : Scenarios
    frame : {"grid", "y-up"}, keyword-only
        How grid cells map to the free space's coordinates (module notes).
    K, kind, dynamic : keyword-only
        As :func:`potnav.simulate.simulate` (kinematic unless ``dynamic``).
    U_max, V_max : float, optional, keyword-only
        Both: the hybrid automaton under the limits (:func:`potnav.hybrid.simulate_hybrid`).
    method : str, keyword-only
        Decomposition (:func:`potnav.deployment.deploy`).
    t_max : float, optional, keyword-only
    progress : callable, optional, keyword-only
        ``progress(done_goals, total_goals)`` after every goal.

    Returns
    -------
    ScenarioRun
    """
    from potnav import deploy

    if (U_max is None) != (V_max is None):
        raise InputError("give U_max and V_max together")
    starts, goals = scenarios.points(frame=frame)
    M = len(starts)
    status = np.full(M, "", dtype=object)
    time, length = np.full(M, np.nan), np.full(M, np.nan)
    geom = free_space.geometry
    inside_s = shapely.contains_xy(geom, starts[:, 0], starts[:, 1])
    inside_g = shapely.contains_xy(geom, goals[:, 0], goals[:, 1])
    status[~inside_s] = "start_blocked"
    status[~inside_g] = "goal_blocked"
    keys, inverse = np.unique(goals, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    for n, g in enumerate(keys):
        rows = np.flatnonzero((inverse == n) & (status == ""))
        if len(rows):
            try:
                dep = deploy(free_space, g, method=method)
            except DeploymentError:
                status[rows] = "deploy_failed"
            else:
                res = _simulate(dep, starts[rows], K=K, kind=kind, dynamic=dynamic, U_max=U_max, V_max=V_max,
                                t_max=t_max)
                status[rows] = res.status
                time[rows] = res.time
                length[rows] = [_path_length(s) for s in res.states]
        if progress is not None:
            progress(n + 1, len(keys))
    opt = np.asarray(scenarios.optimal, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where((status == "reached_goal") & (opt > 0), length / opt, np.nan)
    mode = "hybrid" if U_max is not None else ("dynamic" if dynamic else "kinematic")
    return ScenarioRun(readonly(starts), readonly(goals), readonly(opt), scenarios.bucket,
                       readonly(status.astype(str)), readonly(time), readonly(length), readonly(ratio),
                       len(keys), mode)
