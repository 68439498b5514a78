r"""``gain.orientation``: every cell's :math:`K_{\min} \ge \sup_\Omega A/B` re-derived from its recorded tree.

Per cell (MATH §6; :math:`A/B = sP_\sigma + s^2Q_\sigma` in the frame entries ``M`` of the field):

1. the recorded field (``gain.field_parameters``) is the cell's MATH §2-4 construction
   (:func:`verify.recheck.handoff.field_defect`; in the goal cell also ``c = phi(goal)``, the goal
   and ``goal_a`` the certificate's), the domain's ``delta`` is ``delta_frac`` times the shortest face;
2. the bisection tree (``gain.tree``: roots, one code a node, breadth-first) is decoded here; each
   split halves a box (``x``/``r`` or ``y``/``phi`` at the midpoint, ``theta`` geometrically), so
   the leaves and the dropped boxes cover the roots whatever the split points are;
3. the roots cover :math:`\Omega`: per footprint the theta pieces cover
   ``[theta_lo, theta_hi]``; the Cartesian roots tile the cell's bounding box and every polar
   sector ``[r] x [phi]`` about a vertex (or the goal) tiles ``[r_in, R] x`` its angles, with
   ``r_in`` at most the excluded radius and the angles holding the cell's corner there (the
   cell is convex: it lies in that corner) or the whole circle; every tile that is missing, and
   every box coded "outside", is shown here to hold no interior point of :math:`\Omega`: in the
   closed outer half-plane of a face line or the closed disk of an excluded ball (exact rationals;
   it may touch :math:`\Omega` on that line or circle, and :math:`A/B` is continuous on
   :math:`\Omega`, so the supremum over the rest is the supremum), or (a Cartesian one) inside the
   closed disk of a checked sector;
4. every leaf's bound, from this package's own enclosure (:func:`verify.recheck.series.frame`,
   the leaf's Cartesian hull) and its own maximization over ``theta`` slices, ``s`` and
   ``sigma`` (:func:`theta_bound`), is at most the recorded ``K_min``.

Answers: ``confirmed`` when all of this holds; ``rejected`` when something fails, including a leaf
whose bound here exceeds ``K_min`` (a lowered ``K_min``, or an enclosure here too loose for it:
never confirmed); ``not re-checkable`` without a tree or the field's parameters, or for the
``speed`` field.  Trusted: libm's ``cos``, ``sin``, ``atan2`` to a few ulps (each widened by two
ulps; corner angles compared with a 1e-12 margin).
"""

from __future__ import annotations

import base64
import binascii
import math
import zlib
from fractions import Fraction

import numpy as np

from verify.recheck.base import CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Geo, num
from verify.recheck.cover import Reject, cover, dn2, hulls, in_omega, local_boxes, outside, up2
from verify.recheck.enclosure import Iv
from verify.recheck.geometry import convexity_defect
from verify.recheck.handoff import field_defect
from verify.recheck.series import frame

__all__ = ["CLAIMS", "bound_leaves", "decode_tree", "leaf_bounds", "prepare", "theta_bound"]

ENCODING = ("codes: uint8 per node, breadth-first, zlib, base64; roots: float64 little-endian, "
            "row-major (root_shape), zlib, base64")
LEAF, OUTSIDE, SPLIT = 0, 1, 8


# ---------------------------------------------------------------- the tree

def _unpack(text, what):
    try:
        return zlib.decompress(base64.b64decode(str(text).encode("ascii"), validate=True))
    except (binascii.Error, zlib.error, UnicodeEncodeError, ValueError) as exc:
        raise Reject(f"the tree's {what} do not decode ({exc})") from None


def halve(boxes: np.ndarray, dim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the lower and upper halves of each box: at the midpoint of ``dim`` 0 or 1, geometric in theta (2)."""
    i = np.arange(boxes.shape[0])
    lo, hi = boxes[i, 2 * dim], boxes[i, 2 * dim + 1]
    mid = np.where(dim == 2, np.sqrt(np.abs(lo * hi)), 0.5 * (lo + hi))
    a, b = boxes.copy(), boxes.copy()
    a[i, 2 * dim + 1] = mid
    b[i, 2 * dim] = mid
    return a, b


def decode_tree(tree: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(roots, nodes, codes)`` of a recorded gain tree (the format of ``verify.model.certificate_schema``).

    Parameters
    ----------
    tree : dict
        ``{encoding, nodes, fanout, root_shape, codes, roots}``.
    """
    if tree.get("encoding") != ENCODING:
        raise Reject(f"unknown tree encoding {tree.get('encoding')!r}")
    codes = np.frombuffer(_unpack(tree["codes"], "codes"), dtype=np.uint8)
    flat = np.frombuffer(_unpack(tree["roots"], "roots"), dtype="<f8").astype(float)
    shape = tree["root_shape"]
    if (not isinstance(shape, list) or len(shape) != 2 or shape[1] != 7 or shape[0] * 7 != flat.size
            or codes.size != tree.get("nodes") or not np.all(np.isfinite(flat))):
        raise Reject(f"the tree's sizes do not match its data (root_shape {shape}, {codes.size} codes)")
    roots = flat.reshape(-1, 7)
    bad = sorted(set(codes[(codes > OUTSIDE) & ((codes < SPLIT) | (codes > SPLIT + 2))].tolist()))
    if bad:
        raise Reject(f"unknown tree codes {bad}")
    out, level, at = [], roots, 0
    while level.shape[0]:
        if at + level.shape[0] > codes.size:
            raise Reject(f"the tree's codes end after {codes.size} nodes, inside depth {len(out)}")
        c = codes[at:at + level.shape[0]]
        out.append(level)
        at += level.shape[0]
        par = level[c >= SPLIT]
        lo, hi = halve(par, c[c >= SPLIT].astype(np.int64) - SPLIT)
        level = np.stack([lo, hi], axis=1).reshape(-1, 7)  # each parent's children together
    if at != codes.size:
        raise Reject(f"{codes.size - at} tree codes left over after the last depth")
    return roots, np.concatenate(out), codes


# ---------------------------------------------------------------- the bound of a leaf

def _quad_max(P, Q, a, b):
    r"""Upper bound of :math:`\max_{s\in[a,b]} sP + s^2Q` (``-inf`` where ``a > b``), outward-rounded."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        ends = np.maximum(*((Iv(s) * P + Iv(s).square() * Q).hi for s in (a, b)))
        sv = -P / (2.0 * Q)
        near = (Q < 0) & (sv >= a * (1 - 1e-9) - 1e-300) & (sv <= b * (1 + 1e-9))
        vert = np.where(near, (Iv(P).square() * Iv(-4.0 * Q).recip()).hi, -np.inf)
        out = np.where(a <= b, np.maximum(ends, vert), -np.inf)
    return np.where(np.isnan(out), np.inf, out)


def theta_bound(M, tl, th, s_lo: float, s_hi: float, *, n_sub: int = 32) -> np.ndarray:
    r"""Upper bounds ``(N,)`` of :math:`A/B` over the leaves' ``theta`` ranges, ``s`` and ``sigma``, given ``M``.

    :math:`A/B = s(c - s)W - sV` with :math:`W = M_{pp} + \sigma\cot\vartheta\,M_{pe}`,
    :math:`V = cM_{ee} + \sigma\varsigma M_{ep}` (:math:`c = \cos\vartheta`, :math:`\varsigma = \sin\vartheta`).
    Per geometric slice of ``[tl, th]`` (``c``, ``sin``, ``cot`` enclosed by monotonicity): for
    ``s <= min c`` the bound :math:`s(c^*W^{hi} - V^{lo}) - s^2W^{hi}`, for ``s >= max c`` the same
    with :math:`W^{lo}` (``c*`` the end of ``c`` the sign selects), each maximized exactly over
    ``s``; between, plain interval arithmetic.

    Parameters
    ----------
    M : tuple of 4 Iv, shape (N,)
        ``M_ee, M_ep, M_pe, M_pp``.
    tl, th : numpy.ndarray, shape (N,)
        The orientation ranges, ``0 < tl <= th <= pi/2``.
    s_lo, s_hi : float
        The speed-ratio range.
    n_sub : int, keyword-only
        Slices per leaf.
    """
    k = np.arange(n_sub + 1) / n_sub
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        edges = np.maximum.accumulate(tl[:, None] * (th / tl)[:, None] ** k[None, :], axis=1)
    edges[:, 0], edges[:, -1] = tl, th
    ta, tb = edges[:, :-1], edges[:, 1:]
    c = Iv(np.maximum(dn2(np.cos(tb)), -1.0), np.minimum(up2(np.cos(ta)), 1.0))
    sn = Iv(dn2(np.sin(ta)), np.where(tb >= 1.5707963267948966, 1.0, np.minimum(up2(np.sin(tb)), 1.0)))
    cot = c * sn.recip()
    M_ee, M_ep, M_pe, M_pp = (Iv(m.lo[:, None], m.hi[:, None]) for m in M)
    ub = np.full(ta.shape, -np.inf)
    for sigma in (1.0, -1.0):
        W = M_pp + cot * M_pe * sigma
        V = c * M_ee + sn * M_ep * sigma
        for w, a, b in ((W.hi, np.full(ta.shape, s_lo), np.minimum(c.lo, s_hi)),
                        (W.lo, np.maximum(c.hi, s_lo), np.full(ta.shape, s_hi))):
            P = (Iv(np.where(w >= 0, c.hi, c.lo)) * Iv(w) - Iv(V.lo)).hi
            ub = np.maximum(ub, _quad_max(P, -w, a, b))
        a, b = np.maximum(c.lo, s_lo), np.minimum(c.hi, s_hi)
        S = Iv(np.minimum(a, b), b)
        mid = (S * (c - S) * W - S * V).hi
        ub = np.maximum(ub, np.where(a <= b, np.where(np.isnan(mid), np.inf, mid), -np.inf))
    return ub.max(axis=1)


def leaf_bounds(F: dict, kind: str, leaves, centres, s_lo: float, s_hi: float, *, chunk: int = 8192) -> np.ndarray:
    r"""Upper bounds ``(N,)`` of :math:`A/B` over the leaves ``(N, 7)`` (their Cartesian hulls, :func:`hulls`).

    Parameters
    ----------
    F : dict
        The field's parameters (:func:`verify.recheck.series.frame`).
    kind : {"gradient", "unit"}
    leaves : numpy.ndarray, shape (N, 7)
    centres : numpy.ndarray, shape (k, 2)
        The sectors' centres (vertices, then the goal).
    s_lo, s_hi : float
    chunk : int, keyword-only
        Leaves per evaluation.
    """
    B, (O, c, s) = local_boxes(leaves, centres)
    tl, th = np.minimum(leaves[:, 4], leaves[:, 5]), np.maximum(leaves[:, 4], leaves[:, 5])
    out = np.empty(leaves.shape[0])
    for j in range(0, leaves.shape[0], chunk):
        sl = slice(j, j + chunk)
        loc = (O[sl], Iv(c.lo[sl], c.hi[sl]), Iv(s.lo[sl], s.hi[sl]))
        out[sl] = theta_bound(frame(F, B[sl], kind, loc), tl[sl], th[sl], s_lo, s_hi)
    return out


def _refine(p: dict, L, *, depth: int = 5, cap: int = 40_000) -> np.ndarray:
    """Return the indices of the leaves ``L`` ``(N, 7)`` not shown ``<= K_min`` after ``depth`` subdivisions.

    Each failing piece is cut in eight in its own coordinates (``x``/``r``, ``y``/``phi`` at the
    midpoint, ``theta`` geometrically), so a polar piece's hull hugs it; pieces holding no
    interior point of ``Omega`` are dropped; at most ``cap`` pieces a round (then the rest fail).
    """
    own = np.arange(L.shape[0])
    for _ in range(depth):
        if not own.size or 8 * own.size > cap:
            break
        for dim in (0, 1, 2):
            L = np.concatenate(halve(L, np.full(L.shape[0], dim)))
        own = np.tile(own, 8)
        bad = leaf_bounds(p["F"], p["kind"], L, p["centres"], *p["s"]) > p["K"]
        bad[bad] = ~outside(hulls(L[bad], p["centres"]), p["verts"], p["balls"])
        L, own = L[bad], own[bad]
    return np.unique(own)


# ---------------------------------------------------------------- the claim

def _phi(F: dict, q) -> tuple:
    """Float ``phi(q)`` of the recorded map (MATH §2)."""
    r = (q[0] - F["center"][0], q[1] - F["center"][1])
    t, e = math.hypot(*r), F["epsilon"]
    rho = t if t >= e else -t ** 4 / (8 * e ** 3) + 3 * t * t / (4 * e) + 3 * e / 8
    bt = F["g"] * math.prod(1 + mx * r[0] + my * r[1] for mx, my in F["m"])
    R = F["rotation"]
    return (R[0] * r[0] + R[1] * r[1]) / (rho + bt), (R[2] * r[0] + R[3] * r[1]) / (rho + bt)


def _field_defect(doc: dict, i: int, F: dict, goal) -> str | None:
    """Why the recorded field of cell ``i`` is not its own (or not the certificate's parameters)."""
    cell, par = doc["cells"][i], doc.get("parameters") or {}
    why = field_defect(F, [(num(x, "vertex"), num(y, "vertex")) for x, y in cell["vertices"]], cell["outlet"])
    if why:
        return why
    if goal is None:
        ok = "V_b" not in par or abs(F["k"] - par["V_b"] / math.pi) <= 1e-12 * F["k"]
        return None if ok else f"its k = {F['k']!r} is not V_b/pi"
    c = [num(x, "field c") for x in F["c"]]
    p = _phi(F, goal)
    if list(F["goal"]) != list(goal) or F["goal_a"] != par.get("goal_a", F["goal_a"]) or F["rotation"] != [1, 0, 0, 1]:
        return "its goal, goal_a or rotation is not the certificate's"
    if not (c[0] ** 2 + c[1] ** 2 < 1 and math.hypot(p[0] - c[0], p[1] - c[1]) <= 1e-9):
        return f"its disk goal c = {c} is not phi(goal) = {list(p)}"
    return None


def _domain(geo: Geo, i: int, g: dict, goal) -> dict:
    """Return the stated domain, read and checked against ``delta_frac``."""
    d = g["domain"]
    dom = {k: num(d[k], f"cell {i} gain domain {k}") for k in ("delta", "theta_lo", "theta_hi")}
    dom["s"] = [num(v, f"cell {i} gain speed_ratio") for v in d["speed_ratio"]]
    dom["goal_delta"] = None if goal is None else num(d["goal_delta"], f"cell {i} gain goal_delta")
    if not (0 < dom["theta_lo"] <= dom["theta_hi"] <= math.pi / 2 + 1e-15 and 0 < dom["s"][0] <= dom["s"][1]
            and dom["delta"] > 0 and len(dom["s"]) == 2):
        raise Reject(f"cell {i}: the gain domain {d} is not a valid domain")
    v = geo.cells[i]
    shortest = min(math.hypot(p[0] - q[0], p[1] - q[1]) for p, q in zip(v, v[1:] + v[:1])) / geo.S
    for key, r in (("delta", dom["delta"]), ("goal_delta", dom["goal_delta"])):
        frac = d.get(f"{key}_frac")
        if r is not None and frac is not None and abs(r - num(frac, key) * shortest) > 1e-12 * r:
            raise Reject(f"cell {i}: the stated {key} {r!r} is not {key}_frac x the shortest face")
    return dom


def prepare(geo: Geo, doc: dict, i: int, g: dict) -> dict:
    """Check cell ``i``'s field, domain, tree and cover (module notes, 1.-3.); return what the bounds need.

    Parameters
    ----------
    geo : verify.recheck.base.Geo
        The certificate's exact geometry.
    doc : dict
        The certificate.
    i : int
        The cell.
    g : dict
        Its ``gain`` entry.

    Raises
    ------
    Reject
        With the reason.
    """
    verts = [(num(x, "vertex"), num(y, "vertex")) for x, y in doc["cells"][i]["vertices"]]
    if convexity_defect(geo.cells[i]):
        raise Reject(f"cell {i} is not convex: {convexity_defect(geo.cells[i])}")
    inputs = doc.get("inputs") or {}
    goal = None if i != doc.get("goal_cell") else tuple(num(x, "goal") for x in inputs.get("attractor",
                                                                                              inputs.get("goal")))
    why = _field_defect(doc, i, g["field_parameters"], goal)
    if why:
        raise Reject(f"cell {i}: the recorded field is not the cell's: {why}")
    dom = _domain(geo, i, g, goal)
    try:
        roots, nodes, codes = decode_tree(g["tree"])
        centres = np.array(verts + ([goal] if goal else []), dtype=float)
        radii = [dom["delta"]] * len(verts) + ([dom["goal_delta"]] if goal else [])
        cover(roots, nodes[codes == OUTSIDE], verts, centres, radii, dom)
    except Reject as exc:
        raise Reject(f"cell {i}: {exc}") from None
    balls = [(Fraction(x), Fraction(y), Fraction(r) ** 2) for (x, y), r in zip(centres.tolist(), radii)]
    return {"i": i, "F": g["field_parameters"], "kind": g["field"], "leaves": nodes[codes == LEAF], "verts": verts,
            "centres": centres, "balls": balls, "s": dom["s"], "theta": (dom["theta_lo"], dom["theta_hi"]),
            "K": num(g["K_min"], f"cell {i} K_min")}


def witness(p: dict, L) -> tuple | None:
    r"""Return a state of ``Omega`` in the leaves ``L`` whose :math:`A/B` is provably above ``K_min``, or ``None``.

    Candidates: each leaf's midpoint (in its own coordinates), its theta ends, seven speed ratios
    and both signs; :math:`sP + s^2Q` enclosed from this package's frame at the point, its lower
    end compared.
    """
    C = p["centres"][np.maximum(L[:, 6], 0).astype(np.int64)]
    u, w = 0.5 * (L[:, 0] + L[:, 1]), 0.5 * (L[:, 2] + L[:, 3])
    q = np.where((L[:, 6] >= 0)[:, None], C + u[:, None] * np.c_[np.cos(w), np.sin(w)], np.c_[u, w])
    M = [Iv(m.lo[:, None], m.hi[:, None]) for m in frame(p["F"], np.c_[q[:, 0], q[:, 0], q[:, 1], q[:, 1]], p["kind"])]
    best = (-np.inf, None)
    for theta in (np.clip(L[:, k], *p["theta"]) for k in (4, 5)):  # states of the stated domain only
        c, sn = (Iv(dn2(f(theta))[:, None], up2(f(theta))[:, None]) for f in (np.cos, np.sin))
        for sigma in (1.0, -1.0):
            P = (M[3] - M[0]) * c + (c.square() * M[2] - sn.square() * M[1]) * sn.recip() * sigma
            Q = -(c * M[2] * sn.recip() * sigma) - M[3]
            S = Iv(np.linspace(*p["s"], 7)[None, :])
            f = (S * P + S.square() * Q).lo
            j = np.unravel_index(np.argmax(np.where(np.isnan(f), -np.inf, f)), f.shape)
            if f[j] > best[0]:
                best = (float(f[j]), (j, float(theta[j[0]]), float(S.lo[0, j[1]]), sigma))
    if best[0] > p["K"]:
        (j, _), theta, s, sigma = best[1]
        if in_omega(q[j], p["verts"], p["balls"]):
            return best[0], q[j].tolist(), theta, s, sigma
    return None


def bound_leaves(p: dict) -> str:
    """Show every leaf of a cell ``<= K_min`` (module notes, 4.); return a summary or raise ``Reject``.

    Parameters
    ----------
    p : dict
        What :func:`prepare` returned.
    """
    i, K, leaves, centres = p["i"], p["K"], p["leaves"], p["centres"]
    ub = leaf_bounds(p["F"], p["kind"], leaves, centres, *p["s"])
    bad = np.flatnonzero(ub > K)
    if bad.size:
        L = leaves[bad]
        w = witness(p, L)
        if w:
            raise Reject(f"cell {i}: A/B >= {w[0]:.9g} > K_min = {K:.9g} at the state q = {w[1]}, theta = {w[2]!r}, "
                          f"s = {w[3]!r}, sigma = {w[4]:+g} of Omega (a counterexample, enclosed here)")
        left = bad[_refine(p, L)]
        if left.size:
            j = int(left[np.argmax(ub[left])])
            raise Reject(f"cell {i}: leaf {leaves[j].tolist()} has the bound {ub[j]:.9g} > K_min = {K:.9g}, "
                          f"not shown <= K_min after subdividing it ({left.size} such leaves of {leaves.shape[0]})")
    top = np.max(ub, where=ub <= K, initial=-np.inf)
    return f"{leaves.shape[0]} leaves ({bad.size} subdivided here), largest bound {top:.6g} <= K_min {K:.6g}"


def _per_cell_k(doc: dict, i: int) -> list:
    return [num((c.get("evidence") or {}).get("K_min"), f"cell {i} gain check K_min")
            for c in doc["cells"][i].get("checks") or [] if c.get("name") == "gain.orientation"]


def _bookkeeping(doc: dict, i: int, g: dict) -> str | None:
    """Why cell ``i``'s recorded status, ``K_min``, ``K_found`` and ``gap`` do not agree with each other."""
    if g.get("status") != "proven":
        return f"cell {i}'s gain bound is {g.get('status')}, not proven"
    K, found, gap = (num(g[k], f"cell {i} gain {k}") for k in ("K_min", "K_found", "gap"))
    if any(k != K for k in _per_cell_k(doc, i)) or found > K:
        return f"cell {i}: its check states another K_min, or the falsifier's K_found {found!r} > K_min {K!r}"
    if abs(gap - (K - found) / max(abs(found), 1e-300)) > 1e-12 * max(1.0, abs(gap)):
        return f"cell {i}: K_min {K!r}, K_found {found!r} and gap {gap!r} disagree"
    return None


def gain_verdict(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
    """Decide the ``gain.orientation`` claim: every cell's recorded bound re-derived (module notes)."""
    entries = [(i, c["gain"]) for i, c in enumerate(doc["cells"]) if isinstance(c.get("gain"), dict)]
    if not entries:
        return NOT_RECHECKABLE, "no cell records its gain bound"
    for what, miss in (("bisection tree", "tree"), ("field's parameters", "field_parameters")):
        cells = [i for i, g in entries if not isinstance(g.get(miss), dict)]
        if cells:
            return NOT_RECHECKABLE, f"the {what} is not recorded (cells {cells[:10]})"
    cells = [i for i, g in entries if g.get("field") not in ("gradient", "unit")]
    if cells:
        return NOT_RECHECKABLE, f"no enclosure here of the {entries[0][1].get('field')!r} field (cells {cells[:10]})"
    try:
        why = next(filter(None, (_bookkeeping(doc, i, g) for i, g in entries)), None)
        if why:
            return REJECTED, why
        with np.errstate(all="ignore"):  # a non-finite end is the whole line (never a warning)
            cells = [prepare(geo, doc, i, g) for i, g in entries]  # the cheap checks of every cell first
            out = [f"cell {p['i']}: {bound_leaves(p)}" for p in cells]
    except Reject as exc:
        return REJECTED, str(exc)
    except (KeyError, TypeError) as exc:
        raise BadCertificate(f"gain: malformed ({type(exc).__name__}: {exc})") from None
    return CONFIRMED, (f"{len(entries)} cells: the decoded leaves cover Omega (roots checked, dropped boxes shown "
                       "outside) and each leaf's bound, re-enclosed here, is <= K_min; " + "; ".join(out[:3]))


CLAIMS = {"gain.orientation": gain_verdict}
