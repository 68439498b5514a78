r"""Hand-offs (MATH §5): whether the states leaving a cell through its outlet lie in the target's domains.

The paper's "biggest challenge": states leaving cell ``i`` through its outlet must lie in the
savable set (or a higher domain) of its target ``j``.  :func:`check_handoffs` proves it from
outward-rounded interval enclosures of the field over sub-segments of the outlet
(:func:`prove_outlet`), on the outlet minus a stated neighbourhood of each exit vertex (where the
field cannot be enclosed tightly); that neighbourhood and the rest are sampled, with a
Clopper-Pearson bound on the miss rate; every exit state is placed in the highest domain of
``j`` that holds it (:func:`handoff_domains`).

Notation
--------
==============  ===================================================================
symbol          meaning
==============  ===================================================================
``U_max``       acceleration limit; ``V_max`` speed limit
``n_k, d_k``    inward unit normal and distance of the target's inlet line ``k``
``a, b``        the outlet's ends (exit vertices); ``P(t) = a + t(b - a)``, ``t`` in [0, 1]
``w``           exit direction; ``s`` exit speed
``W``           an arc of directions :math:`[\theta_{lo}, \theta_{hi}]` (radians)
``rho_a, rho_b``  radii (map units) of the excluded outlet points near ``a`` and ``b``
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
from verify.checks.outlet_proof import OutletProof, field_parameters, prove_outlet
from verify.result import CheckResult
from verify.savable.labels import clopper_pearson_upper

__all__ = ["DOMAINS", "OutletProof", "field_parameters", "handoff_domains", "prove_outlet", "check_handoffs"]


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
    r"""Return the highest domain of ``cell`` holding each state: rank ``(...,)`` int.

    ``-1``: none (not braking-savable), ``0``: ``save`` only (:math:`S`), ``1``:
    ``intermediate`` (:math:`S` and :math:`\|\dot q\| \le V_{\max}`), ``2``: ``nominal``
    (that and :math:`\|K(X - \dot q) + DX\,\dot q\| \le U_{\max}` with ``cell``'s field of
    ``kind``).  The domains nest, so rank ``r`` means every domain up to :data:`DOMAINS` ``[r]``
    holds.  ``tol`` is the slack of every inequality (roundoff).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell whose domains are tested.
    q : array_like, shape (..., 2)
        Positions, map units.
    qdot : array_like, shape (..., 2)
        Velocities, map units/s.
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.
    V_max : float, keyword-only
        Speed limit, map units/s.
    K : float, keyword-only
        Velocity-regulation gain of the nominal law, 1/s.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant of the nominal law.
    tol : float, keyword-only
        Slack of every inequality of the domain tests (roundoff).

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



def _exit_states(cell, ab, t, u, *, V, kind, speed_bound):
    r"""Exit states at ``P(t)`` with :math:`\dot q = u\,\bar s\,\hat X(q)` (the float field that runs); ``(q, qdot)``."""
    qs = ab[0] + t[:, None] * (ab[1] - ab[0])
    w = cell.field(qs, kind=kind)
    wn = np.hypot(w[:, 0], w[:, 1])
    w = w / np.where(wn > 0, wn, 1.0)[:, None]
    sbar = V if speed_bound == "V_max" else np.minimum(V, wn)
    return qs, (sbar * u)[:, None] * w


def _sample_excluded(cell, target, ab, proof, rng, *, n, U, V, kind, speed_bound, confidence, tol) -> dict:
    """Return the sampled estimate over the excluded neighbourhoods: ``t`` uniform on them, speed uniform."""
    t_a, t_b = proof.t_excluded
    size = t_a + (1.0 - t_b)
    r = rng.random(n) * size
    t = np.where(r < t_a, r, t_b + (r - t_a))
    qs, qd = _exit_states(cell, ab, t, rng.random(n), V=V, kind=kind, speed_bound=speed_bound)
    marg = braking_margin(target, qs, qd, U_max=U) if n and size > 0 else np.zeros(0)
    miss = marg < -tol
    doc = {"n_samples": int(marg.size), "misses": int(miss.sum()),
           "miss_upper": clopper_pearson_upper(int(miss.sum()), int(marg.size), confidence=confidence),
           "min_margin": float(marg.min()) if marg.size else math.inf,
           "distribution": "q uniform on the excluded outlet points, speed uniform in [0, speed bound]"}
    if miss.any():
        k = int(np.argmin(marg))
        doc["state"] = {"q": qs[k].tolist(), "qdot": qd[k].tolist()}
    return doc


def _failing_line(target, q, qd, U):
    """Return the inlet line of ``target`` whose braking distance is smallest at the state ``(q, qd)``."""
    mask = inlet_lines(target)
    return int(np.flatnonzero(mask)[np.argmin(target.distances(q + np.hypot(*qd) / (2 * U) * qd)[mask])])


def _proven_message(i, j, face, ev, proof: OutletProof, V):
    ex, (ra, rb) = ev["excluded_sampling"], proof.radius
    a, b = ev["proof"]["outlet"]
    return (f"cell {i} face {face} -> cell {j}: proven on the outlet minus its points within {ra:.3g} of {a} and "
            f"{rb:.3g} of {b} (interval enclosures of the field on {len(proof.margin)} sub-segments, braking margin "
            f">= {proof.worst:.3g}): every exit state there with direction in the enclosed arcs and speed <= {V:g} "
            f"is braking-savable (and in the intermediate domain); the excluded points sampled: no miss in "
            f"{ex['n_samples']}, miss rate <= {ex['miss_upper']:.3g} at {ev['confidence']:.0%}")


def _outlet_result(deployment, i, rng, *, U, V, K, kind, n_samples, n_excluded, confidence, angle_slack,
                   directions, speed_bound, n_pieces, exclude_max, tol) -> CheckResult:
    """Return the ``savable.handoff`` result of cell ``i``'s outlet."""
    cell, j = deployment.cells[i], deployment.successor[i]
    target, ab, face = deployment.cells[j], deployment.outlet_segment(i), int(deployment.cells[i].outlet)
    arc = None if directions is None or i not in directions else tuple(float(v) for v in directions[i])
    proof = None
    if speed_bound == "V_max":
        proof = prove_outlet(cell, target, ab, U_max=U, V_max=V, angle_slack=angle_slack, arc=arc,
                             n_pieces=n_pieces, exclude_max=exclude_max, tol=tol)
    qs, qd = _exit_states(cell, ab, rng.random(n_samples), rng.random(n_samples), V=V, kind=kind,
                          speed_bound=speed_bound)
    scores = _domain_scores(target, qs, qd, U_max=U, V_max=V, K=K, kind=kind)
    marg = scores[:, 0]
    miss = marg < -tol
    ev = {"target": j, "face": face, "angle_slack": angle_slack, "n_samples": n_samples, "misses": int(miss.sum()),
          "min_sampled_margin": float(marg.min()) if n_samples else math.inf,
          "miss_upper": clopper_pearson_upper(int(miss.sum()), n_samples, confidence=confidence),
          "confidence": confidence, "U_max": U, "V_max": V, "K": float(K), "kind": kind, "speed_bound": speed_bound,
          "tol": tol, "n_pieces": n_pieces, "exclude_max": exclude_max}
    if proof is not None:
        ev["proof"] = proof.as_dict(ab[0], ab[1], U_max=U, V_max=V, tol=tol, angle_slack=angle_slack)
        ev["proof"]["field"] = field_parameters(cell)
        ev["worst_margin_product_set"] = proof.worst
        ev["excluded"] = [{"vertex": e["vertex"], "radius": e["radius"]} for e in ev["proof"]["excluded"]]
        ev["arc"] = [float(proof.arcs[:, 0].min()), float(proof.arcs[:, 1].max())] if len(proof.arcs) else None
        ev["excluded_sampling"] = _sample_excluded(cell, target, ab, proof, rng, n=n_excluded, U=U, V=V, kind=kind,
                                                   speed_bound=speed_bound, confidence=confidence, tol=tol)
    else:
        ev.update(worst_margin_product_set=None, excluded=None, arc=None, excluded_sampling=None)
    ex_miss = bool(ev["excluded_sampling"] and ev["excluded_sampling"]["misses"])
    proven = proof is not None and proof.proven and not miss.any() and not ex_miss
    rank = _rank(scores, tol)
    ev["landing"] = {name: int(np.sum(rank == r)) for r, name in zip(range(-1, 3), ("none",) + DOMAINS)}
    ev["domains"] = _domain_results(scores, qs, qd, face=face, proven=proven, confidence=confidence, tol=tol)
    counts = ", ".join(f"{k} {v}" for k, v in ev["landing"].items())
    if miss.any() or ex_miss:
        if miss.any():
            k = int(np.argmin(marg))
            q, v = qs[k], qd[k]
        else:
            q, v = (np.array(ev["excluded_sampling"]["state"][key]) for key in ("q", "qdot"))
        line = _failing_line(target, q, v, U)
        ev.update({"state": {"q": q.tolist(), "qdot": v.tolist()}, "target_line": line})
        return CheckResult("savable.handoff", "falsified", "sampling",
                           f"cell {i} face {face} -> cell {j}: state q={np.round(q, 6).tolist()}, "
                           f"qdot={np.round(v, 6).tolist()} is not braking-savable in cell {j} (line {line}); "
                           f"exit states land in: {counts}", ev, cells=(i, j))
    if proven:
        return CheckResult("savable.handoff", "proven",
                           "interval enclosures of the field on outlet sub-segments, closed-form worst case over "
                           "sub-segment x enclosed arc x speed; excluded vertex neighbourhoods sampled",
                           _proven_message(i, j, face, ev, proof, V) + f"; sampled exit states land in: {counts}",
                           ev, cells=(i, j))
    why = ("no proof with speed_bound='field'" if proof is None else
           f"interval proof fails outside the excluded ends: worst margin bound {proof.worst:.3g}")
    return CheckResult("savable.handoff", "estimated", "sampling",
                       f"cell {i} face {face} -> cell {j}: no miss in {n_samples} samples, miss rate <= "
                       f"{ev['miss_upper']:.3g} at {confidence:.0%} ({why}); exit states land in: {counts}", ev,
                       cells=(i, j))


def check_handoffs(deployment, *, U_max: float, V_max: float, K: float = 20.0, kind: str = "unit",
                   n_samples: int = 2000, n_excluded: int | None = None,
                   seed: int = 0, confidence: float = 0.99, angle_slack: float = 0.0,
                   directions: dict | None = None, speed_bound: str = "V_max",
                   n_pieces: int = 16, exclude_max: float = 0.01, tol: float = 1e-9,
                   progress=None) -> list[CheckResult]:
    r"""Decide whether states leaving each cell through its outlet lie in the target's braking savable set.

    For cell ``i`` with target ``j``: the states are ``q`` on the outlet segment
    :math:`[a, b]` and :math:`\dot q = s\,w`, :math:`0 \le s \le V_{\max}`, with direction
    ``w`` that of the nominal field :math:`\hat X_i(q)`.  The test is the MATH §5 set of
    ``j`` (:func:`potnav.save.braking_savable`): the hand-off condition "the savable set or a
    higher domain", the higher domains being subsets of it.  Each exit state is also classified
    by the highest domain of ``j`` it lands in (:func:`handoff_domains`: ``save`` = braking
    set only, ``intermediate``, ``nominal`` with ``j``'s field and gain ``K``): counts per
    domain in ``evidence["landing"]``, and per domain in ``evidence["domains"]`` the misses,
    their Clopper-Pearson bound, a status and a missing state with the face.

    *Proof* (``proven``, :func:`prove_outlet`).  The outlet is cut into sub-segments
    :math:`P([t_k, t_{k+1}])`.  On each, the exact-real gradient field of cell ``i``
    (:mod:`verify.interval`: the closed form with the cell's stored parameters) is enclosed in a
    rectangle :math:`[X_0]\times[X_1]` by outward-rounded interval arithmetic in mean-value form,
    so every exit direction :math:`\hat X_i(q)` of the piece lies in the arc ``W_k`` the rectangle
    spans (the whole circle if it meets 0), widened by ``angle_slack`` (and to hold
    ``directions[i]`` if given).  On the product set :math:`P([t_k, t_{k+1}]) \times W_k \times
    [0, V_{\max}]` the condition for inlet line ``l`` of ``j``,
    :math:`d_l(q) + \frac{s^2}{2U_{\max}} n_l^T w \ge 0`, separates: :math:`d_l` is affine, so its
    minimum on the piece is at an end, and :math:`\min_{s, w} s^2 n_l^T w = V_{\max}^2 \min(0,
    \min_{W_k} n_l^T w)`, the minimum of a cosine over an arc (at an end, or :math:`-1` if the arc
    holds :math:`-n_l`).  Their sum, outward-rounded, bounds the margin on the piece from below.
    Pieces below ``-tol`` are bisected (while that can help).  Near the exit vertices the field
    cannot be enclosed tightly (it is discontinuous at them and the closed form cancels), so the
    failed pieces at each end, at most ``exclude_max`` of the outlet, are excluded: the proof
    speaks of the outlet minus the points within ``evidence["excluded"][k]["radius"]`` (map units)
    of each exit vertex, and those points are sampled instead (``n_excluded`` states, ``q``
    uniform on them, speed uniform; ``evidence["excluded_sampling"]``, with its Clopper-Pearson
    bound).  Status ``proven`` means: the proof holds on that set and neither sampling misses.
    On the product set :math:`\|\dot q\| \le V_{\max}`, so the same proof covers the
    ``intermediate`` domain; the ``nominal`` domain is only sampled.  ``evidence["proof"]``
    holds the pieces (``edges``, the enclosures ``X``, the ``margin`` bounds) and the claim's
    parameters (:meth:`OutletProof.as_dict`): :mod:`verify.recheck` re-decides the claim from them.

    *Sampling* (``estimated``/``falsified``).  ``n_samples`` states with ``q`` uniform on the
    segment, ``s`` uniform in :math:`[0, \bar s(q)]` and :math:`w = \hat X_i(q)` of the float field
    that runs (:meth:`potnav.cell.Cell.field`); a miss (here or in the excluded neighbourhoods)
    names the face and a state; zero misses give a Clopper-Pearson bound on the miss rate.

    With ``speed_bound="V_max"``, :math:`\bar s = V_{\max}`.  Near an exit vertex where an
    inlet line of ``j`` meets the outlet at an angle the field direction crosses, any
    positive speed there is unsavable (:math:`d_l \to 0`), so that hand-off fails for every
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
    n_excluded : int or None, keyword-only
        Samples in the excluded neighbourhoods (``None``: ``n_samples``).
    angle_slack : float, keyword-only
        Radians added on both sides of every enclosed arc (velocity error of the nominal domain).
    directions : dict, optional, keyword-only
        ``{cell index: (theta_lo, theta_hi)}``: an arc every piece's arc is widened to hold.
    speed_bound : {"V_max", "field"}, keyword-only
        Largest exit speed (see above).
    n_pieces : int, keyword-only
        Initial sub-segments of the proof (refined by bisection).
    exclude_max : float, keyword-only
        Largest excluded neighbourhood of an exit vertex, as a fraction of the outlet's length.
    tol : float, keyword-only
        Length slack of the proof (roundoff): ``proven`` means every state of the product
        sets satisfies the braking inequalities within ``-tol``.
    progress : callable, optional, keyword-only
        ``progress(done, total)`` after each outlet.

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
    >>> [0 < e["radius"] < 0.01 for e in r.evidence["excluded"]]
    [True, True]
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
    if not 0.0 <= float(exclude_max) < 0.5:
        raise InputError(f"exclude_max must be in [0, 0.5), got {exclude_max!r}")
    rng = np.random.default_rng(seed)
    opts = dict(U=U, V=V, K=K, kind=kind, n_samples=int(n_samples),
                n_excluded=int(n_samples if n_excluded is None else n_excluded), confidence=confidence,
                angle_slack=float(angle_slack), directions=directions, speed_bound=speed_bound,
                n_pieces=int(n_pieces), exclude_max=float(exclude_max), tol=tol)
    outlets = [i for i in range(len(deployment.cells)) if deployment.successor[i] is not None]
    results = []
    for i in outlets:
        results.append(_outlet_result(deployment, i, rng, **opts))
        if progress is not None:
            progress(len(results), len(outlets))
    return results
