r"""Running a claim: Hypothesis searches for a counterexample, deterministically for a seed.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from hypothesis import HealthCheck, Phase, Verbosity, find, reject, settings
from hypothesis.errors import NoSuchExample, Unsatisfiable

from potnav.errors import InputError
from verify.lemmas.cases import ClaimResult
from verify.lemmas.claims import CLAIMS, Claim
from verify.lemmas.construction import PAPER, Construction
from verify.lemmas.hypothesis_hook import without_local_constants
from verify.result import Status

__all__ = ['ClaimReport', 'run_claim', 'search_settings']


# ----------------------------------------------------------------------------- runner
@dataclass(frozen=True, eq=False)
class ClaimReport:
    """Outcome of fuzzing one claim.

    Attributes
    ----------
    id, statement : str
    original, expected_to_fail : bool
    falsified : bool
    examples : int
        Valid examples checked before stopping (all of them if not falsified).
    inconclusive : int
        Cases skipped (outside the hypotheses, rejected cells, timeouts).
    counterexample : dict or None
        The shrunk :class:`Case` as plain data.
    result : ClaimResult or None
        The predicate's result on the counterexample.
    construction : str
    seed : int
    """

    id: str
    statement: str
    original: bool
    expected_to_fail: bool
    falsified: bool
    examples: int
    inconclusive: int
    counterexample: dict | None
    result: ClaimResult | None
    construction: str
    seed: int

    @property
    def status(self) -> Status:
        """``falsified`` with a counterexample, else ``estimated``.

        No counterexample in ``examples`` random cases is evidence, not a proof.
        """
        return Status.FALSIFIED if self.falsified else Status.ESTIMATED

    @property
    def holds(self) -> bool:
        """True when no counterexample was found (:attr:`Status.holds`)."""
        return self.status.holds

    def to_dict(self) -> dict:
        """Plain data of ``fuzz.json``: the report, the predicate's numbers and trace, the summary."""
        res = self.result
        return {
            "id": self.id, "statement": self.statement, "original": self.original,
            "expected_to_fail": self.expected_to_fail, "falsified": self.falsified, "examples": self.examples,
            "inconclusive": self.inconclusive, "counterexample": self.counterexample,
            "numbers": None if res is None else res.numbers, "trace": None if res is None else res.trace,
            "summary": self.summary(),
        }

    def summary(self) -> str:
        """One line: ``no counterexample in N examples`` or ``FALSIFIED ...``."""
        if not self.falsified:
            return f"{self.id}: no counterexample in {self.examples} examples"
        nums = {k: v for k, v in self.result.numbers.items() if not isinstance(v, list)}
        tag = " (expected)" if self.expected_to_fail else ""
        return f"{self.id}: FALSIFIED{tag} after {self.examples} examples: {nums}"


def search_settings(*, max_examples: int, shrink: bool = True) -> settings:
    """Hypothesis settings of :func:`run_claim`, every setting explicit.

    The parent is Hypothesis's built-in ``default`` profile, not the loaded one; every
    setting Hypothesis has is also given here, so a profile loaded by the caller (the test
    suite's ``ci``, with ``derandomize=True``) changes nothing.

    Parameters
    ----------
    max_examples : int, keyword-only
        Valid examples to try.
    shrink : bool, keyword-only
        Shrink a counterexample found (phases ``shrink`` on).

    Examples
    --------
    >>> s = search_settings(max_examples=7)
    >>> s.max_examples, s.derandomize, s.database
    (7, False, None)
    """
    phases = (Phase.generate, Phase.shrink) if shrink else (Phase.generate,)
    return settings(settings.get_profile("default"), max_examples=int(max_examples), derandomize=False,
                    database=None, verbosity=Verbosity.quiet, phases=phases, stateful_step_count=50,
                    report_multiple_bugs=False, suppress_health_check=list(HealthCheck), deadline=None,
                    print_blob=False, backend="hypothesis")


def _falsifier(claim: Claim, construction: Construction, n: int, shrink_calls: int, progress):
    """Return Hypothesis's condition (True on a failing case) and the counts it keeps.

    ``counts``: ``valid`` cases before the first failure, ``invalid`` (rejected) cases, and
    ``after`` it the number of shrinking calls (past ``shrink_calls`` every case passes).
    """
    counts = {"valid": 0, "invalid": 0, "after": None}
    failing: set = set()

    def condition(case):
        if case in failing:
            return True
        if counts["after"] is not None:
            counts["after"] += 1
            if counts["after"] > shrink_calls:
                return False
        res = claim.check(case, construction=construction)
        if not res.valid:
            counts["invalid"] += 1
            reject()
        if counts["after"] is None:
            counts["valid"] += 1
            if progress is not None:
                progress(counts["valid"], n)
        if not res.holds:
            failing.add(case)
            if counts["after"] is None:
                counts["after"] = 0
        return not res.holds

    return condition, counts


def run_claim(
    claim: Claim | str,
    *,
    examples: int | None = None,
    seed: int = 0,
    construction: Construction = PAPER,
    pool=None,
    shrink_calls: int = 200,
    shrink: bool = True,
    progress=None,
) -> ClaimReport:
    r"""Search for a counterexample to ``claim`` with :func:`hypothesis.find`.

    Deterministic for a seed, whatever the caller loaded: no database, a seeded
    ``random.Random``, a shrink budget counted in predicate calls (``shrink_calls``), not
    seconds, every Hypothesis setting given explicitly (:func:`search_settings`; nothing
    inherited from the loaded profile) and without Hypothesis's pool of constants
    collected from the local modules that happen to be imported (which differs between
    the test suite and the CLI).

    Parameters
    ----------
    claim : Claim or str
    examples : int, optional
        Valid examples to try (default ``claim.examples``).
    seed : int
    construction : Construction
        The construction under test (:data:`PAPER` or a :data:`MUTANTS` entry).
    pool : list of (ndarray, int), optional
        Cells to draw from instead of random cells.
    shrink_calls : int
        Predicate calls allowed after the first failure.
    shrink : bool
        Run Hypothesis's shrink phase.
    progress : callable, optional
        ``progress(done, total)`` after each valid example.

    Returns
    -------
    ClaimReport

    Raises
    ------
    InputError
        Unknown claim id or non-positive ``examples``.

    Examples
    --------
    >>> rep = run_claim("harmonic", examples=5, seed=1)
    >>> rep.falsified, rep.examples
    (False, 5)
    """
    if isinstance(claim, str):
        if claim not in CLAIMS:
            raise InputError(f"unknown claim {claim!r}; known: {', '.join(CLAIMS)}")
        claim = CLAIMS[claim]
    n = claim.examples if examples is None else int(examples)
    if n <= 0:
        raise InputError(f"examples must be positive, got {n}")
    condition, counts = _falsifier(claim, construction, n, shrink_calls, progress)
    cfg = search_settings(max_examples=n, shrink=shrink)
    salt = sum((i + 1) * ord(ch) for i, ch in enumerate(claim.id))
    rng = random.Random(int(seed) * 1_000_003 + salt)
    try:
        with without_local_constants():
            case = find(claim.strategy(pool), condition, settings=cfg, random=rng)
    except (NoSuchExample, Unsatisfiable):  # none found; or Hypothesis gave up on an over-filtered strategy
        case = None
    res = claim.check(case, construction=construction) if case is not None else None
    return ClaimReport(
        id=claim.id, statement=claim.statement, original=claim.original,
        expected_to_fail=claim.expected_to_fail, falsified=case is not None, examples=counts["valid"],
        inconclusive=counts["invalid"], counterexample=None if case is None else case.to_dict(),
        result=res, construction=construction.name, seed=int(seed),
    )
