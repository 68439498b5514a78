r"""The ``potnav`` command.

Subcommands
-----------
``demo``      the built-in maze: deployment, kinematic and dynamic runs, paper figures
``simulate``  simulate a deployment of a user's free space from given starts
``bench``     benchmarks, each printed as a ratio against a baseline run alongside
``certify``   build or load a deployment, run every check, write the certificate and report
``report``    re-render a certificate's report from ``certificate.json``
``fuzz``      search the paper's lemmas and our construction claims for counterexamples

Exit codes: 0 success, 1 a run that completed but did not succeed (a check
that does not hold, a start that did not reach the goal), 2 bad input
(one-line message on stderr).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from potnav.errors import InputError, PotnavError

__all__ = ["main", "build_parser", "parse_point"]

log = logging.getLogger("potnav")


def parse_point(text: str) -> tuple[float, float]:
    """Parse ``"X,Y"`` into two finite floats.

    Examples
    --------
    >>> parse_point("1.5,-2")
    (1.5, -2.0)
    """
    parts = text.replace(" ", "").split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected X,Y but got {text!r}")
    try:
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y but got {text!r}") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise argparse.ArgumentTypeError(f"coordinates must be finite, got {text!r}")
    return x, y


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"potnav: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``potnav`` command."""
    p = _Parser(prog="potnav", description="Build and verify composed local potential-field controllers.")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    d = sub.add_parser("demo", help="built-in maze example: deploy, simulate, write the paper's figures")
    d.add_argument("--out", type=Path, default=Path("demo-out"), help="output folder (default demo-out)")
    d.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain (default 20)")

    s = sub.add_parser("simulate", help="simulate a deployment of a free space")
    s.add_argument("map", type=Path, help="free space: .wkt, .geojson/.json, .mesh, or vertex list .txt/.csv")
    s.add_argument("--goal", type=parse_point, required=True, metavar="X,Y")
    s.add_argument("--start", type=parse_point, action="append", default=[], metavar="X,Y",
                   help="start position (repeatable)")
    s.add_argument("--velocity", type=parse_point, action="append", default=[], metavar="VX,VY",
                   help="initial velocity per start (dynamic; repeatable, default at rest)")
    s.add_argument("--dynamic", action="store_true", help="double integrator under eq. (3)")
    s.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain (default 20)")
    s.add_argument("--kind", choices=("gradient", "unit", "speed"), default="unit", help="field variant")
    s.add_argument("--method", choices=("auto", "given", "hm", "optimal", "triangles"), default="auto",
                   help="decomposition (auto: the mesh's own cells, else hm)")
    s.add_argument("--t-max", type=_positive, default=None, help="time limit per trajectory")
    s.add_argument("--V-max", type=_positive, default=None,
                   help="speed limit: run the hybrid automaton (Save, intermediate, nominal) under the limits "
                        "(with --U-max; --K is the nominal gain)")
    s.add_argument("--U-max", type=_positive, default=None, help="acceleration limit (with --V-max)")
    s.add_argument("--save", choices=("braking", "steering"), default="braking",
                   help="Save policy of the hybrid run (default braking)")
    s.add_argument("--out", type=Path, default=None, help="write trajectories.json and simulation.png here")

    c = sub.add_parser("certify", help="run every check on a free space or deployment file; write the certificate")
    c.add_argument("input", type=Path, nargs="?", default=None,
                   help="free space (.wkt/.geojson/.json/.mesh/.txt) or deployment file (.json)")
    c.add_argument("--example", action="store_true", help="certify the built-in maze (no INPUT needed)")
    c.add_argument("--goal", type=parse_point, default=None, metavar="X,Y", help="goal (needed for a free space)")
    c.add_argument("--method", choices=("auto", "given", "hm", "optimal", "triangles"), default="auto")
    c.add_argument("--out", type=Path, default=Path("certificate-out"), help="output folder")
    c.add_argument("--jobs", type=int, default=None, help="worker processes for per-cell checks")
    c.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain (default 20)")
    c.add_argument("--V-max", type=_positive, default=None, help="speed limit (with --U-max)")
    c.add_argument("--U-max", type=_positive, default=None, help="acceleration limit (with --V-max)")
    c.add_argument("--kind", choices=("gradient", "unit", "speed"), default="unit", help="field variant")
    c.add_argument("--hybrid-runs", type=_count, default=200, metavar="N",
                   help="with the limits: simulate the hybrid automaton from N random starts (default 200; 0: skip)")
    c.add_argument("--speed-profile", choices=("envelope",), default=None,
                   help="with --kind speed and the limits: each cell's speed profile slows down where the flow "
                        "bends so that the along-curve acceleration stays within U_max (potnav.envelope)")

    k = sub.add_parser("kbounds", help="per-cell sound minimum gain K (Lemma 3.3 domain); writes the K-bounds report")
    k.add_argument("input", type=Path, nargs="?", default=None, help="free space or deployment file")
    k.add_argument("--example", action="store_true", help="the built-in maze")
    k.add_argument("--goal", type=parse_point, default=None, metavar="X,Y")
    k.add_argument("--method", choices=("auto", "given", "hm", "optimal", "triangles"), default="auto")
    k.add_argument("--out", type=Path, default=Path("kbounds-out"), help="output folder")
    k.add_argument("--jobs", type=int, default=None, help="worker processes")
    k.add_argument("--kind", choices=("gradient", "unit"), default="gradient", help="field variant (default: paper's)")
    k.add_argument("--curves", type=_count, nargs="?", const=1, default=0, metavar="N",
                   help="also K_min(delta) and K_min(theta_lo) for the N cells of largest K_min (default N=1; "
                        "4 more bounds per cell)")
    k.add_argument("--K", type=_positive, default=20.0,
                   help="the deployment's gain, for the comparison of the two Lemma 3.4 routes (default 20)")
    k.add_argument("--no-edecay", dest="edecay", action="store_false",
                   help="skip the velocity-error certificate of Lemma 3.4 and its comparison")
    k.add_argument("--maps", type=_count, default=24, metavar="N",
                   help="heat maps of the required gain for the N cells of largest K_min (default 24; 0: none)")
    for p_ in (c, k):
        p_.add_argument("--delta-frac", type=_positive, default=0.1,
                        help="excluded vertex neighbourhood, fraction of the cell's shortest face (default 0.1)")
        p_.add_argument("--goal-delta-frac", type=_positive, default=0.1,
                        help="excluded ball around the goal (goal cell), fraction of its shortest face (default 0.1)")
        p_.add_argument("--theta-lo", type=_positive, default=0.1, help="orientation range low end, radians")
        p_.add_argument("--theta-hi", type=_positive, default=1.5, help="orientation range high end, radians")
        p_.add_argument("--speed-ratio", type=parse_point, default=(0.5, 2.0), metavar="LO,HI",
                        help="range of |q_dot|/|X| (default 0.5,2)")
        p_.add_argument("--gain-rtol", type=_positive, default=0.05, help="target gap K_min vs falsifier")
    c.add_argument("--gain", action="store_true", help="also certify the minimum gain K of every outlet cell")
    c.add_argument("--edecay", action="store_true",
                   help="also certify Lemma 3.4 by the velocity-error route (exit only through the outlet)")

    r = sub.add_parser("report", help="re-render report.md, report.html and figures from certificate.json")
    r.add_argument("certificate", type=Path)
    r.add_argument("--out", type=Path, default=None, help="output folder (default: beside the certificate)")

    from verify import fuzz_cli

    fuzz_cli.add_parser(sub)

    b = sub.add_parser("bench", help="benchmarks (ratios against baselines run alongside)")
    b.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run)")
    b.add_argument("--out", type=Path, default=None, help="also write bench.json here")
    return p


def main(argv=None) -> int:
    """Run the ``potnav`` command; return its exit code."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already printed
        return int(exc.code or 0)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2), format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "demo":
            from verify.demo import run_demo

            return run_demo(out=args.out, K=args.K)
        if args.command == "simulate":
            return _cmd_simulate(args)
        if args.command == "certify":
            return _cmd_certify(args)
        if args.command == "kbounds":
            return _cmd_certify(args, kbounds=True)
        if args.command == "report":
            return _cmd_report(args)
        if args.command == "fuzz":
            from verify import fuzz_cli

            return fuzz_cli.run(args)
        if args.command == "bench":
            from verify.bench import run_bench

            return run_bench(quick=args.quick, out=args.out)
    except PotnavError as exc:
        print(f"potnav: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"potnav: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    raise AssertionError(f"unhandled command {args.command}")  # pragma: no cover


def _gain_options(args) -> dict:
    if not args.theta_lo < args.theta_hi <= np.pi / 2:
        raise InputError("need 0 < --theta-lo < --theta-hi <= pi/2")
    lo, hi = args.speed_ratio
    if not 0 < lo <= hi:
        raise InputError("need 0 < LO <= HI in --speed-ratio")
    return {"delta_frac": args.delta_frac, "goal_delta_frac": args.goal_delta_frac, "theta_lo": args.theta_lo,
            "theta_hi": args.theta_hi,
            "speed_ratio": (lo, hi), "rtol": args.gain_rtol}


def _cmd_certify(args, *, kbounds: bool = False) -> int:
    from reports.certificate import render_all
    from verify.certify import certify
    from verify.progress import Progress

    if args.jobs is not None and args.jobs < 1:
        print("potnav: error: --jobs must be at least 1", file=sys.stderr)
        return 2
    if (args.input is None) == (not args.example):
        print("potnav: error: give either INPUT or --example", file=sys.stderr)
        return 2
    if args.example:
        import shapely

        from potnav.examples import maze
        from reports.io import atomic_write_text

        ex = maze()
        args.input = atomic_write_text(args.out / "maze.wkt", shapely.to_wkt(ex.free_space.geometry) + "\n")
        args.goal = args.goal or tuple(ex.goal.tolist())
    gain = _gain_options(args) if kbounds or args.gain else None
    opts = dict(field_kind=args.kind, gain=gain, jobs=args.jobs, out=args.out, K=args.K,
                edecay={} if args.edecay else None)
    if not kbounds:
        opts.update(V_max=args.V_max, U_max=args.U_max, speed_profile=args.speed_profile,
                    hybrid_runs=args.hybrid_runs)
    with Progress("per-cell checks", total=1) as bar:
        doc = certify(args.input, goal=args.goal, method=args.method, fields=not kbounds, progress=bar.update,
                      **opts)
    if gain is not None or args.edecay:
        from reports.kbounds import render_kbounds

        from verify.kbounds import gain_curves, gain_maps

        n_curves = getattr(args, "curves", 0)
        n_maps = getattr(args, "maps", 1)
        curves = gain_curves(doc, max_cells=n_curves) if n_curves else ()
        with Progress("heat maps", total=max(n_maps, 1)) as bar:
            maps = gain_maps(doc, max_cells=n_maps, progress=bar.update) if n_maps else ()
        written = render_kbounds(doc, args.out, gain_maps=maps, curves=curves)
    if kbounds:
        for cell in doc["cells"]:
            g = cell.get("gain")
            if g is not None:
                print(f"cell {cell['id']:>3}: K_min {g['K_min']:.6g}  K_found {g['K_found']:.6g}  "
                      f"{g['status']}  {g['seconds']:.1f} s")
            e = cell.get("edecay")
            rows = [r for r in (e or {}).get("comparison", {}).get("rows", []) if r["K"] == args.K]
            if rows:
                r = rows[0]
                print(f"          Lemma 3.4 at K={args.K:g}: e-decay route certifies exit for {r['exit']:.0%} and "
                      f"q_dot.X > 0 throughout for {r['aligned']:.0%} of sampled states; orientation route "
                      f"{r['orientation']:.0%}" if r.get("orientation") is not None else "")
        bad = [c for c in doc["checks"] if not c["status"] in ("proven", "estimated")]
        print(f"wrote {args.out}/certificate.json and {len(written)} report files: "
              f"{', '.join(p.name for p in written[:4])}{', ...' if len(written) > 4 else ''}")
        return 0 if not bad else 1
    render_all(doc, args.out)
    for c in doc["checks"]:
        print(f"{c['status']:>9}  {c['name']}: {c['message']}")
    verdict = "every check holds" if doc["summary"]["holds"] else "NOT every check holds"
    print(f"{len(doc['cells'])} cells; {verdict}; wrote {args.out}/certificate.json, report.md, report.html")
    return 0 if doc["summary"]["holds"] else 1


def _cmd_report(args) -> int:
    from potnav.errors import FormatError
    from reports.certificate import render_all

    try:
        doc = json.loads(args.certificate.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise FormatError(f"{args.certificate} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    from verify.certificate_schema import validate_certificate

    validate_certificate(doc, name=str(args.certificate))
    out = args.out or args.certificate.parent
    render_all(doc, out)
    print(f"wrote {out}/report.md, report.html, decomposition.png, cell_status.png")
    return 0


def _cmd_simulate(args) -> int:
    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace
    from potnav.simulate import simulate
    from verify.progress import Progress
    from verify.render import free_space_rings
    from reports.figures import plot_paths
    from reports.io import atomic_write_text

    if (args.V_max is None) != (args.U_max is None):
        print("potnav: error: give --V-max and --U-max together", file=sys.stderr)
        return 2
    hybrid = args.V_max is not None
    fs = FreeSpace.load(args.map)
    dep = deploy(fs, args.goal, method=args.method)
    starts = np.array(args.start, dtype=float).reshape(-1, 2)
    if len(starts) == 0:
        print("potnav: error: give at least one --start X,Y", file=sys.stderr)
        return 2
    vel = None
    if args.velocity:
        if not (args.dynamic or hybrid):
            print("potnav: error: --velocity needs --dynamic or --V-max/--U-max", file=sys.stderr)
            return 2
        if len(args.velocity) != len(starts):
            print("potnav: error: give one --velocity per --start", file=sys.stderr)
            return 2
        vel = np.array(args.velocity, dtype=float)
    with Progress("simulate", total=len(starts)) as bar:
        if hybrid:
            from potnav.hybrid import simulate_hybrid

            res = simulate_hybrid(dep, starts, vel, K=args.K, U_max=args.U_max, V_max=args.V_max, kind=args.kind,
                                  save=args.save, t_max=args.t_max, progress=bar.update)
            cells = [[c for n, (c, _, _) in enumerate(s) if n == 0 or c != s[n - 1][0]] for s in res.switches]
        else:
            res = simulate(dep, starts, velocities=vel, dynamic=args.dynamic, K=args.K, kind=args.kind,
                           t_max=args.t_max, progress=bar.update)
            cells = [list(c) for c in res.cells]
    print(f"{len(dep.cells)} cells ({dep.method}), goal cell {dep.goal_cell}, "
          f"{len(dep.unreachable)} cells not connected to the goal")
    for k, st in enumerate(starts):
        print(f"start ({st[0]:g}, {st[1]:g}): {res.status[k]} at t={res.time[k]:.4g} through cells {cells[k]}")
        if hybrid:
            modes = " -> ".join(f"c{c}.{p}@{t:.4g}" for c, p, t in res.switches[k]) or "none"
            print(f"  modes {modes}; max |u| {res.u_max[k]:.4g} (U_max {args.U_max:g}), "
                  f"max |v| {res.v_max[k]:.4g} (V_max {args.V_max:g})")
            if res.status[k] != "reached_goal":
                print(f"  {res.detail[k]}")
    if args.out is not None:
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
            "goal": list(map(float, args.goal)),
            "dynamic": bool(args.dynamic or hybrid),
            "K": args.K if (args.dynamic or hybrid) else None,
            "kind": args.kind,
            "trajectories": trajs,
        }
        if hybrid:
            doc.update(hybrid=True, V_max=args.V_max, U_max=args.U_max, save=args.save)
        atomic_write_text(args.out / "trajectories.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")
        if hybrid:
            title = f"hybrid, K={args.K:g}, V_max={args.V_max:g}, U_max={args.U_max:g} ({args.kind} field)"
        else:
            title = f"{'dynamic, K=%g' % args.K if args.dynamic else 'kinematic'} ({args.kind} field)"
        if hybrid:
            from reports.figures import plot_mode_paths

            plot_mode_paths(free_space_rings(fs), [c.vertices for c in dep.cells], [s[:, :2] for s in res.states],
                            list(res.ranks), statuses=[str(x) for x in res.status], starts=starts, goal=dep.goal,
                            path=args.out / "simulation.png", title=title)
        else:
            plot_paths(free_space_rings(fs), [c.vertices for c in dep.cells],
                       [s[:, :2] for s in res.states if len(s)], starts=starts, goal=dep.goal,
                       path=args.out / "simulation.png", title=title)
        print(f"wrote {args.out / 'trajectories.json'} and {args.out / 'simulation.png'}")
    return 0 if np.all(res.status == "reached_goal") else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
