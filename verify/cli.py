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
that does not hold, a start that did not reach the goal) or an internal error
(one line on stderr naming a log file with the traceback), 2 bad input
(one-line message on stderr), 130 interrupted (SIGINT; one line).

Every command that writes files writes them through
:func:`verify.outdir.output_folder`: ``--out`` is checked before any work, the
run is written into a temporary folder beside it and swapped in only when it
completes, so a folder never mixes two runs and an interrupted run leaves the
old one untouched.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shlex
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from potnav.errors import InputError, PotnavError
from verify.outdir import output_folder
from reports.text import plural

__all__ = ["build_parser", "deployment_json", "given_options", "main", "parse_point", "read_starts", "version"]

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


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _nonnegative(text: str) -> float:
    v = _finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def _jobs(text: str) -> int:
    v = _count(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1 worker, got {text!r}")
    return v


def _fraction(text: str) -> float:
    """Return a fraction of the shortest face: ``0 < f < 1/2`` (:data:`verify.certify.MAX_DELTA_FRAC`)."""
    v = _positive(text)
    if not v < 0.5:
        raise argparse.ArgumentTypeError(
            f"expected 0 < value < 0.5, got {text!r}: from 1/2 on the excluded discs at the two ends of the "
            "shortest face cover it")
    return v


def _open_unit(text: str) -> float:
    v = _positive(text)
    if not v < 1:
        raise argparse.ArgumentTypeError(f"expected 0 < value < 1, got {text!r}")
    return v


def _angle(text: str) -> float:
    v = _positive(text)
    if not v <= np.pi / 2:
        raise argparse.ArgumentTypeError(f"expected an angle in (0, pi/2] radians, got {text!r}")
    return v


def _speed_ratio(text: str) -> tuple[float, float]:
    lo, hi = parse_point(text)
    if not 0 < lo <= hi:
        raise argparse.ArgumentTypeError(f"expected LO,HI with 0 < LO <= HI, got {text!r}")
    return lo, hi


def version() -> str:
    """Return the installed distribution's version (``potnav.__version__`` when not installed).

    Examples
    --------
    >>> version().count(".") >= 1
    True
    """
    from importlib import metadata

    try:
        return metadata.version("potnav")
    except metadata.PackageNotFoundError:
        import potnav

        return potnav.__version__


def _common() -> argparse.ArgumentParser:
    """``-v``/``-q`` accepted after every subcommand too.

    They count into their own dests (``verbose_after``, ``quiet_after``; default ``SUPPRESS``),
    which :class:`_TopParser` adds to the global ones: ``potnav -v certify -v`` is verbosity 2.
    """
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", dest="verbose_after", action="count", default=argparse.SUPPRESS,
                        help="more log output (repeat for more; adds to a -v before the subcommand)")
    common.add_argument("-q", "--quiet", dest="quiet_after", action="store_true", default=argparse.SUPPRESS,
                        help="no progress bars on stderr")
    return common


def _progress(args, label: str, **kw):
    """Make a :class:`verify.progress.Progress` on stderr: shown on a terminal, elsewhere only with ``-v``.

    ``--quiet`` silences it everywhere.
    """
    from verify.progress import Progress, shown_for

    return Progress(label, enabled=shown_for(args), **kw)


class _HelpFormatter(argparse.HelpFormatter):
    """Every option's default after its help: ``(default: X)`` unless the help already says it.

    Flags (no argument) and options whose default is ``None`` state theirs in words.
    """

    def _get_help_string(self, action) -> str:
        text = action.help or ""
        if (not action.option_strings or action.nargs == 0 or action.default in (None, argparse.SUPPRESS)
                or "default" in text):
            return text
        value = action.default
        if isinstance(value, tuple):
            value = ",".join(f"{v:g}" for v in value)
        elif isinstance(value, float):
            value = f"{value:g}"
        return f"{text} (default: {str(value).replace('%', '%%')})"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kw):
        kw.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kw)

    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"potnav: error: {message}\n")


class _TopParser(_Parser):
    """The ``potnav`` parser: ``-v``/``-q`` given after the subcommand add to those given before it."""

    def parse_known_args(self, args=None, namespace=None):
        ns, rest = super().parse_known_args(args, namespace)
        extra = vars(ns)
        if "verbose_after" in extra:
            ns.verbose = (getattr(ns, "verbose", 0) or 0) + extra.pop("verbose_after")
        if extra.pop("quiet_after", False):
            ns.quiet = True
        return ns, rest


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``potnav`` command."""
    p = _TopParser(prog="potnav", description="Build and verify composed local potential-field controllers.")
    p.add_argument("--version", action="version", version=f"potnav {version()}")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (repeat for more)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars on stderr")
    common = _common()
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add = sub.add_parser

    def add_parser(name, **kw):
        return _add(name, parents=[common], **kw)

    sub.add_parser = add_parser

    d = sub.add_parser("demo", help="built-in maze example: deploy, simulate, write the paper's figures")
    d.add_argument("--out", type=Path, default=Path("demo-out"), help="output folder")
    d.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain K")

    s = sub.add_parser("simulate", help="simulate a deployment of a free space")
    s.add_argument("map", type=Path, help="free space (.wkt, .geojson/.json, .mesh, vertex list .txt/.csv, "
                                          "occupancy grid) or deployment file (.json, as certify writes)")
    s.add_argument("--goal", type=parse_point, default=None, metavar="X,Y", help="goal point (required without --scen; no default)")
    s.add_argument("--start", type=parse_point, action="append", default=[], metavar="X,Y",
                   help="start position (repeatable; --start or --starts required without --scen; no default)")
    s.add_argument("--starts", type=Path, default=None, metavar="FILE",
                   help="more start positions: a text or CSV file of X,Y lines (# comments; default: none)")
    s.add_argument("--velocity", type=parse_point, action="append", default=[], metavar="VX,VY",
                   help="initial velocity per start (dynamic; repeatable; default: at rest)")
    s.add_argument("--dynamic", action="store_true", help="double integrator under eq. (3)")
    s.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain K")
    s.add_argument("--kind", choices=("gradient", "unit", "speed"), default="unit", help="field variant: gradient (the paper's), unit (unit speed) or speed (a speed profile)")
    s.add_argument("--method", choices=("auto", "given", "hm", "optimal", "triangles"), default="auto",
                   help="decomposition (auto: the mesh's own cells, else hm)")
    s.add_argument("--t-max", type=_positive, default=None, help="time limit per trajectory, in seconds (default: 20 times the time to cross every cell once)")
    s.add_argument("--V-max", type=_positive, default=None,
                   help="speed limit: run the hybrid automaton (Save, intermediate, nominal) under the limits "
                        "(with --U-max; --K is the nominal gain; default: no limits)")
    s.add_argument("--U-max", type=_positive, default=None, help="acceleration limit (with --V-max; default: no limits)")
    s.add_argument("--save", choices=("braking", "steering"), default="braking",
                   help="Save policy of the hybrid run (with the limits)")
    s.add_argument("--out", type=Path, default=None, help="write trajectories.json and simulation.png here (default: write nothing)")
    from verify import scenario_cli

    scenario_cli.add_arguments(s)

    c = sub.add_parser("certify", help="run every check on a free space or deployment file; write the certificate")
    c.add_argument("input", type=Path, nargs="?", default=None,
                   help="free space (.wkt/.geojson/.json/.mesh/.txt) or deployment file (.json)")
    c.add_argument("--example", action="store_true", help="certify the built-in maze (no INPUT needed)")
    c.add_argument("--goal", type=parse_point, default=None, metavar="X,Y", help="goal point (required for a free space; no default)")
    c.add_argument("--method", choices=("auto", "given", "hm", "optimal", "triangles"), default="auto",
                   help="decomposition: auto (given cells of a mesh, else hm), given, hm (Hertel-Mehlhorn), "
                        "optimal, triangles")
    c.add_argument("--out", type=Path, default=Path("certificate-out"), help="output folder")
    c.add_argument("--jobs", type=_jobs, default=None, help="worker processes for per-cell checks, >= 1 (default: one a CPU)")
    c.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain K")
    c.add_argument("--V-max", type=_positive, default=None, help="speed limit V_max (with --U-max; default: no limits)")
    c.add_argument("--U-max", type=_positive, default=None, help="acceleration limit (with --V-max; default: no limits)")
    c.add_argument("--kind", choices=("gradient", "unit", "speed"), default="unit", help="field variant: gradient (the paper's), unit (unit speed) or speed (a speed profile)")
    c.add_argument("--hybrid-runs", type=_count, default=200, metavar="N",
                   help="with the limits: simulate the hybrid automaton from N random starts (0: skip)")
    c.add_argument("--speed-profile", choices=("envelope",), default=None,
                   help="with --kind speed and the limits: each cell's speed profile slows down where the flow "
                        "bends so that the along-curve acceleration stays within U_max (potnav.envelope; default: none, the "
                             "field's own speed)")

    k = sub.add_parser("kbounds", help="per-cell sound minimum gain K (Lemma 3.3 domain); writes the K-bounds report")
    k.add_argument("input", type=Path, nargs="?", default=None, help="free space or deployment file")
    k.add_argument("--example", action="store_true", help="the built-in maze (no INPUT needed)")
    k.add_argument("--goal", type=parse_point, default=None, metavar="X,Y",
                   help="goal point (required for a free space, no default; a deployment file carries its own)")
    k.add_argument("--method", choices=("auto", "given", "hm", "optimal", "triangles"), default="auto",
                   help="decomposition method, as for certify")
    k.add_argument("--out", type=Path, default=Path("kbounds-out"), help="output folder")
    k.add_argument("--jobs", type=_jobs, default=None, help="worker processes, >= 1 (default: one a CPU)")
    k.add_argument("--kind", choices=("gradient", "unit"), default="gradient", help="field variant (gradient: the paper's)")
    k.add_argument("--curves", type=_count, nargs="?", const=1, default=0, metavar="N",
                   help="also K_min(delta) and K_min(theta_lo) for the N cells of largest K_min (4 more bounds per "
                        "cell; N=1 when given without a value; default: 0, none)")
    k.add_argument("--K", type=_positive, default=20.0,
                   help="the deployment's gain K, for the verdict and the comparison of the two Lemma 3.4 routes")
    k.add_argument("--no-edecay", dest="edecay", action="store_false",
                   help="skip the velocity-error certificate of Lemma 3.4 and its comparison")
    k.add_argument("--maps", type=_count, default=24, metavar="N",
                   help="heat maps of the required gain for the N cells of largest K_min (0: none)")
    for p_ in (c, k):
        p_.add_argument("--delta-frac", type=_fraction, default=0.1,
                        help="excluded vertex neighbourhood, fraction of the cell's shortest face, in (0, 0.5)")
        p_.add_argument("--goal-delta-frac", type=_fraction, default=0.1,
                        help="excluded ball around the goal (goal cell), fraction of its shortest face, in (0, 0.5)")
        p_.add_argument("--theta-lo", type=_angle, default=0.1, help="orientation range low end theta_lo, radians")
        p_.add_argument("--theta-hi", type=_angle, default=1.5,
                        help="orientation range high end theta_hi, radians (<= pi/2)")
        p_.add_argument("--speed-ratio", type=_speed_ratio, default=(0.5, 2.0), metavar="LO,HI",
                        help="range of |q_dot|/|X|, 0 < LO <= HI (default: 0.5,2)")
        p_.add_argument("--gain-rtol", type=_positive, default=0.05, help="target relative gap between the proven K_min and the falsifier's K_found")
        p_.add_argument("--gain-budget", type=_count, default=None, metavar="BOXES",
                        help="work budget of each cell's K_min search, in boxes (default 10000000; never seconds)")
    for p_ in (c, k):
        p_.add_argument("--no-figures", action="store_true",
                        help="write no figures (reports and certificate only; for large maps)")
        p_.add_argument("--geometry-atol", type=_nonnegative, default=0.0, metavar="LENGTH",
                        help="geometry.decomposition tolerance in map units: gaps and overlaps no wider than this "
                             "are accepted and reported (default: 0, only an exact partition is proven)")
    for p_ in (s, c, k):
        p_.add_argument("--json", action="store_true",
                        help="print the summary as one JSON document on stdout, and nothing else there")
    for p_ in (s, c, k):  # the deployment's parameters (potnav.deployment.deploy)
        p_.add_argument("--goal-radius", type=_positive, default=None, metavar="R",
                        help="radius of the goal ball, in map units (default: 1e-3 of the free space's extent)")
        p_.add_argument("--V-b", type=_positive, default=1.0, help="inlet boundary potential V_b of every cell")
        p_.add_argument("--eps-frac", type=_open_unit, default=0.5, metavar="F",
                        help="centre-blend radius, a fraction in (0, 1) of the centre's distance to the boundary")
    for p_ in (s, c, k):  # maps: occupancy grids and a disk robot's footprint (potnav.mapload)
        p_.add_argument("--unknown", choices=("obstacle", "free"), default=None,
                        help="MAP may be an occupancy grid, .yaml (map_server) or .map (MovingAI); "
                             "its unknown cells are obstacles or free (default: obstacle)")
        p_.add_argument("--simplify", type=_positive, default=None, metavar="TOL",
                        help="simplify the free space by TOL map units (only removes free space; default: no simplification)")
        p_.add_argument("--robot-radius", type=_nonnegative, default=None, metavar="R",
                        help="certify a disk robot of radius R: the free space eroded by R (default: a point robot)")
    c.add_argument("--gain", action="store_true",
                   help="also certify the minimum gain K_min of every cell, the goal cell included; exit 1 when "
                        "--K is not above a cell's proven K_min")
    c.add_argument("--edecay", action="store_true",
                   help="also certify Lemma 3.4 by the velocity-error route (exit only through the outlet)")

    r = sub.add_parser("report", help="re-render report.md, report.html and figures from certificate.json")
    r.add_argument("certificate", type=Path, help="a certificate.json written by potnav certify or kbounds")
    r.add_argument("--out", type=Path, default=None, help="output folder (default: beside the certificate, in place)")

    from verify.lemmas import fuzz_cli

    fuzz_cli.add_parser(sub, quiet=False)
    from verify.recheck import add_arguments as recheck_arguments

    recheck_arguments(sub.add_parser("recheck", help="re-verify every proven claim of a certificate, independently"))

    b = sub.add_parser("bench", help="benchmarks (ratios against baselines run alongside)")
    b.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run; targets not judged)")
    b.add_argument("--suite", action="append", choices=("core", "maps", "scale", "controller", "savable", "gain"),
                   default=None,
                   help="run only these suites (repeatable; default: all of core, maps, scale, controller, savable, gain)")
    b.add_argument("--out", type=Path, default=None, help="also write bench.json here (default: print only)")
    return p


def _one_line(text) -> str:
    """``text`` on one line (newlines become ``"; "``)."""
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip()) or "(no message)"


def _crash_log(exc: BaseException, argv) -> str | None:
    """Write the traceback of ``exc`` to a new log file; its path, or ``None`` if it could not be written."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path(tempfile.gettempdir()) / f"potnav-crash-{stamp}-{os.getpid()}.log"
    text = (f"potnav {shlex.join(argv)}\npython {sys.version.split()[0]}\n\n"
            + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
    try:
        path.write_text(text, encoding="utf-8")
    except OSError:
        return None
    return str(path)


def _os_error(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else ""
    return _one_line(f"{exc.strerror or exc}: {where}".rstrip(": "))


def main(argv=None) -> int:
    """Run the ``potnav`` command; return its exit code.

    Never raises (but ``SystemExit`` from ``--help``): bad input is one line on stderr and
    exit 2; SIGINT is ``potnav: interrupted`` and exit 130; any other exception is one line
    ``potnav: internal error: ...`` naming a log file with the traceback, and exit 1.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # argparse: --help (0) or a usage error (2), already printed
            return int(exc.code or 0)
        logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                            format="%(levelname)s %(name)s: %(message)s")
        args.argv = argv
        args.given = given_options(argv)
        _reject_ignored(args)
        return _dispatch(args)
    except PotnavError as exc:
        print(f"potnav: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"potnav: error: {_os_error(exc)}", file=sys.stderr)
        return 2
    except RecursionError:
        print("potnav: error: input nested too deeply to process (recursion limit)", file=sys.stderr)
        return 2
    except MemoryError:
        print("potnav: error: input too large to process (out of memory)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("potnav: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the last resort: one line, the traceback in a log file
        log_path = _crash_log(exc, argv)
        where = f"; traceback in {log_path}" if log_path else ""
        print(f"potnav: internal error: {type(exc).__name__}: {_one_line(exc)}{where}", file=sys.stderr)
        return 1


_UNSET = object()  # a default no command line can produce: an option whose value is still this was not given
_DEPLOY_OPTIONS = ("goal_radius", "V_b", "eps_frac")
_GAIN_OPTIONS = ("delta_frac", "goal_delta_frac", "theta_lo", "theta_hi", "speed_ratio", "gain_rtol", "gain_budget")


def given_options(argv) -> frozenset:
    """Return the dests of the options given on the command line ``argv`` (parsed; the command's too).

    Parsed again with every default replaced by a sentinel (``None`` for the accumulating
    actions), so an option given at its default value counts as given.

    Parameters
    ----------
    argv : list of str
        The command line, without the program name.

    Examples
    --------
    >>> sorted(given_options(["certify", "x.wkt", "--K", "20", "--gain"]))
    ['K', 'command', 'gain', 'input']
    """
    parser = build_parser()
    stack = [parser]
    while stack:
        for action in stack.pop()._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
            elif action.default is not argparse.SUPPRESS:
                accumulates = isinstance(action, (argparse._AppendAction, argparse._CountAction))
                action.default = None if accumulates else _UNSET
    ns = vars(parser.parse_args(argv))
    return frozenset(k for k, v in ns.items() if v is not _UNSET and v is not None and v is not False)


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _ignored_by_deployment_file(args) -> str | None:
    """Name an option that a deployment file makes moot (its goal, cells and parameters are its own)."""
    source = args.map if args.command == "simulate" else args.input
    if source is None or not args.given & {"goal", "method", *_DEPLOY_OPTIONS}:
        return None
    from verify.model.deployfile import looks_like_deployment_file

    if not looks_like_deployment_file(source):
        return None
    opt = _flag(next(d for d in ("goal", "method", *_DEPLOY_OPTIONS) if d in args.given))
    return f"{opt} would be ignored: {source} is a deployment file, which carries its own goal and cells"


def _ignored_by_certify(args) -> str | None:
    """Name a limits, speed-profile or gain option of ``certify`` that its other options make moot."""
    given, limits = args.given, args.given & {"V_max", "U_max"}
    for dest in ("hybrid_runs", "speed_profile"):
        if dest in given and not limits:
            return f"{_flag(dest)} would be ignored without --V-max/--U-max"
    if "speed_profile" in given and args.kind != "speed":
        return "--speed-profile would be ignored without --kind speed"
    gain_given = [d for d in _GAIN_OPTIONS if d in given]
    if gain_given and not args.gain:
        return f"{_flag(gain_given[0])} would be ignored without --gain (or use potnav kbounds)"
    return None


def _ignored_by_simulate(args) -> str | None:
    """Name an option of ``simulate`` that the kind of run makes moot."""
    given, hybrid = args.given, bool(args.given & {"V_max", "U_max"})
    rules = (("save" in given and not hybrid,
              "--save would be ignored without --V-max/--U-max (it is the hybrid run's Save policy)"),
             ("K" in given and not (hybrid or args.dynamic),
              "--K would be ignored by a kinematic run: add --dynamic or --V-max/--U-max"),
             ("dynamic" in given and hybrid,
              "--dynamic would be ignored: the hybrid run (--V-max/--U-max) is always dynamic"),
             ("starts" in given and args.scen is not None,
              "--starts would be ignored: --scen gives the starts and goals"))
    reason = next((text for hit, text in rules if hit), None)
    scen = [d for d in ("scen_frame", "scen_first") if d in given]
    if reason is None and scen and args.scen is None:
        reason = f"{_flag(scen[0])} would be ignored without --scen"
    return reason


def _ignored(args) -> str | None:
    """Say why an option given in ``args`` would be ignored, or return ``None``."""
    given, cmd = args.given, args.command
    reason = _ignored_by_deployment_file(args) if cmd in ("certify", "kbounds", "simulate") else None
    if reason is None and cmd in ("certify", "simulate") and args.kind == "speed" and not given & {"V_max", "U_max"}:
        reason = ("--kind speed would be the unit field without --V-max/--U-max (speed 1 everywhere): "
                  "use --kind unit or give the limits")
    if reason is None and cmd == "certify":
        reason = _ignored_by_certify(args)
    if reason is None and cmd == "fuzz" and args.list:
        other = sorted(given - {"command", "list", "verbose", "quiet"})
        if other:
            reason = f"{_flag(other[0])} would be ignored: --list only lists the claims"
    if reason is None and cmd == "simulate":
        reason = _ignored_by_simulate(args)
    return reason


def _reject_ignored(args) -> None:
    """:class:`InputError` (exit 2, before any work) for an option that the command would ignore."""
    reason = _ignored(args)
    if reason is not None:
        raise InputError(reason)


def _dispatch(args) -> int:
    if args.command == "demo":
        from verify.demo import run_demo

        with _output(args, args.out) as tmp:
            rc = run_demo(out=tmp, K=args.K, shown=args.out,
                          progress=lambda label, total: _progress(args, label, total=total))
        return rc
    if args.command == "simulate":
        return _cmd_simulate(args)
    if args.command == "certify":
        return _cmd_certify(args)
    if args.command == "kbounds":
        return _cmd_certify(args, kbounds=True)
    if args.command == "report":
        return _cmd_report(args)
    if args.command == "recheck":
        from verify.recheck import main as recheck_main

        return recheck_main([str(args.certificate)])
    if args.command == "fuzz":
        from verify.lemmas import fuzz_cli

        return fuzz_cli.run(args, output=lambda path: _output(args, path))
    if args.command == "bench":
        from verify.bench import SUITES, run_bench

        suites = tuple(dict.fromkeys(args.suite)) if args.suite else SUITES
        if args.out is None:
            return run_bench(quick=args.quick, suites=suites)
        with _output(args, args.out) as tmp:
            rc = run_bench(quick=args.quick, out=tmp, shown=args.out, suites=suites)
        return rc
    raise AssertionError(f"unhandled command {args.command}")  # pragma: no cover


def _output(args, path):
    """:func:`verify.outdir.output_folder` for ``path``, recording the command line."""
    return output_folder(path, command=shlex.join(["potnav", *args.argv]))


def _deploy_options(args) -> dict:
    """``goal_radius``, ``V_b``, ``eps_frac`` of :func:`potnav.deployment.deploy`."""
    return {"goal_radius": args.goal_radius, "V_b": args.V_b, "eps_frac": args.eps_frac}


def _map_options(args) -> dict:
    """``unknown``, ``simplify``, ``robot_radius`` of :func:`potnav.mapload.load_map`."""
    return {"unknown": args.unknown, "simplify": args.simplify, "robot_radius": args.robot_radius}


def _gain_options(args) -> dict:
    """Return the gain options of ``certify --gain`` / ``kbounds``, validated before any work."""
    from verify.certify import check_gain_options

    if not args.theta_lo < args.theta_hi:
        raise InputError("need 0 < --theta-lo < --theta-hi <= pi/2")
    opts = {"delta_frac": args.delta_frac, "goal_delta_frac": args.goal_delta_frac, "theta_lo": args.theta_lo,
            "theta_hi": args.theta_hi, "speed_ratio": tuple(args.speed_ratio), "rtol": args.gain_rtol,
            **({"max_boxes": args.gain_budget} if args.gain_budget is not None else {})}
    check_gain_options(opts)
    return opts


def _certify_lines(doc: dict, args, *, kbounds: bool, written: list) -> tuple[list[str], int]:
    """Return what ``certify`` / ``kbounds`` print about ``doc``, and the exit code."""
    lines = []
    if kbounds:
        for cell in doc["cells"]:
            g = cell.get("gain")
            if g is not None:
                lines.append(f"cell {cell['id']:>3}: K_min {g['K_min']:.6g}  K_found {g['K_found']:.6g}  "
                             f"{g['status']}  {g['seconds']:.1f} s")
            e = cell.get("edecay")
            rows = [r for r in (e or {}).get("comparison", {}).get("rows", []) if r["K"] == args.K]
            if rows:
                r = rows[0]
                lines.append(f"          Lemma 3.4 at K={args.K:g}: e-decay route certifies exit for {r['exit']:.0%} "
                             f"and q_dot.X > 0 throughout for {r['aligned']:.0%} of sampled states; orientation "
                             f"route {r['orientation']:.0%}" if r.get("orientation") is not None else "")
        bad = [c for c in doc["checks"] if not c["status"] in ("proven", "estimated")]
        lines.append(f"wrote {args.out}/certificate.json and {len(written)} report files: "
                     f"{', '.join(p.name for p in written[:4])}{', ...' if len(written) > 4 else ''}")
        return lines, (0 if not bad else 1)
    for c in doc["checks"]:
        lines.append(f"{c['status']:>9}  {c['name']}: {c['message']}")
    verdict = doc["summary"]["message"]
    lines.append(f"{plural(len(doc['cells']), 'cell')}; {verdict}; wrote {args.out}/certificate.json, deployment.json, "
                 "report.md, report.html")
    return lines, (0 if doc["summary"]["holds"] else 1)


def deployment_json(doc: dict) -> str:
    """Return the deployment a certificate is about, as a deployment file (:mod:`verify.model.deployfile`).

    Its cells, order, outlets, goal and parameters; the free space is the goal's component (the
    components not connected to the goal have no cells). ``potnav certify`` writes it beside the
    certificate as ``deployment.json``: edit the order there and certify it again.

    Parameters
    ----------
    doc : dict
        The certificate document (as :func:`verify.certify.certify` returns it).
    """
    import shapely

    from verify.model.deployfile import DeploymentSpec

    reachable = {c["component"] for c in doc.get("components", []) if c.get("status") == "reachable"}
    parts = [shapely.Polygon(p["rings"][0], p["rings"][1:]) for p in doc["free_space"]["parts"]
             if not reachable or p["component"] in reachable]
    free_space = parts[0] if len(parts) == 1 else shapely.MultiPolygon(parts)
    cells = doc["cells"]
    spec = DeploymentSpec.from_parts([c["vertices"] for c in cells], successor=[c["target"] for c in cells],
                                     outlet=[c["outlet"] for c in cells], goal=doc["inputs"]["goal"],
                                     goal_cell=doc["goal_cell"], free_space=free_space,
                                     parameters={k: v for k, v in doc["parameters"].items()
                                                 if k in ("V_b", "eps_frac", "goal_a", "goal_radius")})
    return spec.to_json()


def _cmd_certify(args, *, kbounds: bool = False) -> int:
    from reports.certificate import render_all
    from reports.io import atomic_write_text
    from reports.verdict import verdict, verdict_lines
    from verify.certify import certify

    if (args.input is None) == (not args.example):
        raise InputError("give either INPUT or --example")
    gain = _gain_options(args) if kbounds or args.gain else None
    if not kbounds and (args.V_max is None) != (args.U_max is None):
        raise InputError("give --V-max and --U-max together")
    with _output(args, args.out) as out:
        source = args.input
        if args.example:
            import shapely

            from potnav.examples import maze

            ex = maze()
            source = atomic_write_text(out / "maze.wkt", shapely.to_wkt(ex.free_space.geometry) + "\n")
            args.goal = args.goal or tuple(ex.goal.tolist())
        opts = dict(field_kind=args.kind, gain=gain, jobs=args.jobs, out=out, K=args.K,
                    edecay={} if args.edecay else None, map_options=_map_options(args),
                    deploy_options=_deploy_options(args))
        if not kbounds:
            opts.update(V_max=args.V_max, U_max=args.U_max, speed_profile=args.speed_profile,
                        hybrid_runs=args.hybrid_runs)
        from verify.progress import Phases

        phases = Phases(enabled=not getattr(args, "quiet", False), verbose=getattr(args, "verbose", 0) > 0)
        with phases:  # every phase its own line and clock: load, decompose, build cells, ..., cells, writing
            doc = certify(source, goal=args.goal, method=args.method, fields=not kbounds, phase=phases,
                          geometry_atol=args.geometry_atol, figures=not args.no_figures, **opts)
            written = _kbounds_outputs(args, doc, out, gain=gain, phases=phases)
            if not kbounds:
                atomic_write_text(out / "deployment.json", deployment_json(doc))
                update = phases("figures and reports")
                render_all(doc, out, K=args.K, field_kind=args.kind, figures=not args.no_figures, artefacts="all",
                           progress=lambda done, total, name: update(done, total))
        lines, rc = _certify_lines(doc, args, kbounds=kbounds, written=written)
    v = verdict(doc, K=args.K, field_kind=args.kind)
    if args.json:
        _print_json({"command": args.command, "verdict": v, "summary": doc["summary"],
                     "checks": [{k: c[k] for k in ("name", "status", "message")} for c in doc["checks"]],
                     "cells": len(doc["cells"]), "out": str(args.out), "exit_code": max(rc, v["exit_code"])})
    else:
        print("\n".join([*verdict_lines(v), *lines]))
    return max(rc, v["exit_code"])


def _kbounds_outputs(args, doc: dict, out: Path, *, gain, phases) -> list:
    """With ``--gain``/``--edecay`` (or ``kbounds``): the heat maps, curves and ``kbounds.md``; the files written."""
    if gain is None and not args.edecay:
        return []
    from reports.kbounds import render_kbounds

    from verify.gain.kbounds import gain_curves, gain_maps

    n_curves = getattr(args, "curves", 0)
    n_maps = getattr(args, "maps", 1)
    curves = gain_curves(doc, max_cells=n_curves) if n_curves else ()
    maps = gain_maps(doc, max_cells=n_maps, progress=phases("heat maps", max(n_maps, 1))) if n_maps else ()
    update = phases("K-bounds report")
    return render_kbounds(doc, out, gain_maps=maps, curves=curves, K=args.K, field_kind=args.kind,
                          figures=not args.no_figures, progress=lambda done, total, name: update(done, total))


def _cmd_report(args) -> int:
    """Re-render a certificate's report: in place (beside it), or into a new run folder ``--out``.

    A figure the report links but cannot draw (savable slices, hybrid runs) is copied when it
    exists beside the certificate; otherwise the report does not link it.
    """
    import shutil

    from potnav.textio import parse_json, read_text
    from reports.certificate import artefacts_in, linked_figures, render_all, without_figures
    from verify.model.certificate_schema import validate_certificate
    from verify.outdir import add_to_manifest

    cert = args.certificate
    doc = parse_json(read_text(cert, what="certificate"), source=str(cert))
    validate_certificate(doc, name=str(cert))
    here = cert.resolve().parent
    present = [n for n in linked_figures(doc) if Path(n).name == n and not n.startswith(".") and (here / n).is_file()]
    doc = without_figures(doc, [n for n in linked_figures(doc) if n not in present])
    if args.out is None or args.out.resolve() == here:
        files = render_all(doc, here, artefacts="all")
        add_to_manifest(here, [p.name for p in files])
        out = args.out or cert.parent
    else:
        # the artefacts beside the certificate (automaton files, kbounds.md, gain maps, figures) come along,
        # so that the new folder's report links the same files as the original
        beside = list(dict.fromkeys([*present, *(n for n in artefacts_in(here) if n not in linked_figures(doc)
                                                  and n not in ("report.md", "report.html", "certificate.json"))]))
        with _output(args, args.out) as tmp:
            shutil.copyfile(cert, tmp / "certificate.json")
            for name in beside:
                shutil.copyfile(here / name, tmp / name)
            files = [tmp / "certificate.json", *render_all(doc, tmp, artefacts="all"), *(tmp / n for n in beside)]
        out = args.out
    print(f"wrote {out}/{', '.join(p.name for p in files)}")
    return 0


def _cmd_simulate(args) -> int:
    import contextlib

    from potnav.deployment import deploy
    from potnav.geometry import FreeSpace

    if (args.V_max is None) != (args.U_max is None):
        raise InputError("give --V-max and --U-max together")
    if args.scen is not None:
        from verify import scenario_cli

        with _output(args, args.out) if args.out is not None else contextlib.nullcontext() as tmp:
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
    with _output(args, args.out) if args.out is not None else contextlib.nullcontext() as tmp:
        if from_file:
            fs, dep = _deployment_from_file(args)
        else:
            fs = FreeSpace.load(args.map, **_map_options(args))
            with _progress(args, "building cells", total=1, delay=2.0) as build:
                dep = deploy(fs, args.goal, method=args.method, progress=build.update, **_deploy_options(args))
        rc = _simulate_run(args, fs, dep, starts, vel, tmp)
    if args.out is not None and not args.json:
        print(f"wrote {args.out / 'trajectories.json'} and {args.out / 'simulation.png'}")
    return rc


def _deployment_from_file(args):
    """Load the free space and deployment of the deployment file ``args.map``, its order checked first."""
    from potnav.geometry import FreeSpace
    from verify.checks.order import run_order_checks
    from verify.model.deployfile import DeploymentSpec

    given = [_flag(d) for d in ("unknown", "simplify", "robot_radius") if getattr(args, d) is not None]
    if given:
        raise InputError(f"{', '.join(given)} apply to a map, not to a deployment file")
    spec = DeploymentSpec.load(args.map)
    failed = [r for r in run_order_checks(spec) if not r.holds]
    if failed:
        raise InputError(f"{args.map} is not a valid deployment: {failed[0].name}: {_one_line(failed[0].message)} "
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
        _print_json({"command": "simulate", "cells": len(dep.cells), "method": dep.method,
                     "goal": dep.goal, "goal_cell": dep.goal_cell, "unreachable_cells": len(dep.unreachable),
                     "mode": "hybrid" if hybrid else ("dynamic" if args.dynamic else "kinematic"),
                     "K": args.K, "kind": args.kind, "runs": runs,
                     "reached": sum(r["status"] == "reached_goal" for r in runs),
                     "out": None if args.out is None else str(args.out)})
    else:
        print("\n".join(lines))


def _print_json(obj) -> None:
    """``obj`` as one JSON document on stdout (numpy and non-finite numbers as :func:`verify.result.plain`)."""
    from verify.result import plain

    print(json.dumps(plain(obj), indent=1, sort_keys=True, allow_nan=False))


def _simulate_run(args, fs, dep, starts, vel, out) -> int:
    """Simulate, print the outcome per start and (with ``out``) write the trajectories and figure there."""
    from potnav.simulation import simulate
    from reports.figures import plot_paths
    from reports.io import atomic_write_text
    from verify.render import free_space_rings

    hybrid = args.V_max is not None
    with _progress(args, "simulate", total=len(starts)) as bar:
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


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
