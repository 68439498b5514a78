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
task, so no worker rebuilds a cell and a cluster schedules few tasks.  The workers of
certify's own process pool get the deployment's cells once, as they start (forked: nothing
pickled, :func:`verify.workers.shared`), and its tasks only name their cell.  One job runs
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
import logging
from concurrent.futures import Executor
from pathlib import Path
from typing import NamedTuple

from potnav.deployment import deploy
from potnav.errors import InputError
from potnav.mapload import is_grid_path, load_map
from reports.io import atomic_write_bytes
from verify.model.certificate_schema import validate_certificate, write_certificate_schema
from verify.model.deployfile import DeploymentSpec, looks_like_deployment_file
from verify.model.automaton import build_automaton
from verify.model.automaton_json import automaton_file, write_schema
from verify.checks.order import check_guards, check_mode_order, run_order_checks
from verify.model.spaceex import spaceex_refusal, write_spaceex
from verify.certify.cells import SAVABLE_DEFAULTS, check_gain_options
from verify.certify.cellrun import CHUNK_MAX, CHUNKS, chunk_size, merge_cell_checks, run_cells
from verify.certify.document import (
    CERTIFICATE_FORMAT, automaton_part, certificate_document, certificate_text, components_part, write_certificate,
)
from verify.model.cells import profile_fields
from verify.result import CheckResult, plain
from verify.workers import InlineExecutor, cell_executor

# re-exported: CERTIFICATE_FORMAT, CHUNKS, CHUNK_MAX, certificate_text, chunk_size, write_certificate
__all__ = ["certify", "CERTIFICATE_FORMAT", "CHUNKS", "CHUNK_MAX", "SAVABLE_FIGURES_MAX_CELLS", "SPACEEX_MAX_CELLS",
           "SPEED_PROFILES",
           "certificate_text", "chunk_size", "load_input", "write_certificate"]

log = logging.getLogger(__name__)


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
    components, unreachable_cells, far = components_part(checks, unreachable, len(spec.cells))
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
    doc = certificate_document(path, spec, kind, map_source, checks, part, components, unreachable_cells, far, K=K,
                    field_kind=field_kind)
    refusal = None if part is None else _spaceex_refusal(part.automaton, part.dep, spaceex_cells)
    a_file = None if part is None else automaton_file(part.automaton)
    if part is not None:
        doc["automaton"] = automaton_part(part.automaton, refusal, a_file)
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
    with cell_executor(executor, jobs, n, data=dep.cells) as pool:  # its own pool's workers get the cells once
        own_pool = pool is not executor and not isinstance(pool, InlineExecutor)
        per_cell, entries, slice_data = run_cells(spec, dep, pool, shared=own_pool, **run)
    checks += merge_cell_checks(per_cell)
    hybrid_plot = None
    if limits is not None:
        from verify.checks.handoff import check_handoffs

        update = phase("hand-offs")
        # with a speed profile the nominal robot leaves at the field's own speed (it slows at the corners)
        handoffs = check_handoffs(dep, U_max=U_max, V_max=V_max, K=K, kind=field_kind,
                                  speed_bound="field" if profile is not None else "V_max", progress=update)
        checks += merge_cell_checks([[r] for r in handoffs], stored_in="handoff")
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


