r"""Results of checks: what was claimed, how, with which numbers, and its status.

One vocabulary, :class:`Status`, and one protocol, :class:`Result` (``status``, ``holds``,
``to_dict``), for every check and certificate part: :class:`CheckResult`,
:class:`verify.gain.GainBound`, :class:`verify.edecay.EDecayCertificate`,
:class:`verify.lemmas.ClaimReport`.  ``Status`` is a :class:`str` enum, so a status is written to
JSON as its plain value and compares equal to it.

A failed verification is a returned :class:`CheckResult` with status
``falsified`` (and its counterexample in ``evidence``), never an exception.

Statuses
--------
=============  =============================================================
``proven``     a sound computation shows the property (exact, or a bound)
``estimated``  sampling supports it; ``evidence`` states the confidence
``falsified``  a counterexample was found; ``evidence`` holds it
``failed``     the check could not be carried out (solver failure, ...)
``unknown``    neither proven nor falsified
=============  =============================================================
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import Any, Protocol, runtime_checkable

import numpy as np

from potnav.errors import InputError

__all__ = ["Status", "Result", "CheckResult", "plain"]


class Status(StrEnum):
    """The status of a check or a certificate part (table in the module docstring).

    Examples
    --------
    >>> Status("proven") is Status.PROVEN, Status.PROVEN == "proven", Status.ESTIMATED.holds
    (True, True, True)
    >>> Status.FAILED, f"{Status.FAILED}"
    ('failed', 'failed')
    >>> [s.value for s in Status]
    ['proven', 'estimated', 'falsified', 'failed', 'unknown']
    >>> Status.parse("maybe")
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: status must be one of ('proven', 'estimated', 'falsified', 'failed', 'unknown'), got 'maybe'
    """

    PROVEN = "proven"
    ESTIMATED = "estimated"
    FALSIFIED = "falsified"
    FAILED = "failed"
    UNKNOWN = "unknown"

    def __repr__(self) -> str:
        """Return the plain value's repr: a status prints (and ``!r``-formats) as its string did."""
        return repr(self.value)

    @property
    def holds(self) -> bool:
        """True for ``proven`` and (sampling supports it) ``estimated``."""
        return self in (Status.PROVEN, Status.ESTIMATED)

    @classmethod
    def parse(cls, value) -> "Status":
        """Return the member of ``value`` (a member or its string); :class:`InputError` otherwise.

        Parameters
        ----------
        value : Status or str
            A member, or its string (``"proven"``, ``"estimated"``, ...).

        Returns
        -------
        Status
            The member.
        """
        try:
            return cls(value)
        except ValueError:
            raise InputError(f"status must be one of {tuple(s.value for s in cls)}, got {value!r}") from None


@runtime_checkable
class Result(Protocol):
    """What every check and certificate part offers: a :class:`Status`, ``holds``, plain data.

    Examples
    --------
    >>> isinstance(CheckResult("x", "proven", "m", "ok"), Result)
    True
    """

    status: Status

    @property
    def holds(self) -> bool:
        """True when ``status.holds``."""

    def to_dict(self) -> dict:
        """Plain data for ``certificate.json``."""


def plain(value: Any) -> Any:
    """Convert numpy scalars/arrays, tuples and mappings to JSON-ready plain data.

    Non-finite floats become the strings ``"inf"``, ``"-inf"`` and ``"nan"``.

    Parameters
    ----------
    value : object
        Nested mappings, sequences, numpy scalars and arrays, numbers, strings.

    Returns
    -------
    object
        The same data as dicts (string keys), lists, ints, floats, strings, bools and ``None``.

    Examples
    --------
    >>> plain({"a": np.float64(1.5), "b": (np.int64(2), np.array([3.0, np.inf]))})
    {'a': 1.5, 'b': [2, [3.0, 'inf']]}
    """
    kind = type(value)
    if kind is str or kind is int or kind is bool or value is None or (kind is float and math.isfinite(value)):
        return value  # already plain (most leaves): what the conversions below would return
    if isinstance(value, (MappingProxyType, dict)):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        if math.isfinite(v):
            return v
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(value, str):
        return str(value)  # a Status becomes its plain value
    raise InputError(f"cannot serialise {type(value).__name__} in a check result")


@dataclass(frozen=True)
class CheckResult:
    r"""One check's outcome.

    Attributes
    ----------
    name : str
        Stable identifier, e.g. ``"order.in_tree"``.
    status : Status
        A :class:`Status` (its string value is accepted).
    method : str
        How it was decided.
    message : str
        One line for people.
    evidence : mapping
        Plain data (numbers, lists, strings): the numbers behind the status,
        the counterexample when falsified.
    cells : tuple of int
        Cells the result is about (empty for global checks).

    Examples
    --------
    >>> r = CheckResult("order.acyclic", "falsified", "networkx.find_cycle", "cycle 0 -> 1 -> 0",
    ...                 {"cycle": [0, 1]}, cells=(0, 1))
    >>> r.holds, r.to_dict()["evidence"]
    (False, {'cycle': [0, 1]})
    """

    name: str
    status: Status
    method: str
    message: str
    evidence: Any = field(default_factory=dict)
    cells: tuple = ()

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        object.__setattr__(self, "status", Status.parse(self.status))
        object.__setattr__(self, "evidence", MappingProxyType(plain(dict(self.evidence))))
        object.__setattr__(self, "cells", tuple(int(c) for c in self.cells))

    @property
    def holds(self) -> bool:
        """True when the property is proven or (for estimates) supported."""
        return self.status.holds

    def to_dict(self) -> dict:
        """Plain-data form (for ``certificate.json``)."""
        return {
            "name": self.name,
            "status": self.status.value,
            "method": self.method,
            "message": self.message,
            "cells": list(self.cells),
            "evidence": plain(self.evidence),
        }

    def to_json(self) -> str:
        """Canonical JSON (sorted keys)."""
        return json.dumps(self.to_dict(), sort_keys=True)
