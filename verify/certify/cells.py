r"""The per-cell work of ``potnav certify``: one frozen :class:`CellTask` in, plain data out.

A worker gets a :class:`CellTask` (numbers only), rebuilds its cell
(:func:`verify.model.cells.build_cell`) and runs the field checks, the savable-set estimate,
the gain bound and the velocity-error certificate that the task asks for (the last two in
:mod:`verify.certify.searches`, whose names this module re-exports).

Notation
--------
==============  =====================================================
``vertices``    the cell's polygon, shape (n, 2)
``outlet``      outlet face index, ``None`` for the goal cell
``params``      the deployment's parameters (``V_b``, ``eps_frac``, ...)
``limits``      ``(V_max, U_max)`` or ``None``
``K``           velocity-regulation gain
==============  =====================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from potnav.polygon import face_frame, polygon_area
from verify.certify.searches import (GAIN_DEFAULTS, MAX_DELTA_FRAC, cell_edecay, cell_gain,
                                      cell_or_built, check_gain_options, edecay_check, gain_check)
from verify.result import plain
from verify.workers import shared

__all__ = ["CellTask", "run_cell_task", "run_cell_chunk", "cell_field_checks", "cell_savable_check", "cell_gain", "cell_edecay",
           "gain_check", "edecay_check", "check_gain_options", "GAIN_DEFAULTS", "MAX_DELTA_FRAC", "SAVABLE_DEFAULTS"]


def cell_field_checks(vertices, outlet, goal, params: dict, *, n_samples: int = 256, seed: int = 0,
                      cell=None) -> list[dict]:
    r"""Return the sampled construction checks of one cell's field (run in a worker).

    * ``field.boundary_orthogonal``: on points of every face (away from vertices)
      :math:`X` is parallel to the face normal, inward on inlets and outward on
      the outlet;
    * ``field.no_critical_point``: :math:`X \ne 0` at interior samples.

    Both are *estimated*: a finite sample supports them, it proves nothing.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
    outlet : int or None
        Outlet face; ``None`` for the goal cell.
    goal : array_like, shape (2,)
    params : dict
        Deployment parameters (``V_b``, ``eps_frac``, ``goal_a``, ``speed_profile``).
    n_samples : int, keyword-only
        Interior samples (and about as many face samples).
    seed : int, keyword-only
    cell : potnav.cell.Cell, optional, keyword-only
        The prebuilt cell of these data (else rebuilt, :func:`verify.model.cells.build_cell`).

    Returns
    -------
    list of dict
        Plain dicts (picklable, JSON-ready).
    """
    v = np.asarray(vertices, dtype=float)
    cell = cell_or_built(v, outlet, goal, params, cell)
    rng = np.random.default_rng(seed)
    n = len(v)
    nin, _, e, _ = face_frame(v)
    fr = rng.uniform(0.05, 0.95, size=(n_samples // n + 1, n))
    pts = v[None] + fr[..., None] * e[None]
    inner = rng.dirichlet(np.ones(n), size=n_samples) @ v
    if outlet is None:  # the goal itself is the field's zero
        inner = inner[np.hypot(*(inner - goal).T) > 1e-6 * np.sqrt(polygon_area(v))]
    both = cell.field(np.concatenate([pts.reshape(-1, 2), inner]), kind="gradient")  # one call: pointwise
    X, X_inner = both[:pts.size // 2].reshape(pts.shape), both[pts.size // 2:]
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
    speed = np.hypot(*X_inner.T)
    smin = float(speed.min())
    ok = smin > 0 and np.all(np.isfinite(speed))
    res.append({"name": "field.no_critical_point", "status": "estimated" if ok else "falsified",
                "method": f"{len(inner)} interior samples of the gradient field",
                "message": "no zero of X found inside" if ok else "X vanishes or is not finite inside",
                "evidence": {"samples": int(len(inner)), "min_speed": smin}})
    return res


def cell_savable_check(vertices, outlet, goal, params: dict, *, U_max: float, V_max: float, degree: int = 4,
                       seed: int = 0, slices: bool = True, cell=None) -> dict:
    r"""Return the savable-set estimate of one cell (run in a worker): SOS containment, sampled savability.

    Parameters
    ----------
    vertices, outlet, goal, params
        The cell as plain data, as :func:`cell_field_checks`.
    U_max, V_max : float, keyword-only
        Acceleration and speed limits.
    degree : int, keyword-only
        Degree of the SOS certificate.
    seed : int, keyword-only
    slices : bool, keyword-only
        Also compute the slice-figure data.
    cell : potnav.cell.Cell, optional, keyword-only
        As :func:`cell_field_checks`.

    Returns
    -------
    dict
        ``checks``: ``[savable.sos check]`` (plain dicts); ``savable``: the cell's certificate
        entry (:meth:`verify.savable.estimate.SavableReport.entry`); ``slices``: the slice-figure data
        (:func:`verify.savable.slices.savable_slices`, numpy arrays) or ``None``.
    """
    from verify.savable.estimate import estimate_savable
    from verify.savable.slices import savable_slices

    cell = cell_or_built(vertices, outlet, goal, params, cell)
    rep = estimate_savable(cell, U_max=U_max, V_max=V_max, degree=degree, seed=seed,
                           **{k: (list(v) if isinstance(v, tuple) else v) for k, v in SAVABLE_DEFAULTS.items()})
    return {"checks": [rep.check().to_dict()], "savable": plain(rep.entry()),
            "slices": savable_slices(cell, rep) if slices else None}


#: Sampling of the per-cell savable estimate: training and fresh samples, training-label buffer,
#: held-out samples that calibrate the level, and the solvers tried in order.
SAVABLE_DEFAULTS = {"n_train": 600, "n_fresh": 2000, "label_margin": 0.2, "n_calibrate": 1000,
                    "solver": ("CLARABEL", "SCS")}



@dataclass(frozen=True)
class CellTask:
    """One cell's work for a worker, as plain data (nothing but numbers crosses processes).

    Attributes
    ----------
    vertices : list, shape (n, 2)
    outlet : int or None
        Outlet face; ``None`` for the goal cell.
    goal : list, shape (2,)
    params : dict
        The deployment's parameters, with the cell's ``speed_profile`` fields if any.
    seed : int
        The cell's seed (its index).
    limits : tuple (V_max, U_max) or None
        With limits: the savable-set estimate and its hand-off data.
    gain : dict or None
        Gain options (:data:`GAIN_DEFAULTS`): certify the minimum gain.
    kind : str
        Field variant of the gain bound.
    fields : bool
        Run :func:`cell_field_checks`.
    slices : bool
        Also compute the savable-set slices for figures.
    edecay : dict or None
        Options of :func:`cell_edecay`: certify Lemma 3.4 by the velocity-error route.
    K : float
        The velocity-regulation gain.
    cell : potnav.cell.Cell or None
        The cell built once by the parent (its speed profile included; picklable, about 2 kB):
        the worker uses it instead of rebuilding the cell from the plain data.
    shared_cell : bool
        The cell is the worker's ``verify.workers.shared()[seed]`` (the deployment's cells, given
        once to each worker of certify's own process pool) instead of ``cell``.
    """

    vertices: list
    outlet: int | None
    goal: list
    params: dict
    seed: int
    limits: tuple | None = None
    gain: dict | None = None
    kind: str = "unit"
    fields: bool = True
    slices: bool = False
    edecay: dict | None = None
    K: float = 20.0
    cell: Any = None
    shared_cell: bool = False


def run_cell_chunk(tasks) -> list[dict]:
    """Run several :class:`CellTask` in one worker call (one pickling and one scheduling round trip a chunk).

    Parameters
    ----------
    tasks : sequence of CellTask

    Returns
    -------
    list of dict
        :func:`run_cell_task` of each, in order.

    Examples
    --------
    >>> sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> [len(r["checks"]) for r in run_cell_chunk([CellTask(sq, 2, [0.5, 2.0], {}, 0), CellTask(sq, 1, [2.0, .5], {}, 1)])]
    [2, 2]
    """
    return [run_cell_task(t) for t in tasks]


def run_cell_task(task: CellTask) -> dict:
    """Run one :class:`CellTask`: ``{"checks": [...], "entry": {...}}`` plus ``slices``, ``gain``, ``edecay``.

    Parameters
    ----------
    task : CellTask
        The cell (plain data, its prebuilt cell or the worker's shared one) and the work asked.

    Returns
    -------
    dict
        ``checks``: plain check dicts (the field checks, ``savable.sos`` with limits);
        ``entry``: the cell's certificate entry (``savable``, ``gain``, ``edecay`` as run);
        ``slices`` (with limits), ``gain`` (:func:`cell_gain`) and ``edecay``
        (:func:`cell_edecay`) when asked.

    Examples
    --------
    >>> out = run_cell_task(CellTask([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 2.0], {}, 0))
    >>> sorted(out), [c["status"] for c in out["checks"]]
    (['checks', 'entry'], ['estimated', 'estimated'])
    """
    vertices, outlet, goal, params, seed = task.vertices, task.outlet, task.goal, task.params, task.seed
    cell = shared()[seed] if task.shared_cell else task.cell
    cell = cell_or_built(vertices, outlet, goal, params, cell)  # built once here when the parent sent none
    out = {"checks": cell_field_checks(vertices, outlet, goal, params, seed=seed, cell=cell) if task.fields else [],
           "entry": {}}
    if task.limits is not None:
        V_max, U_max = task.limits
        sv = cell_savable_check(vertices, outlet, goal, params, U_max=U_max, V_max=V_max, seed=seed,
                                slices=task.slices, cell=cell)
        out["checks"] += sv["checks"]
        out["entry"]["savable"] = sv["savable"]
        out["slices"] = sv["slices"]
    if task.gain is not None:
        out["gain"] = cell_gain(vertices, outlet, goal, params, kind=task.kind, seed=seed, cell=cell, **task.gain)
        if out["gain"] is not None:
            out["entry"]["gain"] = out["gain"]
    if task.edecay is not None:
        opts = dict(task.edecay)
        g = out.get("gain")
        if g is not None and g["field"] == "gradient" and isinstance(g["K_min"], float) and "gain" not in opts:
            opts["gain_entry"] = g  # compare with the orientation route just certified, no second search
        out["edecay"] = cell_edecay(vertices, outlet, goal, params, K=task.K, seed=seed, cell=cell, **opts)
        if out["edecay"] is not None:
            out["entry"]["edecay"] = out["edecay"]
    return out
