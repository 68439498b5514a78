r"""``potnav certify``: build or load a deployment, run every check, write the certificate.

Per-cell work goes through a :class:`concurrent.futures.Executor` (a process
pool by default). Any executor works, a ``dask.distributed`` client's
included::

    from dask.distributed import Client
    from verify.certify.driver import certify
    with Client(n_workers=4) as client:
        cert = certify("map.mesh", goal=(1.5, 2.5), executor=client.get_executor())

Workers receive plain data (vertices, outlet, goal, parameters) and rebuild
their cell, so nothing but numbers crosses process boundaries.

Notation
--------
==============  =====================================================
``spec``        the deployment as plain data (:mod:`verify.model.deployfile`)
``checks``      :class:`~verify.result.CheckResult` list
``doc``         the certificate document (plain data, JSON)
==============  =====================================================
"""

from __future__ import annotations

import dataclasses

import hashlib
import json
import logging
from concurrent.futures import Executor
from pathlib import Path

import numpy as np
import shapely

from potnav.cell import Cell
from potnav.deployment import deploy
from potnav.errors import InputError
from potnav.geometry import FreeSpace
from potnav.polygon import face_frame, polygon_area, shortest_face
from reports.io import atomic_write_text
from verify.model.certificate_schema import validate_certificate, write_certificate_schema
from verify.model.deployfile import DeploymentSpec, looks_like_deployment_file
from verify.model.automaton import automaton_to_json, build_automaton, write_schema
from verify.checks.order import check_guards, check_mode_order, run_order_checks
from verify.model.spaceex import SPACEEX_SEMANTICS, spaceex_refusal, write_spaceex
from verify.result import CheckResult, Status, plain
from verify.workers import process_pool

__all__ = ["certify", "cell_field_checks", "cell_gain", "cell_savable_check", "CERTIFICATE_FORMAT", "GAIN_DEFAULTS",
           "MAX_DELTA_FRAC", "check_gain_options",
           "SAVABLE_DEFAULTS", "SAVABLE_FIGURES_MAX_CELLS", "load_input", "write_certificate"]

log = logging.getLogger(__name__)

CERTIFICATE_FORMAT = "potnav-certificate"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_input(path, *, goal=None, method: str = "auto") -> tuple[DeploymentSpec, str]:
    """A deployment spec from a deployment file, or built from a free space and a goal."""
    return _load(path, goal=goal, method=method)[:2]


def _load(path, *, goal=None, method: str = "auto", progress=None) -> tuple[DeploymentSpec, str, tuple]:
    """:func:`load_input` and the cells of the components not connected to the goal (a free space's)."""
    path = Path(path)
    if looks_like_deployment_file(path):
        return DeploymentSpec.load(path), "deployment file", ()
    if goal is None:
        if path.suffix.lower() == ".json":  # a .json INPUT that does not parse: say why, not "needs --goal"
            from potnav.textio import parse_json, read_text

            parse_json(read_text(path, what="deployment file or GeoJSON"), source=str(path))
        raise InputError("a free-space INPUT needs --goal X,Y (a deployment file carries its goal)")
    dep = deploy(FreeSpace.load(path), goal, method=method, progress=progress)
    return DeploymentSpec.from_deployment(dep), f"free space ({dep.method} decomposition)", dep.unreachable


def _components_part(checks, unreachable, n_spec: int) -> tuple[list, list, dict]:
    """The document's ``components`` and ``unreachable_cells``, and the summary's ``unreachable``.

    From the ``geometry.decomposition`` evidence: the free space's parts, the goal's marked
    ``reachable``; the others are unreachable (not a failure: no chain of cells leads to the goal).
    The cells of ``unreachable`` get the ids after the deployment's ``n_spec`` cells.
    """
    dec = next(r for r in checks if r.name == "geometry.decomposition")
    comps = plain(dec.evidence["components"])
    owner = {i: c["component"] for c in comps for i in c["unreachable_cells"]}
    extra = [{"id": i, "vertices": plain(v), "component": owner[i]} for i, v in enumerate(unreachable, start=n_spec)]
    far = [c for c in comps if c["status"] == "unreachable"]
    return comps, extra, {"components": [c["component"] for c in far], "area": float(sum(c["area"] for c in far)),
                          "cells": sorted(i for c in far for i in c["cells"] + c["unreachable_cells"])}


def _free_space_part(free_space) -> dict:
    """The certificate's ``free_space``: every part's rings (exterior, then holes; input floats, no closing vertex)."""
    return {"parts": [{"component": k, "rings": [plain(np.asarray(r.coords, dtype=float)[:-1])
                                                  for r in (p.exterior, *p.interiors)]}
                      for k, p in enumerate(shapely.get_parts(free_space))]}


def _summary(checks, unreachable: dict) -> dict:
    holds = all(r.holds for r in checks)
    msg = "every check holds" if holds else "NOT every check holds"
    if unreachable["components"]:
        k = len(unreachable["components"])
        msg += (f" (on the goal's component); {k} component{'s' if k > 1 else ''} of the free space "
                f"(components {unreachable['components']}, area {unreachable['area']:g}, cells "
                f"{unreachable['cells']}) {'are' if k > 1 else 'is'} not connected to the goal: unreachable, "
                "not certified")
    return {"holds": holds, "counts": {s.value: sum(r.status == s for r in checks) for s in Status},
            "message": msg, "unreachable": unreachable}


def cell_field_checks(vertices, outlet, goal, params: dict, *, n_samples: int = 256, seed: int = 0) -> list[dict]:
    r"""Sampled construction checks of one cell's field (run in a worker).

    * ``field.boundary_orthogonal``: on points of every face (away from vertices)
      :math:`X` is parallel to the face normal, inward on inlets and outward on
      the outlet;
    * ``field.no_critical_point``: :math:`X \ne 0` at interior samples.

    Both are *estimated*: a finite sample supports them, it proves nothing.

    Returns plain dicts (picklable, JSON-ready).
    """
    v = np.asarray(vertices, dtype=float)
    cell = _build_cell(v, outlet, goal, params)
    rng = np.random.default_rng(seed)
    n = len(v)
    nin, _, e, _ = face_frame(v)
    fr = rng.uniform(0.05, 0.95, size=(n_samples // n + 1, n))
    pts = v[None] + fr[..., None] * e[None]
    X = cell.field(pts, kind="gradient")
    norm = np.linalg.norm(X, axis=-1)
    usable = np.isfinite(norm) & (norm > 0)  # X underflowing to 0 (or overflowing) decides nothing
    sign = np.ones(n)
    if outlet is not None:
        sign[int(outlet)] = -1.0
    align = np.einsum("kfi,fi->kf", X, nin * sign[:, None])[usable] / norm[usable]  # 1: along the expected normal
    worst = float(align.min()) if align.size else float("nan")
    res = []
    tol = 1e-6
    bad = align.size > 0 and worst < 1 - tol
    status = "falsified" if bad else "unknown" if not usable.all() else "estimated"
    res.append({"name": "field.boundary_orthogonal", "status": status,
                "method": f"{pts.shape[0] * n} face samples, direction of X vs face normals",
                "message": (f"X deviates from the face normal: min alignment {worst:.6g}" if bad else
                            f"X is 0 or not finite in floating point at {int((~usable).sum())} face samples: "
                            "its direction cannot be evaluated there" if status == "unknown" else
                            "X is orthogonal to every face, inward on inlets, outward on the outlet"),
                "evidence": {"samples": int(pts.shape[0] * n), "not_evaluable": int((~usable).sum()),
                             "min_alignment": worst if align.size else None, "tolerance": tol}})
    bary = rng.dirichlet(np.ones(n), size=n_samples)
    inner = bary @ v
    if outlet is None:  # the goal itself is the field's zero
        inner = inner[np.hypot(*(inner - goal).T) > 1e-6 * np.sqrt(polygon_area(v))]
    speed = np.hypot(*cell.field(inner, kind="gradient").T)
    smin = float(speed.min())
    ok = smin > 0 and np.all(np.isfinite(speed))
    res.append({"name": "field.no_critical_point", "status": "estimated" if ok else "falsified",
                "method": f"{len(inner)} interior samples of the gradient field",
                "message": "no zero of X found inside" if ok else "X vanishes or is not finite inside",
                "evidence": {"samples": int(len(inner)), "min_speed": smin}})
    return res


def cell_savable_check(vertices, outlet, goal, params: dict, *, U_max: float, V_max: float, degree: int = 4,
                       seed: int = 0, slices: bool = True) -> dict:
    r"""The savable-set estimate of one cell (run in a worker): SOS containment, sampled savability.

    Returns
    -------
    dict
        ``checks``: ``[savable.sos check]`` (plain dicts); ``savable``: the cell's certificate
        entry (:meth:`verify.savable.estimate.SavableReport.entry`); ``slices``: the slice-figure data
        (:func:`verify.savable.slices.savable_slices`, numpy arrays) or ``None``.
    """
    from verify.savable.estimate import estimate_savable
    from verify.savable.slices import savable_slices

    cell = _build_cell(vertices, outlet, goal, params)
    rep = estimate_savable(cell, U_max=U_max, V_max=V_max, degree=degree, seed=seed,
                           **{k: (list(v) if isinstance(v, tuple) else v) for k, v in SAVABLE_DEFAULTS.items()})
    return {"checks": [rep.check().to_dict()], "savable": plain(rep.entry()),
            "slices": savable_slices(cell, rep) if slices else None}


#: Sampling of the per-cell savable estimate: training and fresh samples, training-label buffer,
#: held-out samples that calibrate the level, and the solvers tried in order.
SAVABLE_DEFAULTS = {"n_train": 600, "n_fresh": 2000, "label_margin": 0.2, "n_calibrate": 1000,
                    "solver": ("CLARABEL", "SCS")}

#: Slice figures (``savable_cell<i>.png``) are written for at most this many cells.
SAVABLE_FIGURES_MAX_CELLS = 16


#: Speed profiles of the ``speed`` field that ``certify(speed_profile=...)`` can build per cell,
#: and the seed of their calibration samples.
SPEED_PROFILES = ("envelope",)
PROFILE_SEED = 0


def _with_profile(cell, profile):
    """``cell`` with the :class:`potnav.envelope.EnvelopeSpeed` whose fields (all but ``cell``) are ``profile``.

    The parent process calibrates each profile once (:meth:`EnvelopeSpeed.build`); workers
    get its fields and rebuild the same object without calibrating again.  ``None``: unchanged.
    """
    if profile is None:
        return cell
    from potnav.envelope import EnvelopeSpeed

    return cell.with_speed_profile(EnvelopeSpeed(cell=cell, **profile))


def _profile_fields(profile) -> dict:
    """The fields of a built profile but its cell (picklable plain values and arrays)."""
    return {f.name: getattr(profile, f.name) for f in dataclasses.fields(profile) if f.name != "cell"}


def _build_cell(vertices, outlet, goal, params: dict):
    v = np.asarray(vertices, dtype=float)
    kw = {k: params[k] for k in ("V_b", "eps_frac") if k in params}
    if outlet is None:
        cell = Cell.build(v, goal=np.asarray(goal, dtype=float), goal_a=params.get("goal_a", 0.25), **kw)
    else:
        cell = Cell.build(v, outlet=int(outlet), **kw)
    return _with_profile(cell, params.get("speed_profile"))


#: Default domain of the gain certificate (Omega of MATH §6): delta as a fraction of the
#: cell's shortest face, orientation range (radians) and speed ratio |q_dot|/|X|.
GAIN_DEFAULTS = {"delta_frac": 0.1, "goal_delta_frac": 0.1, "theta_lo": 0.1, "theta_hi": 1.5,
                 "speed_ratio": (0.5, 2.0), "rtol": 0.05, "max_seconds": 60.0}


#: Open upper end of ``delta_frac`` and ``goal_delta_frac``: from 1/2 on, the excluded discs
#: around the two ends of a cell's shortest face meet and cover that face.
MAX_DELTA_FRAC = 0.5


def _finite_in(opts: dict, key: str, lo: float, hi: float) -> float:
    try:
        v = float(opts[key])
    except (TypeError, ValueError):
        raise InputError(f"gain option {key} must be a number, got {opts[key]!r}") from None
    if not lo < v < hi:
        raise InputError(f"gain option {key} must be in ({lo:g}, {hi:g}), got {v:g}")
    return v


def check_gain_options(gain: dict) -> dict:
    r"""The gain options over :data:`GAIN_DEFAULTS`, validated (before any work).

    ``0 < delta_frac, goal_delta_frac < 1/2`` (:data:`MAX_DELTA_FRAC`; a cell whose
    domain is still empty is reported by :func:`verify.gain.bound.gain_bound`),
    ``0 < theta_lo <= theta_hi <= pi/2``, ``0 < speed_ratio lo <= hi < inf``,
    ``rtol > 0`` and ``max_seconds > 0`` (finite).

    Raises
    ------
    InputError
        An unknown key or a value out of range.

    Examples
    --------
    >>> check_gain_options({"delta_frac": 0.2})["delta_frac"]
    0.2
    >>> check_gain_options({"delta_frac": 5})
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: gain option delta_frac must be in (0, 0.5), got 5
    """
    unknown = sorted(set(gain) - set(GAIN_DEFAULTS))
    if unknown:
        raise InputError(f"unknown gain option(s) {', '.join(unknown)}; known: {', '.join(GAIN_DEFAULTS)}")
    opts = {**GAIN_DEFAULTS, **gain}
    for key in ("delta_frac", "goal_delta_frac"):
        opts[key] = _finite_in(opts, key, 0.0, MAX_DELTA_FRAC)
    for key in ("theta_lo", "theta_hi"):
        opts[key] = _finite_in(opts, key, 0.0, np.pi / 2 + 1e-15)
    if not opts["theta_lo"] <= opts["theta_hi"]:
        raise InputError(f"need theta_lo <= theta_hi, got {opts['theta_lo']:g} > {opts['theta_hi']:g}")
    for key in ("rtol", "max_seconds"):
        opts[key] = _finite_in(opts, key, 0.0, np.inf)
    try:
        lo, hi = (float(v) for v in opts["speed_ratio"])
    except (TypeError, ValueError):
        raise InputError(f"gain option speed_ratio must be a pair (lo, hi), got {opts['speed_ratio']!r}") from None
    if not 0 < lo <= hi < np.inf:
        raise InputError(f"need 0 < speed_ratio lo <= hi < inf, got ({lo:g}, {hi:g})")
    opts["speed_ratio"] = (lo, hi)
    return opts


def cell_gain(vertices, outlet, goal, params: dict, *, kind: str, seed: int = 0, **gain) -> dict:
    r"""The sound minimum gain of one cell (run in a worker), as plain data.

    The goal cell's domain also excludes the ball of radius ``goal_delta_frac`` times the
    shortest face around the goal (``domain["goal_delta"]``), where its field vanishes.
    """
    from verify.gain.bound import gain_bound

    opts = check_gain_options(gain)
    cell = _build_cell(vertices, outlet, goal, params)
    v = cell.vertices
    shortest = shortest_face(v)
    extra = {"goal_delta": opts["goal_delta_frac"] * shortest} if cell.is_goal else {}
    bound = gain_bound(cell, delta=opts["delta_frac"] * shortest, theta_lo=opts["theta_lo"],
                       theta_hi=opts["theta_hi"], speed_ratio=tuple(opts["speed_ratio"]), kind=kind,
                       rtol=opts["rtol"], max_seconds=opts["max_seconds"], seed=seed, **extra)
    doc = bound.to_dict()
    doc["domain"]["delta_frac"] = opts["delta_frac"]
    if cell.is_goal:
        doc["domain"]["goal_delta_frac"] = opts["goal_delta_frac"]
    return doc


def _gain_check(i: int, g: dict) -> CheckResult:
    status = Status.parse(g["status"])
    msg = (f"K_min = {g['K_min']:.6g} (falsifier {g['K_found']:.6g}, gap {g['gap']:.2%}) on the stated domain"
           if isinstance(g["K_min"], float) else g["message"])
    return CheckResult("gain.orientation", status, g["method"], msg,
                       {k: g[k] for k in ("K_min", "K_found", "gap", "field", "domain", "seconds")}, cells=(i,))


def _cell_task(vertices, outlet, goal, params: dict, seed: int, limits, gain, kind, fields: bool = True,
               slices: bool = False, edecay=None, K: float = 20.0) -> dict:
    out = {"checks": cell_field_checks(vertices, outlet, goal, params, seed=seed) if fields else [], "entry": {}}
    if limits is not None:
        sv = cell_savable_check(vertices, outlet, goal, params, U_max=limits[1], V_max=limits[0], seed=seed,
                                slices=slices)
        out["checks"] += sv["checks"]
        out["entry"]["savable"] = sv["savable"]
        out["slices"] = sv["slices"]
    if gain is not None:
        out["gain"] = cell_gain(vertices, outlet, goal, params, kind=kind, seed=seed, **gain)
        if out["gain"] is not None:
            out["entry"]["gain"] = out["gain"]
    if edecay is not None:
        from verify.edecay.certificate import cell_edecay

        opts = dict(edecay)
        g = out.get("gain")
        if g is not None and g["field"] == "gradient" and isinstance(g["K_min"], float) and "gain" not in opts:
            opts["gain_entry"] = g  # compare with the orientation route just certified, no second search
        out["edecay"] = cell_edecay(vertices, outlet, goal, params, K=K, seed=seed, **opts)
        if out["edecay"] is not None:
            out["entry"]["edecay"] = out["edecay"]
    return out


def _run_cells(spec, executor: Executor, progress=None, limits=None, gain=None, kind="unit", fields=True,
               slices=False, edecay=None, K=20.0, profile=None):
    """Per-cell tasks through ``executor``.

    Returns (checks per cell, certificate-entry additions per cell such as ``gain`` and
    ``savable``, slice-figure data per cell or ``None``).
    """
    futures = [
        executor.submit(_cell_task, c.tolist(), o, spec.goal.tolist(),
                        {**spec.parameters, **({"speed_profile": profile[i]} if profile else {})}, i, limits, gain,
                        kind, fields, slices, edecay, K)
        for i, (c, o) in enumerate(zip(spec.cells, spec.outlet))
    ]
    checks, entries, slice_data = [], [], []
    for i, f in enumerate(futures):
        res = f.result()
        cs = [CheckResult(d["name"], d["status"], d["method"], d["message"], d["evidence"], cells=(i,))
              for d in res["checks"]]
        g = res.get("gain")
        if g is not None:
            cs.append(_gain_check(i, g))
        if res.get("edecay") is not None:
            from verify.edecay.certificate import edecay_check

            cs.append(edecay_check(res["edecay"], i))
        checks.append(cs)
        entries.append(res["entry"])
        slice_data.append(res.get("slices"))
        if progress is not None:
            progress(i + 1, len(futures))
    return checks, entries, slice_data


def _profile_entry(dep) -> dict:
    """The ``limits.speed_profile`` entry: the profile, how it was built, its sampled check per cell."""
    per = []
    for i, c in enumerate(dep.cells):
        p = c.speed_profile
        per.append({"cell": i, "cones": int(len(p.centers) + len(p.corner_points)), "L": float(p.L), "p": int(p.p),
                    "check_samples": int(p.check_samples), "check_violations": int(p.check_violations),
                    "violation_bound": float(p.violation_bound)})
    return plain({"name": "envelope", "class": "potnav.envelope.EnvelopeSpeed", "seed": PROFILE_SEED,
                  "claim": "|DY Y| <= U_max along the integral curves wherever rho*kappa <= 1 (proven); "
                           "rho*kappa <= 1 between calibration samples is checked on fresh points (estimated)",
                  "handoff_speed": "exit states at the field's own speed min(V_max, |X|)",
                  "cells": per})


def _handoff_entry(r: CheckResult) -> dict:
    """A cell's ``handoff`` certificate entry from its ``savable.handoff`` result (plain data)."""
    ev = r.evidence
    doc = {"status": r.status.value, "method": r.method, "message": r.message}
    doc.update({k: ev[k] for k in ("target", "face", "landing", "domains", "n_samples", "misses", "miss_upper",
                                   "confidence", "worst_margin_product_set", "arc", "speed_bound", "K",
                                   "excluded", "excluded_sampling", "tol")})
    doc["proof"] = ev.get("proof")  # the proven set and the pieces (enclosures, arcs, margins) for a re-check
    doc["state"] = ev.get("state")
    return plain(doc)


def _write_slice_figures(spec, slice_data, doc: dict, out: Path, *, max_cells: int) -> dict:
    """Write ``savable_cell<i>.png`` per cell (at most ``max_cells`` cells); the doc's ``limits.figures`` part."""
    from reports.figures import plot_savable_slices

    n = len(spec.cells)
    if n > max_cells:
        return {"figures": [], "figures_note": f"slice figures skipped: {n} cells > {max_cells}"}
    names = []
    for i, sl in enumerate(slice_data):
        if sl is None:
            continue
        name = f"savable_cell{i}.png"
        plot_savable_slices(spec.cells[i], spec.outlet[i], sl, path=out / name,
                            title=f"cell {i}: savable-set slices (U_max = {sl['U_max']:g}, V_max = {sl['V_max']:g})")
        doc["cells"][i]["savable"]["figure"] = name
        names.append(name)
    return {"figures": names, "figures_note": f"{len(names)} slice figures written"}


def _merge_cell_checks(per_cell: list[list[CheckResult]]) -> list[CheckResult]:
    """One result per check name over all cells: the worst status wins."""
    rank = {"falsified": 0, "failed": 1, "unknown": 2, "estimated": 3, "proven": 4}
    merged = []
    for name in sorted({r.name for rs in per_cell for r in rs}):
        rs = [r for rs_ in per_cell for r in rs_ if r.name == name]
        worst = min(rs, key=lambda r: rank[r.status])
        bad = [r.cells[0] for r in rs if not r.holds]
        msg = worst.message if bad else f"{rs[0].message} (all {len(rs)} cells)"
        merged.append(CheckResult(name, worst.status, rs[0].method, msg,
                                  {"per_cell": {str(r.cells[0]): dict(r.evidence) for r in rs}, "failing": bad},
                                  cells=bad))
    return merged


def certify(path, *, goal=None, method: str = "auto", K: float = 20.0, V_max: float | None = None,
            U_max: float | None = None, field_kind: str = "unit", gain: dict | None = None,
            edecay: dict | None = None, fields: bool = True, executor: Executor | None = None,
            jobs: int | None = None, out=None, progress=None, savable_figures: int = SAVABLE_FIGURES_MAX_CELLS,
            speed_profile: str | None = None, hybrid_runs: int = 200, geometry_atol: float = 0.0,
            build_progress=None) -> dict:
    r"""Run every check on ``path`` and return the certificate document (plain data).

    Parameters
    ----------
    path : path-like
        A free space (any format of :meth:`potnav.geometry.FreeSpace.load`)
        or a deployment file (:mod:`verify.model.deployfile`).
    goal : (2,) array_like, optional
        Required for a free space.
    executor : concurrent.futures.Executor, optional
        Runs the per-cell checks (default: :func:`verify.workers.process_pool`).
    jobs : int, optional, keyword-only
        Worker processes of the default pool (None: one a CPU); capped at the number
        of cells and of CPUs (:func:`verify.workers.worker_count`, logged at INFO when
        capped). The workers ignore SIGINT and die with this process, however it ends;
        an interrupt cancels the queued cells.
    K : float, keyword-only
        Velocity-regulation gain of the nominal modes.
    V_max, U_max : float, optional, keyword-only
        Speed and acceleration limits (both or neither): Save and
        intermediate modes in the automaton; every cell gets a ``savable``
        entry (SOS inner estimate, :func:`cell_savable_check`) and every
        outlet cell a ``handoff`` entry (:func:`verify.checks.handoff.check_handoffs`,
        domains of the target with gain ``K``); the document gets ``limits``.
    field_kind : {"gradient", "unit", "speed"}, keyword-only
    gain : dict, optional, keyword-only
        If given, the sound minimum gain of every outlet cell (Lemma 3.3's
        orientation error decreases on the domain Omega) is certified with
        these options over :data:`GAIN_DEFAULTS`; each cell's entry gets
        ``"gain"`` (``K_min``, ``K_found``, ``field``, ``domain``...).
    edecay : dict, optional, keyword-only
        If given, Lemma 3.4 by the velocity-error route
        (:func:`verify.edecay.certificate.cell_edecay` with these options and gain ``K``)
        for every outlet cell: each cell's entry gets ``"edecay"`` and a
        ``gain.edecay`` check.
    speed_profile : {"envelope"} or None, keyword-only
        With ``field_kind="speed"`` and both limits: every cell's speed profile is
        :class:`potnav.envelope.EnvelopeSpeed` for these limits (it slows down where the
        flow bends), and the hand-offs are checked at the field's own exit speed; the
        document's ``limits.speed_profile`` records it.
    hybrid_runs : int, keyword-only
        With limits: the ``hybrid.runs`` check simulates the hybrid automaton from this many
        random starts (:func:`verify.checks.hybrid_check.check_hybrid_runs`; ``0`` skips it); with
        ``out`` their paths are drawn in ``hybrid_runs.png``.
    fields : bool, keyword-only
        Run the sampled field checks (``False`` for a gain-only report).
    out : path-like, optional, keyword-only
        If given, ``certificate.json``, ``automaton.json`` (with
        ``automaton.schema.json``) and the SpaceEx export
        ``automaton.xml``/``automaton.cfg`` are written there.
    progress : callable, optional
        ``progress(done, total)`` after every cell.
    build_progress : callable, optional, keyword-only
        ``progress(done, total)`` while a free space's cells are built
        (:func:`potnav.deployment.deploy`).
    geometry_atol : float, keyword-only
        Tolerance of ``geometry.decomposition`` in map units (default 0: only an exact
        partition is proven; see :func:`verify.checks.order.check_decomposition`).
    savable_figures : int, keyword-only
        With limits and ``out``: the slice figures ``savable_cell<i>.png``
        are written if the deployment has at most this many cells (else a
        note in ``limits.figures_note``).
    """
    path = Path(path)
    if gain is not None:
        check_gain_options(gain)
    spec, kind, unreachable = _load(path, goal=goal, method=method, progress=build_progress)
    checks = list(run_order_checks(spec, atol=geometry_atol, unreachable_cells=unreachable))
    components, unreachable_cells, far = _components_part(checks, unreachable, len(spec.cells))
    structural_ok = all(r.holds for r in checks)
    per_cell: list[list[CheckResult]] = [[] for _ in spec.cells]
    entries: list[dict] = [{} for _ in spec.cells]
    slice_data: list = [None] * len(spec.cells)
    automaton = None
    hybrid_plot = None
    limits = None if V_max is None and U_max is None else (V_max, U_max)
    if limits is not None and None in limits:
        raise InputError("give both V_max and U_max, or neither")
    profile = None
    if speed_profile is not None:
        if speed_profile not in SPEED_PROFILES:
            raise InputError(f"unknown speed profile {speed_profile!r}; known: {', '.join(SPEED_PROFILES)}")
        if field_kind != "speed" or limits is None:
            raise InputError("a speed profile needs the speed field and both limits (--kind speed --V-max --U-max)")
    if structural_ok:
        dep = spec.to_deployment()
        if speed_profile is not None:
            from potnav.envelope import EnvelopeSpeed

            built = [EnvelopeSpeed.build(c, U_max=float(U_max), V_max=float(V_max), seed=PROFILE_SEED)
                     for c in dep.cells]
            dep = dataclasses.replace(dep, cells=tuple(c.with_speed_profile(p) for c, p in zip(dep.cells, built)))
            profile = [_profile_fields(p) for p in built]
        automaton = build_automaton(dep, K=K, V_max=V_max, U_max=U_max, field_kind=field_kind)
        checks += [check_mode_order(automaton), check_guards(automaton, spec)]
        run = dict(progress=progress, limits=limits, gain=gain, kind=field_kind, fields=fields,
                   edecay=edecay, K=K, profile=profile,
                   slices=out is not None and len(spec.cells) <= savable_figures)
        if executor is None:
            with process_pool(jobs, len(spec.cells)) as pool:
                per_cell, entries, slice_data = _run_cells(spec, pool, **run)
        else:
            per_cell, entries, slice_data = _run_cells(spec, executor, **run)
        checks += _merge_cell_checks(per_cell)
        if limits is not None:
            from verify.checks.handoff import check_handoffs

            # with a speed profile the nominal robot leaves at the field's own speed (it slows at the corners)
            handoffs = check_handoffs(dep, U_max=U_max, V_max=V_max, K=K, kind=field_kind,
                                      speed_bound="field" if profile is not None else "V_max")
            checks += _merge_cell_checks([[r] for r in handoffs])
            for r in handoffs:
                entries[r.cells[0]]["handoff"] = _handoff_entry(r)
            if hybrid_runs:
                from verify.checks.hybrid_check import check_hybrid_runs

                hyb, hybrid_plot = check_hybrid_runs(dep, K=K, U_max=U_max, V_max=V_max, kind=field_kind,
                                                     n=int(hybrid_runs), record=out is not None)
                checks.append(hyb)
    else:
        checks.append(CheckResult("field.construction", "unknown", "skipped",
                                  "per-cell field checks skipped: the deployment's structure is not valid", {}))
    doc = {
        "format": CERTIFICATE_FORMAT,
        "version": 1,
        "inputs": {"path": path.name, "sha256": _sha256(path), "kind": kind,
                   "goal": plain(spec.goal)},
        "parameters": dict(sorted(spec.parameters.items())),
        "cells": [
            {"id": i, "vertices": plain(c), "outlet": o, "target": s,
             "checks": [r.to_dict() for r in per_cell[i]], **entries[i]}
            for i, (c, o, s) in enumerate(zip(spec.cells, spec.outlet, spec.successor))
        ],
        "goal_cell": spec.goal_cell,
        "free_space": _free_space_part(spec.free_space),
        "components": components,
        "unreachable_cells": unreachable_cells,
        "checks": [r.to_dict() for r in checks],
        "summary": _summary(checks, far),
    }
    refusal = None if automaton is None else spaceex_refusal(automaton, dep)
    if automaton is not None:
        doc["automaton"] = {"modes": len(automaton.modes), "transitions": len(automaton.transitions),
                            "flow_classes": list(automaton.flow_classes), "analyses": list(automaton.analyses),
                            "files": ["automaton.json"] + ([] if refusal else ["automaton.xml", "automaton.cfg"]),
                            "spaceex": refusal or SPACEEX_SEMANTICS}
    if limits is not None and structural_ok:
        doc["limits"] = {"V_max": float(V_max), "U_max": float(U_max), "K": float(K), "field_kind": field_kind,
                         "savable_sampling": plain(dict(SAVABLE_DEFAULTS)), "figures": [],
                         "figures_note": "slice figures are written with an output folder"}
        if profile is not None:
            doc["limits"]["speed_profile"] = _profile_entry(dep)
        if out is not None:
            doc["limits"].update(_write_slice_figures(spec, slice_data, doc, Path(out), max_cells=savable_figures))
            if hybrid_plot is not None:
                from reports.figures import plot_mode_paths

                from verify.render import free_space_rings

                plot_mode_paths(free_space_rings(dep.free_space), [c.vertices for c in dep.cells],
                                hybrid_plot["paths"], hybrid_plot["ranks"], statuses=hybrid_plot["statuses"],
                                starts=hybrid_plot["starts"], goal=dep.goal, path=Path(out) / "hybrid_runs.png",
                                title=f"hybrid automaton from {len(hybrid_plot['paths'])} random starts "
                                      f"(K={K:g}, V_max={V_max:g}, U_max={U_max:g})")
                doc["limits"]["hybrid_figure"] = "hybrid_runs.png"
    validate_certificate(doc)
    if out is not None:
        out = Path(out)
        write_certificate(doc, out)
        write_certificate_schema(out / "certificate.schema.json")
        if automaton is not None:
            atomic_write_text(out / "automaton.json", automaton_to_json(automaton))
            write_schema(out / "automaton.schema.json")
            if refusal is None:
                write_spaceex(automaton, dep, out / "automaton")
    return doc


def write_certificate(doc: dict, out: Path) -> Path:
    """Write ``certificate.json`` (canonical, atomic)."""
    return atomic_write_text(Path(out) / "certificate.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")
