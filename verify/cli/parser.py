"""The argument parser of the ``potnav`` command: every subcommand, its options, their types and help.

Usage errors are one line on stderr and exit 2 (:class:`argparse.ArgumentParser` would print the
usage first); every option's help ends with its default.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

__all__ = ["build_parser", "parse_point", "version"]

_METHODS = ("auto", "given", "hm", "optimal", "triangles")
_KIND_HELP = "field variant: gradient (the paper's), unit (unit speed) or speed (a speed profile)"


def parse_point(text: str) -> tuple[float, float]:
    """Parse ``"X,Y"`` into two finite floats.

    Parameters
    ----------
    text : str
        The option's text, as given on the command line.

    Returns
    -------
    tuple of float
        ``(x, y)``.

    Raises
    ------
    argparse.ArgumentTypeError
        When ``text`` is not two finite numbers (argparse prints the message, exit 2).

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


def _parsed(text: str, parse, expected: str):
    """Return ``parse(text)``; a ``ValueError`` becomes the usage error "expected {expected}"."""
    try:
        return parse(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None


def _require(value, ok: bool, text: str, expected: str, why: str = ""):
    """Return ``value`` if ``ok``, else the usage error "expected {expected}, got {text}{why}"."""
    if not ok:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}{why}")
    return value


def _count(text: str) -> int:
    v = _parsed(text, int, "a whole number")
    return _require(v, v >= 0, text, "a number >= 0")


def _finite(text: str) -> float:
    v = _parsed(text, float, "a number")
    return _require(v, bool(np.isfinite(v)), text, "a finite number")


def _nonnegative(text: str) -> float:
    v = _finite(text)
    return _require(v, v >= 0, text, "a finite number >= 0")


def _positive(text: str) -> float:
    v = _finite(text)
    return _require(v, v > 0, text, "a positive finite number")


def _jobs(text: str) -> int:
    v = _count(text)
    return _require(v, v >= 1, text, "at least 1 worker")


def _fraction(text: str) -> float:
    """Return a fraction of the shortest face: ``0 < f < 1/2`` (:data:`verify.certify.MAX_DELTA_FRAC`)."""
    v = _positive(text)
    return _require(v, v < 0.5, text, "0 < value < 0.5",
                    ": from 1/2 on the excluded discs at the two ends of the shortest face cover it")


def _open_unit(text: str) -> float:
    v = _positive(text)
    return _require(v, v < 1, text, "0 < value < 1")


def _angle(text: str) -> float:
    v = _positive(text)
    return _require(v, v <= np.pi / 2, text, "an angle in (0, pi/2] radians")


def _speed_ratio(text: str) -> tuple[float, float]:
    lo, hi = parse_point(text)
    return _require((lo, hi), 0 < lo <= hi, text, "LO,HI with 0 < LO <= HI")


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
    """Return the argument parser of the ``potnav`` command.

    Returns
    -------
    argparse.ArgumentParser
        The parser; its subcommands in the order ``potnav --help`` lists them.
    """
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
    _add_simulate(sub)
    _add_certify(sub)
    _add_kbounds(sub)
    _add_tools(sub)
    return p


def _add_simulate(sub) -> None:
    """Add ``potnav simulate``."""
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
    s.add_argument("--kind", choices=("gradient", "unit", "speed"), default="unit", help=_KIND_HELP)
    s.add_argument("--method", choices=_METHODS, default="auto",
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
    _add_json(s)
    _add_deployment(s)
    _add_map(s)


def _add_certify(sub) -> None:
    """Add ``potnav certify``."""
    c = sub.add_parser("certify", help="run every check on a free space or deployment file; write the certificate")
    c.add_argument("input", type=Path, nargs="?", default=None,
                   help="free space (.wkt/.geojson/.json/.mesh/.txt) or deployment file (.json)")
    c.add_argument("--example", action="store_true", help="certify the built-in maze (no INPUT needed)")
    c.add_argument("--goal", type=parse_point, default=None, metavar="X,Y", help="goal point (required for a free space; no default)")
    c.add_argument("--method", choices=_METHODS, default="auto",
                   help="decomposition: auto (given cells of a mesh, else hm), given, hm (Hertel-Mehlhorn), "
                        "optimal, triangles")
    c.add_argument("--out", type=Path, default=Path("certificate-out"), help="output folder")
    c.add_argument("--jobs", type=_jobs, default=None, help="worker processes for per-cell checks, >= 1 (default: one a CPU)")
    c.add_argument("--K", type=_positive, default=20.0, help="velocity-regulation gain K")
    c.add_argument("--V-max", type=_positive, default=None, help="speed limit V_max (with --U-max; default: no limits)")
    c.add_argument("--U-max", type=_positive, default=None, help="acceleration limit (with --V-max; default: no limits)")
    c.add_argument("--kind", choices=("gradient", "unit", "speed"), default="unit", help=_KIND_HELP)
    c.add_argument("--hybrid-runs", type=_count, default=200, metavar="N",
                   help="with the limits: simulate the hybrid automaton from N random starts (0: skip)")
    c.add_argument("--speed-profile", choices=("envelope",), default=None,
                   help="with --kind speed and the limits: each cell's speed profile slows down where the flow "
                        "bends so that the along-curve acceleration stays within U_max (potnav.envelope; default: none, the "
                             "field's own speed)")
    _add_gain_search(c)
    _add_json(c)
    _add_deployment(c)
    _add_map(c)
    c.add_argument("--gain", action="store_true",
                   help="also certify the minimum gain K_min of every cell, the goal cell included; exit 1 when "
                        "--K is not above a cell's proven K_min")
    c.add_argument("--edecay", action="store_true",
                   help="also certify Lemma 3.4 by the velocity-error route (exit only through the outlet)")


def _add_kbounds(sub) -> None:
    """Add ``potnav kbounds``."""
    k = sub.add_parser("kbounds", help="per-cell sound minimum gain K (Lemma 3.3 domain); writes the K-bounds report")
    k.add_argument("input", type=Path, nargs="?", default=None, help="free space or deployment file")
    k.add_argument("--example", action="store_true", help="the built-in maze (no INPUT needed)")
    k.add_argument("--goal", type=parse_point, default=None, metavar="X,Y",
                   help="goal point (required for a free space, no default; a deployment file carries its own)")
    k.add_argument("--method", choices=_METHODS, default="auto",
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
    _add_gain_search(k)
    _add_json(k)
    _add_deployment(k)
    _add_map(k)


def _add_gain_search(p_) -> None:
    """Add the K_min search options of ``certify --gain`` and ``kbounds``, then ``--no-figures``, ``--geometry-atol``."""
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
    p_.add_argument("--no-figures", action="store_true",
                    help="write no figures (reports and certificate only; for large maps)")
    p_.add_argument("--geometry-atol", type=_nonnegative, default=0.0, metavar="LENGTH",
                    help="geometry.decomposition tolerance in map units: gaps and overlaps no wider than this "
                         "are accepted and reported (default: 0, only an exact partition is proven)")


def _add_json(p_) -> None:
    """Add ``--json``."""
    p_.add_argument("--json", action="store_true",
                    help="print the summary as one JSON document on stdout, and nothing else there")


def _add_deployment(p_) -> None:
    """Add the deployment's parameters (:func:`potnav.deployment.deploy`)."""
    p_.add_argument("--goal-radius", type=_positive, default=None, metavar="R",
                    help="radius of the goal ball, in map units (default: 1e-3 of the free space's extent)")
    p_.add_argument("--V-b", type=_positive, default=1.0, help="inlet boundary potential V_b of every cell")
    p_.add_argument("--eps-frac", type=_open_unit, default=0.5, metavar="F",
                    help="centre-blend radius, a fraction in (0, 1) of the centre's distance to the boundary")


def _add_map(p_) -> None:
    """Add the map options: occupancy grids and a disk robot's footprint (:func:`potnav.mapload.load_map`)."""
    p_.add_argument("--unknown", choices=("obstacle", "free"), default=None,
                    help="MAP may be an occupancy grid, .yaml (map_server) or .map (MovingAI); "
                         "its unknown cells are obstacles or free (default: obstacle)")
    p_.add_argument("--simplify", type=_positive, default=None, metavar="TOL",
                    help="simplify the free space by TOL map units (only removes free space; default: no simplification)")
    p_.add_argument("--robot-radius", type=_nonnegative, default=None, metavar="R",
                    help="certify a disk robot of radius R: the free space eroded by R (default: a point robot)")


def _add_tools(sub) -> None:
    """Add ``potnav report``, ``fuzz``, ``recheck`` and ``bench``."""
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
