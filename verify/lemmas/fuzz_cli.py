r"""The ``potnav fuzz`` subcommand: search for counterexamples to the paper's lemmas.

Wire it into :mod:`verify.cli` with ``fuzz_cli.add_parser(sub)`` and dispatch
``args.command == "fuzz"`` to :func:`run`.

Exit status: ``0`` when the run completed and no claim was falsified except the
variants marked expected-to-fail (``lemma-3.3-K``, ``lemma-3.4-K``); ``1`` when some other
claim was FALSIFIED (a paper claim or a construction property); ``2`` for bad input
(unknown claim, unreadable map: :class:`potnav.errors.PotnavError`).

Notation
--------
========  ===============================================
``N``     valid examples per claim (``--examples``)
``S``     seed; the same seed gives the same bytes
========  ===============================================

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(prog="potnav")
>>> sub = p.add_subparsers(dest="command")
>>> add_parser(sub)
>>> args = p.parse_args(["fuzz", "--lemma", "harmonic", "--examples", "3", "--quiet"])
>>> args.lemma, args.examples, args.seed
(['harmonic'], 3, 0)
>>> p.parse_args(["fuzz", "--lemma", "a", "b", "--lemma", "c"]).lemma
['a', 'b', 'c']
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from potnav.errors import InputError, PotnavError

__all__ = ["add_parser", "run", "fuzz"]

log = logging.getLogger(__name__)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {v}")
    return v


def add_parser(subparsers, *, quiet: bool = True) -> None:
    """Add the ``fuzz`` subparser (with its options) to ``subparsers``.

    ``quiet=False`` leaves ``--quiet`` out: the caller's subparsers already take it
    (:mod:`verify.cli` gives every subcommand ``-v``/``-q``).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers`` returned.
    quiet : bool, keyword-only
        Add ``--quiet`` (default True).
    """
    f = subparsers.add_parser("fuzz", help="fuzz the paper's lemmas with hypothesis; report counterexamples")
    f.add_argument("--lemma", action="extend", nargs="+", default=None, metavar="ID",
                   help="claim ids: --lemma A B or --lemma A --lemma B (default: all). See --list")
    f.add_argument("--examples", type=_positive_int, default=None, metavar="N",
                   help="valid examples per claim (default: each claim's own)")
    f.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default: 0)")
    f.add_argument("--out", type=Path, default=None, metavar="DIR", help="write fuzz.json, fuzz.md, figures (default: print only)")
    f.add_argument("--cell-from", type=Path, default=None, metavar="MAP",
                   help="draw cells from this deployment file, or from the deployment of this free-space file "
                        "(default: generated cells)")
    f.add_argument("--mutant", default=None, metavar="NAME",
                   help="fuzz a deliberately broken construction (no-feedforward, wrong-outlet-angle, folded-phi; default: none, the paper's)")
    f.add_argument("--shrink-calls", type=_positive_int, default=200, metavar="C",
                   help="predicate calls allowed for shrinking a counterexample (default: 200)")
    f.add_argument("--list", action="store_true", help="list the claims and exit")
    if quiet:
        f.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _cell_pool(path) -> list:
    """``(vertices, outlet)`` of the outlet cells of a deployment file, or of a map's deployment."""
    import numpy as np

    from verify.lemmas.fuzz import cells_from_map
    from verify.model.deployfile import DeploymentSpec, looks_like_deployment_file

    if not looks_like_deployment_file(path):
        return cells_from_map(path)
    spec = DeploymentSpec.load(path)
    pool = [(np.asarray(c, dtype=float), int(o)) for c, o in zip(spec.cells, spec.outlet) if o is not None]
    if not pool:
        raise InputError(f"{path}: the deployment has no cell with an outlet")
    return pool


def fuzz(*, lemmas=None, examples=None, seed: int = 0, cell_from=None, mutant=None,
         shrink_calls: int = 200, quiet: bool = True, stream=None) -> dict:
    """Run the claims and return the plain-data report (see :mod:`reports.fuzz`).

    Parameters
    ----------
    lemmas : list of str, optional
        Claim ids (default: all).
    examples : int, optional
    seed : int
    cell_from : path-like, optional
    mutant : str, optional
        A :data:`verify.lemmas.claims.MUTANTS` key.
    shrink_calls : int
    quiet : bool
        No progress bar.
    stream : file, optional
        Progress stream (default stderr).

    Returns
    -------
    dict
        ``{"command", "seed", "construction", "claims": [entry, ...]}``; entries keep
        their ``trace`` for the figures.

    Raises
    ------
    InputError
        Unknown claim or mutant; map errors from :func:`verify.lemmas.fuzz.cells_from_map`.

    Examples
    --------
    >>> rep = fuzz(lemmas=["harmonic"], examples=3)
    >>> rep["claims"][0]["falsified"], rep["claims"][0]["examples"]
    (False, 3)
    """
    from verify.lemmas.claims import CLAIMS
    from verify.lemmas.construction import MUTANTS, PAPER
    from verify.lemmas.runner import run_claim
    from verify.progress import Progress

    ids = list(lemmas) if lemmas else list(CLAIMS)
    unknown = [i for i in ids if i not in CLAIMS]
    if unknown:
        raise InputError(f"unknown claim(s) {', '.join(unknown)}; known: {', '.join(CLAIMS)}")
    if mutant is not None and mutant not in MUTANTS:
        raise InputError(f"unknown mutant {mutant!r}; known: {', '.join(MUTANTS)}")
    construction = PAPER if mutant is None else MUTANTS[mutant]
    pool = _cell_pool(cell_from) if cell_from is not None else None
    entries = []
    for cid in ids:
        n = examples if examples is not None else CLAIMS[cid].examples
        with Progress(f"fuzz {cid}", total=n, stream=stream, enabled=not quiet) as bar:
            rep = run_claim(cid, examples=n, seed=seed, construction=construction, pool=pool,
                            shrink_calls=shrink_calls, progress=bar.update)
        entries.append(rep.to_dict())
    cmd = ["potnav", "fuzz", "--seed", str(seed)]
    for cid in (lemmas or []):
        cmd += ["--lemma", cid]
    if examples is not None:
        cmd += ["--examples", str(examples)]
    if cell_from is not None:
        cmd += ["--cell-from", str(cell_from)]
    if mutant is not None:
        cmd += ["--mutant", mutant]
    return {"command": " ".join(cmd), "seed": int(seed), "construction": construction.name, "claims": entries}


def run(args, *, output=None) -> int:
    """Execute ``potnav fuzz``; return the exit status (see the module docstring).

    ``output(path)`` is a context manager that yields the folder to write ``--out``'s
    files into (the CLI's :func:`verify.outdir.output_folder`; default: ``path`` itself).
    It is entered before the fuzzing starts, so a bad ``--out`` fails before any work.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``potnav fuzz`` arguments.
    output : callable, optional, keyword-only
        ``output(path)``: a context manager yielding the folder for ``--out``.
    """
    import contextlib

    if output is None:
        output = contextlib.nullcontext
    from reports.fuzz import write_fuzz_report
    from verify.lemmas.claims import CLAIMS
    from verify.progress import shown_for

    if args.list:
        for c in CLAIMS.values():
            tag = "paper" if c.original else ("variant, expected to fail" if c.expected_to_fail else "construction")
            print(f"{c.id:22s} [{tag}] {c.statement}")
        return 0
    try:
        with output(args.out) if args.out is not None else contextlib.nullcontext() as folder:
            report = fuzz(lemmas=args.lemma, examples=args.examples, seed=args.seed, cell_from=args.cell_from,
                          mutant=args.mutant, shrink_calls=args.shrink_calls, quiet=not shown_for(args))
            if folder is not None:
                write_fuzz_report(report, folder)
    except PotnavError as exc:
        print(f"potnav: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"potnav: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    bad = False
    for e in report["claims"]:
        print(e["summary"])
        if e["falsified"] and not e["expected_to_fail"]:
            bad = True
    n_f = sum(e["falsified"] for e in report["claims"])
    print(f"{len(report['claims'])} claims, {n_f} falsified"
          + (f"; report in {args.out}" if args.out is not None else ""))
    return 1 if bad else 0
