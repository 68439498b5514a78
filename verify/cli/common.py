"""What the runners of the ``potnav`` subcommands share: output folders, progress bars, option groups, JSON.

Each takes the parsed command line ``args`` (an :class:`argparse.Namespace` from
:func:`verify.cli.parser.build_parser`, with ``args.argv`` the command line).
"""

from __future__ import annotations

import json
import shlex

from potnav.errors import InputError
from verify.outdir import output_folder

__all__ = ["gain_options", "load_options", "output", "print_json", "progress_bar"]


def output(args, path):
    """Return :func:`verify.outdir.output_folder` for ``path``, recording the command line.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (its ``argv`` is recorded in the folder's manifest).
    path : path-like
        The output folder.

    Returns
    -------
    contextlib.AbstractContextManager
        Entered, the temporary folder to write into; swapped in for ``path`` on success.
    """
    return output_folder(path, command=shlex.join(["potnav", *args.argv]))


def progress_bar(args, label: str, *, total: int, delay: float = 0.0):
    """Make a :class:`verify.progress.Progress` on stderr: shown on a terminal, elsewhere only with ``-v``.

    ``--quiet`` silences it everywhere.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``verbose``, ``quiet``).
    label : str
        The bar's label.
    total : int
        The number of steps.
    delay : float, optional
        Seconds of silence before the bar first shows (default 0).

    Returns
    -------
    verify.progress.Progress
        The bar, a context manager.
    """
    from verify.progress import Progress, shown_for

    return Progress(label, total=total, delay=delay, enabled=shown_for(args))


def load_options(args) -> tuple[dict, dict]:
    """Return the map options and the deployment options given on the command line.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line, with its map and deployment options.

    Returns
    -------
    map_options : dict
        ``unknown``, ``simplify``, ``robot_radius`` of :func:`potnav.mapload.load_map`.
    deploy_options : dict
        ``goal_radius``, ``V_b``, ``eps_frac`` of :func:`potnav.deployment.deploy`.
    """
    return ({"unknown": args.unknown, "simplify": args.simplify, "robot_radius": args.robot_radius},
            {"goal_radius": args.goal_radius, "V_b": args.V_b, "eps_frac": args.eps_frac})


def gain_options(args) -> dict:
    """Return the gain options of ``certify --gain`` / ``kbounds``, validated before any work.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``certify --gain`` or ``kbounds``.

    Returns
    -------
    dict
        The ``gain`` argument of :func:`verify.certify.certify`.

    Raises
    ------
    InputError
        For an empty orientation range or options :func:`verify.certify.check_gain_options` rejects.
    """
    from verify.certify import check_gain_options

    if not args.theta_lo < args.theta_hi:
        raise InputError("need 0 < --theta-lo < --theta-hi <= pi/2")
    opts = {"delta_frac": args.delta_frac, "goal_delta_frac": args.goal_delta_frac, "theta_lo": args.theta_lo,
            "theta_hi": args.theta_hi, "speed_ratio": tuple(args.speed_ratio), "rtol": args.gain_rtol,
            **({"max_boxes": args.gain_budget} if args.gain_budget is not None else {})}
    check_gain_options(opts)
    return opts


def print_json(obj) -> None:
    """Print ``obj`` as one JSON document on stdout (numpy and non-finite numbers as :func:`verify.result.plain`).

    Parameters
    ----------
    obj : object
        Plain data (dicts, lists, numbers, strings, numpy scalars and arrays).
    """
    from verify.result import plain

    print(json.dumps(plain(obj), indent=1, sort_keys=True, allow_nan=False))
