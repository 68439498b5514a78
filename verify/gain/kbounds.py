r"""Figure data of the per-cell K-bounds report (``potnav kbounds``), as plain data for :mod:`reports.kbounds`.

Notation
--------
===========  ===================================================================
``K_min``    certified bound of :math:`\sup_\Omega A/B` of a cell (:mod:`verify.gain.bound`)
``K_found``  the falsifier's largest value, its state is the cell's *worst state*
``Omega``    the cell's certified domain (``domain`` of its gain entry)
===========  ===================================================================

Everything here reads a certificate document (:func:`verify.certify.driver.certify` with
``gain=...``) and recomputes only what a figure needs: the pointwise required gain on a
grid (a sampled estimate, :func:`verify.gain.bound.required_gain_map`) and the curves
:math:`K_{\min}(\delta)`, :math:`K_{\min}(\vartheta_{lo})` (sound bounds,
:func:`verify.gain.bound.gain_curve_delta`, :func:`verify.gain.bound.gain_curve_theta`).
"""

from __future__ import annotations

import logging

__all__ = ["gain_cells", "gain_maps", "gain_curves"]

log = logging.getLogger(__name__)


def gain_cells(doc: dict) -> list[dict]:
    """Cell entries of ``doc`` that carry a numeric ``K_min``, largest ``K_min`` first (ties: lower id).

    Parameters
    ----------
    doc : dict
        A certificate document (plain data) with a ``cells`` list; entries without a
        ``gain`` entry or with a non-float ``K_min`` (e.g. ``"inf"``) are left out.

    Returns
    -------
    list of dict
        The kept cell entries themselves (not copies), sorted.
    """
    cells = [c for c in doc["cells"] if c.get("gain") and isinstance(c["gain"]["K_min"], float)]
    return sorted(cells, key=lambda c: (-c["gain"]["K_min"], c["id"]))


def _cell_of(doc: dict, entry: dict):
    from verify.model.cells import build_cell

    return build_cell(entry["vertices"], entry["outlet"], doc["inputs"].get("attractor", doc["inputs"]["goal"]),
                      doc["parameters"])


def _domain_options(entry: dict) -> dict:
    d = entry["gain"]["domain"]
    opts = dict(theta_hi=d["theta_hi"], speed_ratio=tuple(d["speed_ratio"]), kind=entry["gain"]["field"])
    if "goal_delta" in d:
        opts["goal_delta"] = d["goal_delta"]
    return opts


def gain_maps(doc: dict, *, max_cells: int = 24, n: int = 48, n_theta: int = 24, progress=None) -> list[dict]:
    """Heat-map data of the pointwise required gain, one dict per cell, for the ``max_cells`` largest ``K_min``.

    Each dict has ``cell``, ``vertices``, ``x``, ``y``, ``K`` (``(n, n)``, ``nan`` outside
    ``Omega``), ``worst`` (``(q, q_dot)`` of the falsifier) and ``title``.  ``progress(done,
    total)`` is called after each cell.

    Parameters
    ----------
    doc : dict
        A certificate document with gain entries (:func:`gain_cells`).
    max_cells : int, keyword-only
        How many cells to map, those of largest ``K_min``.
    n : int, keyword-only
        Grid points per axis of each map.
    n_theta : int, keyword-only
        Samples of the orientation error per grid point (the map is an estimate).
    progress : callable or None, keyword-only
        Called as ``progress(done, total)`` after each cell; ``None``: silent.

    Returns
    -------
    list of dict
        One map per chosen cell, in :func:`gain_cells` order.
    """
    from verify.gain.curves import required_gain_map

    out = []
    chosen = gain_cells(doc)[:max_cells]
    for entry in chosen:
        g = entry["gain"]
        d = g["domain"]
        m = required_gain_map(_cell_of(doc, entry), delta=d["delta"], theta_lo=d["theta_lo"], n=n, n_theta=n_theta,
                              **_domain_options(entry))
        out.append({"cell": entry["id"], "vertices": entry["vertices"], "x": m.x, "y": m.y, "K": m.K,
                    "worst": (g["worst_state"]["q"], g["worst_state"]["q_dot"]),
                    "title": f"cell {entry['id']}: required K (estimate); K_min = {g['K_min']:.4g}"})
        if progress is not None:
            progress(len(out), len(chosen))
    return out


def gain_curves(doc: dict, *, max_cells: int = 1, steps: int = 3, rtol: float = 0.2,
                max_boxes: int = 400_000) -> list[dict]:
    r"""Curves :math:`K_{\min}(\delta)` and :math:`K_{\min}(\vartheta_{lo})` for the ``max_cells`` largest ``K_min``.

    Each limit starts at the certified domain's value and is halved ``steps - 1`` times; each
    bound's search has a work budget of ``max_boxes`` boxes (never seconds).
    Returns one dict per cell: ``cell``, ``title`` and ``curves`` (``limit``, ``values``,
    ``K_min``, ``K_found``, ``rate``, ``unbounded``).

    Parameters
    ----------
    doc : dict
        The certificate document; each cell's ``domain`` gives the starting limits.
    max_cells : int, keyword-only
        Number of cells (largest ``K_min`` first) to compute curves for.
    steps : int, keyword-only
        Points per curve: the limits ``v, v/2, ..., v/2**(steps-1)``.
    rtol : float, keyword-only
        Requested relative gap ``(K_min - K_found) / |K_found|`` of each bound (:attr:`verify.gain.bound.GainBound.gap`).
    max_boxes : int, keyword-only
        Work budget of each bound's branch and bound, in boxes.

    Returns
    -------
    list of dict
        Two curves per cell (``delta`` then ``theta_lo``), as plain lists and floats.
    """
    from verify.gain.curves import gain_curve_delta, gain_curve_theta

    out = []
    for entry in gain_cells(doc)[:max_cells]:
        cell = _cell_of(doc, entry)
        d = entry["gain"]["domain"]
        common = dict(rtol=rtol, max_boxes=max_boxes, falsifier_starts=2, **_domain_options(entry))
        halve = [0.5**k for k in range(steps)]
        cd = gain_curve_delta(cell, [d["delta"] * h for h in halve], theta_lo=d["theta_lo"], **common)
        ct = gain_curve_theta(cell, [d["theta_lo"] * h for h in halve], delta=d["delta"], **common)
        curves = [{"limit": c.limit, "values": c.values.tolist(), "K_min": c.K_min.tolist(),
                   "K_found": c.K_found.tolist(), "rate": float(c.rate), "unbounded": bool(c.unbounded)}
                  for c in (cd, ct)]
        log.info("curves of cell %d: rates %s", entry["id"], [round(c["rate"], 3) for c in curves])
        out.append({"cell": entry["id"], "title": f"cell {entry['id']}", "curves": curves})
    return out
