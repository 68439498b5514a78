r"""``potnav certify``: build or load a deployment, run every check, write the certificate.

Per-cell work goes through a :class:`concurrent.futures.Executor` (a process
pool by default). Any executor works, a ``dask.distributed`` client's
included::

    from dask.distributed import Client
    from verify.certify.driver import certify
    with Client(n_workers=4) as client:
        cert = certify("map.mesh", goal=(1.5, 2.5), executor=client.get_executor())

The deployment is built once (loaded, or from a deployment file once its structure
is checked); each task carries its cell as built there (a frozen, picklable
:class:`~verify.certify.cells.CellTask` of about 2 kB), :func:`chunk_size` cells a
task, so no worker rebuilds a cell and a cluster schedules few tasks.  One job runs
the cells in this process (:func:`verify.workers.cell_executor`).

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
from collections.abc import Mapping
from concurrent.futures import Executor
from pathlib import Path
from typing import NamedTuple

import numpy as np
import shapely

from potnav.deployment import deploy
from potnav.errors import InputError
from potnav.mapload import is_grid_path, load_map
from reports.io import atomic_write_bytes, atomic_write_text
from verify.model.certificate_schema import compact_cell_checks, validate_certificate, write_certificate_schema
from verify.model.deployfile import DeploymentSpec, looks_like_deployment_file
from verify.model.automaton import build_automaton
from verify.model.automaton_json import automaton_file, write_schema
from verify.checks.order import check_guards, check_mode_order, run_order_checks
from verify.model.spaceex import SPACEEX_SEMANTICS, spaceex_refusal, write_spaceex
from verify.certify.cells import (
    SAVABLE_DEFAULTS, CellTask, check_gain_options, edecay_check, gain_check, run_cell_chunk,
)
from verify.model.cells import profile_fields
from verify.result import CheckResult, Status, plain
from verify.workers import cell_executor, completed

__all__ = ["certify", "CERTIFICATE_FORMAT", "CHUNKS", "CHUNK_MAX", "SAVABLE_FIGURES_MAX_CELLS", "SPACEEX_MAX_CELLS",
           "SPEED_PROFILES",
           "certificate_text", "chunk_size", "load_input", "write_certificate"]

log = logging.getLogger(__name__)

CERTIFICATE_FORMAT = "potnav-certificate"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_input(path, *, goal=None, method: str = "auto") -> tuple[DeploymentSpec, str]:
    """Return a deployment spec from a deployment file, or built from a free space and a goal."""
    return _load(path, goal=goal, method=method)[:2]


def _load(path, *, goal=None, method: str = "auto", progress=None, map_options=None, deploy_options=None,
          phase=None):
    """Load a deployment spec with its unreachable cells, the map's provenance and the deployment built.

    :func:`load_input`, the cells of the components not connected to the goal (a free space's), the
    map's provenance (:func:`potnav.mapload.load_map`; None unless a grid or ``map_options`` were read)
    and the :class:`potnav.deployment.Deployment` (None for a deployment file: it is built once its
    structure is checked).  ``phase(name, total)`` (optional) is called as ``load``, ``decompose`` and
    ``build cells`` begin.
    """
    path = Path(path)
    phase = phase or _no_phase
    phase("load")
    map_options = {k: v for k, v in (map_options or {}).items() if v is not None}
    if looks_like_deployment_file(path):
        if map_options:
            raise InputError(f"{', '.join(map_options)} apply to a map, not to a deployment file")
        return DeploymentSpec.load(path), "deployment file", (), None, None
    if goal is None:
        if path.suffix.lower() == ".json":  # a .json INPUT that does not parse: say why, not "needs --goal"
            from potnav.textio import parse_json, read_text

            parse_json(read_text(path, what="deployment file or GeoJSON"), source=str(path))
        raise InputError("a free-space INPUT needs --goal X,Y (a deployment file carries its goal)")
    loaded = load_map(path, **map_options)
    phase("decompose")
    dep = deploy(loaded.free_space, goal, method=method, progress=_build_progress(progress, phase),
                 **(deploy_options or {}))
    provenance = loaded.provenance if map_options or is_grid_path(path) else None
    spec = DeploymentSpec.from_deployment(dep)
    return spec, f"free space ({dep.method} decomposition)", dep.unreachable, provenance, dep


def _build_progress(progress, phase):
    """Return deploy's ``progress``: the ``build cells`` phase starts at its first call, ``progress`` follows."""
    update = []

    def build(done, total):
        if not update:
            update.append(phase("build cells", total) or (lambda done, total: None))
        update[0](done, total)
        if progress is not None:
            progress(done, total)

    return build


def _components_part(checks, unreachable, n_spec: int) -> tuple[list, list, dict]:
    """Return the document's ``components`` and ``unreachable_cells``, and the summary's ``unreachable``.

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
    """Return the certificate's ``free_space``: every part's rings (exterior, then holes; input floats, no closing vertex)."""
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


#: The SpaceEx export (closed forms derived with sympy, about a CPU second a cell) is written for at
#: most this many cells; a larger map's certificate says why it has none (``automaton.spaceex``).
SPACEEX_MAX_CELLS = 200


def _spaceex_refusal(automaton, dep, max_cells: int) -> str | None:
    """Why no SpaceEx export is written (too many cells, or :func:`verify.model.spaceex.spaceex_refusal`), else None."""
    n = len(dep.cells)
    if n > max_cells:
        return (f"SpaceEx export skipped: {n} cells > {max_cells} (its closed forms cost about a CPU second a cell; "
                "certify(spaceex_cells=...) raises the limit); automaton.json is the lossless automaton")
    return spaceex_refusal(automaton, dep)


#: Slice figures (``savable_cell<i>.png``) are written for at most this many cells.
SAVABLE_FIGURES_MAX_CELLS = 16


#: Speed profiles of the ``speed`` field that ``certify(speed_profile=...)`` can build per cell,
#: and the seed of their calibration samples.
SPEED_PROFILES = ("envelope",)
PROFILE_SEED = 0


#: Cells per task: about :data:`CHUNKS` tasks a run, at most :data:`CHUNK_MAX` cells each (one
#: pickling and one scheduling round trip a chunk, yet enough chunks to balance the workers).
CHUNKS = 64
CHUNK_MAX = 256


def chunk_size(n: int) -> int:
    """Return the cells per task for ``n`` cells: ``ceil(n / CHUNKS)`` within ``[1, CHUNK_MAX]``.

    Parameters
    ----------
    n : int
        Number of cells.

    Examples
    --------
    >>> chunk_size(10), chunk_size(1000), chunk_size(20000)
    (1, 16, 256)
    """
    return max(1, min(CHUNK_MAX, -(-int(n) // CHUNKS)))


def _cell_results(i: int, res: dict) -> list[CheckResult]:
    """Return cell ``i``'s check results from its task's plain-data result."""
    cs = [CheckResult(d["name"], d["status"], d["method"], d["message"], d["evidence"], cells=(i,))
          for d in res["checks"]]
    if res.get("gain") is not None:
        cs.append(gain_check(i, res["gain"]))
    if res.get("edecay") is not None:
        cs.append(edecay_check(res["edecay"], i))
    return cs


def _run_cells(spec, dep, executor: Executor, progress=None, limits=None, gain=None, kind="unit", fields=True,
               slices=False, edecay=None, K=20.0):
    """Per-cell tasks through ``executor``, :func:`chunk_size` cells a task.

    Each task carries its cell as built once by the parent (``dep.cells[i]``, speed profile included).
    Returns (checks per cell, certificate-entry additions per cell such as ``gain`` and
    ``savable``, slice-figure data per cell or ``None``).
    """
    goal, n = spec.goal.tolist(), len(spec.cells)
    tasks = [CellTask(c.tolist(), o, goal, spec.parameters, i, limits=limits, gain=gain, kind=kind, fields=fields,
                      slices=slices, edecay=edecay, K=K, cell=dep.cells[i])
             for i, (c, o) in enumerate(zip(spec.cells, spec.outlet))]
    step = chunk_size(n)
    futures = [executor.submit(run_cell_chunk, tasks[k:k + step]) for k in range(0, n, step)]
    start = {f: k * step for k, f in enumerate(futures)}
    results: list = [None] * n
    done = 0
    for f in completed(futures):  # progress as chunks end, whatever their order; results kept in cell order
        chunk = f.result()
        results[start[f]:start[f] + len(chunk)] = chunk
        done += len(chunk)
        if progress is not None:
            progress(done, n)
    checks = [_cell_results(i, res) for i, res in enumerate(results)]
    return checks, [res["entry"] for res in results], [res.get("slices") for res in results]


def _profile_entry(dep) -> dict:
    """Return the ``limits.speed_profile`` entry: the profile, how it was built, its sampled check per cell."""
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
    """Return a cell's ``handoff`` certificate entry from its ``savable.handoff`` result (plain data)."""
    ev = r.evidence
    doc = {"status": r.status.value, "method": r.method, "message": r.message}
    doc.update({k: ev[k] for k in ("target", "face", "landing", "domains", "n_samples", "misses", "miss_upper",
                                   "confidence", "worst_margin_product_set", "arc", "speed_bound", "K",
                                   "excluded", "excluded_sampling", "tol")})
    doc["proof"] = ev.get("proof")  # the proven set and the pieces (enclosures, arcs, margins) for a re-check
    doc["state"] = ev.get("state")
    return plain(doc)


def _write_slice_figures(spec, slice_data, doc: dict, out: Path, *, max_cells: int, progress=None) -> dict:
    """Write ``savable_cell<i>.png`` per cell (at most ``max_cells`` cells); the doc's ``limits.figures`` part.

    ``progress(done, total)`` after each figure.
    """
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
        if progress is not None:
            progress(len(names), sum(sl is not None for sl in slice_data))
    return {"figures": names, "figures_note": f"{len(names)} slice figures written"}


def _largest_K_min(r: CheckResult) -> float:
    """Return a per-cell result's proven ``K_min`` (0 when it has none): the worst cell of a gain check needs most."""
    k = r.evidence.get("K_min") if isinstance(r.evidence, Mapping) else None  # results hold a read-only mapping
    return float(k) if isinstance(k, (int, float)) and k == k else 0.0


def _merge_cell_checks(per_cell: list[list[CheckResult]], *, stored_in: str = "checks") -> list[CheckResult]:
    """One result per check name over all cells: the worst status wins.

    The per-cell evidence is stored once, in each cell's entry (``cells[i].checks``, or
    ``cells[i].handoff`` for the hand-offs: ``stored_in``); the merged result's evidence
    names the cells, the failing ones and the worst, and points there.

    Examples
    --------
    >>> rs = [[CheckResult("x", "proven", "m", "ok", {"v": 1}, cells=(0,))],
    ...       [CheckResult("x", "falsified", "m", "bad", {"v": 2}, cells=(1,))]]
    >>> r = _merge_cell_checks(rs)[0]
    >>> r.status.value, dict(r.evidence)
    ('falsified', {'stored_in': 'cells[i].checks', 'n_cells': 2, 'failing': [1], 'worst_cell': 1})
    >>> gs = [[CheckResult("gain.orientation", "proven", "bb", f"K_min = {k}", {"K_min": k}, cells=(i,))]
    ...       for i, k in enumerate((200.5, 1763.3, 9.0))]
    >>> _merge_cell_checks(gs)[0].message  # the cell that needs the largest gain is the worst
    'holds in every one of 3 cells; worst cell 1: K_min = 1763.3'
    """
    rank = {"falsified": 0, "failed": 1, "unknown": 2, "estimated": 3, "proven": 4}
    merged = []
    for name in sorted({r.name for rs in per_cell for r in rs}):
        rs = [r for rs_ in per_cell for r in rs_ if r.name == name]
        worst = min(rs, key=lambda r: (rank[r.status], -_largest_K_min(r)))
        bad = [r.cells[0] for r in rs if not r.holds]
        n = f"{len(rs)} cell{'s' if len(rs) != 1 else ''}"
        msg = (f"fails in {len(bad)} of {n}; worst cell {worst.cells[0]}: {worst.message}" if bad
               else f"holds in every one of {n}; worst cell {worst.cells[0]}: {worst.message}")
        merged.append(CheckResult(name, worst.status, rs[0].method, msg,
                                  {"stored_in": f"cells[i].{stored_in}", "n_cells": len(rs), "failing": bad,
                                   "worst_cell": worst.cells[0]},
                                  cells=bad))
    return merged


def certify(path, *, goal=None, method: str = "auto", K: float = 20.0, V_max: float | None = None,
            U_max: float | None = None, field_kind: str = "unit", gain: dict | None = None,
            edecay: dict | None = None, fields: bool = True, executor: Executor | None = None,
            jobs: int | None = None, out=None, progress=None, savable_figures: int = SAVABLE_FIGURES_MAX_CELLS,
            speed_profile: str | None = None, hybrid_runs: int = 200, geometry_atol: float = 0.0,
            build_progress=None, map_options: dict | None = None, figures: bool = True,
            deploy_options: dict | None = None, phase=None, spaceex_cells: int = SPACEEX_MAX_CELLS) -> dict:
    r"""Run every check on ``path`` and return the certificate document (plain data).

    Parameters
    ----------
    path : path-like
        A free space (any format of :meth:`potnav.geometry.FreeSpace.load`, occupancy grids too)
        or a deployment file (:mod:`verify.model.deployfile`).
    map_options : dict, optional, keyword-only
        ``unknown``, ``simplify``, ``robot_radius`` of :func:`potnav.mapload.load_map`; with a
        grid or any of them the document's ``inputs.map`` records the map's files and options.
    goal : (2,) array_like, optional
        Required for a free space.
    method : {"auto", "given", "hm", "optimal", "triangles"}, keyword-only
        Decomposition of a free space (auto: the mesh's own cells, else hm).
    executor : concurrent.futures.Executor, optional
        Runs the per-cell checks, :func:`chunk_size` cells a task (default:
        :func:`verify.workers.cell_executor`: a process pool, or this process for one job).
    jobs : int, optional, keyword-only
        Worker processes of the default pool (None: one a CPU); capped at the number
        of cells and of CPUs (:func:`verify.workers.worker_count`, logged at INFO when
        capped); one job runs the cells in this process. The workers ignore SIGINT and die with this process, however it ends;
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
    spaceex_cells : int, keyword-only
        The SpaceEx export is written for at most this many cells (:data:`SPACEEX_MAX_CELLS`); a larger
        map's ``automaton.spaceex`` says it was skipped and ``automaton.files`` lists ``automaton.json`` only.
    phase : callable, optional, keyword-only
        ``phase(name, total)`` as each phase begins (``load``, ``decompose``, ``build cells``,
        ``order checks``, ``automaton``, ``cells``, ``certificate``, ``writing``, and with limits
        ``speed profiles``, ``hand-offs``, ``hybrid runs``, ``savable-set figures``); it may return an ``update(done, total)``
        for the phase's progress (:class:`verify.progress.Phases` does).  The cells are built
        once, here, and each task carries its cell (no worker rebuilds it).
    geometry_atol : float, keyword-only
        Tolerance of ``geometry.decomposition`` in map units (default 0: only an exact
        partition is proven; see :func:`verify.checks.order.check_decomposition`).
    savable_figures : int, keyword-only
        With limits and ``out``: the slice figures ``savable_cell<i>.png``
        are written if the deployment has at most this many cells (else a
        note in ``limits.figures_note``).
    figures : bool, keyword-only
        With ``out``: draw the slice figures and ``hybrid_runs.png`` (default); False draws
        none (``potnav certify --no-figures``).
    deploy_options : dict, optional, keyword-only
        Keywords of :func:`potnav.deployment.deploy` for a free space (``goal_radius``, ``V_b``,
        ``eps_frac``); a deployment file carries its own parameters.
    """
    path = Path(path)
    limits = _check_limits(V_max, U_max, speed_profile, field_kind)
    if gain is not None:
        check_gain_options(gain)
    phase = phase or _no_phase
    spec, kind, unreachable, map_source, dep = _load(path, goal=goal, method=method, progress=build_progress,
                                                     map_options=map_options, deploy_options=deploy_options,
                                                     phase=phase)
    phase("order checks")
    checks = list(run_order_checks(spec, atol=geometry_atol, unreachable_cells=unreachable))
    components, unreachable_cells, far = _components_part(checks, unreachable, len(spec.cells))
    opts = dict(K=K, V_max=V_max, U_max=U_max, limits=limits, field_kind=field_kind, gain=gain, edecay=edecay,
                fields=fields, speed_profile=speed_profile, hybrid_runs=hybrid_runs, out=out, figures=figures,
                savable_figures=savable_figures if figures else 0)
    part = None
    if all(r.holds for r in checks):
        part = _verify_cells(spec, dep if dep is not None else spec.to_deployment(), checks, executor=executor,
                             jobs=jobs, progress=progress, phase=phase, **opts)
    else:
        checks.append(CheckResult("field.construction", "unknown", "skipped",
                                  "per-cell field checks skipped: the deployment's structure is not valid", {}))
    phase("certificate")
    doc = _document(path, spec, kind, map_source, checks, part, components, unreachable_cells, far, K=K,
                    field_kind=field_kind)
    refusal = None if part is None else _spaceex_refusal(part.automaton, part.dep, spaceex_cells)
    a_file = None if part is None else automaton_file(part.automaton)
    if part is not None:
        doc["automaton"] = _automaton_part(part.automaton, refusal, a_file)
        if limits is not None:
            _add_limits_part(doc, part.dep, spec, part.slice_data, part.hybrid_plot if figures else None, K=K,
                             V_max=V_max, U_max=U_max, field_kind=field_kind, profile=part.profile, out=out,
                             savable_figures=opts["savable_figures"], progress=phase("savable-set figures"))
    validate_certificate(doc)
    if out is not None:
        phase("writing")
        _write_outputs(doc, Path(out), None if part is None else part.automaton, None if part is None else part.dep,
                       refusal, a_file)
    return doc


def _no_phase(name: str, total: int = 1):
    """Show nothing (the default ``phase`` of :func:`certify`)."""
    return None


class _CellsPart(NamedTuple):
    """What the per-cell phase gives the document: results, entries, figures' data, the automaton."""

    per_cell: list
    entries: list
    slice_data: list
    automaton: object
    dep: object
    profile: list | None
    hybrid_plot: dict | None


def _verify_cells(spec, dep, checks: list, *, executor, jobs, progress, phase, K, V_max, U_max, limits, field_kind,
                  gain, edecay, fields, speed_profile, hybrid_runs, out, figures, savable_figures) -> _CellsPart:
    """Run the automaton, per-cell, hand-off and hybrid checks of a structurally valid deployment.

    Appends the merged results to ``checks``; returns the per-cell part of the document.
    """
    profile = None
    if speed_profile is not None:
        from potnav.envelope import EnvelopeSpeed

        phase("speed profiles", len(dep.cells))
        built = [EnvelopeSpeed.build(c, U_max=float(U_max), V_max=float(V_max), seed=PROFILE_SEED) for c in dep.cells]
        dep = dataclasses.replace(dep, cells=tuple(c.with_speed_profile(p) for c, p in zip(dep.cells, built)))
        profile = [profile_fields(p) for p in built]
    phase("automaton")
    automaton = build_automaton(dep, K=K, V_max=V_max, U_max=U_max, field_kind=field_kind)
    checks += [check_mode_order(automaton), check_guards(automaton, spec)]
    n = len(spec.cells)
    update = phase("cells", n)
    run = dict(progress=_both(progress, update), limits=limits, gain=gain, kind=field_kind, fields=fields,
               edecay=edecay, K=K, slices=out is not None and n <= savable_figures)
    with cell_executor(executor, jobs, n) as pool:
        per_cell, entries, slice_data = _run_cells(spec, dep, pool, **run)
    checks += _merge_cell_checks(per_cell)
    hybrid_plot = None
    if limits is not None:
        from verify.checks.handoff import check_handoffs

        update = phase("hand-offs")
        # with a speed profile the nominal robot leaves at the field's own speed (it slows at the corners)
        handoffs = check_handoffs(dep, U_max=U_max, V_max=V_max, K=K, kind=field_kind,
                                  speed_bound="field" if profile is not None else "V_max", progress=update)
        checks += _merge_cell_checks([[r] for r in handoffs], stored_in="handoff")
        for r in handoffs:
            entries[r.cells[0]]["handoff"] = _handoff_entry(r)
        if hybrid_runs:
            from verify.checks.hybrid_check import check_hybrid_runs

            update = phase("hybrid runs", int(hybrid_runs))
            hyb, hybrid_plot = check_hybrid_runs(dep, K=K, U_max=U_max, V_max=V_max, kind=field_kind,
                                                 n=int(hybrid_runs), record=out is not None, progress=update)
            checks.append(hyb)
    return _CellsPart(per_cell, entries, slice_data, automaton, dep, profile, hybrid_plot)


def _both(*callbacks):
    """Return one ``progress(done, total)`` calling every given callback (``None`` when none is given)."""
    given = [c for c in callbacks if c is not None]
    if not given:
        return None
    return lambda done, total: [c(done, total) for c in given] and None


def _document(path: Path, spec, kind: str, map_source, checks, part, components, unreachable_cells, far, *, K,
              field_kind) -> dict:
    """Return the certificate document but its ``automaton`` and ``limits`` parts."""
    per_cell = part.per_cell if part is not None else [[] for _ in spec.cells]
    entries = part.entries if part is not None else [{} for _ in spec.cells]
    cell_checks, shared = compact_cell_checks([[r.to_dict() for r in rs] for rs in per_cell])
    return {
        "format": CERTIFICATE_FORMAT,
        "version": 1,
        "inputs": {"path": path.name, "sha256": _sha256(path), "kind": kind,
                   "goal": plain(spec.goal), **_attractor(spec, part), "K": float(K), "field_kind": field_kind,
                   **({"map": plain(map_source)} if map_source else {})},
        "parameters": dict(sorted(spec.parameters.items())),
        "cells": [
            {"id": i, "vertices": plain(c), "outlet": o, "target": s,
             "checks": cell_checks[i], **entries[i]}
            for i, (c, o, s) in enumerate(zip(spec.cells, spec.outlet, spec.successor))
        ],
        "cell_checks": shared,
        "goal_cell": spec.goal_cell,
        "free_space": _free_space_part(spec.free_space),
        "components": components,
        "unreachable_cells": unreachable_cells,
        "checks": [r.to_dict() for r in checks],
        "summary": _summary(checks, far),
    }


def _attractor(spec, part) -> dict:
    """Return ``{"attractor": point}`` where deploy moved the goal inside its cell (on a face, or too near one), else ``{}``."""
    if part is None or np.array_equal(np.asarray(part.dep.attractor), np.asarray(spec.goal)):
        return {}
    return {"attractor": plain(part.dep.attractor)}


def _automaton_part(automaton, refusal, a_file: tuple[str, bytes]) -> dict:
    """Return the document's ``automaton`` part: size, classes, files (the JSON's sha256) and the SpaceEx semantics.

    ``a_file``: the JSON file's name and bytes (:func:`verify.model.automaton_json.automaton_file`);
    without limits no SpaceEx semantics but the refusal.
    """
    name, data = a_file
    return {"modes": len(automaton.modes), "transitions": len(automaton.transitions),
            "flow_classes": list(automaton.flow_classes), "analyses": list(automaton.analyses),
            "files": [name] + ([] if refusal else ["automaton.xml", "automaton.cfg"]),
            "sha256": {name: hashlib.sha256(data).hexdigest()},
            "spaceex": refusal or SPACEEX_SEMANTICS}


def _check_limits(V_max, U_max, speed_profile, field_kind) -> tuple | None:
    """``(V_max, U_max)`` or ``None``; :class:`InputError` for half the limits or a bad speed profile."""
    limits = None if V_max is None and U_max is None else (V_max, U_max)
    if limits is not None and None in limits:
        raise InputError("give both V_max and U_max, or neither")
    if speed_profile is not None:
        if speed_profile not in SPEED_PROFILES:
            raise InputError(f"unknown speed profile {speed_profile!r}; known: {', '.join(SPEED_PROFILES)}")
        if field_kind != "speed" or limits is None:
            raise InputError("a speed profile needs the speed field and both limits (--kind speed --V-max --U-max)")
    return limits


def _add_limits_part(doc: dict, dep, spec, slice_data, hybrid_plot, *, K, V_max, U_max, field_kind, profile, out,
                     savable_figures, progress=None) -> None:
    """Add the certificate's ``limits`` part; with an output folder, the slice and hybrid-run figures."""
    doc["limits"] = {"V_max": float(V_max), "U_max": float(U_max), "K": float(K), "field_kind": field_kind,
                     "savable_sampling": plain(dict(SAVABLE_DEFAULTS)), "figures": [],
                     "figures_note": "slice figures are written with an output folder"}
    if profile is not None:
        doc["limits"]["speed_profile"] = _profile_entry(dep)
    if out is None:
        return
    doc["limits"].update(_write_slice_figures(spec, slice_data, doc, Path(out), max_cells=savable_figures,
                                              progress=progress))
    if hybrid_plot is not None:
        from reports.figures import plot_mode_paths

        from verify.render import free_space_rings

        plot_mode_paths(free_space_rings(dep.free_space), [c.vertices for c in dep.cells],
                        hybrid_plot["paths"], hybrid_plot["ranks"], statuses=hybrid_plot["statuses"],
                        starts=hybrid_plot["starts"], goal=dep.goal, path=Path(out) / "hybrid_runs.png",
                        title=f"hybrid automaton from {len(hybrid_plot['paths'])} random starts "
                              f"(K={K:g}, V_max={V_max:g}, U_max={U_max:g})")
        doc["limits"]["hybrid_figure"] = "hybrid_runs.png"


def _write_outputs(doc: dict, out: Path, automaton, dep, refusal, a_file) -> None:
    """``certificate.json`` and its schema; the automaton's JSON (``a_file``: name, bytes), schema and SpaceEx files."""
    write_certificate(doc, out)
    write_certificate_schema(out / "certificate.schema.json")
    if automaton is not None:
        atomic_write_bytes(out / a_file[0], a_file[1])
        write_schema(out / "automaton.schema.json")
        if refusal is None:
            write_spaceex(automaton, dep, out / "automaton")


def certificate_text(doc: dict) -> str:
    r"""Return the canonical text of ``certificate.json``: a top-level key a line, and a cell a line.

    Keys sorted, no spaces, floats as ``repr``: deterministic bytes, written by the C encoder
    (an indented dump of a 20,000-cell document goes through the pure-Python one).

    Parameters
    ----------
    doc : dict
        The certificate document (plain data).

    Examples
    --------
    >>> print(certificate_text({"version": 1, "cells": [{"id": 0, "b": [1.5, 2]}, {"id": 1}]}), end="")
    {
    "cells":[
    {"b":[1.5,2],"id":0},
    {"id":1}
    ],
    "version":1
    }
    """
    def dump(v) -> str:
        return json.dumps(v, sort_keys=True, separators=(",", ":"))

    lines = []
    for key in sorted(doc):
        value = doc[key]
        if key == "cells" and isinstance(value, list):
            text = "[\n" + ",\n".join(dump(c) for c in value) + ("\n]" if value else "]")
        else:
            text = dump(value)
        lines.append(f"{dump(key)}:{text}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def write_certificate(doc: dict, out: Path) -> Path:
    """Write ``certificate.json`` (:func:`certificate_text`: canonical, a cell a line; atomic)."""
    return atomic_write_text(Path(out) / "certificate.json", certificate_text(doc))
