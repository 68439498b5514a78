"""``potnav simulate MAP --scen FILE.scen``: a MovingAI scenario batch, its table and figure.

Runs :func:`potnav.scenario.run_scenarios` (one deployment per goal, each goal's starts batched),
prints a summary on stdout and, with ``--out``, writes ``scenarios.md``, ``scenarios.json`` and
``scenarios.png`` there (:mod:`reports.scenarios`).  Exit 0 when every problem reaches its goal,
1 otherwise.
"""

from __future__ import annotations

import json

import numpy as np

__all__ = ["add_arguments", "run"]


def add_arguments(s) -> None:
    """Add the ``--scen`` options of the ``simulate`` parser ``s``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        The ``simulate`` subcommand's parser.
    """
    s.add_argument("--scen", type=str, default=None, metavar="FILE.scen",
                   help="MovingAI scenario file: run every (start, goal) pair instead of --goal/--start (default: none)")
    s.add_argument("--scen-frame", choices=("grid", "y-up"), default="grid",
                   help="grid cell (x, y) -> map point: grid = (x+0.5, y+0.5), MovingAI axes, y down (polyanya "
                        "meshes); y-up = (x+0.5, height-y-0.5) (default: grid)")
    s.add_argument("--scen-first", type=int, default=None, metavar="N", help="only the first N problems (default: all)")


def _rows(run) -> list:
    return [(int(run.bucket[k]), tuple(run.start[k].tolist()), tuple(run.goal[k].tolist()), float(run.optimal[k]),
             str(run.status[k]), float(run.time[k]), float(run.length[k]), float(run.ratio[k]))
            for k in range(len(run))]


def _fmt(x) -> str:
    return "–" if x is None else f"{x:.4g}"


def run(args, out) -> int:
    """Run the batch of ``args.scen`` on ``args.map``; write the report into ``out`` (or not, when ``None``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``simulate`` command line (``map``, ``scen``, ``scen_frame``, ``scen_first``, ...).
    out : pathlib.Path or None
        The folder to write ``scenarios.md``, ``scenarios.json`` and ``scenarios.png`` into, or
        ``None`` to write nothing.

    Returns
    -------
    int
        0 when every problem reaches its goal, 1 otherwise.
    """
    from pathlib import Path

    from potnav.errors import InputError
    from potnav.geometry import FreeSpace
    from potnav.scenario import read_scenarios, run_scenarios
    from verify.progress import Progress, shown_for

    if args.start or args.goal is not None or args.velocity:
        raise InputError("--scen gives the starts and goals: drop --goal/--start/--velocity")
    if args.scen_first is not None and args.scen_first < 1:
        raise InputError(f"--scen-first must be at least 1, got {args.scen_first}")
    scen = read_scenarios(Path(args.scen))
    if args.scen_first is not None:
        scen = scen.head(args.scen_first)
    fs = FreeSpace.load(args.map, unknown=args.unknown, simplify=args.simplify, robot_radius=args.robot_radius)
    with Progress("scenario goals", total=1, delay=2.0, enabled=shown_for(args)) as bar:
        res = run_scenarios(fs, scen, frame=args.scen_frame, K=args.K, kind=args.kind, dynamic=args.dynamic,
                            U_max=args.U_max, V_max=args.V_max, method=args.method, t_max=args.t_max,
                            progress=bar.update)
    s = res.summary()
    counts = ", ".join(f"{k} {v}" for k, v in s["counts"].items())
    if getattr(args, "json", False):
        from verify.result import plain

        print(json.dumps(plain({"command": "simulate", "scen": str(args.scen), "summary": s}), indent=1,
                         sort_keys=True, allow_nan=False))
    else:
        print(f"{s['problems']} problems, {s['goals']} goals, {s['mode']}: reached {s['reached']}/{s['problems']} "
              f"({100 * s['success_rate']:.1f} %); {counts}")
        print(f"arrival time median {_fmt(s['time_median'])} s, max {_fmt(s['time_max'])} s; "
              f"path length / optimal: median {_fmt(s['ratio_median'])}, worst {_fmt(s['ratio_worst'])}")
    if out is not None:
        from reports.io import atomic_write_text
        from reports.scenarios import plot_scenarios, scenario_markdown

        rows = _rows(res)
        title = f"{Path(args.scen).name} on {Path(args.map).name}"
        atomic_write_text(out / "scenarios.md", scenario_markdown(s, rows, title=title))
        doc = {"map": str(args.map), "scen": str(args.scen), "frame": args.scen_frame, "kind": args.kind,
               "K": args.K, "U_max": args.U_max, "V_max": args.V_max, "summary": s,
               "problems": [dict(zip(("bucket", "start", "goal", "optimal", "status", "time", "length", "ratio"),
                                     [None if isinstance(v, float) and not np.isfinite(v) else v for v in r]))
                            for r in rows]}
        atomic_write_text(out / "scenarios.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")
        plot_scenarios(res.optimal, res.length, res.status.tolist(), res.time, path=out / "scenarios.png",
                       title=f"{title}: {s['reached']}/{s['problems']} reached ({s['mode']})")
        if not getattr(args, "json", False):
            print(f"wrote {args.out / 'scenarios.md'}, scenarios.json and scenarios.png")
    return 0 if s["reached"] == s["problems"] else 1
