r"""A small validator for the subset of JSON Schema (draft 2020-12) that potnav's exports use.

No dependency: the documents we ship (``automaton.json``, later ``certificate.json``)
use only a handful of keywords, and a failing document must give one clear line.

Notation
--------
==============  ==============================================================
``instance``    a decoded JSON value (dict, list, str, int, float, bool, None)
``schema``      a JSON Schema as a Python dict (the subset below)
``path``        JSON path of the offending value, e.g. ``$.modes[3].rank``
==============  ==============================================================

Supported keywords: ``type`` (a name or a list of names), ``enum``, ``const``,
``properties``, ``required``, ``additionalProperties`` (``false`` or a schema),
``items``, ``minItems``, ``maxItems``, ``minimum``, ``exclusiveMinimum``,
``maximum``, ``minLength``, ``pattern``, ``$ref`` (local ``#/$defs/...`` only),
``$defs``; annotation keywords (``$schema``, ``$id``, ``title``,
``description``) are ignored.  Any other keyword raises :class:`InputError`
(a schema bug, not a document bug).

JSON types follow the specification: ``integer`` accepts ints (not bools),
``number`` accepts ints and floats (not bools; NaN and infinities are refused,
JSON has none).

Examples
--------
>>> validate({"K": 2.0}, {"type": "object", "required": ["K"],
...                       "properties": {"K": {"type": "number", "exclusiveMinimum": 0}}})
>>> validate({"K": -1}, {"type": "object",
...                      "properties": {"K": {"type": "number", "exclusiveMinimum": 0}}})
Traceback (most recent call last):
...
potnav.errors.FormatError: document: $.K: -1 is not > 0
"""

from __future__ import annotations

import math
import re
from typing import Any

from potnav.errors import FormatError, InputError

__all__ = ["validate", "SUPPORTED_KEYWORDS"]

#: Keywords the validator understands (others in a schema raise InputError).
SUPPORTED_KEYWORDS = frozenset(
    {
        "type", "enum", "const", "properties", "required", "additionalProperties", "items",
        "minItems", "maxItems", "minimum", "exclusiveMinimum", "maximum", "minLength", "pattern",
        "$ref", "$defs", "$schema", "$id", "title", "description",
    }
)

_TYPE_NAMES = ("object", "array", "string", "integer", "number", "boolean", "null")


def _type_of(x: Any) -> str:
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "boolean"
    if isinstance(x, int):
        return "integer"
    if isinstance(x, float):
        return "number"
    if isinstance(x, str):
        return "string"
    if isinstance(x, list | tuple):
        return "array"
    if isinstance(x, dict):
        return "object"
    return type(x).__name__


def _is_type(x: Any, name: str) -> bool:
    t = _type_of(x)
    if name == "number":
        return t in ("integer", "number") and (t == "integer" or math.isfinite(x))
    return t == name


def _short(x: Any) -> str:
    s = repr(x)
    return s if len(s) <= 40 else s[:37] + "..."


def validate(instance: Any, schema: dict, *, name: str = "document") -> None:
    """Check ``instance`` against ``schema``; raise on the first violation.

    Parameters
    ----------
    instance : JSON value
    schema : dict
        A schema in the supported subset; ``$ref`` resolves against its ``$defs``.
    name : str, keyword-only
        Prefix of the error message (the document's name).

    Raises
    ------
    FormatError
        One line: ``"<name>: <path>: <what is wrong>"``.
    InputError
        The schema uses an unsupported keyword or a non-local ``$ref``.

    Examples
    --------
    >>> s = {"type": "array", "items": {"type": "integer"}, "minItems": 1}
    >>> validate([1, 2], s)
    >>> validate([1, "a"], s, name="ids")
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: ids: $[1]: expected integer, got string
    """
    _validate(instance, schema, schema, "$", name)


def _resolve(ref: str, root: dict) -> dict:
    m = re.fullmatch(r"#/\$defs/([A-Za-z0-9_]+)", ref)
    if m is None or m.group(1) not in root.get("$defs", {}):
        raise InputError(f"schema: unsupported or unknown $ref {ref!r}")
    return root["$defs"][m.group(1)]


def _fail(name: str, path: str, msg: str) -> None:
    raise FormatError(f"{name}: {path}: {msg}")


def _validate(x: Any, s: dict, root: dict, path: str, name: str) -> None:
    if not SUPPORTED_KEYWORDS.issuperset(s):
        raise InputError(f"schema: unsupported keywords {sorted(set(s) - SUPPORTED_KEYWORDS)} at {path}")
    if "$ref" in s:
        _validate(x, _resolve(s["$ref"], root), root, path, name)
    _check_type(x, s, path, name)
    if "const" in s and not (x == s["const"] and _type_of(x) == _type_of(s["const"])):
        _fail(name, path, f"must be {s['const']!r}, got {_short(x)}")
    if "enum" in s and not any(x == e and _type_of(x) == _type_of(e) for e in s["enum"]):
        _fail(name, path, f"{_short(x)} is not one of {s['enum']}")
    if _is_type(x, "number"):
        _check_number(x, s, path, name)
    if isinstance(x, str):
        _check_string(x, s, path, name)
    if isinstance(x, list | tuple):
        _check_array(x, s, root, path, name)
    if isinstance(x, dict):
        _check_object(x, s, root, path, name)


def _check_type(x: Any, s: dict, path: str, name: str) -> None:
    if "type" not in s:
        return
    names = s["type"] if isinstance(s["type"], list) else [s["type"]]
    for t in names:
        if t not in _TYPE_NAMES:
            raise InputError(f"schema: unknown type {t!r} at {path}")
    if not any(_is_type(x, t) for t in names):
        _fail(name, path, f"expected {' or '.join(names)}, got {_type_of(x)}")


def _check_number(x, s: dict, path: str, name: str) -> None:
    if "minimum" in s and not x >= s["minimum"]:
        _fail(name, path, f"{x!r} is not >= {s['minimum']!r}")
    if "exclusiveMinimum" in s and not x > s["exclusiveMinimum"]:
        _fail(name, path, f"{x!r} is not > {s['exclusiveMinimum']!r}")
    if "maximum" in s and not x <= s["maximum"]:
        _fail(name, path, f"{x!r} is not <= {s['maximum']!r}")


def _check_string(x: str, s: dict, path: str, name: str) -> None:
    if "minLength" in s and len(x) < s["minLength"]:
        _fail(name, path, f"string shorter than {s['minLength']}")
    if "pattern" in s and re.search(s["pattern"], x) is None:
        _fail(name, path, f"{_short(x)} does not match {s['pattern']!r}")


def _check_array(x, s: dict, root: dict, path: str, name: str) -> None:
    if "minItems" in s and len(x) < s["minItems"]:
        _fail(name, path, f"expected at least {s['minItems']} items, got {len(x)}")
    if "maxItems" in s and len(x) > s["maxItems"]:
        _fail(name, path, f"expected at most {s['maxItems']} items, got {len(x)}")
    if "items" in s:
        fast = _fast_check(s["items"], root)
        if fast is not None and all(map(fast, x)):
            return  # every item valid: the slow walk below only runs to name the first bad one
        for i, item in enumerate(x):
            _validate(item, s["items"], root, f"{path}[{i}]", name)


_ANNOTATIONS = frozenset({"$schema", "$id", "title", "description"})
_FAST: dict[int, tuple] = {}  # id(schema) -> (schema, predicate or None); the schema kept alive: ids stay unique


def _fast_check(s: dict, root: dict):
    """Return a predicate deciding ``s`` for a homogeneous array's items, or None where ``s`` is not simple.

    Simple: a number or integer with bounds, or an array of those with a length range (after a
    ``$ref``).  The predicate accepts exactly what :func:`_validate` accepts.
    """
    hit = _FAST.get(id(s))
    if hit is None or hit[0] is not s:
        hit = _FAST[id(s)] = (s, _compile_fast(s, root))
    return hit[1]


def _compile_fast(s: dict, root: dict):
    """Build the predicate of :func:`_fast_check` (None where ``s`` is not simple)."""
    keys = set(s) - _ANNOTATIONS
    if keys == {"$ref"}:
        return _fast_check(_resolve(s["$ref"], root), root)
    if keys <= {"type", "minimum", "maximum", "exclusiveMinimum"} and s.get("type") in ("number", "integer"):
        return _scalar_predicate(s)
    if not keys <= {"type", "items", "minItems", "maxItems"} or s.get("type") != "array" or "items" not in s:
        return None
    item = _fast_check(s["items"], root)
    if item is None:
        return None
    lo, hi = s.get("minItems", 0), s.get("maxItems", math.inf)
    return lambda x: type(x) in (list, tuple) and lo <= len(x) <= hi and all(map(item, x))


def _scalar_predicate(s: dict):
    """Return the predicate of a number (or integer) schema with its bounds."""
    lo, hi = s.get("minimum", -math.inf), s.get("maximum", math.inf)
    above = s.get("exclusiveMinimum", -math.inf)
    isfinite = math.isfinite
    if s["type"] == "integer":
        return lambda x: type(x) is int and lo <= x <= hi and x > above
    return lambda x: (type(x) is int or (type(x) is float and isfinite(x))) and lo <= x <= hi and x > above


def _check_object(x: dict, s: dict, root: dict, path: str, name: str) -> None:
    for key in s.get("required", ()):
        if key not in x:
            _fail(name, path, f"missing required key {key!r}")
    props = s.get("properties", {})
    extra = s.get("additionalProperties", True)
    for key in sorted(x, key=str):
        sub = f"{path}.{key}"
        if key in props:
            _validate(x[key], props[key], root, sub, name)
        elif extra is False:
            _fail(name, path, f"unexpected key {key!r}")
        elif isinstance(extra, dict):
            _validate(x[key], extra, root, sub, name)
