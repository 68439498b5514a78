"""What every part of the checker shares: the verdicts, the reading of numbers and the exact geometry.

Every float of the certificate is a dyadic rational, so all coordinates are scaled by one power of
two ``S`` to integers (:class:`Geo`) and every geometric predicate is integer arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CONFIRMED", "REJECTED", "NOT_RECHECKABLE", "BadCertificate", "Verdict"]

CONFIRMED, REJECTED, NOT_RECHECKABLE = "confirmed", "rejected", "not re-checkable"


class BadCertificate(ValueError):
    """The input is not a certificate this checker can read (a one-line reason)."""


@dataclass(frozen=True)
class Verdict:
    """The answer for one claim: ``name``, ``verdict`` and a one-line ``reason``."""

    name: str
    verdict: str
    reason: str


# ---------------------------------------------------------------- reading the certificate

def num(v, what: str) -> float:
    """``v`` as a float (a finite JSON number), else :class:`BadCertificate` naming ``what``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BadCertificate(f"{what}: expected a finite number, got {v!r}")
    return float(v)


def _ring(pts, what: str) -> list:
    if not isinstance(pts, list) or len(pts) < 3:
        raise BadCertificate(f"{what}: expected a list of at least 3 points")
    out = []
    for p in pts:
        if not isinstance(p, list) or len(p) != 2:
            raise BadCertificate(f"{what}: a point must be [x, y], got {p!r}")
        out.append((num(p[0], what), num(p[1], what)))
    return out


class Geo:
    """The certificate's geometry scaled by one power of two ``S`` to exact integer points."""

    def __init__(self, doc: dict):
        cells = doc.get("cells")
        if not isinstance(cells, list) or not cells:
            raise BadCertificate("certificate has no cells")
        self.n = len(cells)
        raw = [_ring(c.get("vertices") if isinstance(c, dict) else None, f"cell {i}") for i, c in enumerate(cells)]
        raw += [_ring(c.get("vertices"), f"unreachable cell {c.get('id')}") for c in doc.get("unreachable_cells") or []]
        self.target = [c.get("target") for c in cells]
        self.outlet = [c.get("outlet") for c in cells]
        self.goal_cell = doc.get("goal_cell")
        goal = (doc.get("inputs") or {}).get("goal")
        self.goal = None if goal is None else _ring([goal] * 3, "inputs.goal")[0]
        fs = doc.get("free_space")
        self.parts = None
        if isinstance(fs, dict) and isinstance(fs.get("parts"), list):
            self.parts = [(p.get("component"), [_ring(r, f"free_space part {k}") for r in p.get("rings") or []])
                          for k, p in enumerate(fs["parts"])]
        floats = [x for r in raw for p in r for x in p] + list(self.goal or ())
        floats += [x for _, rings in self.parts or () for r in rings for p in r for x in p]
        self.S = max(x.as_integer_ratio()[1] for x in floats)
        self.cells = [self._ints(r) for r in raw]
        self.rings = None if self.parts is None else [(k, [self._ints(r) for r in rings]) for k, rings in self.parts]
        self.G = None if self.goal is None else self._ints([self.goal])[0]

    def _ints(self, ring) -> list:
        """Exact integers ``x * S`` (``S`` is a power of two, a multiple of every denominator)."""
        return [tuple(n * (self.S // d) for n, d in (x.as_integer_ratio(), y.as_integer_ratio())) for x, y in ring]

    def pt(self, P) -> str:
        """Return the integer point ``P`` as text in map units."""
        return f"({P[0] / self.S:.17g}, {P[1] / self.S:.17g})"


def cell_index(v, n: int, what: str, *, none: bool = False):
    """``v`` as a cell index in ``[0, n)`` (``None`` allowed with ``none``), else :class:`BadCertificate`."""
    if v is None and none:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n:
        raise BadCertificate(f"{what}: expected a cell index in [0, {n}), got {v!r}")
    return v


def targets(geo: Geo) -> list:
    """Every cell's target (successor) index, or ``None``."""
    return [cell_index(t, geo.n, f"cell {i} target", none=True) for i, t in enumerate(geo.target)]
