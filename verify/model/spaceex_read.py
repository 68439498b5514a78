r"""Reading SpaceEx (SX) models: potnav's exports and other tools' (HyST's re-print), and their comparison.

:func:`parse_spaceex` accepts other tools' SX: a renamed component inside a network, no labels,
assignments in any order, any number format, no ``# potnav.*`` comments.  The result is a
:class:`SpaceExModel`; :func:`compare_models` decides equality of meaning (locations,
transitions, and the values of every flow, invariant and guard at given states), never by
text.  No ``eval``; XML through :mod:`xml.etree.ElementTree` only.

Examples
--------
>>> SpaceExModel.mode_of("c3_nominal_centre")
('c3.nominal', 'centre')
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from potnav.errors import FormatError, InputError
from verify.model.expressions import (
    VARIABLES,
    evaluate_condition,
    evaluate_expression,
    parse_condition,
    parse_expression,
)
from verify.model.spaceex_names import CELL_CALL, LOCATION_PATTERN, SCENARIOS

__all__ = ["SxLocation", "SxTransition", "SpaceExModel", "parse_spaceex", "compare_models"]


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
        """Return the location with this name (``InputError`` if none).

        Parameters
        ----------
        name : str
        """
        for loc in self.locations:
            if loc.name == name:
                return loc
        raise InputError(f"no location {name!r}")

    def setting(self, key: str, default: str | None = None) -> str | None:
        """Return a ``.cfg`` setting.

        Parameters
        ----------
        key : str
        default : str or None, optional
            Returned when the cfg has no such setting.
        """
        return dict(self.settings).get(key, default)

    @staticmethod
    def mode_of(name: str) -> tuple[str, str | None]:
        """Mode id and piece of a potnav location name (``FormatError`` if it is not one).

        Parameters
        ----------
        name : str

        Examples
        --------
        >>> SpaceExModel.mode_of("c3_nominal_centre"), SpaceExModel.mode_of("c0_save")
        (('c3.nominal', 'centre'), ('c0.save', None))
        """
        m = LOCATION_PATTERN.fullmatch(name)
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
    m = CELL_CALL.search(text)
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
