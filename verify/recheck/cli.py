r"""``potnav recheck``: an independent checker of every proven claim of a ``certificate.json``.

The package :mod:`verify.recheck` imports nothing of potnav, nothing else of :mod:`verify`, and no
solver: the standard library and numpy only (numpy for the outward-rounded interval field,
:mod:`verify.recheck.enclosure`).  It re-decides each claim from the data the certificate carries
and answers per claim

* ``confirmed``: re-derived here (exact integer / rational arithmetic on the recorded floats, and
  outward-rounded interval enclosures of the recorded field);
* ``rejected``: the recorded data contradicts the claim (the reason says where);
* ``not re-checkable``: the certificate does not carry what a re-derivation needs (the reason
  says what is missing);
* ``not a proof (<status>)``: the certificate itself does not claim a proof (``estimated``,
  ``falsified``, ...); never confirmed.

The claims: :mod:`~verify.recheck.geometry` (partition and goal, exact), :mod:`~verify.recheck.order`
(prepares graph, outlets, automaton), :mod:`~verify.recheck.sos` (SOS containment from the Gram
matrices, exact ``LDL^T``), :mod:`~verify.recheck.handoff` (hand-offs: the field re-enclosed, the
braking margins in exact rationals), :mod:`~verify.recheck.gain` (``gain.orientation``: the recorded
bisection tree decoded, its cover of ``Omega`` checked, every leaf re-bounded with the interval Taylor
field of :mod:`~verify.recheck.series`).  ``gain.edecay`` is not re-checkable (its ``gamma`` bounds
rest on a float ``gamma`` at an anchor, an assumption the certificate states).

Examples
--------
>>> cell = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
>>> doc = {"format": "potnav-certificate", "goal_cell": 0, "inputs": {"goal": [0.5, 0.5]},
...        "cells": [{"id": 0, "vertices": cell, "outlet": None, "target": None}],
...        "free_space": {"parts": [{"component": 0, "rings": [[p[:] for p in cell]]}]},
...        "checks": [{"name": "geometry.decomposition", "status": "proven"}]}
>>> [(v.name, v.verdict) for v in recheck(doc)]
[('geometry.decomposition', 'confirmed')]
>>> cell[2] = [1.0, 1.000001]  # the cell nudged by 1e-6: a gap between cell and free space
>>> recheck(doc)[0]
Verdict(name='geometry.decomposition', verdict='rejected', reason='edge piece ...')
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from verify.recheck import gain, geometry, handoff, order
from verify.recheck.base import CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Geo, Verdict
from verify.recheck.handoff import handoff_outlets
from verify.recheck.sos import sos_verdicts

__all__ = ["recheck", "recheck_file", "format_table", "add_arguments", "run", "main"]

_CHECKS = {
    **geometry.CLAIMS, **order.CLAIMS, **handoff.CLAIMS, **gain.CLAIMS,
    "gain.edecay": order.not_recorded("its gamma lower bounds start from a float gamma at an anchor, widened by "
                                      "gamma_rtol * V_b (an assumption the certificate states), and this checker "
                                      "encloses X, not gamma itself"),
}


def recheck(doc: dict, *, base=None) -> list[Verdict]:
    """One :class:`Verdict` per check of ``doc`` (a parsed certificate), in its order.

    Parameters
    ----------
    doc : dict
        The certificate.
    base : path-like, optional, keyword-only
        Its folder (where ``automaton.json`` is read from).

    Raises
    ------
    BadCertificate
        Not a certificate this checker can read.
    """
    if not isinstance(doc, dict) or doc.get("format") != "potnav-certificate":
        raise BadCertificate("not a potnav certificate (format is not 'potnav-certificate')")
    checks = doc.get("checks")
    if not isinstance(checks, list) or not all(isinstance(c, dict) and "name" in c for c in checks):
        raise BadCertificate("'checks' must be a list of checks")
    geo = Geo(doc)
    out = []
    for c in checks:
        name, status = str(c["name"]), c.get("status")
        if status != "proven":
            out.append(Verdict(name, f"not a proof ({status})", str(c.get("message", ""))))
            continue
        fn = _CHECKS.get(name)
        if fn is None:
            out.append(Verdict(name, NOT_RECHECKABLE, "no independent re-derivation of this claim here"))
            continue
        v, why = fn(geo, doc, c, base) if name.startswith("automaton.") else fn(geo, doc, c)
        out.append(Verdict(name, v, why))
    return out + sos_verdicts(doc, geo) + handoff_outlets(doc, geo, out)


def recheck_file(path) -> list[Verdict]:
    """:func:`recheck` of the certificate at ``path`` (its folder is the base).

    Parameters
    ----------
    path : path-like
        A ``certificate.json``.

    Raises
    ------
    BadCertificate
        Unreadable, not JSON, or not a certificate this checker can read (one line).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise BadCertificate(f"{path}: cannot read: {exc}") from None
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise BadCertificate(f"{path}: not JSON: {exc}") from None
    try:
        return recheck(doc, base=path.parent)
    except BadCertificate as exc:
        raise BadCertificate(f"{path}: {exc}") from None
    except (TypeError, KeyError, IndexError, AttributeError, ValueError, ZeroDivisionError, OverflowError) as exc:
        raise BadCertificate(f"{path}: malformed certificate ({type(exc).__name__}: {exc})") from None


def format_table(verdicts) -> str:
    """Return the verdicts as an aligned plain-text table.

    Parameters
    ----------
    verdicts : iterable of Verdict
    """
    rows = [("claim", "verdict", "reason")] + [(v.name, v.verdict, v.reason) for v in verdicts]
    w0, w1 = (max(len(r[k]) for r in rows) for k in (0, 1))
    return "\n".join(f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in rows)


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Return the ``recheck`` options (shared by ``potnav recheck`` and ``python -m verify.recheck``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        Receives the ``certificate`` argument.
    """
    parser.add_argument("certificate", help="a certificate.json written by potnav certify")
    return parser


def run(args) -> int:
    """Print the table; 0 if nothing is rejected, 1 otherwise (bad input raises :class:`BadCertificate`).

    Parameters
    ----------
    args : argparse.Namespace
        With ``certificate``.
    """
    verdicts = recheck_file(args.certificate)
    print(format_table(verdicts))
    n = {k: sum(v.verdict == k for v in verdicts) for k in (CONFIRMED, REJECTED, NOT_RECHECKABLE)}
    print(f"{n[CONFIRMED]} confirmed, {n[REJECTED]} rejected, {n[NOT_RECHECKABLE]} not re-checkable, "
          f"{len(verdicts) - sum(n.values())} not claimed as proofs")
    return 1 if n[REJECTED] else 0


def main(argv=None) -> int:
    """``python -m verify.recheck CERTIFICATE``: exit 0, 1 (something rejected) or 2 (bad input).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).
    """
    parser = add_arguments(argparse.ArgumentParser(prog="potnav recheck", description=__doc__.splitlines()[0]))
    args = parser.parse_args(argv)
    try:
        return run(args)
    except BadCertificate as exc:
        print(f"potnav: error: {exc}", file=sys.stderr)
        return 2
