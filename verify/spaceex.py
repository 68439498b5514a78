r"""SpaceEx (SX format) export of the hybrid automaton, and a parser that reads it back.

The model is one base component (``<component id=name>``) with the state
parameters ``x, y, vx, vy`` (real, ``local="false"``, ``d1=1, d2=1``,
``dynamics="any"``), one label parameter per transition, one ``<location>`` per
mode and one ``<transition>`` per jump.  Expressions use SpaceEx syntax
(``x' == vx & ...``; ``&`` for conjunction, ``^`` for powers), which is also the
grammar of :mod:`verify.automaton`.

Notation
--------
==================  ===========================================================
location ``name``   mode id with ``.`` replaced by ``_`` (``c3_nominal``)
location ``id``     1-based position of the mode in :attr:`Automaton.modes`
``<invariant>``     the cell's linear inequalities, then the domain conjuncts
``<guard>``         the linear guard constraints, then the target's domain
``<assignment>``    identity: ``x' == x & y' == y & vx' == vx & vy' == vy``
``.cfg``            SpaceEx settings; ``# potnav.<key> = <value>`` comment lines
                    carry the automaton's parameters (gain, limits, goal, ...)
==================  ===========================================================

**Analysability.** The flows are nonlinear (``algebraic`` Save flows,
``transcendental`` potential-field flows): SpaceEx's LGG and supp scenarios
(and PHAVer) accept only affine dynamics.  They are written as they are; the
``.cfg`` says so in a comment and :attr:`SpaceExExport.spaceex_analysable` is
``False`` with :attr:`SpaceExExport.analyses` listing the analyses they admit.
The cell functions ``X1 .. DX22`` are not SpaceEx built-ins: each location's
functions are the field of that location's cell.

Reading back: in ``<invariant>`` and ``<guard>`` text, a conjunct that is affine
in the state is a :class:`~verify.automaton.Linear` constraint; the others form
the domain (the automaton never writes an affine domain conjunct).  Ranks, flow
classes and analyses follow from the policies.  No ``eval``; XML through
:mod:`xml.etree.ElementTree` only.

Examples
--------
>>> from potnav.geometry import FreeSpace
>>> from potnav.deployment import deploy
>>> from verify.automaton import build_automaton
>>> fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
>>> A = build_automaton(deploy(fs, (0.5, 2.5)), K=5.0, V_max=1.0, U_max=2.0)
>>> ex = to_spaceex(A)
>>> ex.spaceex_analysable, ex.analyses
(False, ('interval', 'simulation'))
>>> parse_spaceex(ex.xml, ex.cfg) == A
True
"""

from __future__ import annotations

import logging
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from potnav.errors import FormatError, InputError
from reports.io import atomic_write_text
from verify.automaton import (
    FLOW_ANALYSES,
    VARIABLES,
    Automaton,
    Mode,
    Transition,
    _POLICY_ORDER,
    check_automaton,
    linear_from_text,
    parse_condition,
    policy_flow_class,
)

__all__ = ["SPACEEX_NS", "SCENARIOS", "SpaceExExport", "to_spaceex", "write_spaceex", "parse_spaceex"]

log = logging.getLogger(__name__)

#: XML namespace of the SX format.
SPACEEX_NS = "http://www-verimag.imag.fr/xml-namespaces/sspaceex"
#: Accepted ``scenario`` values of the ``.cfg``.
SCENARIOS = ("supp", "phaver")
_LINEAR_ONLY = ("spaceex-lgg", "spaceex-supp", "phaver")
_META = ("name", "field_kind", "K", "V_max", "U_max", "V_b", "goal", "goal_radius", "goal_cell", "n_cells")
_LOC = re.compile(r"c(0|[1-9][0-9]*)_(save|intermediate|nominal|goal)")


@dataclass(frozen=True)
class SpaceExExport:
    """A SpaceEx model and its configuration.

    Attributes
    ----------
    xml : str
        The SX model (UTF-8 text, deterministic).
    cfg : str
        The ``.cfg`` text.
    flow_classes : tuple of str
        Distinct flow classes of the modes.
    analyses : tuple of str
        Analyses admitting every flow.
    spaceex_analysable : bool
        Whether SpaceEx's scenarios (LGG/supp, PHAVer) apply to every flow.
    """

    xml: str
    cfg: str
    flow_classes: tuple
    analyses: tuple
    spaceex_analysable: bool


def _conj(parts) -> str:
    parts = [p for p in parts if p != "true"]
    return " & ".join(parts) if parts else "true"


def _loc_name(mode_id: str) -> str:
    return mode_id.replace(".", "_")


def _cfg_value(v) -> str:
    if v is None:
        return "None"
    if isinstance(v, tuple):
        return " ".join(repr(float(c)) for c in v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def to_spaceex(
    automaton: Automaton,
    *,
    initially: str = "vx == 0 & vy == 0",
    forbidden: str = "",
    scenario: str = "supp",
    time_horizon: float = 10.0,
    sampling_time: float = 0.1,
    iter_max: int = 10,
) -> SpaceExExport:
    """Export an automaton as SpaceEx XML and ``.cfg`` text.

    Parameters
    ----------
    automaton : Automaton
    initially, forbidden : str, keyword-only
        SpaceEx ``initially`` / ``forbidden`` conditions (``loc(<name>) == ...``
        allowed; not read back).
    scenario : {"supp", "phaver"}, keyword-only
    time_horizon, sampling_time : float, keyword-only
        Positive.
    iter_max : int, keyword-only
        Positive.

    Returns
    -------
    SpaceExExport

    Raises
    ------
    InputError
        Unknown scenario, non-positive settings, a quote in a condition.

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> from verify.automaton import build_automaton
    >>> fs = FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> ex = to_spaceex(build_automaton(deploy(fs, (1.0, 0.5)), K=3.0))
    >>> 'scenario = "supp"' in ex.cfg
    True
    """
    if scenario not in SCENARIOS:
        raise InputError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
    for nm, v in (("time_horizon", time_horizon), ("sampling_time", sampling_time), ("iter_max", iter_max)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InputError(f"{nm} must be positive, got {v!r}")
    for nm, v in (("initially", initially), ("forbidden", forbidden)):
        if not isinstance(v, str) or '"' in v or "\n" in v:
            raise InputError(f"{nm} must be a one-line string without quotes")
    A = automaton
    root = ET.Element("sspaceex", {"xmlns": SPACEEX_NS, "version": "0.2", "math": "SpaceEx"})
    comp = ET.SubElement(root, "component", {"id": A.name})
    for v in VARIABLES:
        ET.SubElement(
            comp, "param",
            {"name": v, "type": "real", "local": "false", "d1": "1", "d2": "1", "dynamics": "any"},
        )
    for t in A.transitions:
        ET.SubElement(comp, "param", {"name": t.label, "type": "label", "local": "false"})
    ids = {m.id: str(k + 1) for k, m in enumerate(A.modes)}
    for m in A.modes:
        loc = ET.SubElement(comp, "location", {"id": ids[m.id], "name": _loc_name(m.id)})
        ET.SubElement(loc, "invariant").text = _conj([c.text() for c in m.invariant] + [m.domain])
        ET.SubElement(loc, "flow").text = " & ".join(f"{v}' == {e}" for v, e in zip(VARIABLES, m.flow))
    for t in A.transitions:
        tr = ET.SubElement(comp, "transition", {"source": ids[t.source], "target": ids[t.target]})
        ET.SubElement(tr, "label").text = t.label
        ET.SubElement(tr, "guard").text = _conj([c.text() for c in t.guard] + [t.guard_domain])
        ET.SubElement(tr, "assignment").text = " & ".join(f"{v}' == {v}" for v in VARIABLES)
    ET.indent(root, space="  ")
    xml = '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"

    classes = A.flow_classes
    analyses = A.analyses
    ok = all(a in analyses for a in _LINEAR_ONLY[:2]) if scenario == "supp" else "phaver" in analyses
    lines = [
        "# potnav hybrid automaton (Conner, Rizzi, Choset 2003; MATH §5), written by verify.spaceex",
        f"# flow classes: {', '.join(classes)}",
    ]
    if not ok:
        lines.append(
            "# WARNING: nonlinear flows, not analysable by SpaceEx LGG/supp or PHAVer; written as they are"
        )
    lines.append(f"# analyses admitted by every flow: {', '.join(analyses) or 'none'}")
    lines.append("# cell functions X1 X2 DX11 DX12 DX21 DX22 are the field of each location's cell")
    meta = {k: getattr(A, k) for k in _META}
    lines += [f"# potnav.{k} = {_cfg_value(meta[k])}" for k in _META]
    lines += [
        f'system = "{A.name}"',
        f'initially = "{initially}"',
        f'forbidden = "{forbidden}"',
        f'scenario = "{scenario}"',
        'directions = "oct"',
        f"sampling-time = {float(sampling_time)!r}",
        f"time-horizon = {float(time_horizon)!r}",
        f"iter-max = {int(iter_max)}",
        'output-variables = "x,y"',
        'output-format = "GEN"',
    ]
    return SpaceExExport(xml, "\n".join(lines) + "\n", classes, analyses, ok)


def write_spaceex(automaton: Automaton, stem, **options) -> tuple[Path, Path]:
    """Write ``<stem>.xml`` and ``<stem>.cfg``; options as :func:`to_spaceex`.

    Examples
    --------
    >>> import tempfile, os
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> from verify.automaton import build_automaton
    >>> A = build_automaton(deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1, .5)), K=3.0)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     x, c = write_spaceex(A, os.path.join(d, "model"))
    ...     parse_spaceex(x.read_text(), c.read_text()) == A
    True
    """
    ex = to_spaceex(automaton, **options)
    stem = Path(stem)
    xml_path, cfg_path = stem.with_suffix(".xml"), stem.with_suffix(".cfg")
    atomic_write_text(xml_path, ex.xml)
    atomic_write_text(cfg_path, ex.cfg)
    return xml_path, cfg_path


# ----------------------------------------------------------------- parsing
def _float(key: str, text: str) -> float:
    try:
        f = float(text)
    except ValueError:
        raise FormatError(f"spaceex cfg: potnav.{key}: not a number: {text!r}") from None
    if not math.isfinite(f):
        raise FormatError(f"spaceex cfg: potnav.{key}: not finite: {text!r}")
    return f


def _int(key: str, text: str) -> int:
    if re.fullmatch(r"0|[1-9][0-9]*", text) is None:
        raise FormatError(f"spaceex cfg: potnav.{key}: not a non-negative integer: {text!r}")
    return int(text)


def _parse_cfg(cfg_text: str) -> tuple[dict, dict]:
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
    missing = [k for k in _META if k not in meta]
    if missing:
        raise FormatError(f"spaceex cfg: missing '# potnav.{missing[0]} = ...' line")
    if "system" not in settings:
        raise FormatError("spaceex cfg: missing 'system = ...'")
    if settings.get("scenario", "supp") not in SCENARIOS:
        raise FormatError(f"spaceex cfg: scenario must be one of {SCENARIOS}, got {settings['scenario']!r}")
    out = {"name": meta["name"], "field_kind": meta["field_kind"]}
    for k in ("K", "goal_radius"):
        out[k] = _float(k, meta[k])
    for k in ("V_max", "U_max", "V_b"):
        out[k] = None if meta[k] == "None" else _float(k, meta[k])
    g = meta["goal"].split()
    if len(g) != 2:
        raise FormatError(f"spaceex cfg: potnav.goal: expected two numbers, got {meta['goal']!r}")
    out["goal"] = (_float("goal", g[0]), _float("goal", g[1]))
    for k in ("goal_cell", "n_cells"):
        out[k] = _int(k, meta[k])
    return out, settings


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child_text(el, tag: str, where: str) -> str:
    found = [c for c in el if _local(c.tag) == tag]
    if len(found) != 1:
        raise FormatError(f"spaceex xml: {where}: expected one <{tag}>, found {len(found)}")
    text = (found[0].text or "").strip()
    if not text:
        raise FormatError(f"spaceex xml: {where}: empty <{tag}>")
    return text


def _split(text: str, where: str) -> tuple[tuple, str]:
    """Linear conjuncts and the remaining (domain) text of a condition."""
    parse_condition(text)  # whole-text syntax check (FormatError)
    if text.strip() == "true":
        return (), "true"
    lin, rest = [], []
    for part in (p.strip() for p in text.split("&")):
        c = linear_from_text(part)
        (lin if c is not None else rest).append(c if c is not None else part)
    return tuple(lin), (" & ".join(rest) if rest else "true")


def _flow(text: str, where: str) -> tuple:
    parts = [p.strip() for p in text.split("&")]
    out = {}
    for p in parts:
        m = re.fullmatch(r"(x|y|vx|vy)'\s*==\s*(.+)", p)
        if m is None or m.group(1) in out:
            raise FormatError(f"spaceex xml: {where}: bad flow conjunct {p[:60]!r}")
        out[m.group(1)] = m.group(2)
    if set(out) != set(VARIABLES):
        raise FormatError(f"spaceex xml: {where}: flow must define {', '.join(VARIABLES)}")
    return tuple(out[v] for v in VARIABLES)


def parse_spaceex(xml_text: str, cfg_text: str) -> Automaton:
    """Read a model written by :func:`to_spaceex` back into an :class:`Automaton`.

    Parameters
    ----------
    xml_text, cfg_text : str

    Returns
    -------
    Automaton
        ``parse_spaceex(*to_spaceex(A)[:2]) == A``.

    Raises
    ------
    FormatError
        Malformed XML or cfg, a missing component or parameter, a location name
        that is not a mode id, a non-identity assignment, a label that does not
        match its transition, bad expressions, or an automaton failing
        :func:`~verify.automaton.check_automaton`.

    Examples
    --------
    >>> parse_spaceex("<sspaceex/>", "")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: spaceex cfg: missing '# potnav.name = ...' line
    """
    meta, settings = _parse_cfg(cfg_text)
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise FormatError(f"spaceex xml: not well-formed: {exc}") from None
    if _local(root.tag) != "sspaceex":
        raise FormatError(f"spaceex xml: root must be <sspaceex>, got <{_local(root.tag)}>")
    comps = [c for c in root if _local(c.tag) == "component" and c.get("id") == settings["system"]]
    if len(comps) != 1:
        raise FormatError(f"spaceex xml: expected one component id={settings['system']!r}, found {len(comps)}")
    comp = comps[0]
    if comp.get("id") != meta["name"]:
        raise FormatError(f"spaceex: component {comp.get('id')!r} differs from potnav.name {meta['name']!r}")
    params = {p.get("name"): p for p in comp if _local(p.tag) == "param"}
    for v in VARIABLES:
        p = params.get(v)
        if p is None or p.get("type") != "real":
            raise FormatError(f"spaceex xml: missing real parameter {v!r}")

    names, modes_raw = {}, []
    for k, loc in enumerate(el for el in comp if _local(el.tag) == "location"):
        lid, name = loc.get("id"), loc.get("name") or ""
        m = _LOC.fullmatch(name)
        if m is None:
            raise FormatError(f"spaceex xml: location {lid!r}: name {name!r} is not a mode (c<cell>_<policy>)")
        if lid in names:
            raise FormatError(f"spaceex xml: duplicate location id {lid!r}")
        names[lid] = f"c{m.group(1)}.{m.group(2)}"
        where = f"location {name}"
        inv, dom = _split(_child_text(loc, "invariant", where), where)
        modes_raw.append((int(m.group(1)), m.group(2), inv, dom, _flow(_child_text(loc, "flow", where), where)))
    ranks: dict[int, list] = {}
    for cell, pol, *_ in modes_raw:
        ranks.setdefault(cell, []).append(pol)
    modes = []
    for cell, pol, inv, dom, flow in modes_raw:
        rank = sorted(ranks[cell], key=_POLICY_ORDER.__getitem__).index(pol)
        fc = policy_flow_class(pol)
        modes.append(Mode(f"c{cell}.{pol}", cell, pol, rank, flow, inv, dom, fc, FLOW_ANALYSES[fc]))

    identity = " & ".join(f"{v}' == {v}" for v in VARIABLES)
    trans = []
    for k, tr in enumerate(el for el in comp if _local(el.tag) == "transition"):
        where = f"transition {k}"
        src, dst = tr.get("source"), tr.get("target")
        if src not in names or dst not in names:
            raise FormatError(f"spaceex xml: {where}: source {src!r} / target {dst!r} is not a location id")
        assign = re.sub(r"\s+", " ", _child_text(tr, "assignment", where))
        if assign != identity:
            raise FormatError(f"spaceex xml: {where}: assignment must be the identity, got {assign[:60]!r}")
        guard, gdom = _split(_child_text(tr, "guard", where), where)
        t = Transition(names[src], names[dst], guard, gdom)
        label = _child_text(tr, "label", where)
        if label != t.label:
            raise FormatError(f"spaceex xml: {where}: label {label!r} should be {t.label!r}")
        if label not in params or params[label].get("type") != "label":
            raise FormatError(f"spaceex xml: {where}: label {label!r} is not declared")
        trans.append(t)

    A = Automaton(
        meta["name"], meta["field_kind"], meta["K"], meta["V_max"], meta["U_max"], meta["V_b"], meta["goal"],
        meta["goal_radius"], meta["goal_cell"], meta["n_cells"], tuple(modes), tuple(trans),
    )
    check_automaton(A, name="spaceex")
    return A
