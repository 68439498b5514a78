r"""``automaton.json``: the lossless JSON form of a hybrid automaton, its schema and its reader.

Notation as in :mod:`verify.model.automaton`, whose docstring holds the table and the notes.

Files (:func:`write_automaton`, :func:`read_automaton`): an automaton of at most
:data:`GZIP_CELLS` cells is written as ``automaton.json`` (:func:`automaton_to_json`: indented,
for reading); a larger one as ``automaton.json.gz``: the same document in one line
(:func:`automaton_to_json` with ``compact=True``: no spaces, sorted keys, ``repr`` floats),
gzip-compressed with a zero timestamp and no file name, so that the bytes depend on the
automaton only (for a given zlib).  The per-mode texts repeat (every nominal mode carries the
same flow, every jump the target's domain): gzip stores them once, 20x smaller than the
indented text (a 20,000-cell maze: about 1 MB against 40 MB).  Both read back exactly.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import re
from pathlib import Path

from potnav.errors import FormatError
from potnav.policies import FIELD_KINDS
from potnav.textio import parse_json
from reports.io import atomic_write_bytes, atomic_write_text
from verify.model.automaton import POLICY_ORDER, FLOW_ANALYSES, POLICIES, Automaton, Linear, Mode, Transition
from verify.model.expressions import (
    RELATIONS,
    VARIABLES,
    parse_condition,
    parse_expression,
)
from verify.model.schema import validate

__all__ = ['automaton_from_json', 'AUTOMATON_SCHEMA', 'automaton_file', 'automaton_to_json', 'check_automaton', 'GZIP_CELLS',
           'read_automaton', 'schema_json', 'write_automaton', 'write_schema']

#: Automata of more cells are written gzip-compressed (``automaton.json.gz``).
GZIP_CELLS = 1000


# ----------------------------------------------------------------- JSON
_NUM = {"type": "number"}


_POS = {"type": "number", "exclusiveMinimum": 0}


_POS_OR_NULL = {"type": ["number", "null"], "exclusiveMinimum": 0}


_NAT = {"type": "integer", "minimum": 0}


#: JSON Schema (draft 2020-12) of ``automaton.json``.
AUTOMATON_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://potnav.invalid/schema/automaton.json",
    "title": "potnav hybrid automaton",
    "description": "Hybrid automaton of a potential-field deployment (MATH §5); see verify.automaton.",
    "type": "object",
    "required": [
        "format", "version", "name", "field_kind", "K", "V_max", "U_max", "V_b", "goal", "goal_radius",
        "goal_cell", "n_cells", "variables", "modes", "transitions",
    ],
    "additionalProperties": False,
    "properties": {
        "format": {"const": "potnav.automaton"},
        "version": {"const": 1},
        "name": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$"},
        "field_kind": {"enum": list(FIELD_KINDS)},
        "K": _POS,
        "V_max": _POS_OR_NULL,
        "U_max": _POS_OR_NULL,
        "V_b": {"type": ["number", "null"]},
        "goal": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
        "goal_radius": _POS,
        "goal_cell": _NAT,
        "n_cells": {"type": "integer", "minimum": 1},
        "variables": {"const": list(VARIABLES)},
        "modes": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/mode"}},
        "transitions": {"type": "array", "items": {"$ref": "#/$defs/transition"}},
    },
    "$defs": {
        "linear": {
            "description": "coeffs . (x, y, vx, vy) + const REL 0",
            "type": "object",
            "required": ["coeffs", "const", "rel"],
            "additionalProperties": False,
            "properties": {
                "coeffs": {"type": "array", "items": _NUM, "minItems": 4, "maxItems": 4},
                "const": _NUM,
                "rel": {"enum": list(RELATIONS)},
            },
        },
        "mode_id": {"type": "string", "pattern": r"^c(0|[1-9][0-9]*)\.(save|intermediate|nominal|goal)$"},
        "mode": {
            "type": "object",
            "required": ["id", "cell", "policy", "rank", "flow", "invariant", "domain", "flow_class", "analyses"],
            "additionalProperties": False,
            "properties": {
                "id": {"$ref": "#/$defs/mode_id"},
                "cell": _NAT,
                "policy": {"enum": list(POLICIES)},
                "rank": _NAT,
                "flow": {"type": "array", "items": {"type": "string", "minLength": 1}, "minItems": 4, "maxItems": 4},
                "invariant": {"type": "array", "items": {"$ref": "#/$defs/linear"}},
                "domain": {"type": "string", "minLength": 1},
                "flow_class": {"enum": list(FLOW_ANALYSES)},
                "analyses": {"type": "array", "items": {"type": "string", "minLength": 1}},
            },
        },
        "transition": {
            "type": "object",
            "required": ["source", "target", "guard", "guard_domain", "reset"],
            "additionalProperties": False,
            "properties": {
                "source": {"$ref": "#/$defs/mode_id"},
                "target": {"$ref": "#/$defs/mode_id"},
                "guard": {"type": "array", "items": {"$ref": "#/$defs/linear"}},
                "guard_domain": {"type": "string", "minLength": 1},
                "reset": {"const": "identity"},
            },
        },
    },
}


def _lin_doc(c: Linear) -> dict:
    return {"coeffs": list(c.coeffs), "const": c.const, "rel": c.rel}


def _to_doc(A: Automaton) -> dict:
    return {
        "format": "potnav.automaton",
        "version": 1,
        "name": A.name,
        "field_kind": A.field_kind,
        "K": A.K,
        "V_max": A.V_max,
        "U_max": A.U_max,
        "V_b": A.V_b,
        "goal": list(A.goal),
        "goal_radius": A.goal_radius,
        "goal_cell": A.goal_cell,
        "n_cells": A.n_cells,
        "variables": list(VARIABLES),
        "modes": [
            {
                "id": m.id, "cell": m.cell, "policy": m.policy, "rank": m.rank, "flow": list(m.flow),
                "invariant": [_lin_doc(c) for c in m.invariant], "domain": m.domain,
                "flow_class": m.flow_class, "analyses": list(m.analyses),
            }
            for m in A.modes
        ],
        "transitions": [
            {
                "source": t.source, "target": t.target, "guard": [_lin_doc(c) for c in t.guard],
                "guard_domain": t.guard_domain, "reset": t.reset,
            }
            for t in A.transitions
        ],
    }


def automaton_to_json(automaton: Automaton, *, compact: bool = False) -> str:
    """Deterministic JSON text (sorted keys, indent 2, ``repr`` floats, final newline).

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The automaton to write.
    compact : bool, keyword-only
        One line without spaces (the same document; written by the C encoder, which an
        indented dump of a large automaton does not use).

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> from verify.model.automaton import build_automaton
    >>> text = automaton_to_json(build_automaton(deploy(fs, (1.0, 0.5)), K=3.0))
    >>> json.loads(text)["format"]
    'potnav.automaton'
    """
    if compact:
        return json.dumps(_to_doc(automaton), separators=(",", ":"), sort_keys=True, allow_nan=False) + "\n"
    return json.dumps(_to_doc(automaton), indent=2, sort_keys=True, allow_nan=False) + "\n"


def automaton_file(automaton: Automaton, *, gzip_cells: int = GZIP_CELLS) -> tuple[str, bytes]:
    """Return the automaton's file name and bytes: ``automaton.json``, or ``automaton.json.gz`` above ``gzip_cells`` cells.

    See the module docstring; :func:`write_automaton` writes them.

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The automaton to write.
    gzip_cells : int, keyword-only
        Largest number of cells written uncompressed.
    """
    if automaton.n_cells <= gzip_cells:
        return "automaton.json", automaton_to_json(automaton).encode("utf-8")
    text = automaton_to_json(automaton, compact=True)
    return "automaton.json.gz", gzip.compress(text.encode("utf-8"), compresslevel=6, mtime=0)


def write_automaton(automaton: Automaton, folder, *, gzip_cells: int = GZIP_CELLS) -> tuple[str, str]:
    """Write :func:`automaton_file` into ``folder`` (atomically); return the file's name and its sha256.

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The automaton to write.
    folder : str or path-like
        An existing folder.
    gzip_cells : int, keyword-only
        Largest number of cells written uncompressed.

    Examples
    --------
    >>> import tempfile
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> from verify.model.automaton import build_automaton
    >>> A = build_automaton(deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1.0, 0.5)), K=3.0)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     name, sha = write_automaton(A, d, gzip_cells=0)
    ...     name, read_automaton(Path(d) / name) == A
    ('automaton.json.gz', True)
    """
    name, data = automaton_file(automaton, gzip_cells=gzip_cells)
    atomic_write_bytes(Path(folder) / name, data)
    return name, hashlib.sha256(data).hexdigest()


def read_automaton(path) -> Automaton:
    """Read and validate ``automaton.json`` or ``automaton.json.gz`` (by its suffix).

    Parameters
    ----------
    path : str or path-like
        The file (:func:`write_automaton`).

    Raises
    ------
    FormatError
        Not gzip, not UTF-8, or as :func:`automaton_from_json`.
    """
    path = Path(path)
    data = path.read_bytes()
    if path.suffix == ".gz":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError) as exc:
            raise FormatError(f"{path.name}: not gzip: {exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{path.name}: not UTF-8: {exc}") from None
    return automaton_from_json(text)


def _f(v) -> float | None:
    return None if v is None else float(v)


def _lin_from(d: dict) -> Linear:
    return Linear(tuple(float(c) for c in d["coeffs"]), float(d["const"]), d["rel"])


def automaton_from_json(text: str) -> Automaton:
    """Load and validate an automaton written by :func:`automaton_to_json`.

    Parameters
    ----------
    text : str

    Returns
    -------
    Automaton
        ``automaton_from_json(automaton_to_json(A)) == A``.

    Raises
    ------
    FormatError
        Not JSON; a schema violation (``"automaton.json: $.K: -1.0 is not > 0"``);
        a semantic error (unknown mode reference, duplicate id, bad expression, ...).

    Examples
    --------
    >>> automaton_from_json('{"format": "potnav.automaton"}')
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: automaton.json: $: missing required key 'version'
    """
    if not isinstance(text, str):
        raise FormatError(f"automaton.json: not JSON: expected text, got {type(text).__name__}")
    doc = parse_json(text, source="automaton.json")
    validate(doc, AUTOMATON_SCHEMA, name="automaton.json")
    modes = tuple(
        Mode(
            m["id"], m["cell"], m["policy"], m["rank"], tuple(m["flow"]),
            tuple(_lin_from(c) for c in m["invariant"]), m["domain"], m["flow_class"], tuple(m["analyses"]),
        )
        for m in doc["modes"]
    )
    trans = tuple(
        Transition(t["source"], t["target"], tuple(_lin_from(c) for c in t["guard"]), t["guard_domain"], t["reset"])
        for t in doc["transitions"]
    )
    A = Automaton(
        doc["name"], doc["field_kind"], float(doc["K"]), _f(doc["V_max"]), _f(doc["U_max"]), _f(doc["V_b"]),
        tuple(float(g) for g in doc["goal"]), float(doc["goal_radius"]), doc["goal_cell"], doc["n_cells"],
        modes, trans,
    )
    check_automaton(A, name="automaton.json")
    return A


def check_automaton(automaton: Automaton, *, name: str = "automaton") -> None:
    """Semantic checks beyond the schema; raise :class:`FormatError` on the first failure.

    Checks: an identifier name, a known field kind, positive ``K``,
    ``goal_radius`` and limits; ``goal_cell < n_cells``; limits both given or both absent; mode ids
    unique and equal to ``c<cell>.<policy>``; cells in range; each cell's ranks
    are ``0..k-1`` with policies in chain order and one top policy (``goal``
    exactly in the goal cell); transitions reference existing modes; switches go
    up the order; every expression and condition parses.

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The automaton to check.
    name : str, keyword-only
        Its name in error messages (a file name).

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]])
    >>> from verify.model.automaton import build_automaton
    >>> check_automaton(build_automaton(deploy(fs, (1.0, 0.5)), K=3.0))
    """

    def fail(msg: str) -> None:
        raise FormatError(f"{name}: {msg}")

    _check_header(automaton, fail)
    by_id = _check_modes(automaton, fail)
    for cell in range(automaton.n_cells):
        _check_chain(automaton, cell, fail)
    _check_transitions(automaton, by_id, fail)


def _check_header(A: Automaton, fail) -> None:
    if not (isinstance(A.name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", A.name)):
        fail(f"name must be an identifier, got {A.name!r}")
    if A.field_kind not in FIELD_KINDS:
        fail(f"field_kind must be one of {FIELD_KINDS}, got {A.field_kind!r}")
    for key in ("K", "V_max", "U_max", "goal_radius"):
        v = getattr(A, key)
        if not (v is None and key in ("V_max", "U_max")) and not (
            isinstance(v, float) and math.isfinite(v) and v > 0
        ):
            fail(f"{key} must be a positive finite number, got {v!r}")
    if not 0 <= A.goal_cell < A.n_cells:
        fail(f"goal_cell {A.goal_cell} is not a cell index (n_cells={A.n_cells})")
    if (A.V_max is None) != (A.U_max is None):
        fail("V_max and U_max must both be numbers or both be null")


def _check_modes(A: Automaton, fail) -> dict[str, Mode]:
    by_id: dict[str, Mode] = {}
    for k, m in enumerate(A.modes):
        if m.id in by_id:
            fail(f"modes[{k}]: duplicate mode id {m.id!r}")
        by_id[m.id] = m
        if m.id != f"c{m.cell}.{m.policy}":
            fail(f"modes[{k}]: id {m.id!r} does not match cell {m.cell} and policy {m.policy!r}")
        if not 0 <= m.cell < A.n_cells:
            fail(f"modes[{k}]: cell {m.cell} out of range (n_cells={A.n_cells})")
        if m.flow_class not in FLOW_ANALYSES:
            fail(f"modes[{k}]: unknown flow_class {m.flow_class!r}")
        for e in m.flow:
            parse_expression(e)
        parse_condition(m.domain)
    return by_id


def _check_chain(A: Automaton, cell: int, fail) -> None:
    chain = [m for m in A.modes if m.cell == cell]
    if not chain:
        fail(f"cell {cell} has no mode")
    ranks = sorted(m.rank for m in chain)
    if ranks != list(range(len(chain))):
        fail(f"cell {cell}: ranks {ranks} are not 0..{len(chain) - 1}")
    pols = [m.policy for m in sorted(chain, key=lambda m: m.rank)]
    if [POLICY_ORDER[p] for p in pols] != sorted(POLICY_ORDER[p] for p in pols) or len(set(
        POLICY_ORDER[p] for p in pols
    )) != len(pols):
        fail(f"cell {cell}: policies {pols} are not in chain order save < intermediate < nominal/goal")
    top = "goal" if cell == A.goal_cell else "nominal"
    if pols[-1] != top:
        fail(f"cell {cell}: highest mode must be {top!r}, got {pols[-1]!r}")


def _check_transitions(A: Automaton, by_id: dict[str, Mode], fail) -> None:
    for k, t in enumerate(A.transitions):
        for role in ("source", "target"):
            ref = getattr(t, role)
            if ref not in by_id:
                fail(f"transitions[{k}]: {role} {ref!r} is not a mode")
        if t.reset != "identity":
            fail(f"transitions[{k}]: reset must be 'identity', got {t.reset!r}")
        if t.kind == "switch" and by_id[t.target].rank <= by_id[t.source].rank:
            fail(f"transitions[{k}]: switch {t.source} -> {t.target} does not go up the order")
        parse_condition(t.guard_domain)


def schema_json() -> str:
    """:data:`AUTOMATON_SCHEMA` as deterministic JSON text.

    Examples
    --------
    >>> json.loads(schema_json())["$schema"]
    'https://json-schema.org/draft/2020-12/schema'
    """
    return json.dumps(AUTOMATON_SCHEMA, indent=2, sort_keys=True) + "\n"


def write_schema(path) -> Path:
    """Write :func:`schema_json` to ``path``; returns the path.

    Parameters
    ----------
    path : str or path-like
        File to write the JSON Schema to (atomically).

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_schema(os.path.join(d, "automaton.schema.json"))
    ...     p.read_text() == schema_json()
    True
    """
    return atomic_write_text(path, schema_json())
