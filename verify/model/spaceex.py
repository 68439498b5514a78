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
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from potnav.errors import FormatError, InputError
from reports.io import atomic_write_text
from verify.model.automaton import Automaton
from verify.model.expressions import (
    CELL_FUNCTIONS,
    VARIABLES,
    evaluate_condition,
    evaluate_expression,
    parse_condition,
    parse_expression,
)
from verify.model.closed_form import PIECES, cell_forms, closed_form_refusal, piece_condition, spaceex_number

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

#: XML namespace of the SX format.
SPACEEX_NS = "http://www-verimag.imag.fr/xml-namespaces/sspaceex"
#: Accepted ``scenario`` values of the ``.cfg``.
SCENARIOS = ("supp", "phaver")
_META = ("name", "field_kind", "K", "V_max", "U_max", "V_b", "goal", "goal_radius", "goal_cell", "n_cells")
_LOC = re.compile(r"c(0|[1-9][0-9]*)_(save|intermediate|nominal|goal)(_centre)?")
_CALL = re.compile(r"\b(" + "|".join(CELL_FUNCTIONS) + r")\s*\(")
#: What the export encodes of potnav's semantics (also in the XML note, the cfg and certificates).
SPACEEX_SEMANTICS = _SEMANTICS = (
    "urgency (switch up as soon as a higher domain holds) and priority (first enabled transition) of "
    "potnav's automaton are encoded through invariants: save holds while |v|^2 >= V_max^2, intermediate "
    "while |u_nom|^2 >= U_max^2; not encoded: on those closed boundaries both successors are allowed, and "
    "a run may stop on an outlet guard; transitions are listed in priority order per source"
)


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
    semantics: str = _SEMANTICS


def spaceex_refusal(automaton: Automaton, deployment) -> str | None:
    """Why the automaton's fields have no closed form (one line), or ``None`` if they have.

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


def location_name(mode_id: str, piece: str | None) -> str:
    """SX location name of a mode piece (``"c3.nominal", "centre"`` -> ``"c3_nominal_centre"``).

    Examples
    --------
    >>> location_name("c3.nominal", "outer"), location_name("c0.save", None)
    ('c3_nominal', 'c0_save')
    """
    base = mode_id.replace(".", "_")
    return base + "_centre" if piece == "centre" else base


def _conj(parts) -> str:
    parts = [p for p in parts if p and p != "true"]
    return " & ".join(parts) if parts else "true"


def _cfg_value(v) -> str:
    if isinstance(v, tuple):
        return " ".join(repr(float(c)) for c in v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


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
        if _CALL.search(part) is None:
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
    if not any(_CALL.search(e) for e in mode.flow):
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


# ----------------------------------------------------------------- initial, forbidden, horizon
def _starts(starts, velocities, dep, A: Automaton):
    """Return the validated starts ``(M, 2)``, velocities ``(M, 2)`` and the location of each."""
    from potnav.hybrid import highest_mode, mode_policy

    try:
        q = np.array(starts, dtype=float)
        v = np.zeros_like(q) if velocities is None else np.array(velocities, dtype=float)
    except (TypeError, ValueError):
        raise InputError("starts and start velocities must be numeric arrays of shape (M, 2)") from None
    q, v = np.atleast_2d(q), np.atleast_2d(v)
    if q.ndim != 2 or q.shape[1] != 2 or len(q) == 0 or v.shape != q.shape:
        raise InputError(f"starts must have shape (M, 2) with velocities of the same shape, got {q.shape}, {v.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise InputError("starts and start velocities must be finite")
    cells = dep.locate(q)
    names = []
    for k, (ci, qk, vk) in enumerate(zip(cells.tolist(), q, v)):
        if ci < 0:
            raise InputError(f"start {qk.tolist()} is not in a cell of the deployment")
        cell = dep.cells[ci]
        if A.U_max is None:
            pol = A.modes_of(ci)[-1].policy
        else:
            r = int(highest_mode(cell, qk, vk, K=A.K, kind=A.field_kind, U_max=A.U_max, V_max=A.V_max))
            if r < 0:
                raise InputError(f"start state {qk.tolist() + vk.tolist()} lies in no domain of cell {ci}")
            pol = mode_policy(cell, r)
        piece = None if pol == "save" else (
            "centre" if float(np.hypot(*(qk - cell.diskmap.center))) <= cell.diskmap.epsilon else "outer")
        names.append(location_name(f"c{ci}.{pol}", piece))
    return q, v, names


def _point(inst: str, loc: str, state) -> str:
    vals = " & ".join(f"{n} == {spaceex_number(c)}" for n, c in zip(VARIABLES, state))
    return f"loc({inst}) == {loc} & {vals}"


def _default_initial(inst: str, locs: list, dep, V_max) -> str:
    """Return the default initial set: each cell's box in every location.

    Each cell's bounding box in every location (the invariants select): at rest, or in Save
    with ``|vx|, |vy| <= 2 V_max`` (at rest the intermediate domain holds).
    """
    parts = []
    for loc in locs:
        lo, hi = np.min(dep.cells[loc.mode.cell].vertices, axis=0), np.max(dep.cells[loc.mode.cell].vertices, axis=0)
        box = (f"x >= {spaceex_number(lo[0])} & x <= {spaceex_number(hi[0])} & y >= {spaceex_number(lo[1])} & "
               f"y <= {spaceex_number(hi[1])}")
        if loc.mode.policy == "save":
            b = spaceex_number(2.0 * V_max)
            vel = f"vx >= -{b} & vx <= {b} & vy >= -{b} & vy <= {b}"
        else:
            vel = "vx == 0.0 & vy == 0.0"
        parts.append(f"loc({inst}) == {loc.name} & {box} & {vel}")
    return " | ".join(parts)


def _forbidden(inst: str, locs: list, dep, modes) -> str:
    """On a face other than the outlet: leaving the free space (boundary) or crossing back (inlet)."""
    parts = []
    for loc in locs:
        if loc.piece == "centre" or (modes is not None and loc.mode.id not in modes):
            continue
        cell = dep.cells[loc.mode.cell]
        V = np.asarray(cell.vertices, dtype=float)
        for f in range(len(V)):
            if f == cell.outlet:
                continue
            a, b = V[f], V[(f + 1) % len(V)]
            line = int(cell.face_line[f])
            n, o = np.asarray(cell.normals[line], dtype=float), float(cell.offsets[line])
            t = (b - a) / np.linalg.norm(b - a)
            conds = [f"{spaceex_number(n[0])}*x + {spaceex_number(n[1])}*y + {spaceex_number(-o)} <= 0",
                     f"{spaceex_number(t[0])}*x + {spaceex_number(t[1])}*y + {spaceex_number(-t @ a)} >= 0",
                     f"{spaceex_number(-t[0])}*x + {spaceex_number(-t[1])}*y + {spaceex_number(t @ b)} >= 0"]
            parts.append(f"loc({inst}) == {loc.name} & " + " & ".join(conds))
    return " | ".join(parts)


def _horizon(A: Automaton, dep, q, v, *, margin: float) -> tuple[float, str]:
    """Return the simulated worst arrival time from the starts times ``margin``, else a crossing-time bound."""
    from potnav.hybrid import simulate_hybrid
    from potnav.simulation import default_t_max, simulate

    if q is not None:
        if A.U_max is None:
            res = simulate(dep, q, velocities=v, dynamic=True, K=A.K, kind=A.field_kind, record=False)
        else:
            res = simulate_hybrid(dep, q, v, K=A.K, U_max=A.U_max, V_max=A.V_max, kind=A.field_kind, record=False)
        ok = res.status == "reached_goal"
        if np.any(ok):
            worst = float(np.max(res.time[ok]))
            return margin * worst, (f"{margin:g} x the worst simulated arrival time {worst:.6g} of the "
                                    f"{int(ok.sum())}/{len(ok)} starts that reach the goal")
    t = default_t_max(dep, kind=A.field_kind, factor=margin)
    return t, f"{margin:g} x the time to cross every cell once at the field's speed (no simulated arrival)"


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
        q, v, names = _starts(starts, start_velocities, dep, A)
        initially = " | ".join(_point(inst, nm, np.concatenate([qk, vk])) for nm, qk, vk in zip(names, q, v))
    else:
        q = v = None
        initially = _default_initial(inst, locs, dep, A.V_max)
    if time_horizon is None:
        time_horizon, why = _horizon(A, dep, q, v, margin=float(horizon_margin))
    else:
        why = "given"
    forbidden = _forbidden(inst, locs, dep, modes)
    jumps = int(iter_max) if iter_max is not None else len(locs) + 10 * A.n_cells
    analysable = scenario == "supp" and all(a in A.analyses for a in ("spaceex-lgg", "spaceex-supp")) or (
        scenario == "phaver" and "phaver" in A.analyses)
    header = (f"potnav hybrid automaton {A.name} (Conner, Rizzi, Choset 2003; MATH 5), written by verify.spaceex; "
              f"flows, invariants and guards in closed form (verify.closed_form); semantics: {_SEMANTICS}")
    lines = [
        "# potnav hybrid automaton (Conner, Rizzi, Choset 2003; MATH §5), written by verify.spaceex",
        f"# {len(locs)} locations ({len(A.modes)} modes; the field's centre blend is a location of its own), "
        f"{len(trans)} transitions",
        f"# flow classes: {', '.join(A.flow_classes)}",
        "# flows are closed form in x, y, vx, vy (+ - * / ^ sqrt): nonlinear, so SpaceEx LGG/supp and PHAVer "
        "(affine only) do not apply; Flow* (nonpoly ode), dReach, HyComp, HyST's pysim take them"
        if not analysable else "# flows are affine",
        f"# analyses admitted by every flow: {', '.join(A.analyses) or 'none'}",
        f"# semantics: {_SEMANTICS}",
        "# initially: " + ("the given start states, each in the location potnav starts in" if q is not None else
                           "each cell's bounding box in every location, at rest (Save: |vx|, |vy| <= 2 V_max)"),
        "# forbidden: on a face other than the outlet (a boundary face: leaving the free space; an inlet: "
        "crossing back)" + ("" if modes is None else f", in the locations of {', '.join(modes)} only"),
        f"# time-horizon: {why}",
    ]
    meta = {k: getattr(A, k) for k in _META}
    lines += [f"# potnav.{k} = {_cfg_value(meta[k])}" for k in _META if meta[k] is not None]
    unset = [k for k in _META if meta[k] is None]
    if unset:
        lines.append(f"# not set: {', '.join(f'potnav.{k}' for k in unset)}")
    lines += [
        f'system = "{A.name}_sys"',
        f'initially = "{initially}"',
        f'forbidden = "{forbidden}"',
        f'scenario = "{scenario}"',
        'directions = "oct"',
        f"sampling-time = {float(sampling_time)!r}",
        f"time-horizon = {float(time_horizon)!r}",
        f"iter-max = {jumps}",
        'output-variables = "x,y"',
        'output-format = "GEN"',
    ]
    xml = _xml(A, locs, trans, header)
    return SpaceExExport(xml, "\n".join(lines) + "\n", A.flow_classes, A.analyses, analysable, len(locs),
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


# ----------------------------------------------------------------- reading
@dataclass(frozen=True)
class SxLocation:
    """A location read from SX: name, invariant text, flow right-hand sides ``(x', y', vx', vy')``."""

    name: str
    invariant: str
    flow: tuple


@dataclass(frozen=True)
class SxTransition:
    """A transition read from SX (identity reset): source and target location names, guard text."""

    source: str
    target: str
    guard: str


@dataclass(frozen=True)
class SpaceExModel:
    r"""An SX model over ``x, y, vx, vy`` as read by :func:`parse_spaceex`.

    Attributes
    ----------
    component : str
        Id of the base component (the one with locations).
    instance : str or None
        Its instance name in the network (what ``loc(...)`` names), if bound.
    locations : tuple of SxLocation
    transitions : tuple of SxTransition
        In document order (priority order per source for potnav's exports).
    settings : tuple of (str, str)
        ``.cfg`` settings (``system``, ``initially``, ``forbidden``, ...).
    meta : tuple of (str, str)
        ``# potnav.<key> = <value>`` lines, if any.
    """

    component: str
    instance: str | None
    locations: tuple
    transitions: tuple
    settings: tuple = ()
    meta: tuple = ()

    def location(self, name: str) -> SxLocation:
        """Return the location with this name (``InputError`` if none)."""
        for loc in self.locations:
            if loc.name == name:
                return loc
        raise InputError(f"no location {name!r}")

    def setting(self, key: str, default: str | None = None) -> str | None:
        """Return a ``.cfg`` setting."""
        return dict(self.settings).get(key, default)

    @staticmethod
    def mode_of(name: str) -> tuple[str, str | None]:
        """Mode id and piece of a potnav location name (``FormatError`` if it is not one).

        Examples
        --------
        >>> SpaceExModel.mode_of("c3_nominal_centre"), SpaceExModel.mode_of("c0_save")
        (('c3.nominal', 'centre'), ('c0.save', None))
        """
        m = _LOC.fullmatch(name)
        if m is None:
            raise FormatError(f"spaceex: location {name!r} is not a potnav mode (c<cell>_<policy>[_centre])")
        return f"c{m.group(1)}.{m.group(2)}", ("centre" if m.group(3) else (None if m.group(2) == "save" else "outer"))


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _children(el, tag: str) -> list:
    return [c for c in el if _local(c.tag) == tag]


def _text(el, tag: str, where: str, default: str | None = None) -> str:
    found = _children(el, tag)
    if len(found) > 1:
        raise FormatError(f"spaceex xml: {where}: more than one <{tag}>")
    text = re.sub(r"\s+", " ", (found[0].text or "") if found else "").strip()
    if not text:
        if default is None:
            raise FormatError(f"spaceex xml: {where}: missing or empty <{tag}>")
        return default
    return text


def _self_contained(text: str, where: str) -> None:
    m = _CALL.search(text)
    if m is not None:
        raise FormatError(f"spaceex xml: {where}: calls {m.group(1)}, which SpaceEx does not define")


def _condition(text: str, where: str) -> str:
    try:
        parse_condition(text)
    except FormatError as exc:
        raise FormatError(f"spaceex xml: {where}: {exc}") from None
    _self_contained(text, where)
    return text


def _read_flow(text: str, where: str) -> tuple:
    out = {}
    for part in (p.strip() for p in text.split("&")):
        m = re.fullmatch(r"(x|y|vx|vy)\s*'\s*==\s*(.+)", part)
        if m is None or m.group(1) in out:
            raise FormatError(f"spaceex xml: {where}: bad flow conjunct {part[:60]!r}")
        try:
            parse_expression(m.group(2))
        except FormatError as exc:
            raise FormatError(f"spaceex xml: {where}: {exc}") from None
        _self_contained(m.group(2), where)
        out[m.group(1)] = m.group(2).strip()
    if set(out) != set(VARIABLES):
        raise FormatError(f"spaceex xml: {where}: flow must define {', '.join(VARIABLES)}")
    return tuple(out[v] for v in VARIABLES)


def _read_assignment(text: str, where: str) -> None:
    for part in (p.strip() for p in text.split("&")):
        m = re.fullmatch(r"(x|y|vx|vy)\s*'\s*==\s*(x|y|vx|vy)", part)
        if m is None or m.group(1) != m.group(2):
            raise FormatError(f"spaceex xml: {where}: assignment must be the identity, got {part[:60]!r}")


def _read_cfg(cfg_text: str) -> tuple[dict, dict]:
    meta, settings = {}, {}
    for no, raw in enumerate(cfg_text.splitlines(), 1):
        line = raw.strip()
        m = re.fullmatch(r"#\s*potnav\.([A-Za-z_]+)\s*=\s*(.*)", line)
        if m:
            meta[m.group(1)] = m.group(2).strip()
            continue
        if not line or line.startswith("#"):
            continue
        m = re.fullmatch(r"([A-Za-z][A-Za-z0-9_-]*)\s*=\s*(.*)", line)
        if m is None:
            raise FormatError(f"spaceex cfg: line {no}: expected 'key = value', got {raw[:60]!r}")
        val = m.group(2).strip()
        if len(val) >= 2 and val[0] == val[-1] == '"':
            val = val[1:-1]
        settings[m.group(1)] = val
    if settings.get("scenario", "supp") not in SCENARIOS:
        raise FormatError(f"spaceex cfg: scenario must be one of {SCENARIOS}, got {settings['scenario']!r}")
    return meta, settings


def _base_and_instance(root, system: str | None) -> tuple:
    comps = {c.get("id"): c for c in _children(root, "component")}
    bases = [c for c in comps.values() if _children(c, "location")]
    if len(bases) != 1:
        raise FormatError(f"spaceex xml: expected one component with locations, found {len(bases)}")
    base = bases[0]
    if system is not None and system not in comps:
        raise FormatError(f"spaceex xml: the cfg's system {system!r} is not a component")
    top = comps.get(system) if system is not None else None
    instance = None
    for c in ([top] if top is not None else comps.values()):
        for b in _children(c, "bind"):
            if b.get("component") == base.get("id"):
                instance = b.get("as")
    if top is not None and top is not base and instance is None:
        raise FormatError(f"spaceex xml: system {system!r} does not bind {base.get('id')!r}")
    return base, instance


def parse_spaceex(xml_text: str, cfg_text: str = "") -> SpaceExModel:
    """Read an SX model over ``x, y, vx, vy`` (potnav's or another tool's, e.g. HyST's re-print).

    Parameters
    ----------
    xml_text : str
    cfg_text : str, optional
        The ``.cfg``; its ``system`` picks the network.

    Returns
    -------
    SpaceExModel

    Raises
    ------
    FormatError
        Malformed XML or cfg; not exactly one component with locations; a missing state
        variable; a flow not defining every variable; a reset that is not the identity;
        a transition naming no location; an expression outside the grammar or calling a
        function SpaceEx does not define (``X1``, ...).

    Examples
    --------
    >>> parse_spaceex("<sspaceex/>")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: spaceex xml: expected one component with locations, found 0
    """
    meta, settings = _read_cfg(cfg_text)
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise FormatError(f"spaceex xml: not well-formed: {exc}") from None
    if _local(root.tag) != "sspaceex":
        raise FormatError(f"spaceex xml: root must be <sspaceex>, got <{_local(root.tag)}>")
    base, instance = _base_and_instance(root, settings.get("system"))
    real = {p.get("name") for p in _children(base, "param") if p.get("type") == "real"}
    for v in VARIABLES:
        if v not in real:
            raise FormatError(f"spaceex xml: missing real parameter {v!r}")
    names, locs = {}, []
    for loc in _children(base, "location"):
        lid, name = loc.get("id"), loc.get("name") or ""
        if lid in names or not name or name in names.values():
            raise FormatError(f"spaceex xml: location {lid!r} ({name!r}): duplicate or missing id or name")
        names[lid] = name
        where = f"location {name}"
        locs.append(SxLocation(name, _condition(_text(loc, "invariant", where, "true"), where),
                               _read_flow(_text(loc, "flow", where), where)))
    trans = []
    for k, tr in enumerate(_children(base, "transition")):
        where = f"transition {k}"
        src, dst = tr.get("source"), tr.get("target")
        if src not in names or dst not in names:
            raise FormatError(f"spaceex xml: {where}: source {src!r} / target {dst!r} is not a location id")
        _read_assignment(_text(tr, "assignment", where, "x' == x"), where)
        trans.append(SxTransition(names[src], names[dst], _condition(_text(tr, "guard", where, "true"), where)))
    return SpaceExModel(base.get("id"), instance, tuple(locs), tuple(trans), tuple(sorted(settings.items())),
                        tuple(sorted(meta.items())))


def _location_differences(loc, other, s: np.ndarray, *, rtol: float, atol: float) -> list[str]:
    """Return how two locations' flows and invariants differ at the states ``s`` ``(m, 4)``."""
    out = []
    fa = np.stack([evaluate_expression(e, s) for e in loc.flow], axis=-1)
    fb = np.stack([evaluate_expression(e, s) for e in other.flow], axis=-1)
    err = np.linalg.norm(fa - fb, axis=-1) - (rtol * np.linalg.norm(fb, axis=-1) + atol)
    if not np.all(err <= 0):
        k = int(np.argmax(np.where(np.isnan(err), np.inf, err)))
        out.append(f"flow of {loc.name} differs at {s[k].tolist()}: {fa[k].tolist()} vs {fb[k].tolist()}")
    if not np.array_equal(evaluate_condition(loc.invariant, s), evaluate_condition(other.invariant, s)):
        out.append(f"invariant of {loc.name} differs")
    return out


def compare_models(a: SpaceExModel, b: SpaceExModel, states, *, rtol: float = 1e-9, atol: float = 1e-12) -> tuple:
    r"""Where two SX models differ in meaning; empty if they agree.

    Compares the location names, the transitions (source, target), and at the given
    states the values of every flow (``|f_a - f_b| <= rtol |f_b| + atol``, the 4-vector
    norm), invariant and guard (truth values).

    Parameters
    ----------
    a, b : SpaceExModel
    states : array_like (M, 4) or dict
        States ``(x, y, vx, vy)``, or per location name (guards use their source's).
    rtol, atol : float, keyword-only

    Returns
    -------
    tuple of str
        One line per difference found.
    """
    out = []
    na, nb = [loc.name for loc in a.locations], [loc.name for loc in b.locations]
    if sorted(na) != sorted(nb):
        out.append(f"locations differ: {sorted(set(na) ^ set(nb))[:5]}")
    ta = {(t.source, t.target): t for t in a.transitions}
    tb = {(t.source, t.target): t for t in b.transitions}
    if len(ta) != len(a.transitions) or len(tb) != len(b.transitions):
        out.append("a model has two transitions between the same locations")
    if set(ta) != set(tb):
        out.append(f"transitions differ: {sorted(set(ta) ^ set(tb))[:5]}")

    def at(name):
        s = states.get(name) if isinstance(states, dict) else states
        return None if s is None else np.asarray(s, dtype=float)

    for loc in a.locations:
        s = at(loc.name)
        if loc.name in nb and s is not None:
            out += _location_differences(loc, b.location(loc.name), s, rtol=rtol, atol=atol)
    for key, t in ta.items():
        s = at(key[0])
        if key in tb and s is not None and not np.array_equal(
                evaluate_condition(t.guard, s), evaluate_condition(tb[key].guard, s)):
            out.append(f"guard {key[0]} -> {key[1]} differs")
    return tuple(out)
