r"""The per-cell work of ``potnav certify``: one frozen :class:`CellTask` in, plain data out.

A worker gets a :class:`CellTask` (numbers only), rebuilds its cell
(:func:`verify.model.cells.build_cell`) and runs the field checks, the savable-set estimate,
the gain bound and the velocity-error certificate that the task asks for.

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

from potnav.arrays import as_real
from potnav.errors import InputError
from potnav.polygon import face_frame, polygon_area, shortest_face
from verify.gain.bound import DEFAULT_MAX_BOXES
from verify.model.cells import build_cell
from verify.result import CheckResult, Status, plain
from verify.workers import shared

__all__ = ["CellTask", "run_cell_task", "run_cell_chunk", "cell_field_checks", "cell_savable_check", "cell_gain", "cell_edecay",
           "gain_check", "edecay_check", "check_gain_options", "GAIN_DEFAULTS", "MAX_DELTA_FRAC", "SAVABLE_DEFAULTS"]


def _cell(vertices, outlet, goal, params: dict, cell):
    """Return ``cell`` when given (built once by the parent), else the cell rebuilt from the plain data."""
    return build_cell(vertices, outlet, goal, params) if cell is None else cell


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
    cell = _cell(v, outlet, goal, params, cell)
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

    cell = _cell(vertices, outlet, goal, params, cell)
    rep = estimate_savable(cell, U_max=U_max, V_max=V_max, degree=degree, seed=seed,
                           **{k: (list(v) if isinstance(v, tuple) else v) for k, v in SAVABLE_DEFAULTS.items()})
    return {"checks": [rep.check().to_dict()], "savable": plain(rep.entry()),
            "slices": savable_slices(cell, rep) if slices else None}


#: Sampling of the per-cell savable estimate: training and fresh samples, training-label buffer,
#: held-out samples that calibrate the level, and the solvers tried in order.
SAVABLE_DEFAULTS = {"n_train": 600, "n_fresh": 2000, "label_margin": 0.2, "n_calibrate": 1000,
                    "solver": ("CLARABEL", "SCS")}


#: Default domain of the gain certificate (Omega of MATH §6): delta as a fraction of the
#: cell's shortest face, orientation range (radians), speed ratio |q_dot|/|X|, target gap and
#: the search's work budget (boxes evaluated, never seconds: same inputs, same status on any machine).
GAIN_DEFAULTS = {"delta_frac": 0.1, "goal_delta_frac": 0.1, "theta_lo": 0.1, "theta_hi": 1.5,
                 "speed_ratio": (0.5, 2.0), "rtol": 0.05,
                 "max_boxes": DEFAULT_MAX_BOXES}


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


def _positive_int(opts: dict, key: str) -> int:
    v = opts[key]
    ok = not isinstance(v, bool) and isinstance(v, (int, np.integer, float)) and np.isfinite(v) and v == int(v)
    if not ok or v < 1:
        raise InputError(f"gain option {key} must be a positive integer, got {v!r}")
    return int(v)


def check_gain_options(gain: dict) -> dict:
    r"""Return the gain options over :data:`GAIN_DEFAULTS`, validated (before any work).

    ``0 < delta_frac, goal_delta_frac < 1/2`` (:data:`MAX_DELTA_FRAC`; a cell whose
    domain is still empty is reported by :func:`verify.gain.bound.gain_bound`),
    ``0 < theta_lo <= theta_hi <= pi/2``, ``0 < speed_ratio lo <= hi < inf``,
    ``rtol > 0`` (finite) and ``max_boxes`` a positive integer.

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
    opts["rtol"] = _finite_in(opts, "rtol", 0.0, np.inf)
    opts["max_boxes"] = _positive_int(opts, "max_boxes")
    try:
        lo, hi = (float(v) for v in opts["speed_ratio"])
    except (TypeError, ValueError):
        raise InputError(f"gain option speed_ratio must be a pair (lo, hi), got {opts['speed_ratio']!r}") from None
    if not 0 < lo <= hi < np.inf:
        raise InputError(f"need 0 < speed_ratio lo <= hi < inf, got ({lo:g}, {hi:g})")
    opts["speed_ratio"] = (lo, hi)
    return opts


def cell_gain(vertices, outlet, goal, params: dict, *, kind: str, seed: int = 0, cell=None,
              delta_frac: float = GAIN_DEFAULTS["delta_frac"], goal_delta_frac: float = GAIN_DEFAULTS["goal_delta_frac"],
              theta_lo: float = GAIN_DEFAULTS["theta_lo"], theta_hi: float = GAIN_DEFAULTS["theta_hi"],
              speed_ratio: tuple = GAIN_DEFAULTS["speed_ratio"], rtol: float = GAIN_DEFAULTS["rtol"],
              max_boxes: int = GAIN_DEFAULTS["max_boxes"]) -> dict:
    r"""Return the sound minimum gain of one cell (run in a worker), as plain data.

    The goal cell's domain also excludes the ball of radius ``goal_delta_frac`` times the
    shortest face around the goal (``domain["goal_delta"]``), where its field vanishes.

    Parameters
    ----------
    vertices, outlet, goal, params
        The cell as plain data, as :func:`cell_field_checks`.
    kind : str, keyword-only
        Field variant.
    seed : int, keyword-only
        Seed of the falsifier's starts.
    cell : potnav.cell.Cell, optional, keyword-only
        As :func:`cell_field_checks`.
    delta_frac, goal_delta_frac : float, keyword-only
        Radii of the discs excluded around the vertices and (goal cell) the goal, as fractions
        of the cell's shortest face, in ``(0, MAX_DELTA_FRAC)``.
    theta_lo, theta_hi : float, keyword-only
        Orientation-error range of the domain Omega, radians.
    speed_ratio : (float, float), keyword-only
        Range of ``|q_dot| / |X|`` on Omega.
    rtol : float, keyword-only
        Relative gap at which the search stops.
    max_boxes : int, keyword-only
        The search's work budget in boxes.  (Every default is :data:`GAIN_DEFAULTS`'s;
        :func:`check_gain_options` checks the values.)
    """
    from verify.checks.outlet_proof import field_parameters
    from verify.gain.bound import gain_bound

    opts = check_gain_options({"delta_frac": delta_frac, "goal_delta_frac": goal_delta_frac, "theta_lo": theta_lo,
                               "theta_hi": theta_hi, "speed_ratio": speed_ratio, "rtol": rtol,
                               "max_boxes": max_boxes})
    cell = _cell(vertices, outlet, goal, params, cell)
    v = cell.vertices
    shortest = shortest_face(v)
    extra = {"goal_delta": opts["goal_delta_frac"] * shortest} if cell.is_goal else {}
    bound = gain_bound(cell, delta=opts["delta_frac"] * shortest, theta_lo=opts["theta_lo"],
                       theta_hi=opts["theta_hi"], speed_ratio=tuple(opts["speed_ratio"]), kind=kind,
                       rtol=opts["rtol"], max_boxes=opts["max_boxes"], seed=seed, **extra)
    doc = bound.to_dict()
    doc["domain"]["delta_frac"] = opts["delta_frac"]
    doc["field_parameters"] = field_parameters(cell)  # what verify.recheck re-evaluates the leaves with
    if cell.is_goal:
        doc["domain"]["goal_delta_frac"] = opts["goal_delta_frac"]
    return doc


def gain_check(i: int, g: dict) -> CheckResult:
    """Return cell ``i``'s ``gain.orientation`` check from its gain result ``g`` (plain data).

    Parameters
    ----------
    i : int
        The cell's index.
    g : dict
        The cell's gain bound as plain data: ``status``, ``method``, ``K_min``, ``K_found``,
        ``gap``, ``field``, ``domain``, ``seconds`` and, without a bound, ``message``.
    """
    status = Status.parse(g["status"])
    msg = (f"K_min = {g['K_min']:.6g} (falsifier {g['K_found']:.6g}, gap {g['gap']:.2%}) on the stated domain"
           if isinstance(g["K_min"], float) else g["message"])
    keys = ("K_min", "K_found", "gap", "field", "domain", "seconds", "boxes", "max_boxes")
    return CheckResult("gain.orientation", status, g["method"], msg, {k: g[k] for k in keys if k in g}, cells=(i,))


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

    Examples
    --------
    >>> out = run_cell_task(CellTask([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 2.0], {}, 0))
    >>> sorted(out), [c["status"] for c in out["checks"]]
    (['checks', 'entry'], ['estimated', 'estimated'])
    """
    vertices, outlet, goal, params, seed = task.vertices, task.outlet, task.goal, task.params, task.seed
    cell = shared()[seed] if task.shared_cell else task.cell
    cell = _cell(vertices, outlet, goal, params, cell)  # built once here when the parent sent none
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


#: Keywords of :func:`verify.edecay.certificate.edecay_certificate` that :func:`cell_edecay` passes on
#: (``None``: that function's default).
EDECAY_OPTIONS = ("delta_e", "delta_e_frac", "levels", "rtol", "gamma_rtol", "grid", "batch", "max_boxes",
                  "falsifier_starts", "falsifier_maxiter", "consistency_rtol")


def cell_edecay(vertices, outlet, goal, params: dict, *, K: float, seed: int = 0, cell=None,
                K_factors: tuple = (0.25, 0.5, 1.0, 2.0, 4.0), compare: bool = True, n_states: int = 2000,
                speed_ratio: tuple = (0.25, 4.0), gain: dict | bool | None = None, gain_entry: dict | None = None,
                delta_e: float | None = None, delta_e_frac: float | None = None, levels: int | None = None,
                rtol: float | None = None, gamma_rtol: float | None = None, grid: int | None = None,
                batch: int | None = None, max_boxes: int | None = None, falsifier_starts: int | None = None,
                falsifier_maxiter: int | None = None, consistency_rtol: float | None = None) -> dict | None:
    r"""Return the velocity-error certificate of one cell as plain data (run in a worker); ``None`` for the goal cell.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
    outlet : int or None
    goal : array_like, shape (2,)
    params : dict
        Deployment parameters (``V_b``, ``eps_frac``, ``goal_a``).
    cell : potnav.cell.Cell, optional, keyword-only
        As :func:`cell_field_checks`.
    K : float, keyword-only
        The deployment's gain; the comparison runs at ``K * K_factors`` and, when the
        orientation route gives a finite ``K_min``, at ``1.01 K_min`` and ``2 K_min``.
    seed : int, keyword-only
        Seed of the falsifier and of the compared states.
    K_factors : tuple of float, keyword-only
        The comparison's gains, as multiples of ``K``.
    compare : bool, keyword-only
        Compare the velocity-error route with the orientation route on sampled states.
    n_states : int, keyword-only
        States of the comparison.
    speed_ratio : (float, float), keyword-only
        Range of ``|q_dot| / |X|`` of the compared states.
    gain : dict or False or None, keyword-only
        Options of :func:`cell_gain` (over :data:`GAIN_DEFAULTS`) for the orientation route,
        gradient field; ``False`` skips it.
    gain_entry : dict or None, keyword-only
        A gradient-field :meth:`verify.gain.bound.GainBound.to_dict` already computed for this
        cell, used instead of a new search.
    delta_e, delta_e_frac, levels, rtol, gamma_rtol, grid, batch, max_boxes, falsifier_starts, falsifier_maxiter, consistency_rtol : keyword-only
        Options of :func:`verify.edecay.certificate.edecay_certificate` (:data:`EDECAY_OPTIONS`;
        ``None``: its default).

    Returns
    -------
    dict or None
        :meth:`EDecayCertificate.to_dict` plus ``K`` and ``comparison``.

    Examples
    --------
    >>> d = cell_edecay([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 2.0], {"V_b": 1.0}, K=5.0,
    ...                 levels=4, rtol=0.3, falsifier_starts=0, compare=False)
    >>> d["status"], d["field"], d["K"]
    ('proven', 'gradient', 5.0)
    >>> cell_edecay([[0, 0], [1, 0], [1, 1], [0, 1]], None, [0.5, 0.5], {}, K=5.0) is None
    True
    """
    from verify.edecay.certificate import edecay_certificate
    from verify.edecay.compare import compare_routes
    from verify.gain.bound import GainBound

    if outlet is None:
        return None
    K = as_real(K, name="K", positive=True)
    given = dict(delta_e=delta_e, delta_e_frac=delta_e_frac, levels=levels, rtol=rtol, gamma_rtol=gamma_rtol,
                 grid=grid, batch=batch, max_boxes=max_boxes, falsifier_starts=falsifier_starts,
                 falsifier_maxiter=falsifier_maxiter, consistency_rtol=consistency_rtol)
    gain_opts = {} if gain is None else gain
    cell = _cell(vertices, outlet, goal, params, cell)
    cert = edecay_certificate(cell, **{k: v for k, v in given.items() if v is not None})
    doc = cert.to_dict()
    doc["K"] = K
    if compare:
        g = None
        if gain_entry is None and gain_opts is not False:  # the orientation route, as certify runs it
            gain_entry = cell_gain(vertices, outlet, goal, params, kind="gradient", seed=seed, cell=cell, **gain_opts)
        if gain_entry is not None:
            if gain_entry.get("field") != "gradient":
                raise InputError(f"the comparison needs the gradient field's gain entry, got {gain_entry.get('field')!r}")
            g = GainBound.from_dict(gain_entry)
        Ks = [K * float(f) for f in K_factors]
        if g is not None and np.isfinite(g.K_min) and g.K_min > 0:
            Ks += [1.01 * g.K_min, 2.0 * g.K_min]  # where the orientation route starts to certify
        doc["comparison"] = compare_routes(cert, K_values=sorted(Ks), gain=g, n_states=n_states,
                                           speed_ratio=speed_ratio, seed=seed)
        if g is not None:
            doc["comparison"]["gain"] = {k: gain_entry[k] for k in ("K_min", "K_found", "status", "domain")}
    return doc


def edecay_check(doc: dict, i: int) -> CheckResult:
    r"""Return the :class:`verify.result.CheckResult` ``gain.edecay`` of cell ``i`` from :func:`cell_edecay`'s dict.

    Examples
    --------
    >>> d = cell_edecay([[0, 0], [1, 0], [1, 1], [0, 1]], 2, [0.5, 2.0], {}, K=5.0, levels=4, rtol=0.3,
    ...                 falsifier_starts=0, compare=False)
    >>> r = edecay_check(d, 0)
    >>> r.name, r.status, r.cells
    ('gain.edecay', 'proven', (0,))
    """
    m_lo = doc["m_lo"]
    msg = (f"m_lo from {m_lo[-1]:.6g} to {m_lo[0]:.6g} on {len(m_lo)} levels, gap {doc['gap']:.2%}; "
           f"exit-ball radius {doc['domain']['delta_e']:.3g}" if doc["status"] == "proven" else doc["message"])
    keys = ("m_lo", "m_found", "gap", "domain", "converged", "seconds")
    return CheckResult("gain.edecay", doc["status"], doc["method"], msg, {k: doc[k] for k in keys}, cells=(i,))
