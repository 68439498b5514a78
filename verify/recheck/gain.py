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
   every box coded "outside", is shown outside :math:`\Omega` here: beyond a face line or inside
   an excluded open ball (exact rationals), or (a Cartesian one) inside the closed disk of a
   checked sector;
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
from verify.recheck.enclosure import Iv
from verify.recheck.geometry import convexity_defect
from verify.recheck.handoff import field_defect
from verify.recheck.series import frame

__all__ = ["CLAIMS", "bound_leaves", "decode_tree", "hulls", "leaf_bounds", "prepare", "theta_bound"]

ENCODING = ("codes: uint8 per node, breadth-first, zlib, base64; roots: float64 little-endian, "
            "row-major (root_shape), zlib, base64")
LEAF, OUTSIDE, SPLIT = 0, 1, 8
_MARGIN = 1e-12


class _Reject(Exception):
    """The recorded data does not show the claim (the message says where)."""


def _dn(x):
    return np.nextafter(np.nextafter(x, -np.inf), -np.inf)


def _up(x):
    return np.nextafter(np.nextafter(x, np.inf), np.inf)


# ---------------------------------------------------------------- the tree

def _unpack(text, what):
    try:
        return zlib.decompress(base64.b64decode(str(text).encode("ascii"), validate=True))
    except (binascii.Error, zlib.error, UnicodeEncodeError, ValueError) as exc:
        raise _Reject(f"the tree's {what} do not decode ({exc})") from None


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
        raise _Reject(f"unknown tree encoding {tree.get('encoding')!r}")
    codes = np.frombuffer(_unpack(tree["codes"], "codes"), dtype=np.uint8)
    flat = np.frombuffer(_unpack(tree["roots"], "roots"), dtype="<f8").astype(float)
    shape = tree["root_shape"]
    if (not isinstance(shape, list) or len(shape) != 2 or shape[1] != 7 or shape[0] * 7 != flat.size
            or codes.size != tree.get("nodes") or not np.all(np.isfinite(flat))):
        raise _Reject(f"the tree's sizes do not match its data (root_shape {shape}, {codes.size} codes)")
    roots = flat.reshape(-1, 7)
    bad = sorted(set(codes[(codes > OUTSIDE) & ((codes < SPLIT) | (codes > SPLIT + 2))].tolist()))
    if bad:
        raise _Reject(f"unknown tree codes {bad}")
    out, level, at = [], roots, 0
    while level.shape[0]:
        if at + level.shape[0] > codes.size:
            raise _Reject(f"the tree's codes end after {codes.size} nodes, inside depth {len(out)}")
        c = codes[at:at + level.shape[0]]
        out.append(level)
        at += level.shape[0]
        par = level[c >= SPLIT]
        lo, hi = halve(par, c[c >= SPLIT].astype(np.int64) - SPLIT)
        level = np.stack([lo, hi], axis=1).reshape(-1, 7)  # each parent's children together
    if at != codes.size:
        raise _Reject(f"{codes.size - at} tree codes left over after the last depth")
    return roots, np.concatenate(out), codes


# ---------------------------------------------------------------- boxes in the plane

def _trig_iv(a, b, fn, shift: float):
    """Enclosure of ``fn`` (``np.cos``, or ``np.sin`` with ``shift = pi/2``) over ``[a, b]`` (arrays).

    The ends' values widened by two ulps, and +-1 where a maximum (``shift + 2k pi``) or a
    minimum (``shift + (2k + 1) pi``) may lie inside (tested with a 1e-9 slack).
    """
    k0 = np.ceil((a - shift - 1e-9) / math.pi)
    hit0, hit1 = k0 * math.pi <= b - shift + 1e-9, (k0 + 1) * math.pi <= b - shift + 1e-9
    odd = np.mod(k0, 2) == 1
    top, bottom = (hit0 & ~odd) | (hit1 & odd), (hit0 & odd) | (hit1 & ~odd)
    fa, fb = fn(a), fn(b)
    return (np.where(bottom, -1.0, np.maximum(_dn(np.minimum(fa, fb)), -1.0)),
            np.where(top, 1.0, np.minimum(_up(np.maximum(fa, fb)), 1.0)))


def hulls(boxes: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Return the Cartesian hulls ``(N, 4)`` of the planar parts of boxes (polar ones about ``centres[owner]``).

    Parameters
    ----------
    boxes : numpy.ndarray, shape (N, 7)
        Gain boxes ``(a_lo, a_hi, b_lo, b_hi, theta_lo, theta_hi, owner)``.
    centres : numpy.ndarray, shape (k, 2)
        The sectors' centres.
    """
    lo, hi = np.minimum(boxes[:, [0, 2]], boxes[:, [1, 3]]), np.maximum(boxes[:, [0, 2]], boxes[:, [1, 3]])
    out = np.stack([lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]], axis=1)
    pol = boxes[:, 6] >= 0
    if np.any(pol):
        C = centres[boxes[pol, 6].astype(np.int64)]
        R = Iv(lo[pol, 0], hi[pol, 0])
        for j, (fn, shift) in enumerate(((np.cos, 0.0), (np.sin, math.pi / 2))):
            v = R * Iv(*_trig_iv(lo[pol, 1], hi[pol, 1], fn, shift)) + C[:, j]
            out[pol, 2 * j], out[pol, 2 * j + 1] = v.lo, v.hi
    return out


def _corners(h) -> list:
    return [(Fraction(float(x)), Fraction(float(y))) for x in h[:2] for y in h[2:]]


def _outside_one(h, verts, balls) -> bool:
    """Whether the Cartesian box ``h`` is provably outside the closed cell or inside one open ball (exact)."""
    P = _corners(h)
    n = len(verts)
    for i in range(n):
        (ax, ay), (bx, by) = verts[i], verts[(i + 1) % n]
        if all((bx - ax) * (y - ay) - (by - ay) * (x - ax) < 0 for x, y in P):
            return True
    return any(all((x - cx) ** 2 + (y - cy) ** 2 < r2 for x, y in P) for cx, cy, r2 in balls)


def _maybe(H: np.ndarray, verts, balls) -> np.ndarray:
    """Boxes ``(N, 4)`` that floats cannot rule out of :func:`_outside_one` (the rest are surely not outside)."""
    X, Y = H[:, [0, 0, 1, 1]], H[:, [2, 3, 2, 3]]
    v = np.array(verts, dtype=float)
    tol = 1e-9 * (1.0 + np.abs(v).max() + np.abs(H).max(initial=0.0)) ** 2
    out = np.zeros(H.shape[0], dtype=bool)
    for (ax, ay), (bx, by) in zip(v, np.roll(v, -1, axis=0)):
        out |= np.all((bx - ax) * (Y - ay) - (by - ay) * (X - ax) < tol, axis=1)
    for cx, cy, r2 in balls:
        out |= np.all((X - float(cx)) ** 2 + (Y - float(cy)) ** 2 < float(r2) * (1 + 1e-9) + tol, axis=1)
    return out


def _outside(H: np.ndarray, verts, balls, disks=()) -> np.ndarray:
    """Per Cartesian box of ``H`` ``(N, 4)``: outside ``Omega``, or (``disks``) inside a closed checked disk."""
    ok = np.zeros(H.shape[0], dtype=bool)
    for j in np.flatnonzero(_maybe(H, verts, list(balls) + [(x, y, r2 * (1 + 1e-9)) for x, y, r2 in disks])):
        h = H[j]
        P = _corners(h)
        ok[j] = _outside_one(h, verts, balls) or any(all((x - cx) ** 2 + (y - cy) ** 2 <= r2 for x, y in P)
                                                     for cx, cy, r2 in disks)
    return ok


def _tiles(lo, hi, A_lo, A_hi, B_lo, B_hi):
    """Return the tiles of the grid of all ends ``(T, 4)`` and whether some box ``[A] x [B]`` holds each."""
    ea, eb = np.unique(np.r_[A_lo, A_hi]), np.unique(np.r_[B_lo, B_hi])
    if ea[0] > lo[0] or ea[-1] < hi[0] or eb[0] > lo[1] or eb[-1] < hi[1]:
        raise _Reject(f"the roots span [{ea[0]:.17g}, {ea[-1]:.17g}] x [{eb[0]:.17g}, {eb[-1]:.17g}], not "
                      f"[{lo[0]:.17g}, {hi[0]:.17g}] x [{lo[1]:.17g}, {hi[1]:.17g}]")
    I, J = (g.ravel() for g in np.meshgrid(np.arange(ea.size - 1), np.arange(eb.size - 1), indexing="ij"))
    T = np.stack([ea[I], ea[I + 1], eb[J], eb[J + 1]], axis=1)
    held = np.zeros(T.shape[0], dtype=bool)
    for a0, a1, b0, b1 in zip(A_lo, A_hi, B_lo, B_hi):
        held |= (a0 <= T[:, 0]) & (T[:, 1] <= a1) & (b0 <= T[:, 2]) & (T[:, 3] <= b1)
    return T, held


def _theta_cover(roots, lo: float, hi: float) -> None:
    """Every planar footprint's theta pieces cover ``[lo, hi]``."""
    feet = {}
    for r in roots.tolist():
        feet.setdefault((*r[:4], r[6]), []).append((r[4], r[5]))
    for foot, pieces in feet.items():
        reach = lo
        for a, b in sorted(pieces):
            if a > reach:
                break
            reach = max(reach, b)
        if reach < hi:
            raise _Reject(f"the roots at {list(foot)} cover theta only up to {reach:.17g} of [{lo:.17g}, {hi:.17g}]")


def _corner_ok(verts, j: int, p0: float, p1: float) -> bool:
    """Whether ``[p0, p1]`` holds the angles of the cell's corner at vertex ``j`` (margin 1e-12)."""
    n = len(verts)
    a = (verts[(j + 1) % n][0] - verts[j][0], verts[(j + 1) % n][1] - verts[j][1])
    b = (verts[j - 1][0] - verts[j][0], verts[j - 1][1] - verts[j][1])
    psi = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
    psi = psi + 2 * math.pi if psi <= 0 else psi
    start = math.atan2(a[1], a[0])
    return any(p0 + _MARGIN <= start + t and start + t + psi + _MARGIN <= p1 for t in (-2 * math.pi, 0.0, 2 * math.pi))


def _polar_cover(roots, k: int, verts, centre, r_ex: float, balls, full: bool) -> tuple:
    """Check sector ``k``'s polar roots (module notes, 3.); return its closed disk ``(cx, cy, R^2)``."""
    P = roots[roots[:, 6] == k]
    ea, eb = np.unique(np.r_[P[:, 0], P[:, 1]]), np.unique(np.r_[P[:, 2], P[:, 3]])
    if ea[0] > r_ex:
        raise _Reject(f"sector {k}'s boxes start at radius {ea[0]:.17g} > the excluded radius {r_ex:.17g}")
    if not (eb[-1] - eb[0] >= 2 * math.pi + _MARGIN if full else _corner_ok(verts, k, eb[0], eb[-1])):
        raise _Reject(f"sector {k}'s angles [{eb[0]:.17g}, {eb[-1]:.17g}] do not hold the cell's corner there")
    T, held = _tiles((ea[0], eb[0]), (ea[-1], eb[-1]), P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    miss = T[~held]
    boxes = np.c_[miss, np.zeros((miss.shape[0], 2)), np.full(miss.shape[0], 0.0)]
    ok = miss[:, 1] < r_ex
    ok[~ok] = _outside(hulls(boxes[~ok], np.array([centre])), verts, balls)
    if not ok.all():
        raise _Reject(f"sector {k}: the polar piece {miss[~ok][0].tolist()} meets Omega and no root holds it")
    return Fraction(centre[0]), Fraction(centre[1]), Fraction(float(ea[-1])) ** 2


def _cover(roots, out_nodes, verts, centres, radii, dom) -> None:
    """Raise :class:`_Reject` unless the roots minus the dropped boxes cover ``Omega`` (module notes, 3.)."""
    _theta_cover(roots, dom["theta_lo"], dom["theta_hi"])
    n = len(verts)
    owners = set(roots[:, 6].tolist()) | set(out_nodes[:, 6].tolist())
    if not owners <= {-1.0} | {float(k) for k in range(len(centres))}:
        raise _Reject(f"box owners {sorted(owners)} are not -1 (Cartesian) or a sector 0 ... {len(centres) - 1}")
    balls = [(Fraction(cx), Fraction(cy), Fraction(r) ** 2) for (cx, cy), r in zip(centres.tolist(), radii)]
    disks = [_polar_cover(roots, k, verts, centres[k], radii[k], balls, k == n)
             for k in sorted(int(o) for o in owners if o >= 0 and np.any(roots[:, 6] == o))]
    C = roots[roots[:, 6] == -1]
    if not C.shape[0]:
        raise _Reject("no Cartesian root boxes")
    v = np.array(verts)
    T, held = _tiles(v.min(axis=0), v.max(axis=0), C[:, 0], C[:, 1], C[:, 2], C[:, 3])
    miss = T[~held]
    bad = ~_outside(miss, verts, balls, disks)
    if bad.any():
        raise _Reject(f"the piece {miss[bad][0].tolist()} of the bounding box meets Omega and no root holds it")
    H, pol = hulls(out_nodes, centres), out_nodes[:, 6] >= 0
    ok = np.zeros(H.shape[0], dtype=bool)
    own = np.array([radii[int(o)] for o in out_nodes[pol, 6]])
    ok[pol] = (np.maximum(out_nodes[pol, 0], out_nodes[pol, 1]) < own) | _outside(H[pol], verts, balls)
    ok[~pol] = _outside(H[~pol], verts, balls, disks)
    if not ok.all():
        raise _Reject(f"a box coded outside Omega, {out_nodes[~ok][0].tolist()}, meets it ({int((~ok).sum())} such)")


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
    c = Iv(np.maximum(_dn(np.cos(tb)), -1.0), np.minimum(_up(np.cos(ta)), 1.0))
    sn = Iv(_dn(np.sin(ta)), np.where(tb >= 1.5707963267948966, 1.0, np.minimum(_up(np.sin(tb)), 1.0)))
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
    H = hulls(leaves, centres)
    tl, th = np.minimum(leaves[:, 4], leaves[:, 5]), np.maximum(leaves[:, 4], leaves[:, 5])
    return _box_bounds(F, kind, H, tl, th, s_lo, s_hi, chunk=chunk)


def _box_bounds(F, kind, H, tl, th, s_lo, s_hi, *, chunk: int = 8192) -> np.ndarray:
    out = np.empty(H.shape[0])
    for j in range(0, H.shape[0], chunk):
        sl = slice(j, j + chunk)
        out[sl] = theta_bound(frame(F, H[sl], kind), tl[sl], th[sl], s_lo, s_hi)
    return out


def _refine(F, kind, H, tl, th, s, K: float, verts, balls, *, depth: int = 4, cap: int = 40_000) -> np.ndarray:
    """Return the indices of the boxes ``H`` ``(N, 4)`` x ``[tl, th]`` not shown ``<= K`` after ``depth`` subdivisions.

    Each failing piece is cut in eight (``x``, ``y`` at the midpoint, ``theta`` geometrically);
    pieces shown outside ``Omega`` are dropped; at most ``cap`` pieces a round (then the rest fail).
    """
    own = np.arange(H.shape[0])
    for _ in range(depth):
        if not own.size or 8 * own.size > cap:
            break
        xm, ym, tm = 0.5 * (H[:, 0] + H[:, 1]), 0.5 * (H[:, 2] + H[:, 3]), np.sqrt(tl * th)
        parts = [(np.c_[x0, x1, y0, y1], t0, t1) for x0, x1 in ((H[:, 0], xm), (xm, H[:, 1]))
                 for y0, y1 in ((H[:, 2], ym), (ym, H[:, 3])) for t0, t1 in ((tl, tm), (tm, th))]
        H, tl, th = (np.concatenate([p[k] for p in parts]) for k in range(3))
        own = np.tile(own, 8)
        bad = _box_bounds(F, kind, H, tl, th, *s) > K
        bad[bad] = ~_outside(H[bad], verts, balls)
        H, tl, th, own = H[bad], tl[bad], th[bad], own[bad]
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
        raise _Reject(f"cell {i}: the gain domain {d} is not a valid domain")
    v = geo.cells[i]
    shortest = min(math.hypot(p[0] - q[0], p[1] - q[1]) for p, q in zip(v, v[1:] + v[:1])) / geo.S
    for key, r in (("delta", dom["delta"]), ("goal_delta", dom["goal_delta"])):
        frac = d.get(f"{key}_frac")
        if r is not None and frac is not None and abs(r - num(frac, key) * shortest) > 1e-12 * r:
            raise _Reject(f"cell {i}: the stated {key} {r!r} is not {key}_frac x the shortest face")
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
    _Reject
        With the reason.
    """
    verts = [(num(x, "vertex"), num(y, "vertex")) for x, y in doc["cells"][i]["vertices"]]
    if convexity_defect(geo.cells[i]):
        raise _Reject(f"cell {i} is not convex: {convexity_defect(geo.cells[i])}")
    inputs = doc.get("inputs") or {}
    goal = None if i != doc.get("goal_cell") else tuple(num(x, "goal") for x in inputs.get("attractor",
                                                                                              inputs.get("goal")))
    why = _field_defect(doc, i, g["field_parameters"], goal)
    if why:
        raise _Reject(f"cell {i}: the recorded field is not the cell's: {why}")
    dom = _domain(geo, i, g, goal)
    try:
        roots, nodes, codes = decode_tree(g["tree"])
        centres = np.array(verts + ([goal] if goal else []), dtype=float)
        radii = [dom["delta"]] * len(verts) + ([dom["goal_delta"]] if goal else [])
        _cover(roots, nodes[codes == OUTSIDE], verts, centres, radii, dom)
    except _Reject as exc:
        raise _Reject(f"cell {i}: {exc}") from None
    balls = [(Fraction(x), Fraction(y), Fraction(r) ** 2) for (x, y), r in zip(centres.tolist(), radii)]
    return {"i": i, "F": g["field_parameters"], "kind": g["field"], "leaves": nodes[codes == LEAF], "verts": verts,
            "centres": centres, "balls": balls, "s": dom["s"], "theta": (dom["theta_lo"], dom["theta_hi"]),
            "K": num(g["K_min"], f"cell {i} K_min")}


def _in_omega(q, verts, balls) -> bool:
    """Whether the float point ``q`` is in the closed cell and outside every open ball (exact)."""
    x, y = Fraction(float(q[0])), Fraction(float(q[1]))
    n = len(verts)
    if any((verts[(k + 1) % n][0] - verts[k][0]) * (y - Fraction(verts[k][1]))
           - (verts[(k + 1) % n][1] - verts[k][1]) * (x - Fraction(verts[k][0])) < 0 for k in range(n)):
        return False
    return all((x - cx) ** 2 + (y - cy) ** 2 >= r2 for cx, cy, r2 in balls)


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
    for theta in (np.maximum(L[:, 4], p["theta"][0]), np.minimum(L[:, 5], p["theta"][1])):
        c, sn = (Iv(_dn(f(theta))[:, None], _up(f(theta))[:, None]) for f in (np.cos, np.sin))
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
        if _in_omega(q[j], p["verts"], p["balls"]):
            return best[0], q[j].tolist(), theta, s, sigma
    return None


def bound_leaves(p: dict) -> str:
    """Show every leaf of a cell ``<= K_min`` (module notes, 4.); return a summary or raise ``_Reject``.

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
            raise _Reject(f"cell {i}: A/B >= {w[0]:.9g} > K_min = {K:.9g} at the state q = {w[1]}, theta = {w[2]!r}, "
                          f"s = {w[3]!r}, sigma = {w[4]:+g} of Omega (a counterexample, enclosed here)")
        tl, th = np.minimum(L[:, 4], L[:, 5]), np.maximum(L[:, 4], L[:, 5])
        left = bad[_refine(p["F"], p["kind"], hulls(L, centres), tl, th, p["s"], K, p["verts"], p["balls"])]
        if left.size:
            j = int(left[np.argmax(ub[left])])
            raise _Reject(f"cell {i}: leaf {leaves[j].tolist()} has the bound {ub[j]:.9g} > K_min = {K:.9g}, "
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
        cells = [prepare(geo, doc, i, g) for i, g in entries]  # the cheap checks of every cell first
        out = [f"cell {p['i']}: {bound_leaves(p)}" for p in cells]
    except _Reject as exc:
        return REJECTED, str(exc)
    except (KeyError, TypeError) as exc:
        raise BadCertificate(f"gain: malformed ({type(exc).__name__}: {exc})") from None
    return CONFIRMED, (f"{len(entries)} cells: the decoded leaves cover Omega (roots checked, dropped boxes shown "
                       "outside) and each leaf's bound, re-enclosed here, is <= K_min; " + "; ".join(out[:3]))


CLAIMS = {"gain.orientation": gain_verdict}
