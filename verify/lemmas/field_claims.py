r"""The construction's properties as predicates on one case: phi a diffeomorphism, X without zeros, orthogonal to the faces, gamma_d harmonic, the alpha intervals.

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import math

import numpy as np

from potnav.errors import PotnavError
from verify.lemmas.cases import Case, ClaimResult, evaluable, invalid
from verify.lemmas.construction import PAPER, Construction
from verify.lemmas.fuzz import (
    place_point,
)
from verify.lemmas.starts import orientation_error, setup_cell

__all__ = [
    "check_alpha_intervals",
    "check_boundary_orthogonal",
    "check_harmonic",
    "check_no_critical_point",
    "check_phi_diffeomorphism",
]


@evaluable
def check_phi_diffeomorphism(case: Case, *, construction: Construction = PAPER, n_ray: int = 64,
                             unit_tol: float = 1e-9, ray_tol: float = 1e-9, det_tol: float = 1e-12) -> ClaimResult:
    r""":math:`\varphi` maps the cell diffeomorphically onto the disk.

    At the case's interior point: :math:`|\varphi| \le 1 +` ``unit_tol`` (``< 1`` up to
    rounding: near a vertex :math:`1 - |\varphi|` is below the resolution of a double),
    :math:`\det D\varphi > 0` (relative to :math:`\|D\varphi\|_F^2`, down to ``-det_tol``:
    at points where :math:`|\varphi|` rounds to 1 the determinant is at rounding level); at the face point ``extra``: :math:`||\varphi| - 1| \le`
    ``unit_tol``; along the ray from the centre through the interior point to the boundary,
    :math:`\varphi` stays on one ray of the disk (cross product ``<= ray_tol``) and moves
    outward (increments ``>= -ray_tol``): injective.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    n_ray : int, keyword-only
        Points on the ray from the centre through the case's point to the boundary.
    unit_tol : float, keyword-only
        Allowed excess of ``|phi|`` over 1 inside, and of ``||phi| - 1|`` on a face.
    ray_tol : float, keyword-only
        Allowed cross product (leaving the disk's ray) and decrease of ``|phi|`` along it.
    det_tol : float, keyword-only
        Allowed negative ``det Dphi``, relative to ``|Dphi|_F**2``.
    """
    try:
        cell, L, T = setup_cell(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    if case.point[0] == "face":
        return invalid("interior point needed")
    v = cell.vertices
    q = place_point(v, case.point)
    fq = place_point(v, case.extra)
    if not np.all(cell.distances(q) > 0):
        return invalid("point not interior")
    c = cell.diskmap.center
    d = q - c
    nd = cell.normals @ d
    with np.errstate(divide="ignore"):
        tt = np.where(nd < 0, cell.distances(c) / -nd, np.inf)
    b = c + float(tt.min()) * d
    ts = np.linspace(0.0, 1.0, n_ray + 1)[1:]
    pts = c + ts[:, None] * (b - c)
    pts = np.vstack([pts[:-1], q[None]])
    order = np.argsort(np.r_[ts[:-1], 1.0 / float(tt.min())])
    pts = pts[order]
    every = np.vstack([q[None], fq[None], pts, b[None]])
    ok = np.all(np.isfinite(every), axis=1)  # at the centre the ray is undefined (NaN): inconclusive, below
    P, J = np.full(every.shape, np.nan), np.full(every.shape + (2,), np.nan)
    P[ok], J[ok] = construction.phi(cell, every[ok])
    pq, pf, pr, pb = P[0], P[1], P[2:-1], P[-1]
    det = float(np.linalg.det(J[0]))
    ub = pb / max(float(np.hypot(*pb)), 1e-300)
    proj = pr @ ub
    cross = np.abs(pr[:, 0] * ub[1] - pr[:, 1] * ub[0])
    inc = np.diff(np.r_[0.0, proj])
    nums = {"point": q.tolist(), "abs_phi": float(np.hypot(*pq)), "det_Dphi": det,
            "det_over_norm2": det / max(float(np.sum(J[0] ** 2)), 1e-300),
            "face_point": fq.tolist(), "abs_phi_face_minus_1": float(np.hypot(*pf) - 1),
            "min_ray_increment": float(inc.min()), "max_ray_cross": float(cross.max())}
    rel_det = det / max(float(np.sum(J[0] ** 2)), 1e-300)
    holds = (np.hypot(*pq) <= 1 + unit_tol and rel_det > -det_tol and abs(np.hypot(*pf) - 1) <= unit_tol
             and inc.min() >= -ray_tol and cross.max() <= ray_tol)
    s = np.linalg.norm(pts - c, axis=1) / float(np.linalg.norm(b - c))
    return ClaimResult(holds=bool(holds), numbers=nums,
                       trace={"path": pts.tolist(), "x": s.tolist(), "y": proj.tolist(),
                              "xlabel": "fraction of the ray", "ylabel": "phi along the ray"})


def check_no_critical_point(case: Case, *, construction: Construction = PAPER) -> ClaimResult:
    r"""Return the pulled-back potential has no critical point inside: :math:`X(q) \ne 0`, finite.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    """
    try:
        cell, L, T = setup_cell(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    q = place_point(cell.vertices, case.point)
    if case.point[0] == "face" or not np.all(cell.distances(q) > 0):
        return invalid("point not interior")
    X = construction.field_and_jacobian(cell, q)[0]
    nX = float(np.hypot(*X))
    return ClaimResult(holds=bool(np.isfinite(nX) and nX > 0),
                       numbers={"point": q.tolist(), "abs_X_times_T_over_L": nX * T / L},
                       trace={"path": [q.tolist()], "arrows": [[q.tolist(), X.tolist()]]})


@evaluable
def check_boundary_orthogonal(case: Case, *, construction: Construction = PAPER,
                              angle_tol: float = 1e-6, round_factor: float = 1e4,
                              max_allowed: float = 1e-2) -> ClaimResult:
    r"""``X`` is orthogonal to the boundary: inward on inlet faces, outward on the outlet.

    At a face point (away from the vertices), the angle between ``X`` and the face's
    inward normal must be at most ``allowed`` (inlet) or ``pi - allowed`` at least (outlet),
    ``allowed = angle_tol + round_factor * eps * c`` with the cancellation
    ``c = |Dphi| |grad gamma_d| / |X|`` (slivers and near-exit-vertex points cancel badly).
    Points where ``allowed > max_allowed`` are inconclusive: double precision cannot tell
    the direction of ``X`` there.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    angle_tol : float, keyword-only
        Base angle tolerance, radians.
    round_factor : float, keyword-only
        Multiple of ``eps * c`` (machine epsilon times the cancellation) added to it.
    max_allowed : float, keyword-only
        Largest tolerance, radians; a point needing more is inconclusive.
    """
    try:
        cell, L, T = setup_cell(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    kind, face = case.point[0], int(case.point[1]) % len(cell.vertices)
    if kind != "face":
        return invalid("face point needed")
    q = place_point(cell.vertices, case.point)
    n = cell.normals[cell.face_line[face]]
    X = construction.field_and_jacobian(cell, q)[0]
    if not np.all(np.isfinite(X)) or np.hypot(*X) == 0:
        return ClaimResult(holds=False, numbers={"point": q.tolist(), "X": X.tolist(), "reason": "X zero/non-finite"})
    ang = float(orientation_error(X, n))
    outlet = face == cell.outlet
    want = math.pi if outlet else 0.0
    err = abs(ang - want)
    # rounding: X = -Dphi^T grad(gamma_d) may cancel to far below |Dphi| |grad gamma_d|
    P, J = construction.phi(cell, q)
    G = cell.disk_potential.gradient(P)
    cond = float(np.linalg.norm(J, 2) * np.hypot(*G) / np.hypot(*X))
    allowed = angle_tol + round_factor * np.finfo(float).eps * cond
    if allowed > max_allowed:
        return invalid(f"ill-conditioned: |X| is {1 / cond:.1e} of |Dphi| |grad gamma_d| (inconclusive)")
    return ClaimResult(holds=bool(err <= allowed),
                       numbers={"point": q.tolist(), "face": face, "outlet": bool(outlet),
                                "angle_to_inward_normal": ang, "error": err, "cancellation": cond,
                                "allowed": float(allowed)},
                       trace={"path": [q.tolist()], "arrows": [[q.tolist(), (X / np.hypot(*X) * 0.2 * L).tolist()]]})


@evaluable
def check_harmonic(case: Case, *, construction: Construction = PAPER, h_frac: float = 1e-2,
                   rel_tol: float = 1e-3, abs_tol: float = 1e-7) -> ClaimResult:
    r""":math:`\gamma_d` is harmonic: 5-point Laplacian ~ 0 at a disk point.

    The disk point is ``r (cos t, sin t)`` with ``(r, t) = extra``; second differences with
    ``h = h_frac (1 - r)`` and ``h/2`` combined by Richardson extrapolation (error ``O(h^4)``);
    holds if ``|lap| <= rel_tol * (|d_xx| + |d_yy|) + abs_tol * V_b / (1 - r)**2``.

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    h_frac : float, keyword-only
        Difference step as a fraction of the distance ``1 - r`` to the circle.
    rel_tol : float, keyword-only
        Tolerance relative to ``|d_xx| + |d_yy|``.
    abs_tol : float, keyword-only
        Absolute tolerance, in units of ``V_b / (1 - r)**2``.
    """
    try:
        cell, L, T = setup_cell(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    r, a = case.extra
    p = r * np.array([math.cos(a), math.sin(a)])
    g = cell.disk_potential.value

    def second(h):
        v = g(np.array([p, p + [h, 0], p - [h, 0], p + [0, h], p - [0, h]]))
        return (v[1] + v[2] - 2 * v[0]) / h**2, (v[3] + v[4] - 2 * v[0]) / h**2

    h = h_frac * (1 - r)
    (ax, ay), (bx, by) = second(h), second(h / 2)
    dxx, dyy = (4 * bx - ax) / 3, (4 * by - ay) / 3  # Richardson: O(h^4)
    lap = float(dxx + dyy)
    bound = rel_tol * (abs(dxx) + abs(dyy)) + abs_tol * construction.V_b / (1 - r) ** 2
    return ClaimResult(holds=bool(abs(lap) <= bound),
                       numbers={"disk_point": p.tolist(), "laplacian": lap, "bound": float(bound),
                                "alpha": list(cell.alpha)})


@evaluable
def check_alpha_intervals(case: Case, *, construction: Construction = PAPER) -> ClaimResult:
    r"""Return the paper's :math:`\alpha_0 \in (-\pi, -\pi/2)`, :math:`\alpha_1 \in (\pi/2, \pi)` (MATH §2 rotation).

    Parameters
    ----------
    case : verify.lemmas.cases.Case
        The fuzz input: cell, outlet, point (and velocity, gain, extra where the claim uses them).
    construction : verify.lemmas.construction.Construction, keyword-only
        The construction under test (the paper's, or a mutant).
    """
    try:
        cell, L, T = setup_cell(case, construction)
    except PotnavError as exc:
        return invalid(str(exc))
    a0, a1 = cell.alpha
    holds = -math.pi < a0 < -math.pi / 2 and math.pi / 2 < a1 < math.pi
    return ClaimResult(holds=bool(holds), numbers={"alpha0": a0, "alpha1": a1},
                       trace={"path": [cell.diskmap.center.tolist()]})
