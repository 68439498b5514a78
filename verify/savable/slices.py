r"""Savable-set slices for figures: exact braking set, sampled labels and the SOS estimate on a q-grid.

For a cell and its :class:`verify.savable.estimate.SavableReport`, :func:`savable_slices` evaluates on a
grid of positions, at a few fixed speeds and headings, the exact braking savable set (closed
form, :func:`verify.savable.estimate.label_closed_form`), the margin of MATH §5's set ``B``
(:func:`potnav.save.braking_margin`) and the SOS estimate's :math:`p - \text{level}`, plus the
training samples near each slice; :func:`reports.figures.plot_savable_slices` draws them.

Notation
--------
==============  ===================================================================
symbol          meaning
==============  ===================================================================
``q``           position on the grid ``(ny, nx, 2)``
``speed``       fixed :math:`\|\dot q\|` of a slice (a fraction of ``V_max``)
``heading``     fixed direction of :math:`\dot q` (radians)
``U_max``       acceleration limit; ``V_max`` speed limit
``p``           the SOS estimate's polynomial; ``{p >= level}`` the estimate
==============  ===================================================================
"""

from __future__ import annotations


import numpy as np

from potnav.errors import InputError
from potnav.save import braking_margin
from verify.savable.estimate import SavableReport
from verify.savable.labels import label_closed_form

__all__ = ["slice_headings", "savable_slices"]


def slice_headings(cell) -> tuple[float, float]:
    r"""Two headings (radians, in :math:`[0, 2\pi)`) for slices: out through the reference face, and back.

    The reference face is the outlet (face 0 in the goal cell); the first heading is its
    outward normal (toward the outlet), the second the opposite one (toward the inlets).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell (its reference face: the outlet, face 0 in the goal cell).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> [round(h, 6) for h in slice_headings(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=1))]
    [0.0, 3.141593]
    """
    face = 0 if cell.outlet is None else int(cell.outlet)
    n = np.asarray(cell.normals, dtype=float)[int(cell.face_line[face])]
    h = float(np.arctan2(-n[1], -n[0])) % (2 * np.pi)
    return h, (h + np.pi) % (2 * np.pi)


def savable_slices(cell, report: SavableReport, *, speeds=(0.25, 0.5, 0.75, 1.0), headings=None,
                   n_grid: int = 64, heading_window: float = np.pi / 8, speed_window: float = 0.125) -> dict:
    r"""Fixed-velocity slices of the savable sets over the cell's q-plane (data for a figure).

    For every heading :math:`h` and speed :math:`s = f\,V_{\max}` (``f`` in ``speeds``) the
    velocity is :math:`\dot q = s(\cos h, \sin h)` and, on an ``n_grid`` square grid over the
    cell's bounding box (``nan``/``False`` outside the cell):

    * ``exact``: savable by braking at ``U_max`` (:func:`label_closed_form`, the exact set);
    * ``braking``: the margin of the MATH §5 set ``B`` (:func:`potnav.save.braking_margin`,
      ``B`` is where it is ``>= 0``; an inner estimate of the exact set);
    * ``sos``: :math:`p - \mathrm{level}` of the SOS estimate (``None`` if uncertified), whose
      zero contour bounds the estimate;
    * ``dots``/``dot_savable``: the training samples whose heading is within
      ``heading_window`` and speed within ``speed_window`` :math:`V_{\max}` of the slice, with
      their labels.

    Parameters
    ----------
    cell : Cell
    report : SavableReport
        From :func:`estimate_savable` (its training samples and estimate).
    speeds : sequence of float, keyword-only
        Fractions of :math:`V_{\max}`.
    headings : sequence of float, optional, keyword-only
        Radians; default :func:`slice_headings`.
    n_grid : int, keyword-only
    heading_window, speed_window : float, keyword-only

    Returns
    -------
    dict
        ``grid_x``, ``grid_y`` ``(n_grid, n_grid)``, ``inside`` bool, ``U_max``, ``V_max``,
        ``level`` and ``panels``: a list (headings outer, speeds inner) of dicts ``speed``,
        ``heading``, ``exact`` (bool grid), ``braking``, ``sos`` (float grids; ``sos`` ``None``
        if uncertified),
        ``dots`` ``(k, 2)``, ``dot_savable`` ``(k,)``.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> from verify.savable.estimate import estimate_savable
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> rep = estimate_savable(cell, U_max=1.0, V_max=1.0, degree=2, n_train=100, n_fresh=100)
    >>> sl = savable_slices(cell, rep, speeds=(1.0,), n_grid=11)
    >>> len(sl["panels"]), sl["panels"][0]["exact"].shape
    (2, (11, 11))
    """
    est = report.estimate
    V, U = est.V_max, report.U_max
    if report.q is None:
        raise InputError("the report carries no training samples")
    heads = slice_headings(cell) if headings is None else tuple(float(h) for h in headings)
    v = np.asarray(cell.vertices, dtype=float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n_grid), np.linspace(lo[1], hi[1], n_grid))
    g = np.stack([gx, gy], axis=-1)
    inside = cell.contains(g)
    sp = np.hypot(*np.asarray(report.qdot).T)
    ang = np.arctan2(report.qdot[:, 1], report.qdot[:, 0])
    panels = []
    for h in heads:
        w = np.array([np.cos(h), np.sin(h)])
        near_h = np.abs(np.angle(np.exp(1j * (ang - h)))) <= heading_window
        for f in speeds:
            qd = np.broadcast_to(f * V * w, g.shape)
            sos = None
            if est.certified:
                sos = np.where(inside, est.value(g, qd) - max(est.level, 0.0), np.nan)
            near = near_h & (np.abs(sp - f * V) <= speed_window * V)
            panels.append({
                "speed": float(f * V), "heading": float(h),
                "exact": label_closed_form(cell, g, qd, U_max=U) & inside,
                "braking": braking_margin(cell, g, qd, U_max=U),
                "sos": sos, "dots": np.array(report.q[near]), "dot_savable": np.array(report.labels[near]),
            })
    return {"grid_x": gx, "grid_y": gy, "inside": inside, "U_max": U, "V_max": V, "level": est.level,
            "panels": panels}
