r"""The JSON Schema (draft 2020-12) of ``certificate.json``, and its validation.

Top level::

    format    "potnav-certificate"          version   1
    inputs    {path, sha256, kind, goal}     parameters {name: number}
    goal_cell integer                        cells     [{id, vertices, outlet, target, checks, gain?}]
    checks    [check]                        summary   {holds, counts}
    automaton {modes, transitions, flow_classes, analyses, files}   (when built)

A cell's ``gain`` (with ``certify --gain``) holds ``K_min`` (sound upper bound on
the supremum of A/B over the domain), ``K_found`` (the falsifier's value),
``gap``, ``field``, ``domain`` (``delta``, ``theta_lo``, ``theta_hi`` in radians,
``speed_ratio`` ``[lo, hi]`` of ``|q_dot|/|X|``), ``method``, ``status``, ``seconds``.

A *check* is ``{name, status, method, message, cells, evidence}`` with
``status`` one of proven / estimated / falsified / failed / unknown;
``evidence`` is free-form plain data (numbers, strings, lists, objects;
non-finite numbers are written as the strings ``"inf"``, ``"-inf"``,
``"nan"``).

Notation
--------
==========  ==========================================
``doc``     a parsed certificate
==========  ==========================================
"""

from __future__ import annotations

import json

from reports.io import atomic_write_text
from verify.result import STATUSES
from verify.schema import validate

__all__ = ["CERTIFICATE_SCHEMA", "validate_certificate", "write_certificate_schema"]

_CHECK = {
    "type": "object",
    "required": ["name", "status", "method", "message", "cells", "evidence"],
    "additionalProperties": False,
    "properties": {
        "name": {"type": "string", "pattern": r"^[a-z_]+(\.[a-z_0-9]+)+$"},
        "status": {"enum": list(STATUSES)},
        "method": {"type": "string"},
        "message": {"type": "string"},
        "cells": {"type": "array", "items": {"type": "integer", "minimum": 0}},
        "evidence": {"type": "object"},
    },
}

CERTIFICATE_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "potnav-certificate-1",
    "title": "potnav certificate",
    "type": "object",
    "required": ["format", "version", "inputs", "parameters", "goal_cell", "cells", "checks", "summary"],
    "additionalProperties": False,
    "$defs": {
        "point": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
        "check": _CHECK,
        "gain": {
            "type": "object",
            "required": ["K_min", "K_found", "gap", "field", "domain", "method", "status", "seconds"],
            "properties": {
                "K_min": {"type": ["number", "string"]},
                "K_found": {"type": ["number", "string"]},
                "gap": {"type": ["number", "string"]},
                "field": {"enum": ["gradient", "unit"]},
                "status": {"enum": ["proven", "unknown", "failed"]},
                "method": {"type": "string"},
                "seconds": {"type": "number", "minimum": 0},
                "domain": {
                    "type": "object",
                    "required": ["delta", "theta_lo", "theta_hi"],
                    "properties": {
                        "delta": {"type": "number", "minimum": 0},
                        "theta_lo": {"type": "number", "minimum": 0},
                        "theta_hi": {"type": "number", "maximum": 3.1416},
                        "speed_ratio": {"type": "array", "items": {"type": "number"}, "minItems": 2,
                                        "maxItems": 2},
                        "speed": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
                    },
                },
            },
        },
    },
    "properties": {
        "format": {"const": "potnav-certificate"},
        "version": {"const": 1},
        "inputs": {
            "type": "object",
            "required": ["path", "sha256", "kind", "goal"],
            "additionalProperties": False,
            "properties": {
                "path": {"type": "string"},
                "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
                "kind": {"type": "string"},
                "goal": {"$ref": "#/$defs/point"},
            },
        },
        "parameters": {"type": "object", "additionalProperties": {"type": "number"}},
        "goal_cell": {"type": "integer", "minimum": 0},
        "cells": {
            "type": "array",
            "minItems": 1,
            "items": {
                "type": "object",
                "required": ["id", "vertices", "outlet", "target", "checks"],
                "additionalProperties": False,
                "properties": {
                    "gain": {"$ref": "#/$defs/gain"},
                    "id": {"type": "integer", "minimum": 0},
                    "vertices": {"type": "array", "minItems": 3, "items": {"$ref": "#/$defs/point"}},
                    "outlet": {"type": ["integer", "null"], "minimum": 0},
                    "target": {"type": ["integer", "null"], "minimum": 0},
                    "checks": {"type": "array", "items": {"$ref": "#/$defs/check"}},
                },
            },
        },
        "checks": {"type": "array", "items": {"$ref": "#/$defs/check"}},
        "summary": {
            "type": "object",
            "required": ["holds", "counts"],
            "additionalProperties": False,
            "properties": {
                "holds": {"type": "boolean"},
                "counts": {"type": "object", "additionalProperties": {"type": "integer", "minimum": 0}},
            },
        },
        "automaton": {
            "type": "object",
            "required": ["modes", "transitions", "flow_classes", "analyses", "files"],
            "additionalProperties": False,
            "properties": {
                "modes": {"type": "integer", "minimum": 1},
                "transitions": {"type": "integer", "minimum": 0},
                "flow_classes": {"type": "array", "items": {"type": "string"}},
                "analyses": {"type": "array", "items": {"type": "string"}},
                "files": {"type": "array", "items": {"type": "string"}},
            },
        },
    },
}


def validate_certificate(doc, *, name: str = "certificate.json") -> None:
    """Raise :class:`~potnav.errors.FormatError` (one line) unless ``doc`` follows the schema.

    Examples
    --------
    >>> validate_certificate({"format": "potnav-certificate"})
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: certificate.json: $: missing required key 'version'
    """
    validate(doc, CERTIFICATE_SCHEMA, name=name)


def write_certificate_schema(path):
    """Write the schema as JSON (sorted keys) to ``path``."""
    return atomic_write_text(path, json.dumps(CERTIFICATE_SCHEMA, indent=1, sort_keys=True) + "\n")
