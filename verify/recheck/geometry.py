r"""Geometry claims, decided exactly on the certificate's floats: ``geometry.decomposition``, ``geometry.goal``.

The partition test is the chain argument (cells convex and counter-clockwise have winding number 1
inside, 0 outside; so has the free space's boundary, holes clockwise): if the cells' edge chain minus
the free-space boundary chain is zero piece by piece on every exact supporting line (a sweep per line,
``O(n log n)``), the cells cover the free space, lie in it and have disjoint interiors; the exact area
identity is checked as well.
"""

from __future__ import annotations

import math

from verify.recheck.base import CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Geo, cell_index

__all__ = ["CLAIMS", "convexity_defect"]

def cross(o, a, b) -> int:
    """Twice the signed area of the triangle ``o a b`` (exact integers)."""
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


def convexity_defect(ring) -> str | None:
    """Why ``ring`` is not a convex counter-clockwise polygon turning once (every turn >= 0), or ``None``.

    Parameters
    ----------
    ring : list of (int, int)
        The polygon's exact integer vertices (:class:`verify.recheck.base.Geo`).
    """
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


def line(p, q):
    """``(key, t_p, t_q, sign)``: the exact supporting line of segment ``p -> q`` and positions along it."""
    dx, dy = q[0] - p[0], q[1] - p[1]
    g = math.gcd(dx, dy)
    ux, uy = dx // g, dy // g
    sign = 1
    if ux < 0 or (ux == 0 and uy < 0):
        ux, uy, sign = -ux, -uy, -1
    key = (ux, uy, ux * p[1] - uy * p[0])
    return key, ux * p[0] + uy * p[1], ux * q[0] + uy * q[1], sign


def by_line(segments) -> dict:
    """Segments ``(p, q, weight, owner, face)`` grouped by line: ``{key: [(lo, hi, net, owner, face, P_lo, P_hi)]}``."""
    lines: dict = {}
    for p, q, w, owner, face in segments:
        key, tp, tq, sign = line(p, q)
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


def contacts(lines: dict) -> dict:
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
            c = cross(a, b, P)
            if c == 0 and min(a[0], b[0]) <= P[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= P[1] <= max(a[1], b[1]):
                return "boundary"
            if (a[1] > P[1]) != (b[1] > P[1]) and (c > 0) == (b[1] > a[1]):
                odd = not odd
    return "inside" if odd else "outside"


# ---------------------------------------------------------------- the claims

def _oriented(rings) -> list:
    """Return a part's rings: the exterior counter-clockwise, the holes clockwise (exact signed areas)."""
    return [r if (_twice_area(r) > 0) == (j == 0) else r[::-1] for j, r in enumerate(rings)]


def _claimed_rings(geo: Geo, doc: dict) -> list:
    """Rings of the parts the partition claim speaks of: those holding cells, and the goal's."""
    comps = doc.get("components")
    if not isinstance(comps, list) or not comps:
        keep = None
    else:
        keep = {c.get("component") for c in comps
                if c.get("cells") or c.get("unreachable_cells") or c.get("status") == "reachable"}
    return [r for k, rings in geo.rings if keep is None or k in keep for r in _oriented(rings)]


def cell_segments(geo: Geo) -> list:
    """Every cell's edges as segments ``(p, q, 1, cell, face)``."""
    return [e for i, c in enumerate(geo.cells) for e in _edges(c, 1, i)]


def _area(twice: int, geo: Geo) -> str:
    try:
        return f"{twice / (2 * geo.S ** 2):.17g}"
    except OverflowError:
        return "> 1.8e308"


def _decomposition(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
    if geo.rings is None:
        return NOT_RECHECKABLE, "the certificate does not carry the free space's rings (free_space)"
    bad = [(i, why) for i, c in enumerate(geo.cells) if (why := convexity_defect(c)) is not None]
    if bad:
        return REJECTED, f"cell {bad[0][0]} is not convex: {bad[0][1]} ({len(bad)} non-convex cells)"
    rings = _claimed_rings(geo, doc)
    segs = cell_segments(geo) + [e for r in rings for e in _edges(r, -1, None)]
    pieces, count = _unmatched(by_line(segs))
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


def _goal(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
    if geo.rings is None:
        return NOT_RECHECKABLE, "the certificate does not carry the free space's rings (free_space)"
    if geo.G is None:
        raise BadCertificate("inputs.goal is missing")
    gc = cell_index(geo.goal_cell, geo.n, "goal_cell")
    where = _location(geo.G, [r for _, rings in geo.rings for r in rings])
    if where != "inside":
        return REJECTED, f"the goal {geo.pt(geo.G)} is {where} the free space (must be inside)"
    if _location(geo.G, [geo.cells[gc]]) == "outside":
        return REJECTED, f"the goal {geo.pt(geo.G)} is outside its goal cell {gc}"
    return CONFIRMED, f"the goal is inside the free space and in the closed goal cell {gc} (exact crossing number)"


CLAIMS = {"geometry.decomposition": _decomposition, "geometry.goal": _goal}
