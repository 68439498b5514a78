r"""The cover of ``Omega`` by a gain tree's roots, and boxes shown to hold no interior point of it (exact).

See :mod:`verify.recheck.gain` (module notes, 3.).  Self-contained: numpy, :mod:`fractions` and
:class:`verify.recheck.enclosure.Iv`.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from verify.recheck.enclosure import Iv

__all__ = ["Reject", "cover", "dn2", "hulls", "in_omega", "local_boxes", "outside", "up2"]

_MARGIN = 1e-12


class Reject(Exception):
    """The recorded data does not show the claim (the message says where)."""


def dn2(x):
    """Return ``x`` two ulps down (for libm results).

    Parameters
    ----------
    x : numpy.ndarray
    """
    return np.nextafter(np.nextafter(x, -np.inf), -np.inf)


def up2(x):
    """Return ``x`` two ulps up (for libm results).

    Parameters
    ----------
    x : numpy.ndarray
    """
    return np.nextafter(np.nextafter(x, np.inf), np.inf)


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
    return (np.where(bottom, -1.0, np.maximum(dn2(np.minimum(fa, fb)), -1.0)),
            np.where(top, 1.0, np.minimum(up2(np.maximum(fa, fb)), 1.0)))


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


def local_boxes(boxes: np.ndarray, centres: np.ndarray):
    r"""Return boxes in local coordinates ``(N, 4)`` and ``(O, c, s)`` (:func:`verify.recheck.series.frame`).

    Cartesian boxes stay (``O = 0``, ``R = I``).  A polar box about ``C`` is put in the frame of
    the exact rotation by :math:`\psi = 2\arctan t + k\pi` (``c``, ``s`` enclosing
    :math:`(1 - t^2, 2t)/(1 + t^2)`, ``t = tan((phi_m - k pi)/2)``, ``k`` the nearest integer to
    ``phi_m/pi``): ``u = r cos(phi - psi)``, ``v = r sin(phi - psi)`` over the box, with
    :math:`\psi` taken within 1e-12.  Its hull there hugs the thin polar box (an axis-aligned hull
    does not).

    Parameters
    ----------
    boxes : numpy.ndarray, shape (N, 7)
    centres : numpy.ndarray, shape (k, 2)
    """
    H = hulls(boxes, centres)
    N = boxes.shape[0]
    O, c, s = np.zeros((N, 2)), Iv(np.ones(N)), Iv(np.zeros(N))
    pol = boxes[:, 6] >= 0
    if not np.any(pol):
        return H, (O, c, s)
    lo, hi = np.minimum(boxes[pol, :4:2], boxes[pol, 1:4:2]), np.maximum(boxes[pol, :4:2], boxes[pol, 1:4:2])
    pm = 0.5 * (lo[:, 1] + hi[:, 1])
    k = np.round(pm / math.pi)
    t = np.tan(0.5 * (pm - k * math.pi))
    T = Iv(t)
    inv = (T.square() + 1.0).recip()
    sign = np.where(np.mod(k, 2) == 1, -1.0, 1.0)
    cp, sp = (1.0 - T.square()) * inv * sign, T * inv * (2.0 * sign)
    psi = 2.0 * np.arctan(t) + k * math.pi
    R = Iv(lo[:, 0], hi[:, 0])
    a, b = lo[:, 1] - psi - 1e-12, hi[:, 1] - psi + 1e-12
    u, v = (R * Iv(*_trig_iv(a, b, fn, shift)) for fn, shift in ((np.cos, 0.0), (np.sin, math.pi / 2)))
    H[pol] = np.stack([u.lo, u.hi, v.lo, v.hi], axis=1)
    O[pol] = centres[boxes[pol, 6].astype(np.int64)]
    c.lo[pol], c.hi[pol], s.lo[pol], s.hi[pol] = cp.lo, cp.hi, sp.lo, sp.hi
    return H, (O, c, s)


def _corners(h) -> list:
    return [(Fraction(float(x)), Fraction(float(y))) for x in h[:2] for y in h[2:]]


def _outside_one(h, verts, balls) -> bool:
    """Whether no interior point of the box ``h`` is in ``Omega`` (exact).

    ``h`` lies in the closed outer half-plane of a face line or in the closed disk of an excluded
    ball: it meets ``Omega`` at most on that line or circle, a set without interior points, and
    :math:`A/B` is continuous on ``Omega``, so its supremum is that over the rest of ``Omega``.
    """
    P = _corners(h)
    n = len(verts)
    for i in range(n):
        (ax, ay), (bx, by) = verts[i], verts[(i + 1) % n]
        if all((bx - ax) * (y - ay) - (by - ay) * (x - ax) <= 0 for x, y in P):
            return True
    return any(all((x - cx) ** 2 + (y - cy) ** 2 <= r2 for x, y in P) for cx, cy, r2 in balls)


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


def outside(H: np.ndarray, verts, balls, disks=()) -> np.ndarray:
    """Per Cartesian box of ``H``: outside ``Omega``, or (``disks``) inside a closed checked disk (exact).

    Parameters
    ----------
    H : numpy.ndarray, shape (N, 4)
        ``x_lo, x_hi, y_lo, y_hi``.
    verts : list of (float, float)
        The cell's vertices, counter-clockwise.
    balls : list of (Fraction, Fraction, Fraction)
        The excluded open balls ``(cx, cy, r^2)``.
    disks : list of (Fraction, Fraction, Fraction)
        Closed disks that checked polar sectors cover.
    """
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
        raise Reject(f"the roots span [{ea[0]:.17g}, {ea[-1]:.17g}] x [{eb[0]:.17g}, {eb[-1]:.17g}], not "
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
            raise Reject(f"the roots at {list(foot)} cover theta only up to {reach:.17g} of [{lo:.17g}, {hi:.17g}]")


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
        raise Reject(f"sector {k}'s boxes start at radius {ea[0]:.17g} > the excluded radius {r_ex:.17g}")
    if not (eb[-1] - eb[0] >= 2 * math.pi + _MARGIN if full else _corner_ok(verts, k, eb[0], eb[-1])):
        raise Reject(f"sector {k}'s angles [{eb[0]:.17g}, {eb[-1]:.17g}] do not hold the cell's corner there")
    T, held = _tiles((ea[0], eb[0]), (ea[-1], eb[-1]), P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    miss = T[~held]
    boxes = np.c_[miss, np.zeros((miss.shape[0], 2)), np.full(miss.shape[0], 0.0)]
    ok = miss[:, 1] <= r_ex
    ok[~ok] = outside(hulls(boxes[~ok], np.array([centre])), verts, balls)
    if not ok.all():
        raise Reject(f"sector {k}: the polar piece {miss[~ok][0].tolist()} meets Omega and no root holds it")
    return Fraction(centre[0]), Fraction(centre[1]), Fraction(float(ea[-1])) ** 2


def cover(roots, out_nodes, verts, centres, radii, dom) -> None:
    """Raise :class:`Reject` unless the roots minus the dropped boxes cover ``Omega`` (:mod:`verify.recheck.gain`, 3.).

    Parameters
    ----------
    roots : numpy.ndarray, shape (r, 7)
        The tree's roots.
    out_nodes : numpy.ndarray, shape (m, 7)
        Its boxes coded outside.
    verts : list of (float, float)
        The cell's vertices.
    centres : numpy.ndarray, shape (k, 2)
        The sectors' centres (vertices, then the goal).
    radii : list of float
        Their excluded radii.
    dom : dict
        ``theta_lo``, ``theta_hi``.
    """
    _theta_cover(roots, dom["theta_lo"], dom["theta_hi"])
    n = len(verts)
    owners = set(roots[:, 6].tolist()) | set(out_nodes[:, 6].tolist())
    if not owners <= {-1.0} | {float(k) for k in range(len(centres))}:
        raise Reject(f"box owners {sorted(owners)} are not -1 (Cartesian) or a sector 0 ... {len(centres) - 1}")
    balls = [(Fraction(cx), Fraction(cy), Fraction(r) ** 2) for (cx, cy), r in zip(centres.tolist(), radii)]
    disks = [_polar_cover(roots, k, verts, centres[k], radii[k], balls, k == n)
             for k in sorted(int(o) for o in owners if o >= 0 and np.any(roots[:, 6] == o))]
    C = roots[roots[:, 6] == -1]
    if not C.shape[0]:
        raise Reject("no Cartesian root boxes")
    v = np.array(verts)
    T, held = _tiles(v.min(axis=0), v.max(axis=0), C[:, 0], C[:, 1], C[:, 2], C[:, 3])
    miss = T[~held]
    bad = ~outside(miss, verts, balls, disks)
    if bad.any():
        raise Reject(f"the piece {miss[bad][0].tolist()} of the bounding box meets Omega and no root holds it")
    H, pol = hulls(out_nodes, centres), out_nodes[:, 6] >= 0
    ok = np.zeros(H.shape[0], dtype=bool)
    own = np.array([radii[int(o)] for o in out_nodes[pol, 6]])
    ok[pol] = (np.maximum(out_nodes[pol, 0], out_nodes[pol, 1]) <= own) | outside(H[pol], verts, balls)
    ok[~pol] = outside(H[~pol], verts, balls, disks)
    if not ok.all():
        raise Reject(f"a box coded outside Omega, {out_nodes[~ok][0].tolist()}, meets it ({int((~ok).sum())} such)")


def in_omega(q, verts, balls) -> bool:
    """Whether the float point ``q`` is in the closed cell and outside every open ball (exact).

    Parameters
    ----------
    q : sequence of 2 float
    verts : list of (float, float)
    balls : list of (Fraction, Fraction, Fraction)
    """
    x, y = Fraction(float(q[0])), Fraction(float(q[1]))
    n = len(verts)
    if any((verts[(k + 1) % n][0] - verts[k][0]) * (y - Fraction(verts[k][1]))
           - (verts[(k + 1) % n][1] - verts[k][1]) * (x - Fraction(verts[k][0])) < 0 for k in range(n)):
        return False
    return all((x - cx) ** 2 + (y - cy) ** 2 >= r2 for cx, cy, r2 in balls)
