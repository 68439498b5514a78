r"""``savable.handoff`` (and ``savable.handoff.outlets``) from each outlet's recorded interval ``proof``.

Per outlet: its outlet is the cell's outlet face, its limits the certificate's; the pieces
``P([t_k, t_{k+1}])`` increase and reach each exit vertex up to the stated excluded radius
(``radius^2 >= t^2 |b - a|^2``, exact).  The recorded field (``proof.field``) must be the MATH §2-3
construction of this cell (:func:`field_defect`), and every recorded rectangle ``X_k`` must hold
this module's own outward-rounded enclosure of that field over the piece
(:func:`verify.recheck.enclosure.segment_field`, bisected up to ``depth`` times where one enclosure
is not inside): so the field over the piece lies in ``X_k``.  Then for every inlet face ``l`` of the
target the braking margin over piece x directions of ``X_k`` (widened by ``angle_slack``) x
``[0, V_max]`` is at least ``min_t d_l(P(t)) + V^2/(2U) min(0, min_w n_l^T w) >= -tol``, in exact
rationals (the distances at the piece's ends; the cosine at the rectangle's corners, or ``-1`` if
it meets the ray of ``-n_l``) with square roots rounded outward; the recorded margin must lie in
``[-tol, that bound + tol]``.  The recorded arcs are not used (re-derived from ``X_k``).
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np

from verify.recheck.base import (CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Geo, Verdict, cell_index, num,
                                 targets)
from verify.recheck.enclosure import segment_field
from verify.recheck.geometry import cross

__all__ = ["CLAIMS", "field_defect", "uncovered_pieces"]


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
    return [float(x) if isinstance(x, str) and x in ("inf", "-inf", "nan") else num(x, what) for x in v]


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


def _piece_bound(lines, t0: float, t1: float, R, reach: Fraction, slack: Fraction) -> Fraction:
    """Lower bound of the braking margin over the piece ``P([t0, t1])`` x the directions of ``R`` x ``[0, V]``."""
    out = []
    for e, E2, lo, hi, c0, c1 in lines:
        d = min(c0 + Fraction(t0) * c1, c0 + Fraction(t1) * c1)
        out.append(d / (hi if d >= 0 else lo) + reach * max(Fraction(-1), min(Fraction(0), _cos_lo(e, E2, R) - slack)))
    return min(out)


def _target_lines(geo: Geo, s: int, A, B) -> list[tuple]:
    """Return, per inlet face of target cell ``s``, its edge data over the outlet segment ``A B``."""
    tgt, tf = geo.cells[s], geo.outlet[s]
    lines = []
    for k in (k for k in range(len(tgt)) if k != tf):
        v, w = tgt[k], tgt[(k + 1) % len(tgt)]
        e = (w[0] - v[0], w[1] - v[1])
        E2 = Fraction(e[0] ** 2 + e[1] ** 2)
        lo, hi = _sqrt_in(E2)
        lines.append((e, E2, lo * geo.S, hi * geo.S, cross(v, w, A), cross(v, w, B) - cross(v, w, A)))
    return lines


# ---------------------------------------------------------------- the recorded field and its enclosures

def _close(a, b, tol: float) -> bool:
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def _field_params(F, *, goal: bool = False) -> tuple:
    """``(c, R, m, g, eps, E, k)`` of the recorded field, validated (``goal``: no ``E``, ``k``)."""
    if not isinstance(F, dict):
        raise BadCertificate("proof.field: expected an object")
    c, R = ([num(x, f"proof.field {key}") for x in F[key]] for key in ("center", "rotation"))
    E = [[1.0, 0.0], [1.0, 0.0]] if goal else [[num(x, "proof.field E") for x in e] for e in F["E"]]
    m = [[num(x, "proof.field m") for x in row] for row in F["m"]]
    g, eps, k = (num(F[key], f"proof.field {key}") if key in F or not goal else 1.0 for key in ("g", "epsilon", "k"))
    if len(c) != 2 or len(R) != 4 or len(E) != 2 or len(m) < 3 or any(len(r) != 2 for r in m + E):
        raise BadCertificate("proof.field: wrong shapes")
    return c, R, m, g, eps, E, k


def field_defect(F: dict, verts: list, f: int | None, *, tol: float = 1e-9) -> str | None:
    r"""Why the recorded field ``F`` is not the MATH §2-3 field of the cell ``verts`` with outlet ``f``, or ``None``.

    Within ``tol`` (relative): ``R`` is a rotation; every face lies on a line ``1 + m_i^T(q - c) = 0``
    and every vertex on the non-negative side of every line; ``c`` is the analytic centre
    (:math:`\nabla\sum\log d_i = \sum_i m_i = 0`); ``g = (\prod_i 1/|m_i|)^{1/N}``;
    ``0 < epsilon < 1/|m_out|`` (so the outlet is outside the blend disk); ``E_1``, ``E_0`` are the
    directions of ``R(v - c)`` for the outlet's first and second vertex; ``k > 0``.

    Parameters
    ----------
    F : dict
        The recorded ``proof.field`` (:func:`verify.recheck.enclosure.segment_field`).
    verts : list of (float, float)
        The cell's vertices.
    f : int or None
        Its outlet face (``None``: the goal cell, whose exit points and blend radius are not checked).
    tol : float, keyword-only
        Relative tolerance of the comparisons.
    """
    c, (r00, r01, r10, r11), m, g, eps, E, k = _field_params(F, goal=f is None)
    if not (_close(r00, r11, tol) and _close(r01, -r10, tol) and _close(r00 ** 2 + r10 ** 2, 1.0, tol)):
        return "its rotation is not a rotation"
    d = [[1.0 + mx * (x - c[0]) + my * (y - c[1]) for mx, my in m] for x, y in verts]
    if min(map(min, d)) < -tol:
        return "a cell vertex is outside one of its lines"
    n = len(verts)
    if any(not any(abs(d[j][i]) <= tol and abs(d[(j + 1) % n][i]) <= tol for i in range(len(m))) for j in range(n)):
        return "a face of the cell is on none of its lines"
    size = sum(math.hypot(*r) for r in m)
    if math.hypot(sum(r[0] for r in m), sum(r[1] for r in m)) > 1e-6 * size:
        return "its centre is not the analytic centre of the cell"
    if g <= 0 or k <= 0 or min(map(math.hypot, *zip(*m))) <= 0 or not _close(
            math.log(g), -sum(math.log(math.hypot(*r)) for r in m) / len(m), tol):
        return "its scale g (or k) is not the cell's"
    if f is None:  # the goal cell: no outlet, no exit points
        return None
    out = next(i for i in range(len(m)) if abs(d[f][i]) <= tol and abs(d[(f + 1) % n][i]) <= tol)
    if not 0 < eps * math.hypot(*m[out]) < 1:
        return f"its blend radius {eps:g} reaches the outlet"
    for e, (x, y) in zip(E, (verts[(f + 1) % n], verts[f])):
        sx, sy = r00 * (x - c[0]) + r01 * (y - c[1]), r10 * (x - c[0]) + r11 * (y - c[1])
        if not (_close(e[0], sx / math.hypot(sx, sy), tol) and _close(e[1], sy / math.hypot(sx, sy), tol)):
            return "its exit points are not the outlet vertices' directions"
    return None


def uncovered_pieces(F: dict, a, b, t, X, *, depth: int = 6) -> np.ndarray:
    """Return the indices of the pieces ``[t_k, t_{k+1}]`` whose enclosed field is not shown inside ``X_k`` ``(P, 4)``.

    Each piece is bisected up to ``depth`` times where its enclosure sticks out (the union of the parts'
    enclosures is an enclosure of the piece).

    Parameters
    ----------
    F : dict
        The field's parameters.
    a, b : sequence of 2 float
        The outlet's ends.
    t : sequence of float, length P + 1
        The pieces' ends.
    X : array_like, shape (P, 4)
        The recorded rectangles ``X0 lo, X0 hi, X1 lo, X1 hi``.
    depth : int, keyword-only
        Bisection levels at most.
    """
    idx, lo, hi = np.arange(len(X)), np.asarray(t[:-1], dtype=float), np.asarray(t[1:], dtype=float)
    X = np.asarray(X, dtype=float)
    for level in range(depth + 1):
        E = np.array(segment_field(F, a, b, lo, hi)).T
        R = X[idx]
        out = (E[:, 0] < R[:, 0]) | (E[:, 1] > R[:, 1]) | (E[:, 2] < R[:, 2]) | (E[:, 3] > R[:, 3])
        idx, lo, hi = idx[out], lo[out], hi[out]
        if not idx.size or level == depth:
            break
        mid = 0.5 * lo + 0.5 * hi
        idx, lo, hi = np.repeat(idx, 2), np.ravel(np.c_[lo, mid]), np.ravel(np.c_[mid, hi])
    return np.unique(idx)


# ---------------------------------------------------------------- the claim

def _frame_defect(geo: Geo, doc: dict, i: int, h: dict) -> str | None:
    """Why the proof of cell ``i`` is not about its outlet, the certificate's limits and the whole outlet."""
    p, f = h["proof"], cell_index(geo.outlet[i], len(geo.cells[i]), f"cell {i} outlet")
    c, verts = geo.cells[i], doc["cells"][i]["vertices"]
    A, B = c[f], c[(f + 1) % len(c)]
    ends = [verts[f], verts[(f + 1) % len(c)]]
    if [[num(x, "proof outlet") for x in v] for v in p["outlet"]] != ends or [
            e["vertex"] for e in p["excluded"]] != ends:
        return f"cell {i}: the proof's outlet {p['outlet']} (or its excluded vertices) is not its outlet face {f}"
    U, V = (num(p[k], f"cell {i} proof {k}") for k in ("U_max", "V_max"))
    lim = doc.get("limits") or {}
    if (lim.get("U_max", U), lim.get("V_max", V)) != (U, V) or h.get("target") != targets(geo)[i]:
        return f"cell {i}: the proof is for U_max={U:g}, V_max={V:g}, target {h.get('target')}, not the certificate's"
    t, X, m = _reals(p["edges"], "edges"), p["X"], _reals(p["margin"], "margin")
    if len(X) != len(t) - 1 or len(m) != len(X) or not X or any(b <= a for a, b in itertools.pairwise(t)):
        return f"cell {i}: the proof's pieces are not {len(X)} increasing sub-segments with enclosures and margins"
    L2 = Fraction((B[0] - A[0]) ** 2 + (B[1] - A[1]) ** 2, geo.S ** 2)
    radii = [num(e["radius"], "radius") for e in p["excluded"]]
    if [e["radius"] for e in h.get("excluded") or p["excluded"]] != radii:
        return f"cell {i}: the stated excluded radii are not the proof's"
    for r, gap, end in zip(radii, (Fraction(t[0]), 1 - Fraction(t[-1])), "ab"):
        if r < 0 or gap < 0 or Fraction(r) ** 2 < gap * gap * L2:
            return f"cell {i}: the pieces leave outlet points outside radius {r:.6g} of exit vertex {end} unproven"
    return None


def _field_defect(doc: dict, i: int, p: dict, X: list) -> str | None:
    """Why the recorded field of cell ``i`` is not its own, or a rectangle ``X_k`` misses some of it."""
    verts, f = doc["cells"][i]["vertices"], doc["cells"][i]["outlet"]
    why = field_defect(p["field"], [(num(x, "vertex"), num(y, "vertex")) for x, y in verts], f)
    if why:
        return f"cell {i}: the recorded field is not the cell's: {why}"
    t = _reals(p["edges"], "edges")
    bad = uncovered_pieces(p["field"], *p["outlet"], t, X)
    if bad.size:
        k = int(bad[0])
        E = [float(v[0]) for v in segment_field(p["field"], *p["outlet"], np.array([t[k]]), np.array([t[k + 1]]))]
        return (f"cell {i} piece {k} (t in [{t[k]:.17g}, {t[k + 1]:.17g}]): the field is not inside the recorded "
                f"enclosure {X[k]} (re-evaluated: {E}; {bad.size} such pieces)")
    return None


def _handoff_defect(geo: Geo, doc: dict, i: int, h: dict) -> str | None:
    """Why cell ``i``'s recorded hand-off proof does not show its claim, or ``None`` (see the module notes)."""
    p, s = h["proof"], targets(geo)[i]
    why = _frame_defect(geo, doc, i, h)
    if why:
        return why
    X = [_reals(R, "X") for R in p["X"]]
    if any(len(R) != 4 for R in X):
        raise BadCertificate(f"cell {i}: a field enclosure is not [X0 lo, X0 hi, X1 lo, X1 hi]")
    why = _field_defect(doc, i, p, X)
    if why:
        return why
    U, V, tol, slack = (num(p[k], f"cell {i} proof {k}") for k in ("U_max", "V_max", "tol", "angle_slack"))
    c, f, t, m = geo.cells[i], geo.outlet[i], _reals(p["edges"], "edges"), _reals(p["margin"], "margin")
    lines = _target_lines(geo, s, c[f], c[(f + 1) % len(c)])
    reach = Fraction(V) ** 2 / (2 * Fraction(U))
    for k, (R, t0, t1) in enumerate(zip(X, t, t[1:])):
        bound = _piece_bound(lines, t0, t1, R, reach, Fraction(slack))
        if bound < -Fraction(tol) or not -tol <= m[k] <= bound + Fraction(tol):
            return (f"cell {i} piece {k} (t in [{t0:.17g}, {t1:.17g}]): the braking margin bound in cell {s} is "
                    f"{float(bound):.3g} (recorded {m[k]:.3g}, tol {tol:g})")
    return None


def handoff_verdict(geo: Geo, doc: dict, entries: list) -> tuple[str, str]:
    """Return the hand-off claim of the outlets ``[(i, handoff entry)]`` from their recorded proofs."""
    missing = [i for i, h in entries if not isinstance(h.get("proof"), dict)]
    if missing:
        return NOT_RECHECKABLE, f"no interval proof recorded (cells {missing[:10]})"
    missing = [i for i, h in entries if "field" not in h["proof"]]
    if missing:
        return NOT_RECHECKABLE, f"the field's parameters are not recorded (proof.field of cells {missing[:10]})"
    for i, h in entries:
        why = f"cell {i}'s hand-off is {h.get('status')}" if h.get("status") != "proven" else None
        why = why or _handoff_defect(geo, doc, i, h)
        if why:
            return REJECTED, why
    n = sum(len(h["proof"]["X"]) for _, h in entries)
    return CONFIRMED, (f"{len(entries)} outlets, {n} pieces: each outlet minus its stated vertex radii is tiled by "
                       "field rectangles that hold the cell's field (re-enclosed here, outward-rounded), and the "
                       "braking margin in the target over piece x enclosed directions x [0, V_max] is >= -tol "
                       "(exact rationals)")


def _entries(doc: dict, *, proven: bool = False) -> list:
    return [(i, c["handoff"]) for i, c in enumerate(doc["cells"]) if isinstance(c.get("handoff"), dict)
            and (not proven or c["handoff"].get("status") == "proven")]


def handoff_outlets(doc: dict, geo: Geo, out: list) -> list[Verdict]:
    """``savable.handoff.outlets``: the proven outlets, when the whole hand-off claim is not a proof."""
    entries = _entries(doc, proven=True)
    if not entries or any(v.name == "savable.handoff" and not v.verdict.startswith("not a proof") for v in out):
        return []
    return [Verdict("savable.handoff.outlets", *handoff_verdict(geo, doc, entries))]


CLAIMS = {"savable.handoff": lambda geo, doc, claim: handoff_verdict(geo, doc, _entries(doc))}
