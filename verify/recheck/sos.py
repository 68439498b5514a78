r"""``savable.sos.containment``: the containment part of every certified SOS estimate, from its Gram matrices.

The face targets ``g_k`` must vanish on the cell's faces (within ``face_tol`` times the scale) and
the last be the speed disk exactly; the exact residual ``r_k = g_k - p - coef(z^T Q_k z)`` must be
``<= res_tol``; folded into ``Q_k`` it gives ``g_k - p = z^T Q'_k z`` exactly, and an exact ``LDL^T``
shows ``Q'_k + eig_tol I`` PSD (the reason counts the exactly SOS ones).
"""

from __future__ import annotations

import math
from fractions import Fraction

from verify.recheck.base import CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Geo, Verdict, num

__all__ = ["sos_verdicts"]


def _fractions(text, n: int | None, what: str) -> list:
    try:
        vals = [Fraction(num(float(x), what)) for x in str(text).split()]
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
    ell = num(g["scale"], f"cell {i} scale")
    tol = face_tol * ell
    for k, t in enumerate(targets[:-1]):
        gap = _face_gap(t, E, cell, g["center"], ell)
        if gap < 0 or gap > tol:
            return f"cell {i}: constraint {k} is not a face line of the cell (off by {float(gap):.3g} map units)"
    eig_tol, res_tol = Fraction(num(s["eig_tol"], "eig_tol")), num(s["res_tol"], "res_tol")
    for k, (t, Q) in enumerate(zip(targets, grams)):
        res, exact, psd = _gram_constraint(E, basis, t, p, Q, eig_tol)
        tally.append(exact)
        if res > res_tol or not psd:
            return (f"cell {i} constraint {k}: the Gram matrix is not PSD within eig_tol={float(eig_tol):g}"
                    if psd is False and res <= res_tol else
                    f"cell {i} constraint {k}: coefficient residual {res:.3g} > res_tol {res_tol:g}")
    return None


def _containment(cells, geo: Geo, *, face_tol: float = 1e-9) -> tuple[str, str]:
    """``savable.sos.containment`` from the recorded Gram matrices (see the module notes)."""
    tally: list = []
    for i, s in cells:
        why = _cell_containment(i, s, [(x / geo.S, y / geo.S) for x, y in geo.cells[i]], tally, face_tol=face_tol)
        if why is not None:
            return REJECTED, why
    return CONFIRMED, (f"{len(cells)} cells: {{p >= 0}} lies in the cell (faces within {face_tol:g} x scale) and "
                       "the speed disk: residuals <= res_tol, Gram matrices PSD within eig_tol (exact LDL^T; "
                       f"{sum(tally)} of {len(tally)} exactly SOS)")

def sos_verdicts(doc: dict, geo: Geo) -> list[Verdict]:
    """``savable.sos.containment``: the containment part of every certified SOS estimate.

    Parameters
    ----------
    doc : dict
        The certificate.
    geo : Geo
        Its exact geometry.
    """
    cells = [(i, c["savable"]) for i, c in enumerate(doc["cells"]) if isinstance(c.get("savable"), dict)
             and c["savable"].get("sos_status") == "certified"]
    if not cells:
        return []
    missing = [i for i, s in cells if "gram" not in s]
    if missing:
        return [Verdict("savable.sos.containment", NOT_RECHECKABLE,
                        f"Gram matrices not recorded (cells {missing[:10]}): only their smallest eigenvalues")]
    return [Verdict("savable.sos.containment", *_containment(cells, geo))]