r"""``potnav recheck``: an independent checker of every proven claim of a ``certificate.json``.

This module imports nothing of potnav, nothing else of :mod:`verify`, and no solver: only the
standard library.  It re-decides each claim from the data the certificate carries and answers
per claim

* ``confirmed``: re-derived here (exact integer / rational arithmetic on the recorded floats);
* ``rejected``: the recorded data contradicts the claim (the reason says where);
* ``not re-checkable``: the certificate does not carry what a re-derivation needs (the reason
  says what is missing);
* ``not a proof (<status>)``: the certificate itself does not claim a proof (``estimated``,
  ``falsified``, ...); never confirmed.

Geometry is decided exactly: every float is a dyadic rational, so all coordinates are scaled by one
power of two to integers and every predicate is integer arithmetic.  The partition test is the chain
argument (cells convex and counter-clockwise have winding number 1 inside, 0 outside; so has the free
space's boundary, holes clockwise): if the cells' edge chain minus the free-space boundary chain is
zero piece by piece on every exact supporting line (a sweep per line, ``O(n log n)``), the cells cover
the free space, lie in it and have disjoint interiors; the exact area identity is checked as well.

SOS containment (``savable.sos.containment``, the part of ``savable.sos`` certify calls proven "up to
the recheck tolerances"): the face targets ``g_k`` must vanish on the cell's faces (within ``face_tol``
times the scale) and the last be the speed disk exactly; the exact residual ``r_k = g_k - p -
coef(z^T Q_k z)`` must be ``<= res_tol``; folded into ``Q_k`` it gives ``g_k - p = z^T Q'_k z``
exactly, and an exact ``LDL^T`` shows ``Q'_k + eig_tol I`` PSD (the reason counts the exactly SOS ones).

Hand-offs (``savable.handoff``; ``savable.handoff.outlets`` for the proven outlets when the whole claim
is not a proof), from each outlet's recorded ``proof``: its outlet is the cell's outlet face, its
limits the certificate's; the pieces ``P([t_k, t_{k+1}])`` increase and reach each exit vertex up to
the stated excluded radius (``radius^2 >= t^2 |b - a|^2``, exact); every field rectangle ``X_k`` holds
a vector within 1e-9 rad of the outlet normal (the exact field is normal to the outlet, MATH §3: a
consistency check of the enclosures, which are not re-evaluated); and for every inlet face ``l`` of
the target the braking margin over piece x directions of ``X_k`` (widened by ``angle_slack``) x
``[0, V_max]`` is at least ``min_t d_l(P(t)) + V^2/(2U) min(0, min_w n_l^T w) >= -tol``, in exact
rationals (the distances at the piece's ends; the cosine at the rectangle's corners, or ``-1`` if it
meets the ray of ``-n_l``) with square roots rounded outward; the recorded margin must lie in
``[-tol, that bound + tol]``.  The recorded arcs are not used (re-derived from ``X_k``).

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
import itertools
import json
import math
import sys
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

__all__ = ["CONFIRMED", "REJECTED", "NOT_RECHECKABLE", "BadCertificate", "Verdict", "recheck", "recheck_file",
           "format_table", "main"]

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

def _num(v, what: str) -> float:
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
        out.append((_num(p[0], what), _num(p[1], what)))
    return out


class _Geo:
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
        return f"({P[0] / self.S:.17g}, {P[1] / self.S:.17g})"


# ---------------------------------------------------------------- exact predicates on integer points

def _cross(o, a, b) -> int:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _twice_area(ring) -> int:
    return sum(p[0] * q[1] - q[0] * p[1] for p, q in zip(ring, ring[1:] + ring[:1]))


def _upper(d) -> bool:
    """Direction ``d`` in the half-turn ``[0, pi)`` (pseudo-angle order, exact)."""
    return d[1] > 0 or (d[1] == 0 and d[0] > 0)


def _angle_less(a, b) -> bool:
    ua, ub = _upper(a), _upper(b)
    if ua != ub:
        return ua
    return a[0] * b[1] - a[1] * b[0] > 0


def _convexity_defect(ring) -> str | None:
    """Why ``ring`` is not a convex counter-clockwise polygon turning once (every turn >= 0), or ``None``."""
    n = len(ring)
    e = [(ring[(i + 1) % n][0] - ring[i][0], ring[(i + 1) % n][1] - ring[i][1]) for i in range(n)]
    for i in range(n):
        a, b = e[i - 1], e[i]
        if b == (0, 0):
            return f"repeated vertex {i + 1 if i + 1 < n else 0}"
        c = a[0] * b[1] - a[1] * b[0]
        if c < 0:
            return f"reflex (clockwise) turn at vertex {i}"
        if c == 0 and a[0] * b[0] + a[1] * b[1] < 0:
            return f"spike at vertex {i}"
    descents = sum(_angle_less(e[i], e[i - 1]) for i in range(n))
    if descents != 1 or _twice_area(ring) <= 0:
        return f"the boundary turns {descents} times around (not once counter-clockwise)"
    return None


def _line(p, q):
    """``(key, t_p, t_q, sign)``: the exact supporting line of segment ``p -> q`` and positions along it."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    g = math.gcd(dx, dy)
    ux, uy = dx // g, dy // g
    sign = 1
    if ux < 0 or (ux == 0 and uy < 0):
        ux, uy, sign = -ux, -uy, -1
    key = (ux, uy, ux * p[1] - uy * p[0])
    return key, ux * p[0] + uy * p[1], ux * q[0] + uy * q[1], sign


def _by_line(segments) -> dict:
    """Segments ``(p, q, weight, owner, face)`` grouped by line: ``{key: [(lo, hi, net, owner, face, P_lo, P_hi)]}``."""
    lines: dict = {}
    for p, q, w, owner, face in segments:
        key, tp, tq, sign = _line(p, q)
        lo, hi, P, Q = (tp, tq, p, q) if tp < tq else (tq, tp, q, p)
        lines.setdefault(key, []).append((lo, hi, w * sign, owner, face, P, Q))
    return lines


def _edges(ring, weight, owner):
    n = len(ring)
    return [(ring[i], ring[(i + 1) % n], weight, owner, i) for i in range(n)]


def _unmatched(lines: dict, *, keep: int = 3) -> tuple[list, int]:
    """Return the pieces of non-zero net multiplicity.

    Pieces of positive length where the net multiplicity is not 0: the first ``keep`` as
    ``(P, Q, net, cells)`` and how many there are.
    """
    out, count = [], 0
    for segs in lines.values():
        events, where = {}, {}
        for lo, hi, w, _, _, P, Q in segs:
            events[lo] = events.get(lo, 0) + w
            events[hi] = events.get(hi, 0) - w
            where[lo], where[hi] = P, Q
        ts, net = sorted(events), 0
        for a, b in zip(ts, ts[1:]):
            net += events[a]
            if net:
                count += 1
                if len(out) < keep:
                    who = sorted({o for lo, hi, _, o, _, _, _ in segs if lo <= a and b <= hi and o is not None})
                    out.append((where[a], where[b], net, who))
    return out, count


def _contacts(lines: dict) -> dict:
    """Cell edges overlapping along a piece of positive length: ``{(i, j): [(face_i, face_j, lo, hi)]}``, ``i < j``."""
    out: dict = {}
    for segs in lines.values():
        active: list = []
        for lo, hi, _, owner, face, _, _ in sorted((s for s in segs if s[3] is not None), key=lambda s: s[:2]):
            active = [a for a in active if a[1] > lo]
            for _, ahi, aown, aface in active:
                if aown != owner:
                    key, faces = ((aown, owner), (aface, face)) if aown < owner else ((owner, aown), (face, aface))
                    out.setdefault(key, []).append((*faces, lo, min(hi, ahi)))
            active.append((lo, hi, owner, face))
    return out


def _location(P, rings) -> str:
    """``inside``, ``boundary`` or ``outside`` of the even-odd region of ``rings`` (exact crossing number)."""
    odd = False
    for r in rings:
        for a, b in zip(r, r[1:] + r[:1]):
            c = _cross(a, b, P)
            if c == 0 and min(a[0], b[0]) <= P[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= P[1] <= max(a[1], b[1]):
                return "boundary"
            if (a[1] > P[1]) != (b[1] > P[1]) and (c > 0) == (b[1] > a[1]):
                odd = not odd
    return "inside" if odd else "outside"


# ---------------------------------------------------------------- the claims

def _oriented(rings) -> list:
    """Return a part's rings: the exterior counter-clockwise, the holes clockwise (exact signed areas)."""
    return [r if (_twice_area(r) > 0) == (j == 0) else r[::-1] for j, r in enumerate(rings)]


def _claimed_rings(geo: _Geo, doc: dict) -> list:
    """Rings of the parts the partition claim speaks of: those holding cells, and the goal's."""
    comps = doc.get("components")
    if not isinstance(comps, list) or not comps:
        keep = None
    else:
        keep = {c.get("component") for c in comps
                if c.get("cells") or c.get("unreachable_cells") or c.get("status") == "reachable"}
    return [r for k, rings in geo.rings if keep is None or k in keep for r in _oriented(rings)]


def _cell_segments(geo: _Geo) -> list:
    return [e for i, c in enumerate(geo.cells) for e in _edges(c, 1, i)]


def _area(twice: int, geo: _Geo) -> str:
    try:
        return f"{twice / (2 * geo.S ** 2):.17g}"
    except OverflowError:
        return "> 1.8e308"


def _decomposition(geo: _Geo, doc: dict, claim: dict) -> tuple[str, str]:
    if geo.rings is None:
        return NOT_RECHECKABLE, "the certificate does not carry the free space's rings (free_space)"
    bad = [(i, why) for i, c in enumerate(geo.cells) if (why := _convexity_defect(c)) is not None]
    if bad:
        return REJECTED, f"cell {bad[0][0]} is not convex: {bad[0][1]} ({len(bad)} non-convex cells)"
    rings = _claimed_rings(geo, doc)
    segs = _cell_segments(geo) + [e for r in rings for e in _edges(r, -1, None)]
    pieces, count = _unmatched(_by_line(segs))
    cells_area, free_area = sum(map(_twice_area, geo.cells)), sum(map(_twice_area, rings))
    within = (claim.get("evidence") or {}).get("partition") == "within_atol"
    if (count or cells_area != free_area) and within:
        return NOT_RECHECKABLE, ("claimed up to defects of inradius <= atol, not exactly; this checker "
                                 f"decides exact partitions only ({count} unmatched edge pieces)")
    if count:
        P, Q, net, who = pieces[0]
        whose = f"of cell(s) {who}" if who else "of the free-space boundary"
        kind = "overlap" if net > 0 and who else "gap or cell outside the free space"
        return REJECTED, (f"edge piece {geo.pt(P)} - {geo.pt(Q)} {whose} is matched by no other edge (net "
                          f"multiplicity {net:+d}: {kind}); {count} unmatched pieces: not a partition")
    if cells_area != free_area:
        return REJECTED, f"cell area {_area(cells_area, geo)} != free-space area {_area(free_area, geo)}"
    return CONFIRMED, (f"{len(geo.cells)} cells convex (every turn >= 0, one turn); every edge piece cancels "
                       f"against the free-space boundary; exact area {_area(free_area, geo)}")


def _goal(geo: _Geo, doc: dict, claim: dict) -> tuple[str, str]:
    if geo.rings is None:
        return NOT_RECHECKABLE, "the certificate does not carry the free space's rings (free_space)"
    if geo.G is None:
        raise BadCertificate("inputs.goal is missing")
    gc = _cell_index(geo.goal_cell, geo.n, "goal_cell")
    where = _location(geo.G, [r for _, rings in geo.rings for r in rings])
    if where != "inside":
        return REJECTED, f"the goal {geo.pt(geo.G)} is {where} the free space (must be inside)"
    if _location(geo.G, [geo.cells[gc]]) == "outside":
        return REJECTED, f"the goal {geo.pt(geo.G)} is outside its goal cell {gc}"
    return CONFIRMED, f"the goal is inside the free space and in the closed goal cell {gc} (exact crossing number)"


def _cell_index(v, n: int, what: str, *, none: bool = False):
    if v is None and none:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n:
        raise BadCertificate(f"{what}: expected a cell index in [0, {n}), got {v!r}")
    return v


def _targets(geo: _Geo) -> list:
    return [_cell_index(t, geo.n, f"cell {i} target", none=True) for i, t in enumerate(geo.target)]


def _in_tree(geo: _Geo, doc: dict, claim: dict) -> tuple[str, str]:
    gc, succ = _cell_index(geo.goal_cell, geo.n, "goal_cell"), _targets(geo)
    if succ[gc] is not None:
        return REJECTED, f"the goal cell {gc} has a successor ({succ[gc]})"
    roots = [i for i, s in enumerate(succ) if s is None and i != gc]
    if roots:
        return REJECTED, f"cells without a successor other than the goal cell: {roots[:10]}"
    depth = _depths(succ, gc)
    if None in depth:
        i = depth.index(None)
        walk = [i]
        while succ[walk[-1]] not in walk:
            walk.append(succ[walk[-1]])
        loop = walk[walk.index(succ[walk[-1]]):]
        return REJECTED, "the prepares graph has a cycle " + " -> ".join(map(str, loop + loop[:1]))
    return CONFIRMED, f"every cell's successor walk ends at the goal cell {gc} (depth {max(depth)})"


def _depths(succ: list, gc: int) -> list:
    """Successor steps from each cell to the goal cell (``None``: never reaches it); linear time."""
    depth: list = [None] * len(succ)
    depth[gc] = 0
    state = [0] * len(succ)  # 0 new, 1 on the current walk, 2 done
    for start in range(len(succ)):
        walk, i = [], start
        while i is not None and state[i] == 0 and depth[i] is None:
            state[i] = 1
            walk.append(i)
            i = succ[i]
        d = None if i is None or state[i] == 1 and depth[i] is None else depth[i]
        for j in reversed(walk):
            d = None if d is None else d + 1
            depth[j], state[j] = d, 2
    return depth


def _complete(geo: _Geo, doc: dict, claim: dict) -> tuple[str, str]:
    gc = _cell_index(geo.goal_cell, geo.n, "goal_cell")
    depth = _depths(_targets(geo), gc)
    parent = list(range(len(geo.cells)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in _contacts(_by_line(_cell_segments(geo))):
        parent[find(i)] = find(j)
    comp = [i for i in range(len(geo.cells)) if find(i) == find(gc)]
    stranded = [i for i in comp if i >= geo.n or depth[i] is None]
    if stranded:
        return REJECTED, f"cells {stranded[:10]} share a segment chain with the goal cell but do not reach it"
    return CONFIRMED, (f"the {len(comp)} cells sharing a segment chain with the goal cell all reach it "
                       "(exact collinear overlaps)")


def _outlet_defect(i: int, s: int, f: int, geo: _Geo, contacts: dict) -> str | None:
    pairs = contacts.get((min(i, s), max(i, s)), [])
    mine = [(a, lo, hi) if i < s else (b, lo, hi) for a, b, lo, hi in pairs]
    others = sorted({g for g, _, _ in mine if g != f})
    if others:
        return f"cell {i} also shares face(s) {others} with its target {s}"
    c = geo.cells[i]
    _, tp, tq, _ = _line(c[f], c[(f + 1) % len(c)])
    at = min(tp, tq)
    for lo, hi in sorted((lo, hi) for _, lo, hi in mine):
        if lo > at:
            break
        at = max(at, hi)
    if at < max(tp, tq):
        return f"outlet face {f} of cell {i} is not wholly shared with its target {s}"
    return None


def _outlets(geo: _Geo, doc: dict, claim: dict) -> tuple[str, str]:
    succ, contacts, bad, n_out = _targets(geo), None, [], 0
    for i, (s, f) in enumerate(zip(succ, geo.outlet)):
        if (s is None) != (f is None):
            bad.append(f"cell {i}: target {s} but outlet {f}")
        elif s is not None:
            n_out += 1
            f = _cell_index(f, len(geo.cells[i]), f"cell {i} outlet")
            contacts = _contacts(_by_line(_cell_segments(geo))) if contacts is None else contacts
            why = _outlet_defect(i, s, f, geo, contacts)
            if why is not None:
                bad.append(why)
    if bad:
        return REJECTED, f"{bad[0]} ({len(bad)} bad outlets)"
    return CONFIRMED, f"{n_out} outlets are each exactly the segment shared with the target (exact)"


def _automaton_doc(doc: dict, base) -> dict | None:
    files = (doc.get("automaton") or {}).get("files") or []
    if base is None or "automaton.json" not in files or not (Path(base) / "automaton.json").is_file():
        return None
    try:
        a = json.loads((Path(base) / "automaton.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise BadCertificate(f"automaton.json: {exc}") from None
    if not isinstance(a, dict) or not isinstance(a.get("modes"), list) or not isinstance(a.get("transitions"), list):
        raise BadCertificate("automaton.json: not a potnav automaton")
    return a


def _automaton(kind: str):
    def check(geo: _Geo, doc: dict, claim: dict, base=None) -> tuple[str, str]:
        a = _automaton_doc(doc, base)
        if a is None:
            return NOT_RECHECKABLE, "automaton.json is not next to the certificate"
        rec = doc["automaton"]
        if (len(a["modes"]), len(a["transitions"])) != (rec.get("modes"), rec.get("transitions")):
            return NOT_RECHECKABLE, (f"automaton.json ({len(a['modes'])} modes, {len(a['transitions'])} "
                                     f"transitions) is not the certificate's ({rec.get('modes')}, "
                                     f"{rec.get('transitions')})")
        modes = {m.get("id"): m for m in a["modes"] if isinstance(m, dict)}
        succ = _targets(geo)
        for t in a["transitions"]:
            src, dst = modes.get(t.get("source")), modes.get(t.get("target"))
            if src is None or dst is None:
                return REJECTED, f"transition {t.get('source')} -> {t.get('target')} refers to a missing mode"
            if kind == "order" and src.get("cell") == dst.get("cell") and not dst.get("rank") > src.get("rank"):
                return REJECTED, f"switch {t['source']} -> {t['target']} does not go up the partial order"
            if kind == "guards" and src.get("cell") != dst.get("cell") and succ[src["cell"]] != dst.get("cell"):
                return REJECTED, f"outlet jump {t['source']} -> {t['target']} does not lead into the target cell"
        if kind == "order":
            return CONFIRMED, "every in-cell switch of automaton.json goes strictly up in rank (so no cycle)"
        return CONFIRMED, "every transition of automaton.json joins existing modes; jumps go to the target cell"
    return check


def _not_recorded(what: str):
    def check(geo: _Geo, doc: dict, claim: dict) -> tuple[str, str]:
        return NOT_RECHECKABLE, what
    return check


# ---------------------------------------------------------------- hand-offs: the recorded interval proofs

def _sqrt_in(x: Fraction) -> tuple[Fraction, Fraction]:
    """Floats ``lo <= sqrt(x) <= hi`` (checked exactly), as fractions."""
    lo = hi = math.sqrt(x)
    while Fraction(lo) ** 2 > x:
        lo = math.nextafter(lo, 0.0)
    while Fraction(hi) ** 2 < x:
        hi = math.nextafter(hi, math.inf)
    return Fraction(lo), Fraction(hi)


def _reals(v, what: str) -> list:
    """Numbers of a list (``"inf"``-style strings allowed: a non-finite enclosure is the whole plane)."""
    if not isinstance(v, list):
        raise BadCertificate(f"{what}: expected a list")
    return [float(x) if isinstance(x, str) and x in ("inf", "-inf", "nan") else _num(x, what) for x in v]


def _cos_lo(e, E2: Fraction, R) -> Fraction:
    r"""Return a lower bound of :math:`\min n^Tw` over the rectangle ``R``.

    Lower bound of :math:`\min n^Tw` over the directions ``w`` of the rectangle ``R`` (``n`` = ``e``'s left
    normal): ``-1`` if ``R`` meets the closed ray of ``-n`` (or is not finite), else the worst corner.
    """
    if not all(map(math.isfinite, R)):
        return Fraction(-1)
    lam = [-math.inf, math.inf]  # {lam : lam (-e_1, e_0) in R}, exactly
    for lo, hi, m in ((*R[:2], -e[1]), (*R[2:], e[0])):
        if m:
            a, b = sorted((Fraction(lo) / m, Fraction(hi) / m))
            lam = [max(lam[0], a), min(lam[1], b)]
        elif not lo <= 0 <= hi:
            lam = [1, 0]
    if lam[0] <= min(lam[1], 0):
        return Fraction(-1)
    cs = [(Fraction(x), Fraction(y)) for x in R[:2] for y in R[2:]]
    return min([Fraction(0)] + [c / _sqrt_in(E2 * (x * x + y * y))[0] for x, y in cs if (c := e[0] * y - e[1] * x) < 0])


def _misses_normal(n, R, tol: float = 1e-9) -> bool:
    """Whether the rectangle ``R`` surely holds no vector within ``tol`` radians of the direction ``n``."""
    if not all(map(math.isfinite, R)):
        return False
    cs = [(x, y) for x in R[:2] for y in R[2:]]
    sin = [(n[0] * y - n[1] * x) / (math.hypot(x, y) or 1.0) for x, y in cs]
    return min(sin) > tol or max(sin) < -tol or max(n[0] * x + n[1] * y for x, y in cs) <= 0


def _piece_bound(lines, t0: float, t1: float, R, reach: Fraction, slack: Fraction) -> Fraction:
    """Lower bound of the braking margin over the piece ``P([t0, t1])`` x the directions of ``R`` x ``[0, V]``."""
    out = []
    for e, E2, lo, hi, c0, c1 in lines:
        d = min(c0 + Fraction(t0) * c1, c0 + Fraction(t1) * c1)
        out.append(d / (hi if d >= 0 else lo) + reach * max(Fraction(-1), min(Fraction(0), _cos_lo(e, E2, R) - slack)))
    return min(out)


def _target_lines(geo: _Geo, s: int, A, B) -> list[tuple]:
    """Return, per inlet face of target cell ``s``, its edge data over the outlet segment ``A B``."""
    tgt, tf = geo.cells[s], geo.outlet[s]
    lines = []
    for k in (k for k in range(len(tgt)) if k != tf):
        v, w = tgt[k], tgt[(k + 1) % len(tgt)]
        e = (w[0] - v[0], w[1] - v[1])
        E2 = Fraction(e[0] ** 2 + e[1] ** 2)
        lo, hi = _sqrt_in(E2)
        lines.append((e, E2, lo * geo.S, hi * geo.S, _cross(v, w, A), _cross(v, w, B) - _cross(v, w, A)))
    return lines


def _handoff_defect(geo: _Geo, doc: dict, i: int, h: dict) -> str | None:
    """Why cell ``i``'s recorded hand-off proof does not show its claim, or ``None`` (see the module notes)."""
    p, s, f = h["proof"], _targets(geo)[i], _cell_index(geo.outlet[i], len(geo.cells[i]), f"cell {i} outlet")
    c, verts = geo.cells[i], doc["cells"][i]["vertices"]
    A, B = c[f], c[(f + 1) % len(c)]
    ends = [verts[f], verts[(f + 1) % len(c)]]
    if [[_num(x, "proof outlet") for x in v] for v in p["outlet"]] != ends or [
            e["vertex"] for e in p["excluded"]] != ends:
        return f"cell {i}: the proof's outlet {p['outlet']} (or its excluded vertices) is not its outlet face {f}"
    U, V, tol, slack = (_num(p[k], f"cell {i} proof {k}") for k in ("U_max", "V_max", "tol", "angle_slack"))
    lim = doc.get("limits") or {}
    if (lim.get("U_max", U), lim.get("V_max", V)) != (U, V) or h.get("target") != s:
        return f"cell {i}: the proof is for U_max={U:g}, V_max={V:g}, target {h.get('target')}, not the certificate's"
    t, X, m = _reals(p["edges"], "edges"), p["X"], _reals(p["margin"], "margin")
    if len(X) != len(t) - 1 or len(m) != len(X) or not X or any(b <= a for a, b in itertools.pairwise(t)):
        return f"cell {i}: the proof's pieces are not {len(X)} increasing sub-segments with enclosures and margins"
    L2 = Fraction((B[0] - A[0]) ** 2 + (B[1] - A[1]) ** 2, geo.S ** 2)
    radii = [_num(e["radius"], "radius") for e in p["excluded"]]
    if [e["radius"] for e in h.get("excluded") or p["excluded"]] != radii:
        return f"cell {i}: the stated excluded radii are not the proof's"
    for r, gap, end in zip(radii, (Fraction(t[0]), 1 - Fraction(t[-1])), "ab"):
        if r < 0 or gap < 0 or Fraction(r) ** 2 < gap * gap * L2:
            return f"cell {i}: the pieces leave outlet points outside radius {r:.6g} of exit vertex {end} unproven"
    lines = _target_lines(geo, s, A, B)
    big = max(abs(B[1] - A[1]), abs(B[0] - A[0]))
    n_out = ((B[1] - A[1]) / big, (A[0] - B[0]) / big)
    reach = Fraction(V) ** 2 / (2 * Fraction(U))
    for k, (R, t0, t1) in enumerate(zip(X, t, t[1:])):
        R = _reals(R, "X")
        if len(R) != 4 or _misses_normal(n_out, R):
            return (f"cell {i} piece {k}: the enclosure {R} holds no field vector along the outlet normal "
                    "(the exact field is normal to the outlet, MATH 3)")
        bound = _piece_bound(lines, t0, t1, R, reach, Fraction(slack))
        if bound < -Fraction(tol) or not -tol <= m[k] <= bound + Fraction(tol):
            return (f"cell {i} piece {k} (t in [{t0:.17g}, {t1:.17g}]): the braking margin bound in cell {s} is "
                    f"{float(bound):.3g} (recorded {m[k]:.3g}, tol {tol:g})")
    return None


def _handoff_verdict(geo: _Geo, doc: dict, entries: list) -> tuple[str, str]:
    """Return the hand-off claim of the outlets ``[(i, handoff entry)]`` from their recorded proofs."""
    missing = [i for i, h in entries if not isinstance(h.get("proof"), dict)]
    if missing:
        return NOT_RECHECKABLE, f"no interval proof recorded (cells {missing[:10]})"
    for i, h in entries:
        why = f"cell {i}'s hand-off is {h.get('status')}" if h.get("status") != "proven" else None
        why = why or _handoff_defect(geo, doc, i, h)
        if why:
            return REJECTED, why
    n = sum(len(h["proof"]["X"]) for _, h in entries)
    return CONFIRMED, (f"{len(entries)} outlets, {n} pieces: each outlet minus its stated vertex radii is tiled by "
                       "field enclosures that meet the outlet normal, and the braking margin in the target over "
                       "piece x enclosed directions x [0, V_max] is >= -tol (exact rationals)")


_CHECKS = {
    "geometry.decomposition": _decomposition,
    "geometry.goal": _goal,
    "order.in_tree": _in_tree,
    "order.complete": _complete,
    "order.outlets": _outlets,
    "automaton.partial_order": _automaton("order"),
    "automaton.guards": _automaton("guards"),
    "gain.orientation": _not_recorded("boxes not recorded: the branch-and-bound leaves and their interval "
                                      "bounds are not in the certificate (only their count)"),
    "gain.edecay": _not_recorded("boxes not recorded: the branch-and-bound leaves and their interval "
                                 "bounds are not in the certificate"),
    "savable.handoff": lambda geo, doc, claim: _handoff_verdict(geo, doc, _handoff_entries(doc)),
}




def _fractions(text, n: int | None, what: str) -> list:
    try:
        vals = [Fraction(_num(float(x), what)) for x in str(text).split()]
    except ValueError:
        raise BadCertificate(f"{what}: not a list of numbers") from None
    if n is not None and len(vals) != n:
        raise BadCertificate(f"{what}: expected {n} numbers, got {len(vals)}")
    return vals


def _psd_shortfall(Q: list) -> Fraction | None:
    """``None`` if the symmetric rational matrix ``Q`` is PSD (exact ``LDL^T``), else the first bad pivot."""
    A, n = [row[:] for row in Q], len(Q)
    for k in range(n):
        d = A[k][k]
        if d < 0 or (d == 0 and any(A[k][j] for j in range(k + 1, n))):
            return d if d < 0 else Fraction(-1)
        if d == 0:
            continue
        for i in range(k + 1, n):
            f = A[k][i] / d
            if f:
                for j in range(i, n):
                    A[i][j] -= f * A[k][j]
    return None


def _gram_constraint(E: list, basis: int, target: list, p: list, upper: list, eig_tol: Fraction):
    """``(residual max, exact SOS?, PSD within eig_tol?)`` of ``target - p = z^T Q z + r`` (exact)."""
    Q = [[Fraction(0)] * basis for _ in range(basis)]
    it = iter(upper)
    for a in range(basis):
        for b in range(a, basis):
            Q[a][b] = Q[b][a] = next(it)
    index = {e: k for k, e in enumerate(E)}
    r = [t - q for t, q in zip(target, p)]
    slot: dict = {}
    for a in range(basis):
        for b in range(a, basis):
            k = index.get(tuple(x + y for x, y in zip(E[a], E[b])))
            if k is None:
                raise BadCertificate("a product of the Gram basis is not among the exponents")
            r[k] -= Q[a][b] * (1 if a == b else 2)
            if k not in slot or a == b:
                slot[k] = (a, b)
    if any(r[k] for k in range(len(E)) if k not in slot):
        return math.inf, False, False
    for k, (a, b) in slot.items():  # fold the residual into Q: then target - p = z^T Q z exactly
        Q[a][b] += r[k] if a == b else r[k] / 2
        Q[b][a] = Q[a][b]
    exact = _psd_shortfall(Q) is None
    shifted = [[q + (eig_tol if i == j else 0) for j, q in enumerate(row)] for i, row in enumerate(Q)]
    return float(max(map(abs, r))), exact, exact or _psd_shortfall(shifted) is None


def _face_gap(g: list, E: list, cell: list, center: list, scale: float) -> Fraction:
    """Return the largest gap of affine ``g`` at the ends of its cell face.

    Largest ``|g(z(v))| * scale`` at the ends of the cell face best matched by affine ``g`` (map units), or
    ``-1`` if ``g`` is not affine in the position or not positive at the vertex mean.
    """
    idx = {e: k for k, e in enumerate(E)}
    if any(c for e, c in zip(E, g) if e not in ((0, 0, 0, 0), (1, 0, 0, 0), (0, 1, 0, 0))):
        return Fraction(-1)
    c0, cx, cy = (g[idx[e]] for e in ((0, 0, 0, 0), (1, 0, 0, 0), (0, 1, 0, 0)))
    S, (ox, oy) = Fraction(scale), (Fraction(center[0]), Fraction(center[1]))
    val = [c0 + cx * (Fraction(x) - ox) / S + cy * (Fraction(y) - oy) / S for x, y in cell]
    if sum(val) <= 0:
        return Fraction(-1)
    return min(max(abs(val[i]), abs(val[(i + 1) % len(val)])) for i in range(len(val))) * S


def _cell_containment(i: int, s: dict, cell: list, tally: list, *, face_tol: float) -> str | None:
    """Why cell ``i``'s recorded SOS estimate does not prove containment, or ``None``."""
    g = s["gram"]
    E = [tuple(int(v) for v in e.split(",")) for e in str(g["exponents"]).split(";")]
    M, deg = len(E), int(s["degree"])
    basis = sum(sum(e) <= deg // 2 for e in E)
    p = _fractions(g["p"], M, f"cell {i} p")
    targets = [_fractions(t, M, f"cell {i} target") for t in g["targets"]]
    grams = [_fractions(q, basis * (basis + 1) // 2, f"cell {i} gram") for q in g["grams"]]
    if len(grams) != len(targets) or len(targets) < 2:
        return f"cell {i}: {len(grams)} Gram matrices for {len(targets)} constraints"
    disk = {(0, 0, 0, 0): 1, (0, 0, 2, 0): -1, (0, 0, 0, 2): -1}
    if any(t != disk.get(e, 0) for e, t in zip(E, targets[-1])):
        return f"cell {i}: the last constraint is not the speed disk 1 - |z_v|^2"
    ell = _num(g["scale"], f"cell {i} scale")
    tol = face_tol * ell
    for k, t in enumerate(targets[:-1]):
        gap = _face_gap(t, E, cell, g["center"], ell)
        if gap < 0 or gap > tol:
            return f"cell {i}: constraint {k} is not a face line of the cell (off by {float(gap):.3g} map units)"
    eig_tol, res_tol = Fraction(_num(s["eig_tol"], "eig_tol")), _num(s["res_tol"], "res_tol")
    for k, (t, Q) in enumerate(zip(targets, grams)):
        res, exact, psd = _gram_constraint(E, basis, t, p, Q, eig_tol)
        tally.append(exact)
        if res > res_tol or not psd:
            return (f"cell {i} constraint {k}: the Gram matrix is not PSD within eig_tol={float(eig_tol):g}"
                    if psd is False and res <= res_tol else
                    f"cell {i} constraint {k}: coefficient residual {res:.3g} > res_tol {res_tol:g}")
    return None


def _containment(cells, geo: _Geo, *, face_tol: float = 1e-9) -> tuple[str, str]:
    """``savable.sos.containment`` from the recorded Gram matrices (see the module notes)."""
    tally: list = []
    for i, s in cells:
        why = _cell_containment(i, s, [(x / geo.S, y / geo.S) for x, y in geo.cells[i]], tally, face_tol=face_tol)
        if why is not None:
            return REJECTED, why
    return CONFIRMED, (f"{len(cells)} cells: {{p >= 0}} lies in the cell (faces within {face_tol:g} x scale) and "
                       "the speed disk: residuals <= res_tol, Gram matrices PSD within eig_tol (exact LDL^T; "
                       f"{sum(tally)} of {len(tally)} exactly SOS)")

def _sos_verdicts(doc: dict, geo: _Geo) -> list[Verdict]:
    """``savable.sos.containment``: the containment part of every certified SOS estimate."""
    cells = [(i, c["savable"]) for i, c in enumerate(doc["cells"]) if isinstance(c.get("savable"), dict)
             and c["savable"].get("sos_status") == "certified"]
    if not cells:
        return []
    missing = [i for i, s in cells if "gram" not in s]
    if missing:
        return [Verdict("savable.sos.containment", NOT_RECHECKABLE,
                        f"Gram matrices not recorded (cells {missing[:10]}): only their smallest eigenvalues")]
    return [Verdict("savable.sos.containment", *_containment(cells, geo))]

def _handoff_entries(doc: dict, *, proven: bool = False) -> list:
    return [(i, c["handoff"]) for i, c in enumerate(doc["cells"]) if isinstance(c.get("handoff"), dict)
            and (not proven or c["handoff"].get("status") == "proven")]


def _handoff_outlets(doc: dict, geo: _Geo, out: list) -> list[Verdict]:
    """``savable.handoff.outlets``: the proven outlets, when the whole hand-off claim is not a proof."""
    entries = _handoff_entries(doc, proven=True)
    if not entries or any(v.name == "savable.handoff" and not v.verdict.startswith("not a proof") for v in out):
        return []
    return [Verdict("savable.handoff.outlets", *_handoff_verdict(geo, doc, entries))]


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
    geo = _Geo(doc)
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
    return out + _sos_verdicts(doc, geo) + _handoff_outlets(doc, geo, out)


def recheck_file(path) -> list[Verdict]:
    """:func:`recheck` of the certificate at ``path`` (its folder is the base)."""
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
    """Return the verdicts as an aligned plain-text table."""
    rows = [("claim", "verdict", "reason")] + [(v.name, v.verdict, v.reason) for v in verdicts]
    w0, w1 = (max(len(r[k]) for r in rows) for k in (0, 1))
    return "\n".join(f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in rows)


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Return the ``recheck`` options (shared by ``potnav recheck`` and ``python -m verify.recheck``)."""
    parser.add_argument("certificate", help="a certificate.json written by potnav certify")
    return parser


def run(args) -> int:
    """Print the table; 0 if nothing is rejected, 1 otherwise (bad input raises :class:`BadCertificate`)."""
    verdicts = recheck_file(args.certificate)
    print(format_table(verdicts))
    n = {k: sum(v.verdict == k for v in verdicts) for k in (CONFIRMED, REJECTED, NOT_RECHECKABLE)}
    print(f"{n[CONFIRMED]} confirmed, {n[REJECTED]} rejected, {n[NOT_RECHECKABLE]} not re-checkable, "
          f"{len(verdicts) - sum(n.values())} not claimed as proofs")
    return 1 if n[REJECTED] else 0


def main(argv=None) -> int:
    """``python -m verify.recheck CERTIFICATE``: exit 0, 1 (something rejected) or 2 (bad input)."""
    parser = add_arguments(argparse.ArgumentParser(prog="potnav recheck", description=__doc__.splitlines()[0]))
    args = parser.parse_args(argv)
    try:
        return run(args)
    except BadCertificate as exc:
        print(f"potnav: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
