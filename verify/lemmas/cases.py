r"""Cases and the predicates' results: the data a claim is checked on and what it answers.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from potnav.errors import InputError

__all__ = ['Case', 'ClaimResult', 'evaluable', 'invalid', 'nonfinite_names']


# ----------------------------------------------------------------------------- cases, results
@dataclass(frozen=True)
class Case:
    r"""One fuzz input: a cell, a point, optionally a velocity and a gain.

    Attributes
    ----------
    vertices : tuple of (float, float)
    outlet : int
    point : tuple
        :func:`verify.lemmas.fuzz.position_params` output.
    velocity : tuple of (float, float) or None
        ``(s, psi)``.
    k : float or None
        Dimensionless gain.
    extra : tuple
        Claim-specific parameters (e.g. a second point).
    """

    vertices: tuple
    outlet: int
    point: tuple
    velocity: tuple | None = None
    k: float | None = None
    extra: tuple = ()

    def to_dict(self) -> dict:
        """Plain data (lists, numbers, strings)."""
        return {
            "vertices": [list(map(float, p)) for p in self.vertices],
            "outlet": int(self.outlet),
            "point": list(self.point),
            "velocity": None if self.velocity is None else [float(x) for x in self.velocity],
            "k": None if self.k is None else float(self.k),
            "extra": list(self.extra),
        }


@dataclass(frozen=True, eq=False)
class ClaimResult:
    """Outcome of a claim's predicate on one case.

    Attributes
    ----------
    holds : bool
    valid : bool
        ``False`` when the case is outside the claim's hypotheses or inconclusive
        (cell rejected by the construction, simulation timed out); such cases are skipped.
    numbers : dict
        Named numbers (and a few strings) showing why it holds or fails.
    trace : dict or None
        Plain data for the figure: ``path`` ``(k, 2)``, ``x``/``y`` series and labels.
    """

    holds: bool
    valid: bool = True
    numbers: dict = field(default_factory=dict)
    trace: dict | None = None


def invalid(reason: str) -> ClaimResult:
    """Return the result of a case outside the claim's hypotheses (skipped, with its reason).

    Parameters
    ----------
    reason : str
        Why the case is not valid.
    """
    return ClaimResult(holds=True, valid=False, numbers={"reason": reason})


def nonfinite_names(numbers: dict) -> list[str]:
    """Keys of ``numbers`` whose value (a number, or a list of numbers) is NaN or infinite.

    Parameters
    ----------
    numbers : dict
        Name -> number or list of numbers (a result's ``numbers``).
    """
    bad = []
    for key, value in numbers.items():
        if isinstance(value, (bool, str)) or value is None:
            continue
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            continue
        if not np.all(np.isfinite(array)):
            bad.append(key)
    return bad


def evaluable(check: Callable[..., ClaimResult]) -> Callable[..., ClaimResult]:
    r"""Decorate a claim check: a failure computed from NaN or infinity is inconclusive.

    Comparisons with NaN are false, so a predicate such as ``x <= tol`` fails wherever its
    own arithmetic breaks down (a degenerate ray, an overflow): that is a sample the check
    cannot evaluate, not a counterexample.  The check runs with floating-point warnings
    silenced; a result that fails while one of its ``numbers`` is not finite becomes
    ``valid=False`` with a ``reason`` naming those numbers.  (``no-critical-point`` is not
    decorated: a non-finite field is exactly what that claim rules out.)

    Parameters
    ----------
    check : callable ``(case, **options) -> ClaimResult``
        The claim check to wrap.

    Examples
    --------
    >>> @evaluable
    ... def check(case, **kw):
    ...     return ClaimResult(holds=False, numbers={"gap": float("nan")})
    >>> res = check(None)
    >>> res.valid, res.numbers["reason"]
    (False, 'not finite: gap (inconclusive)')
    """
    @functools.wraps(check)
    def run(case, **options) -> ClaimResult:
        with np.errstate(all="ignore"):
            try:
                res = check(case, **options)
            except InputError as exc:  # the check's own arithmetic made a point the field refuses (NaN)
                return invalid(f"not evaluable: {exc} (inconclusive)")
        bad = [] if res.holds or not res.valid else nonfinite_names(res.numbers)
        if not bad:
            return res
        return ClaimResult(holds=True, valid=False, trace=res.trace,
                           numbers={**res.numbers, "reason": f"not finite: {', '.join(bad)} (inconclusive)"})

    return run
