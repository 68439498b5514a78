r"""Hand-offs (MATH §5): do the states leaving a cell through its outlet lie in the target's domains?

The paper's "biggest challenge": states leaving cell ``i`` through its outlet must lie in the
savable set (or a higher domain) of its target ``j``.  :func:`check_handoffs` proves it by a
separable worst case over the outlet, the exit-direction arc and the speed where it applies,
and samples it otherwise, with a Clopper-Pearson bound on the miss rate; every exit state is
placed in the highest domain of ``j`` that holds it (:func:`handoff_domains`).

Notation
--------
==============  ===================================================================
symbol          meaning
==============  ===================================================================
``U_max``       acceleration limit; ``V_max`` speed limit
``n_k, d_k``    inward unit normal and distance of the target's inlet line ``k``
``w``           exit direction; ``s`` exit speed
``rank``        highest domain of the target holding an exit state (:data:`DOMAINS`:
                ``-1`` none, ``0`` save, ``1`` intermediate, ``2`` nominal)
``K``           gain of the nominal policy :math:`u = K(X - \dot q) + DX\,\dot q` (eq. 3)
==============  ===================================================================
"""

from __future__ import annotations

import math

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from potnav.save import braking_margin, inlet_lines, nominal_limits
from verify.result import CheckResult
from verify.savable import clopper_pearson_upper

__all__ = ["DOMAINS", "handoff_domains", "check_handoffs"]


#: Domains of a cell's modes, lowest first (MATH §5, :mod:`verify.automaton`): the braking
#: savable set ``S``; ``intermediate`` = ``S`` and :math:`\|\dot q\| \le V_{\max}`; ``nominal``
#: = that and :math:`\|u_{nom}\| \le U_{\max}` (eq. 3 with the cell's field and gain ``K``).
DOMAINS = ("save", "intermediate", "nominal")


def _domain_scores(cell, q, qdot, *, U_max, V_max, K, kind):
    """Per state and domain, how far it is from failing: ``(..., 3)``; ``>= -tol`` holds (lengths/speeds/accels)."""
    marg = braking_margin(cell, q, qdot, U_max=U_max)
    lim = nominal_limits(cell, q, qdot, K=K, kind=kind, U_max=U_max, V_max=V_max)
    speed = np.minimum(marg, V_max - lim.speed)
    return np.stack([marg, speed, np.minimum(speed, U_max - lim.u_norm)], axis=-1)


def handoff_domains(cell, q, qdot, *, U_max: float, V_max: float, K: float, kind: str = "unit",
                    tol: float = 1e-9) -> np.ndarray:
    r"""The highest domain of ``cell`` holding each state: rank ``(...,)`` int.

    ``-1``: none (not braking-savable), ``0``: ``save`` only (:math:`S`), ``1``:
    ``intermediate`` (:math:`S` and :math:`\|\dot q\| \le V_{\max}`), ``2``: ``nominal``
    (that and :math:`\|K(X - \dot q) + DX\,\dot q\| \le U_{\max}` with ``cell``'s field of
    ``kind``).  The domains nest, so rank ``r`` means every domain up to :data:`DOMAINS` ``[r]``
    holds.  ``tol`` is the slack of every inequality (roundoff).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1)
    >>> X = cell.field([[0.5, 0.5]], kind="unit")[0]
    >>> q = [[0.5, 0.5]] * 4
    >>> v = [X, 0.2 * X, [0.0, 3.0], [0.0, -5.0]]    # on the field; slow; too fast; leaves
    >>> handoff_domains(cell, q, v, U_max=10.0, V_max=1.0, K=20.0).tolist()
    [2, 1, 0, -1]
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    return _rank(_domain_scores(cell, q, qdot, U_max=U, V_max=V, K=K, kind=kind), tol)


def _rank(scores, tol):
    """Highest domain index whose score (and every lower one) is ``>= -tol``; ``-1`` for none."""
    return np.sum(np.cumprod(scores >= -tol, axis=-1), axis=-1) - 1


def _domain_results(scores, qs, qd, *, face, proven, confidence, tol):
    """Per domain: hits, misses, Clopper-Pearson bound, status and the worst missing state."""
    n = len(scores)
    out = {}
    for r, name in enumerate(DOMAINS):
        miss = scores[:, r] < -tol
        k = int(miss.sum())
        st = "falsified" if k else ("proven" if proven and name != "nominal" else "estimated")
        e = {"status": st, "hits": n - k, "misses": k,
             "miss_upper": clopper_pearson_upper(k, n, confidence=confidence),
             "worst_score": float(scores[:, r].min()) if n else math.inf}
        if k:
            j = int(np.argmin(scores[:, r]))
            e["state"] = {"q": qs[j].tolist(), "qdot": qd[j].tolist()}
            e["face"] = face
        out[name] = e
    return out


def _arc_min_cos(normal, lo, hi):
    r""":math:`\min_{\theta \in [lo, hi]} n^T(\cos\theta, \sin\theta)`.

    Unit normals ``n`` ``(L, 2)``, arc ends ``lo, hi`` ``(P, 1)``; returns ``(P, L)``.
    """
    phi = np.arctan2(normal[:, 1], normal[:, 0])[None, :]
    opposite = phi + np.pi
    k = np.ceil((lo - opposite) / (2 * np.pi))
    inside = opposite + 2 * np.pi * k <= hi
    ends = np.minimum(np.cos(lo - phi), np.cos(hi - phi))
    return np.where(inside, -1.0, ends)


def check_handoffs(deployment, *, U_max: float, V_max: float, K: float = 20.0, kind: str = "unit",
                   n_samples: int = 2000,
                   seed: int = 0, confidence: float = 0.99, angle_slack: float = 0.0,
                   n_probe: int = 512, directions: dict | None = None, speed_bound: str = "V_max",
                   n_pieces: int = 16, tol: float = 1e-9) -> list[CheckResult]:
    r"""Do states leaving each cell through its outlet lie in the target's braking savable set?

    For cell ``i`` with target ``j``: the states are ``q`` on the outlet segment
    :math:`[a, b]` and :math:`\dot q = s\,w`, :math:`0 \le s \le V_{\max}`, with direction
    ``w`` that of the nominal field :math:`\hat X_i(q)`.  The test is the MATH §5 set of
    ``j`` (:func:`potnav.save.braking_savable`): the hand-off condition "the savable set or a
    higher domain", the higher domains being subsets of it.  Each exit state is also classified
    by the highest domain of ``j`` it lands in (:func:`handoff_domains`: ``save`` = braking
    set only, ``intermediate``, ``nominal`` with ``j``'s field and gain ``K``): counts per
    domain in ``evidence["landing"]``, and per domain in ``evidence["domains"]`` the misses,
    their Clopper-Pearson bound, a status and a missing state with the face.

    *Proof* (``proven``).  Split the outlet into ``n_pieces`` equal sub-segments; on each, let
    ``W`` be the arc of directions :math:`[\theta_{lo}, \theta_{hi}]` spanned by
    :math:`\hat X_i` on its share of the ``n_probe`` points (ends included), widened by
    ``angle_slack`` (or given, for the whole outlet, in ``directions[i]``).  On the product set
    :math:`[a, b] \times W \times [0, V_{\max}]` of a piece the condition for inlet line ``k`` of ``j``,
    :math:`d_k(q) + \frac{s^2}{2U_{\max}} n_k^T w \ge 0`, separates: :math:`d_k` is affine, so
    its minimum on the segment is at an endpoint, and
    :math:`\min_{s, w} s^2 n_k^T w = V_{\max}^2 \min(0, \min_W n_k^T w)`, the minimum of a
    cosine over an arc (at an end, or :math:`-1` if the arc holds :math:`-n_k`).  The sum of
    the two minima is the exact worst case over the product set.  The proof covers that
    explicit set; that ``W`` holds every exit direction is itself sampled (``n_probe``).  On
    the product set :math:`\|\dot q\| \le V_{\max}`, so the same proof covers the
    ``intermediate`` domain; the ``nominal`` domain is only sampled.

    *Sampling* (``estimated``/``falsified``).  ``n_samples`` states with ``q`` uniform on the
    segment, ``s`` uniform in :math:`[0, \bar s(q)]` and :math:`w = \hat X_i(q)`; a miss names
    the face and a state; zero misses give a Clopper-Pearson bound on the miss rate.

    With ``speed_bound="V_max"``, :math:`\bar s = V_{\max}`.  Near an exit vertex where an
    inlet line of ``j`` meets the outlet at an angle the field direction crosses, any
    positive speed there is unsavable (:math:`d_k \to 0`), so that hand-off fails for every
    ``U_max``: the paper's "biggest challenge".  ``speed_bound="field"`` uses the nominal
    domain's own speed, :math:`\bar s = \min(V_{\max}, \|X_i(q)\|)` (a field of kind
    ``"speed"`` that slows down at the exit vertices passes); only sampling applies then.

    Parameters
    ----------
    deployment : Deployment
    U_max, V_max : float, keyword-only
    K : float, keyword-only
        Gain of the target's nominal policy (its domain).
    kind : str, keyword-only
        Field kind of the nominal policy.
    n_samples, seed, confidence : keyword-only
    angle_slack : float, keyword-only
        Radians added on both sides of the sampled arc (velocity error of the nominal domain).
    n_probe : int, keyword-only
        Outlet points used to find the arcs.
    n_pieces : int, keyword-only
        Sub-segments of the proof (each with its own arc).
    directions : dict, optional, keyword-only
        ``{cell index: (theta_lo, theta_hi)}`` overriding the sampled arc.
    speed_bound : {"V_max", "field"}, keyword-only
        Largest exit speed (see above).
    tol : float, keyword-only
        Length slack of the proof (roundoff): ``proven`` means every state of the product
        set satisfies the braking inequalities within ``-tol``.

    Returns
    -------
    list of CheckResult
        One ``savable.handoff`` result per outlet; its status is that of the ``save`` domain
        (the hand-off condition).

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> import shapely
    >>> a = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    >>> fs = FreeSpace(shapely.box(0, 0, 2, 1), cells=(a, a + [1, 0]))
    >>> r = check_handoffs(deploy(fs, (1.5, 0.5)), U_max=10.0, V_max=1.0)[0]
    >>> r.status, {k: d["status"] for k, d in r.evidence["domains"].items()}
    ('proven', {'save': 'proven', 'intermediate': 'proven', 'nominal': 'falsified'})
    >>> tri = deploy(FreeSpace.from_vertices([[0, 0], [4, 0], [4, 1], [0, 1]]), (3.5, 0.5),
    ...              method="triangles")   # diagonal outlet: the vertex (0, 0) fails
    >>> r = check_handoffs(tri, U_max=10.0, V_max=1.0)[0]
    >>> r.status, r.evidence["face"], r.evidence["target_line"]
    ('falsified', 2, 0)
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    if speed_bound not in ("V_max", "field"):
        raise InputError(f"speed_bound must be 'V_max' or 'field', got {speed_bound!r}")
    rng = np.random.default_rng(seed)
    out = []
    for i, cell in enumerate(deployment.cells):
        j = deployment.successor[i]
        if j is None:
            continue
        target = deployment.cells[j]
        ab = deployment.outlet_segment(i)
        face = int(cell.outlet)
        # per piece: the arc of exit directions, the endpoint distances
        m = max(2, n_probe // n_pieces)
        edges = np.linspace(0.0, 1.0, n_pieces + 1)
        t = edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * np.linspace(0.0, 1.0, m)[None, :]
        probe = ab[0] + t[..., None] * (ab[1] - ab[0])  # (P, m, 2)
        Xp = cell.field(probe, kind=kind)
        nz = np.hypot(Xp[..., 0], Xp[..., 1]) > 0
        ang = np.full(nz.shape, np.nan)
        if nz.any():
            ang[nz] = np.unwrap(np.arctan2(Xp[nz][:, 1], Xp[nz][:, 0]))
        moving = nz.any(axis=1)  # pieces where the field is not zero everywhere probed
        with np.errstate(invalid="ignore"):
            lo = np.where(moving, np.nanmin(np.where(nz, ang, np.inf), axis=1), 0.0) - angle_slack
            hi = np.where(moving, np.nanmax(np.where(nz, ang, -np.inf), axis=1), 0.0) + angle_slack
        if directions is not None and i in directions:
            lo = np.full(n_pieces, float(directions[i][0]))
            hi = np.full(n_pieces, float(directions[i][1]))
            moving = np.ones(n_pieces, dtype=bool)
        mask = inlet_lines(target)
        nt = np.asarray(target.normals)[mask]
        dpiece = target.distances(probe[:, [0, -1]])[..., mask]  # (P, 2, L)
        dmin = dpiece.min(axis=1)
        arc = _arc_min_cos(nt, lo[:, None], hi[:, None])
        worst_dir = np.where(moving[:, None], np.minimum(0.0, arc), 0.0)
        worst = dmin + V * V / (2 * U) * worst_dir  # (P, L)
        proven = speed_bound == "V_max" and bool(np.all(worst >= -tol))
        lo, hi = float(lo.min()), float(hi.max())
        # sampling
        s = rng.random(n_samples)
        qs = ab[0] + s[:, None] * (ab[1] - ab[0])
        w = cell.field(qs, kind=kind)
        wn = np.hypot(*w.T)
        w = w / np.where(wn > 0, wn, 1.0)[:, None]
        sbar = V if speed_bound == "V_max" else np.minimum(V, wn)
        qd = (sbar * rng.random(n_samples))[:, None] * w
        scores = _domain_scores(target, qs, qd, U_max=U, V_max=V, K=K, kind=kind)
        marg = scores[:, 0]
        miss = marg < -tol
        proven = proven and not miss.any()
        rank = _rank(scores, tol)
        landing = {name: int(np.sum(rank == r)) for r, name in zip(range(-1, 3), ("none",) + DOMAINS)}
        domains = _domain_results(scores, qs, qd, face=face, proven=proven, confidence=confidence, tol=tol)
        counts = ", ".join(f"{k} {v}" for k, v in landing.items())
        ev = {"target": j, "face": face, "arc": [lo, hi], "angle_slack": angle_slack,
              "worst_margin_product_set": float(worst.min()) if worst.size else math.inf,
              "worst_piece": int(np.unravel_index(np.argmin(worst), worst.shape)[0]) if worst.size else -1,
              "n_pieces": n_pieces,
              "n_samples": n_samples, "misses": int(miss.sum()),
              "min_sampled_margin": float(marg.min()) if n_samples else math.inf,
              "miss_upper": clopper_pearson_upper(int(miss.sum()), n_samples, confidence=confidence),
              "confidence": confidence, "U_max": U, "V_max": V, "K": float(K), "kind": kind,
              "speed_bound": speed_bound, "tol": tol, "landing": landing, "domains": domains}
        if miss.any():
            k = int(np.argmin(marg))
            line = int(np.flatnonzero(mask)[np.argmin(target.distances(
                qs[k] + np.hypot(*qd[k]) / (2 * U) * qd[k])[mask])])
            ev.update({"state": {"q": qs[k].tolist(), "qdot": qd[k].tolist()}, "target_line": line})
            out.append(CheckResult(
                "savable.handoff", "falsified", "sampling",
                f"cell {i} face {face} -> cell {j}: state q={np.round(qs[k], 6).tolist()}, "
                f"qdot={np.round(qd[k], 6).tolist()} is not braking-savable in cell {j} (line {line}); "
                f"exit states land in: {counts}",
                ev, cells=(i, j)))
        elif proven:
            out.append(CheckResult(
                "savable.handoff", "proven", "closed-form worst case over segment x arc x speed",
                f"cell {i} face {face} -> cell {j}: every exit state with direction in "
                f"[{lo:.4f}, {hi:.4f}] rad and speed <= {V:g} is braking-savable (and in the intermediate "
                f"domain); sampled exit states land in: {counts}", ev, cells=(i, j)))
        else:
            out.append(CheckResult(
                "savable.handoff", "estimated", "sampling",
                f"cell {i} face {face} -> cell {j}: no miss in {n_samples} samples, miss rate <= "
                f"{ev['miss_upper']:.3g} at {confidence:.0%} (product-set worst case "
                f"{ev['worst_margin_product_set']:.3g} < 0); exit states land in: {counts}", ev,
                cells=(i, j)))
    return out
