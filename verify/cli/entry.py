"""The ``potnav`` entry point: parse, reject ignored options, run the subcommand, report a failure in one line."""

from __future__ import annotations

import logging
import sys

from verify.cli.common import output, progress_bar
from verify.cli.errors import report_failure
from verify.cli.given import given_options, reject_ignored
from verify.cli.parser import build_parser

__all__ = ["main"]


def main(argv=None) -> int:
    """Run the ``potnav`` command; return its exit code.

    Never raises (but ``SystemExit`` from ``--help``): bad input is one line on stderr and
    exit 2; SIGINT is ``potnav: interrupted`` and exit 130; any other exception is one line
    ``potnav: internal error: ...`` naming a log file with the traceback, and exit 1.

    Parameters
    ----------
    argv : list of str, optional
        The command line without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 success, 1 a run that did not succeed or an internal error, 2 bad
        input, 130 interrupted.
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
        reject_ignored(args)
        return _dispatch(args)
    except KeyboardInterrupt:
        print("potnav: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        return report_failure(exc, argv)


def _dispatch(args) -> int:
    """Run the subcommand ``args.command``; return its exit code."""
    if args.command == "demo":
        from verify.demo import run_demo

        with output(args, args.out) as tmp:
            rc = run_demo(out=tmp, K=args.K, shown=args.out,
                          progress=lambda label, total: progress_bar(args, label, total=total))
        return rc
    if args.command in ("simulate", "certify", "kbounds", "report"):
        from verify.cli import cmd_certify, cmd_report, cmd_simulate

        if args.command == "kbounds":
            return cmd_certify.run_certify(args, kbounds=True)
        run = {"simulate": cmd_simulate.run_simulate, "certify": cmd_certify.run_certify,
               "report": cmd_report.run_report}[args.command]
        return run(args)
    if args.command == "recheck":
        from verify.recheck import main as recheck_main

        return recheck_main([str(args.certificate)])
    if args.command == "fuzz":
        from verify.lemmas import fuzz_cli

        return fuzz_cli.run(args, output=lambda path: output(args, path))
    if args.command == "bench":
        return _bench(args)
    raise AssertionError(f"unhandled command {args.command}")  # pragma: no cover


def _bench(args) -> int:
    """``potnav bench``: the suites asked for (all by default), ``bench.json`` with ``--out``."""
    from verify.bench import SUITES, run_bench

    suites = tuple(dict.fromkeys(args.suite)) if args.suite else SUITES
    if args.out is None:
        return run_bench(quick=args.quick, suites=suites)
    with output(args, args.out) as tmp:
        rc = run_bench(quick=args.quick, out=tmp, shown=args.out, suites=suites)
    return rc
