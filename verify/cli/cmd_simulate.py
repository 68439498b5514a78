"""``potnav simulate``: a deployment simulated from given starts, kinematic, dynamic or hybrid."""

from __future__ import annotations

import argparse
import json

import numpy as np

from potnav.errors import InputError
from reports.text import plural
from verify.cli.parser import parse_point
from verify.cli.common import load_options, output, print_json, progress_bar
from verify.cli.errors import one_line
from verify.cli.given import flag

__all__ = ["read_starts", "run_simulate"]


def run_simulate(args) -> int:
    """Run ``potnav simulate``: a deployment of a map or deployment file, from given starts (or ``--scen``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``simulate`` command line.

    Returns
    -------
    int
        0 when every start reaches the goal, 1 otherwise.
    """
    import contextlib

    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace

    if (args.V_max is None) != (args.U_max is None):
        raise InputError("give --V-max and --U-max together")
    if args.scen is not None:
        from verify import scenario_cli

        with output(args, args.out) if args.out is not None else contextlib.nullcontext() as tmp:
            return scenario_cli.run(args, tmp)
    from verify.model.deployfile import looks_like_deployment_file

    from_file = looks_like_deployment_file(args.map)
    if args.goal is None and not from_file:
        raise InputError("give --goal X,Y (or --scen FILE.scen)")
    hybrid = args.V_max is not None
    starts = np.array([*args.start, *(read_starts(args.starts) if args.starts is not None else [])],
                      dtype=float).reshape(-1, 2)
    if len(starts) == 0:
        raise InputError("give at least one --start X,Y (or --starts FILE)")
    vel = None
    if args.velocity:
        if not (args.dynamic or hybrid):
            raise InputError("--velocity needs --dynamic or --V-max/--U-max")
        if len(args.velocity) != len(starts):
            raise InputError("give one --velocity per --start")
        vel = np.array(args.velocity, dtype=float)
    with output(args, args.out) if args.out is not None else contextlib.nullcontext() as tmp:
        if from_file:
            fs, dep = _deployment_from_file(args)
        else:
            map_options, deploy_options = load_options(args)
            fs = FreeSpace.load(args.map, **map_options)
            with progress_bar(args, "building cells", total=1, delay=2.0) as build:
                dep = deploy(fs, args.goal, method=args.method, progress=build.update, **deploy_options)
        rc = _simulate_run(args, fs, dep, starts, vel, tmp)
    if args.out is not None and not args.json:
        print(f"wrote {args.out / 'trajectories.json'} and {args.out / 'simulation.png'}")
    return rc


def _deployment_from_file(args):
    """Load the free space and deployment of the deployment file ``args.map``, its order checked first."""
    from potnav.geometry import FreeSpace
    from verify.checks.order import run_order_checks
    from verify.model.deployfile import DeploymentSpec

    given = [flag(d) for d in ("unknown", "simplify", "robot_radius") if getattr(args, d) is not None]
    if given:
        raise InputError(f"{', '.join(given)} apply to a map, not to a deployment file")
    spec = DeploymentSpec.load(args.map)
    failed = [r for r in run_order_checks(spec) if not r.holds]
    if failed:
        raise InputError(f"{args.map} is not a valid deployment: {failed[0].name}: {one_line(failed[0].message)} "
                         "(potnav certify reports every check)")
    return FreeSpace(spec.free_space), spec.to_deployment()


def read_starts(path) -> list[tuple[float, float]]:
    r"""Read the start positions of a text or CSV file: one ``X,Y`` (or ``X Y``) a line.

    Blank lines, ``#`` comments and a first line of column names (``x,y``) are skipped; any
    other line that is not two finite numbers is an :class:`InputError` naming it.

    Parameters
    ----------
    path : path-like
        The starts file.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = Path(d) / "s.csv"
    ...     _ = p.write_text("x,y\n0.5, 2.5\n# second\n1.5 0.5\n")
    ...     read_starts(p)
    [(0.5, 2.5), (1.5, 0.5)]
    """
    from potnav.textio import read_text

    points = []
    for n, line in enumerate(read_text(path, what="starts file").splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        fields = text.replace(",", " ").replace(";", " ").split()
        try:
            points.append(parse_point(",".join(fields)))
        except argparse.ArgumentTypeError as exc:
            if n == 1 and not points and not any(ch.isdigit() for ch in text):
                continue  # a header
            raise InputError(f"{path}, line {n}: {exc}") from None
    if not points:
        raise InputError(f"{path} holds no X,Y line")
    return points


def _simulate_summary(args, dep, starts, res, cells, *, hybrid: bool) -> None:
    """Print the outcome per start: lines, or with ``--json`` one JSON document."""
    runs, lines = [], [(f"{plural(len(dep.cells), 'cell')} ({dep.method}), goal cell {dep.goal_cell}, "
                        f"{plural(len(dep.unreachable), 'cell')} not connected to the goal")]
    for k, st in enumerate(starts):
        run = {"start": st, "status": str(res.status[k]), "time": res.time[k], "cells": cells[k]}
        lines.append(f"start ({st[0]:g}, {st[1]:g}): {res.status[k]} at t={res.time[k]:.4g} through cells {cells[k]}")
        if hybrid:
            run.update(modes=[{"cell": c, "mode": p, "time": t} for c, p, t in res.switches[k]],
                       u_max=res.u_max[k], v_max=res.v_max[k], detail=res.detail[k])
            modes = " -> ".join(f"c{c}.{p}@{t:.4g}" for c, p, t in res.switches[k]) or "none"
            lines.append(f"  modes {modes}; max |u| {res.u_max[k]:.4g} (U_max {args.U_max:g}), "
                         f"max |v| {res.v_max[k]:.4g} (V_max {args.V_max:g})")
            if res.status[k] != "reached_goal":
                lines.append(f"  {res.detail[k]}")
        runs.append(run)
    if args.json:
        print_json({"command": "simulate", "cells": len(dep.cells), "method": dep.method,
                     "goal": dep.goal, "goal_cell": dep.goal_cell, "unreachable_cells": len(dep.unreachable),
                     "mode": "hybrid" if hybrid else ("dynamic" if args.dynamic else "kinematic"),
                     "K": args.K, "kind": args.kind, "runs": runs,
                     "reached": sum(r["status"] == "reached_goal" for r in runs),
                     "out": None if args.out is None else str(args.out)})
    else:
        print("\n".join(lines))


def _simulate_run(args, fs, dep, starts, vel, out) -> int:
    """Simulate, print the outcome per start and (with ``out``) write the trajectories and figure there."""
    from potnav.simulation import simulate
    from reports.figures import plot_paths
    from reports.io import atomic_write_text
    from verify.render import free_space_rings

    hybrid = args.V_max is not None
    with progress_bar(args, "simulate", total=len(starts)) as bar:
        if hybrid:
            from potnav.hybrid import simulate_hybrid

            res = simulate_hybrid(dep, starts, vel, K=args.K, U_max=args.U_max, V_max=args.V_max, kind=args.kind,
                                  save=args.save, t_max=args.t_max, progress=bar.update)
            cells = [[c for n, (c, _, _) in enumerate(s) if n == 0 or c != s[n - 1][0]] for s in res.switches]
        else:
            res = simulate(dep, starts, velocities=vel, dynamic=args.dynamic, K=args.K, kind=args.kind,
                           t_max=args.t_max, progress=bar.update)
            cells = [list(c) for c in res.cells]
    _simulate_summary(args, dep, starts, res, cells, hybrid=hybrid)
    if out is not None:
        trajs = []
        for k in range(len(starts)):
            tr = {"start": starts[k].tolist(), "status": str(res.status[k]), "time": float(res.time[k]),
                  "cells": cells[k], "t": res.t[k].tolist(), "states": res.states[k].tolist()}
            if hybrid:
                tr.update(switches=[{"cell": c, "mode": p, "time": t} for c, p, t in res.switches[k]],
                          detail=res.detail[k], u=res.u[k].tolist(), u_max=float(res.u_max[k]),
                          v_max=float(res.v_max[k]), limits_ok=bool(res.limits_ok[k]))
            trajs.append(tr)
        doc = {
            "map": str(args.map),
            "goal": list(map(float, args.goal if args.goal is not None else dep.goal)),
            "dynamic": bool(args.dynamic or hybrid),
            "K": args.K if (args.dynamic or hybrid) else None,
            "kind": args.kind,
            "trajectories": trajs,
        }
        if hybrid:
            doc.update(hybrid=True, V_max=args.V_max, U_max=args.U_max, save=args.save)
        atomic_write_text(out / "trajectories.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")
        if hybrid:
            title = f"hybrid, K={args.K:g}, V_max={args.V_max:g}, U_max={args.U_max:g} ({args.kind} field)"
        else:
            title = f"{'dynamic, K=%g' % args.K if args.dynamic else 'kinematic'} ({args.kind} field)"
        if hybrid:
            from reports.figures import plot_mode_paths

            plot_mode_paths(free_space_rings(fs), [c.vertices for c in dep.cells], [s[:, :2] for s in res.states],
                            list(res.ranks), statuses=[str(x) for x in res.status], starts=starts, goal=dep.goal,
                            path=out / "simulation.png", title=title)
        else:
            plot_paths(free_space_rings(fs), [c.vertices for c in dep.cells],
                       [s[:, :2] for s in res.states if len(s)], starts=starts, goal=dep.goal,
                       path=out / "simulation.png", title=title)
    return 0 if np.all(res.status == "reached_goal") else 1
