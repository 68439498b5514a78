r"""The gain bound and the velocity-error certificate of one cell, for ``potnav certify``'s workers.

:func:`cell_gain` and :func:`cell_edecay` run in a worker (:mod:`verify.certify.cells` calls
them for a :class:`~verify.certify.cells.CellTask`); :func:`gain_check` and :func:`edecay_check`
turn their plain results into the certificate's ``gain.orientation`` and ``gain.edecay`` checks;
:func:`check_gain_options` validates the user's ``--gain`` options where they enter.

Notation
--------
===========  ===========================================================
``K``        velocity-regulation gain
``K_min``    the sound minimum gain of the cell (MATH §6)
``delta``    radius of the balls about the cell's exit vertices left out of Omega
``vertices`` the cell's polygon, shape (n, 2); ``outlet`` its outlet face (``None``: goal cell)
``params``   the deployment's parameters (``V_b``, ``eps_frac``, ...)
===========  ===========================================================
"""

from __future__ import annotations

import numpy as np

from potnav.arrays import as_real
from potnav.errors import InputError
from potnav.polygon import shortest_face
from verify.gain.bound import DEFAULT_MAX_BOXES
from verify.model.cells import build_cell
from verify.result import CheckResult, Status

__all__ = ["cell_or_built", "cell_gain", "cell_edecay", "gain_check", "edecay_check", "check_gain_options",
           "GAIN_DEFAULTS", "MAX_DELTA_FRAC", "EDECAY_OPTIONS"]


def cell_or_built(vertices, outlet, goal, params: dict, cell):
    """Return ``cell`` when given (built once by the parent), else the cell rebuilt from the plain data.

    Parameters
    ----------
    vertices : (n, 2) array_like
        The cell's polygon.
    outlet : int or None
        Outlet face index (``None``: the goal cell).
    goal : (2,) array_like
        The goal (the goal cell's attractor).
    params : dict
        The deployment's parameters.
    cell : potnav.cell.Cell or None
        The prebuilt cell, or ``None``.
    """
    return build_cell(vertices, outlet, goal, params) if cell is None else cell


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

    Parameters
    ----------
    gain : dict
        Gain options, a subset of the keys of :data:`GAIN_DEFAULTS` (``delta_frac``,
        ``goal_delta_frac``: fractions of the cell's shortest face; ``theta_lo``, ``theta_hi``:
        radians; ``speed_ratio``: a pair; ``rtol``; ``max_boxes``).

    Returns
    -------
    dict
        Every key of :data:`GAIN_DEFAULTS`, the values converted (floats, an int
        ``max_boxes``, a tuple ``speed_ratio``) and the others at their defaults.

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
    cell = cell_or_built(vertices, outlet, goal, params, cell)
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
    cell = cell_or_built(vertices, outlet, goal, params, cell)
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

    Parameters
    ----------
    doc : dict
        :func:`cell_edecay`'s result (not ``None``): ``status``, ``method``, ``m_lo``,
        ``m_found``, ``gap``, ``domain``, ``converged``, ``seconds`` and, unless proven,
        ``message``.
    i : int
        The cell's index.

    Returns
    -------
    CheckResult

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
