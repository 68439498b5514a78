r"""SpaceEx (SX format) export of the hybrid automaton, self-contained, and a reader of SX models.

The export is a model other verifiers load (HyST and, through it, Flow*, dReach,
HyCreate, HyComp, pysim).  The JSON automaton (:mod:`verify.automaton`) stays the
lossless form; the SX model is its closed-form rendering for a deployment.

Model
-----
==========================  ====================================================
base component ``<name>``   state ``x, y, vx, vy``; one location per (mode, piece)
network ``<name>_sys``      binds the base component ``as="<name>"``, so
                            ``loc(<name>) == c3_nominal`` resolves; the cfg's
                            ``system``
location ``c<i>_<policy>``  the mode outside the centre blend (or the Save mode,
                            whose flow does not use the field); ``..._centre``
                            inside it (:mod:`verify.closed_form`)
``<flow>``                  closed form in ``x, y, vx, vy`` (``+ - * / ^ sqrt``)
``<invariant>``             cell (``n.q + c >= 0`` per line), piece, domain and
                            the urgency conjunct (below); all non-strict
``<guard>``                 target domain and piece (the target cell's field);
                            outlets: ``n.q + c <= 0`` (at or past the outlet
                            line: a half-space, with the invariant ``>= 0``),
                            the segment bounds and ``n.v <= 0``
``<assignment>``            identity
==========================  ====================================================

Semantics.  potnav's automaton switches *up* as soon as a higher domain holds (urgency)
and takes the first enabled transition (priority).  SpaceEx's semantics are *may*
semantics; the export encodes both through invariants: Save holds only while
``|v|^2 >= V_max^2`` (it must leave once the intermediate domain is entered) and the
intermediate mode only while ``|u_nom|^2 >= U_max^2``; a jump into a lower mode when a
higher domain holds violates the lower mode's invariant, so priority among targets is
encoded too.  What is not encoded: on the closed boundaries (equality) both
successors are allowed, and a run may stop on a guard (SpaceEx does not force a jump
where an invariant still holds on the outlet line).  Transitions are listed per source
in potnav's priority order, which is what first-enabled simulators (HyST's pysim) use.
The centre blend (``|q - q_x| = eps``) is a switching surface between two locations of
the same mode; it never meets an outlet (``eps < min_i d_i(q_x)``).

Reading (:func:`parse_spaceex`) accepts other tools' SX: a renamed component inside a
network, no labels, assignments in any order, any number format, no ``# potnav.*``
comments.  The result is a :class:`SpaceExModel`; :func:`compare_models` decides
equality of meaning (locations, transitions, and the values of every flow, invariant
and guard at given states), never by text.  No ``eval``; XML through
:mod:`xml.etree.ElementTree` only.

Examples
--------
>>> from potnav.geometry import FreeSpace
>>> from potnav.deployment import deploy
>>> from verify.model.automaton import build_automaton
>>> dep = deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1.5, 0.5))
>>> ex = to_spaceex(build_automaton(dep, K=3.0), dep, starts=[[0.5, 0.5]])
>>> [loc.name for loc in parse_spaceex(ex.xml, ex.cfg).locations]
['c0_goal', 'c0_goal_centre']
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from potnav.errors import InputError
from reports.io import atomic_write_text
from verify.model.automaton import Automaton
from verify.model.closed_form import PIECES, cell_forms, closed_form_refusal, piece_condition, spaceex_number
from verify.model.expressions import VARIABLES
from verify.model.spaceex_cfg import (
    cfg_text,
    default_initial,
    forbidden_set,
    point_state,
    start_locations,
    time_horizon_of,
)
from verify.model.spaceex_names import CELL_CALL, SCENARIOS, SPACEEX_NS, SPACEEX_SEMANTICS, location_name
from verify.model.spaceex_read import SpaceExModel, SxLocation, SxTransition, compare_models, parse_spaceex

__all__ = [
    "SPACEEX_NS",
    "SCENARIOS",
    "SPACEEX_SEMANTICS",
    "spaceex_refusal",
    "SpaceExExport",
    "SxLocation",
    "SxTransition",
    "SpaceExModel",
    "location_name",
    "to_spaceex",
    "write_spaceex",
    "parse_spaceex",
    "compare_models",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SpaceExExport:
    """A SpaceEx model and its configuration.

    Attributes
    ----------
    xml, cfg : str
        The SX model and the ``.cfg`` (deterministic text).
    flow_classes, analyses : tuple of str
        The automaton's flow classes and the analyses admitting every flow.
    spaceex_analysable : bool
        Whether SpaceEx's own scenarios (LGG/supp, PHAVer: affine flows) apply.
    n_locations, n_transitions : int
    time_horizon : float
    semantics : str
        What of potnav's semantics is and is not encoded (also in the XML and cfg).
    """

    xml: str
    cfg: str
    flow_classes: tuple
    analyses: tuple
    spaceex_analysable: bool
    n_locations: int
    n_transitions: int
    time_horizon: float
    semantics: str = SPACEEX_SEMANTICS


def spaceex_refusal(automaton: Automaton, deployment) -> str | None:
    """Why the automaton's fields have no closed form (one line), or ``None`` if they have.

    Parameters
    ----------
    automaton : Automaton
    deployment : potnav.deployment.Deployment
        The deployment the automaton was built from.

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> from verify.model.automaton import build_automaton
    >>> dep = deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1.5, 0.5))
    >>> spaceex_refusal(build_automaton(dep, K=3.0), dep) is None
    True
    """
    for i, cell in enumerate(deployment.cells):
        why = closed_form_refusal(cell, automaton.field_kind)
        if why is not None:
            return f"cell {i}: {why}"
    return None


def _conj(parts) -> str:
    parts = [p for p in parts if p and p != "true"]
    return " & ".join(parts) if parts else "true"


_FORMS_CACHE: dict = {}
_FORMS_CACHE_SIZE = 256


class _Forms:
    """Closed forms per (cell, piece), built once (and kept for the last few hundred cells)."""

    def __init__(self, automaton: Automaton, deployment) -> None:
        self.A, self.dep = automaton, deployment

    def get(self, cell: int, piece: str):
        c = self.dep.cells[cell]
        key = (id(c), piece, self.A.field_kind, self.A.K, self.A.U_max)
        hit = _FORMS_CACHE.get(key)
        if hit is None or hit[0] is not c:  # the cell object itself is kept, so its id is not reused
            if len(_FORMS_CACHE) >= _FORMS_CACHE_SIZE:
                _FORMS_CACHE.pop(next(iter(_FORMS_CACHE)))
            hit = _FORMS_CACHE[key] = (c, cell_forms(c, piece=piece, kind=self.A.field_kind, K=self.A.K,
                                                      U_max=self.A.U_max))
        return hit[1]


def _pieces(mode) -> tuple:
    return (None,) if mode.policy == "save" else PIECES


def _domain(mode, piece, forms: _Forms) -> str:
    """Return the mode's domain with every cell-function conjunct written in closed form."""
    out = []
    for part in (p.strip() for p in mode.domain.split("&")):
        if part == "true":
            continue
        if CELL_CALL.search(part) is None:
            out.append(part)
            continue
        if mode.policy not in ("nominal", "goal") or forms.A.U_max is None:
            raise InputError(f"mode {mode.id}: no closed form for the domain conjunct {part[:60]!r}")
        f = forms.get(mode.cell, piece)
        out.append(f"{f.u_nominal_norm2} <= {spaceex_number(forms.A.U_max**2)}")
    return _conj(out)


def _urgency(mode, piece, forms: _Forms) -> str:
    """Return the conjunct that makes the switch up urgent (see the module notes)."""
    A = forms.A
    ranks = {m.policy for m in A.modes_of(mode.cell)}
    if mode.policy == "save" and "intermediate" in ranks:
        return f"vx^2 + vy^2 >= {spaceex_number(A.V_max**2)}"
    if mode.policy == "intermediate":
        return f"{forms.get(mode.cell, piece).u_nominal_norm2} >= {spaceex_number(A.U_max**2)}"
    return ""


def _flow(mode, piece, forms: _Forms) -> tuple:
    if not any(CELL_CALL.search(e) for e in mode.flow):
        return tuple(mode.flow)
    f = forms.get(mode.cell, piece)
    u = f.u_intermediate if mode.policy == "intermediate" else f.u_nominal
    if mode.policy not in ("intermediate", "nominal", "goal") or u[0] is None:
        raise InputError(f"mode {mode.id}: no closed form for its flow")
    return ("vx", "vy") + tuple(u)


def _lin_text(c, rel: str | None = None) -> str:
    t = c.text()
    return t if rel is None else t.rsplit(" ", 2)[0] + f" {rel} 0"


def _outlet_guard(t) -> list:
    """Half-space form of an outlet guard: ``==`` -> ``<=`` (at or past the line), ``<`` -> ``<=``."""
    out = []
    for c in t.guard:
        out.append(_lin_text(c, {"==": "<=", "<": "<=", ">": ">="}.get(c.rel)))
    return out


@dataclass(frozen=True)
class _Loc:
    name: str
    mode: object
    piece: str | None
    invariant: str
    flow: tuple


def _locations(forms: _Forms) -> list:
    out = []
    for m in forms.A.modes:
        for piece in _pieces(m):
            cell = forms.dep.cells[m.cell]
            inv = _conj([_lin_text(c, ">=" if c.rel == ">" else None) for c in m.invariant]
                        + [piece_condition(cell, piece) if piece else "", _domain(m, piece, forms),
                           _urgency(m, piece, forms)])
            out.append(_Loc(location_name(m.id, piece), m, piece, inv, _flow(m, piece, forms)))
    return out


def _transitions(forms: _Forms, locs: list) -> list:
    """``(source, target, guard)`` per source location, in priority order, blends last."""
    A, dep = forms.A, forms.dep
    by_mode: dict = {}
    for loc in locs:
        by_mode.setdefault(loc.mode.id, []).append(loc)
    out = []
    for src in locs:
        for t in A.transitions_from(src.mode.id):
            if t.kind == "outlet" and src.piece == "centre":
                continue  # the centre disk does not meet the outlet
            dst_mode = A.mode(t.target)
            lin = _outlet_guard(t) if t.kind == "outlet" else []
            for dst in by_mode[t.target]:
                if t.kind == "switch" and src.piece and dst.piece and dst.piece != src.piece:
                    continue
                if t.kind == "outlet" and dst.piece == "centre":
                    continue  # the outlet lies outside the target's blend disk (eps < min d_i(q_x))
                cell = dep.cells[dst_mode.cell]
                guard = _conj(lin + [_domain(dst_mode, dst.piece, forms),
                                     piece_condition(cell, dst.piece) if dst.piece else ""])
                out.append((src.name, dst.name, guard))
        if src.piece:
            other = "centre" if src.piece == "outer" else "outer"
            cell = dep.cells[src.mode.cell]
            out.append((src.name, location_name(src.mode.id, other), piece_condition(cell, other)))
    return out



# ----------------------------------------------------------------- export
def _param(parent, name: str, **extra) -> None:
    ET.SubElement(parent, "param", {"name": name, "type": "real", "local": "false", "d1": "1", "d2": "1",
                                    "dynamics": "any", **extra})


def _xml(A: Automaton, locs: list, trans: list, header: str) -> str:
    root = ET.Element("sspaceex", {"xmlns": SPACEEX_NS, "version": "0.2", "math": "SpaceEx"})
    comp = ET.SubElement(root, "component", {"id": A.name})
    ET.SubElement(comp, "note").text = header
    for v in VARIABLES:
        _param(comp, v)
    ids = {loc.name: str(k + 1) for k, loc in enumerate(locs)}
    for loc in locs:
        el = ET.SubElement(comp, "location", {"id": ids[loc.name], "name": loc.name})
        ET.SubElement(el, "invariant").text = loc.invariant
        ET.SubElement(el, "flow").text = " & ".join(f"{v}' == {e}" for v, e in zip(VARIABLES, loc.flow))
    for src, dst, guard in trans:
        tr = ET.SubElement(comp, "transition", {"source": ids[src], "target": ids[dst]})
        ET.SubElement(tr, "guard").text = guard
        ET.SubElement(tr, "assignment").text = " & ".join(f"{v}' == {v}" for v in VARIABLES)
    net = ET.SubElement(root, "component", {"id": f"{A.name}_sys"})
    for v in VARIABLES:
        _param(net, v, controlled="true")
    bind = ET.SubElement(net, "bind", {"component": A.name, "as": A.name})
    for v in VARIABLES:
        ET.SubElement(bind, "map", {"key": v}).text = v
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def to_spaceex(
    automaton: Automaton,
    deployment,
    *,
    starts=None,
    start_velocities=None,
    forbidden_modes=None,
    scenario: str = "supp",
    time_horizon: float | None = None,
    horizon_margin: float = 1.5,
    sampling_time: float = 0.01,
    iter_max: int | None = None,
) -> SpaceExExport:
    r"""Export an automaton as a self-contained SpaceEx model (XML and ``.cfg``).

    Parameters
    ----------
    automaton : Automaton
        Built from ``deployment`` (:func:`verify.automaton.build_automaton`).
    deployment : potnav.deployment.Deployment
        Its cells give the closed-form fields.
    starts : array_like (M, 2), optional, keyword-only
        Initial positions: ``initially`` is these states, each in the location potnav would
        start in (validated: in a cell and in a domain).  Without: each cell's bounding box
        in every location, at rest (Save: ``|vx|, |vy| <= 2 V_max``); the invariants select.
    start_velocities : array_like (M, 2), optional, keyword-only
        Default at rest.
    forbidden_modes : iterable of str, optional, keyword-only
        Mode ids whose locations carry the ``forbidden`` set (default all; dReach takes one).
    scenario : {"supp", "phaver"}, keyword-only
    time_horizon : float, optional, keyword-only
        Default: ``horizon_margin`` times the worst simulated arrival time from the starts,
        or times the time to cross every cell once (the cfg says which).
    horizon_margin, sampling_time : float, keyword-only
        Positive.
    iter_max : int, optional, keyword-only
        Jumps; default the number of locations plus 10 times the cells.

    Returns
    -------
    SpaceExExport

    Raises
    ------
    InputError
        Bad options, starts outside the cells or in no domain, an unknown forbidden mode,
        a field without a closed form (the envelope speed profile).
    """
    A, dep = automaton, deployment
    if len(dep.cells) != A.n_cells:
        raise InputError(f"the deployment has {len(dep.cells)} cells, the automaton {A.n_cells}")
    if scenario not in SCENARIOS:
        raise InputError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
    for nm, val in (("time_horizon", time_horizon), ("horizon_margin", horizon_margin),
                    ("sampling_time", sampling_time), ("iter_max", iter_max)):
        if val is not None and not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
            raise InputError(f"{nm} must be positive, got {val!r}")
    modes = None if forbidden_modes is None else tuple(forbidden_modes)
    if modes is not None:
        for mid in modes:
            A.mode(mid)
    forms = _Forms(A, dep)
    locs = _locations(forms)
    trans = _transitions(forms, locs)
    inst = A.name
    if starts is not None:
        q, v, names = start_locations(starts, start_velocities, dep, A)
        initially = " | ".join(point_state(inst, nm, np.concatenate([qk, vk])) for nm, qk, vk in zip(names, q, v))
    else:
        q = v = None
        initially = default_initial(inst, locs, dep, A.V_max)
    if time_horizon is None:
        time_horizon, why = time_horizon_of(A, dep, q, v, margin=float(horizon_margin))
    else:
        why = "given"
    forbidden = forbidden_set(inst, locs, dep, modes)
    jumps = int(iter_max) if iter_max is not None else len(locs) + 10 * A.n_cells
    analysable = scenario == "supp" and all(a in A.analyses for a in ("spaceex-lgg", "spaceex-supp")) or (
        scenario == "phaver" and "phaver" in A.analyses)
    header = (f"potnav hybrid automaton {A.name} (Conner, Rizzi, Choset 2003; MATH 5), written by verify.spaceex; "
              f"flows, invariants and guards in closed form (verify.closed_form); semantics: {SPACEEX_SEMANTICS}")
    cfg = cfg_text(A, n_locs=len(locs), n_trans=len(trans), analysable=analysable, given_starts=q is not None,
                   modes=modes, why=why, initially=initially, forbidden=forbidden, scenario=scenario,
                   sampling_time=sampling_time, time_horizon=time_horizon, jumps=jumps)
    xml = _xml(A, locs, trans, header)
    return SpaceExExport(xml, cfg, A.flow_classes, A.analyses, analysable, len(locs),
                         len(trans), float(time_horizon))


def write_spaceex(automaton: Automaton, deployment, stem, *, starts=None, start_velocities=None,
                  forbidden_modes=None, scenario: str = "supp", time_horizon: float | None = None,
                  horizon_margin: float = 1.5, sampling_time: float = 0.01,
                  iter_max: int | None = None) -> tuple[Path, Path]:
    """Write ``<stem>.xml`` and ``<stem>.cfg`` of :func:`to_spaceex`.

    Parameters
    ----------
    automaton, deployment : as :func:`to_spaceex`
    stem : path-like
        The two files' path without suffix.
    starts, start_velocities, forbidden_modes, scenario, time_horizon : keyword-only
        As :func:`to_spaceex`.
    horizon_margin, sampling_time, iter_max : keyword-only
        As :func:`to_spaceex`.

    Returns
    -------
    (Path, Path)
        The XML and cfg files.

    Examples
    --------
    >>> import tempfile, os
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> from verify.model.automaton import build_automaton
    >>> dep = deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1.5, 0.5))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     x, c = write_spaceex(build_automaton(dep, K=3.0), dep, os.path.join(d, "model"), time_horizon=5.0)
    ...     len(parse_spaceex(x.read_text(), c.read_text()).transitions)
    2
    """
    ex = to_spaceex(automaton, deployment, starts=starts, start_velocities=start_velocities,
                    forbidden_modes=forbidden_modes, scenario=scenario, time_horizon=time_horizon,
                    horizon_margin=horizon_margin, sampling_time=sampling_time, iter_max=iter_max)
    stem = Path(stem)
    xml_path, cfg_path = stem.with_suffix(".xml"), stem.with_suffix(".cfg")
    atomic_write_text(xml_path, ex.xml)
    atomic_write_text(cfg_path, ex.cfg)
    return xml_path, cfg_path


