"""Which options the user gave, and the rule that an option a command would ignore is an error.

``potnav certify x.wkt --hybrid-runs 10`` without ``--V-max``/``--U-max`` is rejected before any
work (exit 2), naming the option and why it would be ignored, rather than silently ignored.
"""

from __future__ import annotations

import argparse

from potnav.errors import InputError
from verify.cli.parser import build_parser

__all__ = ["flag", "given_options", "reject_ignored"]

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


def flag(dest: str) -> str:
    """Return the option of the dest ``dest`` (``"V_max"`` -> ``"--V-max"``).

    Parameters
    ----------
    dest : str
        An argparse dest.

    Returns
    -------
    str
        The option as the user types it.
    """
    return "--" + dest.replace("_", "-")


def _ignored_by_deployment_file(args) -> str | None:
    """Name an option that a deployment file makes moot (its goal, cells and parameters are its own)."""
    source = args.map if args.command == "simulate" else args.input
    if source is None or not args.given & {"goal", "method", *_DEPLOY_OPTIONS}:
        return None
    from verify.model.deployfile import looks_like_deployment_file

    if not looks_like_deployment_file(source):
        return None
    opt = flag(next(d for d in ("goal", "method", *_DEPLOY_OPTIONS) if d in args.given))
    return f"{opt} would be ignored: {source} is a deployment file, which carries its own goal and cells"


def _ignored_by_certify(args) -> str | None:
    """Name a limits, speed-profile or gain option of ``certify`` that its other options make moot."""
    given, limits = args.given, args.given & {"V_max", "U_max"}
    for dest in ("hybrid_runs", "speed_profile"):
        if dest in given and not limits:
            return f"{flag(dest)} would be ignored without --V-max/--U-max"
    if "speed_profile" in given and args.kind != "speed":
        return "--speed-profile would be ignored without --kind speed"
    gain_given = [d for d in _GAIN_OPTIONS if d in given]
    if gain_given and not args.gain:
        return f"{flag(gain_given[0])} would be ignored without --gain (or use potnav kbounds)"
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
        reason = f"{flag(scen[0])} would be ignored without --scen"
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
            reason = f"{flag(other[0])} would be ignored: --list only lists the claims"
    if reason is None and cmd == "simulate":
        reason = _ignored_by_simulate(args)
    return reason


def reject_ignored(args) -> None:
    """Raise :class:`InputError` (exit 2, before any work) for an option that the command would ignore.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line, with ``args.given`` (:func:`given_options`).

    Raises
    ------
    InputError
        Naming the first such option and why it would be ignored.
    """
    reason = _ignored(args)
    if reason is not None:
        raise InputError(reason)

