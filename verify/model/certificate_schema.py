r"""The JSON Schema (draft 2020-12) of ``certificate.json``, and its validation.

Top level::

    format    "potnav-certificate"          version   1
    inputs    {path, sha256, kind, goal, map?}  parameters {name: number}
    goal_cell integer                        cells     [{id, vertices, outlet, target, checks, gain?,
                                                         savable?, handoff?}]
    checks    [check]                        summary   {holds, counts, message?, unreachable?}
    cell_checks {name: {method, message}}    (the text the per-cell checks of that name share)
    components [{component, status, area, cells, unreachable_cells}]   (the free space's parts)
    free_space {parts: [{component, rings}]}   (each part's exterior ring, then its holes)
    unreachable_cells [{id, vertices, component}]   (cells of parts not connected to the goal)
    automaton {modes, transitions, flow_classes, analyses, files, sha256, spaceex}   (when built; sha256
              of automaton.json, or of automaton.json.gz above 1000 cells)
    limits    {V_max, U_max, K, field_kind, savable_sampling, figures, figures_note}   (with limits)

A cell's ``gain`` (with ``certify --gain``) holds ``K_min`` (sound upper bound on
the supremum of A/B over the domain), ``K_found`` (the falsifier's value),
``gap``, ``field``, ``domain`` (``delta``, ``theta_lo``, ``theta_hi`` in radians,
``speed_ratio`` ``[lo, hi]`` of ``|q_dot|/|X|``; in the goal cell also ``goal_delta``, the
radius of the excluded ball around the goal), ``method``, ``status``, ``boxes`` (evaluated) and
``max_boxes`` (the search's work budget: budgets are counted in work, never in seconds, so the
same inputs give the same statuses on any machine; ``unknown`` with "budget of N boxes
exhausted" when it runs out), ``seconds`` (recorded only) and ``tree``: every box the search
evaluated, as its bisection tree, so that a checker can re-evaluate every box
(:func:`verify.gain.boxes.decode_boxes`; ``field_parameters`` holds the field's floats for
:mod:`verify.recheck.gain`).  A tree is ``{encoding, nodes, fanout, root_shape,
codes, roots}``: ``roots`` the initial cover (``root_shape = [r, d]`` float64 little-endian,
row-major), ``codes`` one byte per node in breadth-first order (the roots first, then depth by
depth; children in the order of their parents, each parent's in split order), both
zlib-compressed and base64-encoded (``encoding`` says so).  A code is 0 for a leaf (bounded,
never split), 1 ... 7 for a box dropped (gain: 1, provably outside the domain), 8 and above for
a split (gain: 8, 9, 10 halve the first, second coordinate at the midpoint or theta at
:math:`\sqrt{\vartheta_{lo}\vartheta_{hi}}`; e-decay: 8 cuts in four quarters, and 2 marks a box
whose ``gamma`` lower bound is above the top level).  Gain boxes are rows ``(a_lo, a_hi, b_lo,
b_hi, theta_lo, theta_hi, owner)`` (Cartesian for ``owner = -1``, else polar ``[r] x [phi]``
around vertex sector ``owner``), e-decay boxes ``(x_lo, x_hi, y_lo, y_hi)``.  ``K_min`` is the
largest bound of the leaves; ``m_lo`` the running minimum of theirs
(:func:`verify.edecay.search.decode_boxes`).  An outlet cell's ``edecay`` carries its ``tree`` too.

With limits (``certify --V-max --U-max``) every cell has ``savable``: the sampled savable
fraction (``savable_fraction`` of the training labels, ``exact_fraction`` of the closed-form
braking labels, ``braking_fraction`` of the MATH §5 set ``B``), the SOS step (``degree``,
``solver``, ``solver_status``, ``sos_status``, ``eig_tol``, ``res_tol``, the smallest Gram
eigenvalue ``min_eigs`` and the coefficient residual ``residuals`` of the independent recheck
per SOS constraint), and the fresh-sample validation (``coverage`` of the savable samples,
``false_positives`` of ``n_inside`` and the Clopper-Pearson bound ``fp_upper`` at
``confidence``; ``null`` without a certified estimate); ``figure`` names its slice figure.
Every outlet cell has ``handoff``: ``status`` (proven / estimated / falsified), ``target``,
``face``, ``landing`` (exit-state counts by the highest target domain: ``none``, ``save``,
``intermediate``, ``nominal``), ``domains`` (per domain: ``status``, ``hits``, ``misses``,
``miss_upper``, and a missing ``state`` with its ``face``), ``state`` (a failing exit
state, or ``null``) and ``proof`` (the interval proof, :meth:`verify.handoff.OutletProof.as_dict`:
the outlet, the excluded vertex radii, the claim's limits and tolerances, the sub-segment
``edges`` with their field enclosures ``X`` and margin bounds, and the ``field``'s parameters,
:func:`verify.checks.handoff.field_parameters`; ``null`` without one).  A certified
savable entry has ``gram`` (:func:`verify.savable._gram_entry`: exponents, frame, ``p``, face
targets and Gram upper triangles as strings of exact reprs).  :mod:`verify.recheck` re-decides
hand-offs and SOS containment from these.

Evidence is stored once.  A check run per cell (``field.*``, ``gain.*``, ``savable.*``) keeps its
per-cell result, evidence included, in ``cells[i].checks``, and the hand-off's in
``cells[i].handoff``; the top-level check of the same name is their merge (worst status) and its
``evidence`` only points there: ``stored_in`` (``"cells[i].checks"`` or ``"cells[i].handoff"``),
``n_cells``, ``failing`` (cell ids) and ``worst_cell``.  (Certificates written before this kept a
copy of every cell's evidence in the merged check's ``evidence.per_cell``; readers accept both.)
A per-cell check leaves out what is the same in every cell: its ``cells`` (the cell's own id) and
its ``method`` and ``message`` where they are ``cell_checks[name]`` (the text most cells share,
written once at the top level); :func:`cell_checks` puts them back.

``components`` lists the parts of the free space (``status`` ``reachable`` for the goal's,
``unreachable`` for the others, with their ``area``, the deployment's ``cells`` in them and the
ids of ``unreachable_cells``, numbered after the deployment's cells); ``summary.unreachable``
totals the unreachable parts.  ``summary.holds`` is about the goal's part only.
``free_space`` carries every part's rings (the input floats; ``component`` is the part's index in
``components``), so that :mod:`verify.recheck` decides the partition from the certificate alone.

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
from verify.result import Status
from verify.model.schema import validate

__all__ = ["CERTIFICATE_SCHEMA", "cell_checks", "compact_cell_checks", "validate_certificate",
           "write_certificate_schema"]

#: A bisection tree (:func:`verify.interval.bnb.tree_to_dict`), inlined where used (the gain
#: definition is also validated on its own).
_TREE = {
    "type": ["object", "null"],
    "required": ["encoding", "nodes", "fanout", "root_shape", "codes", "roots"],
    "properties": {
        "encoding": {"type": "string"},
        "nodes": {"type": "integer", "minimum": 0},
        "fanout": {"type": "integer", "minimum": 0},
        "root_shape": {"type": "array", "items": {"type": "integer", "minimum": 0}, "minItems": 2,
                       "maxItems": 2},
        "codes": {"type": "string", "description": "uint8 per node, breadth-first, zlib, base64"},
        "roots": {"type": "string", "description": "float64 little-endian, zlib, base64"},
    },
}

_CHECK = {
    "type": "object",
    "required": ["name", "status", "method", "message", "cells", "evidence"],
    "additionalProperties": False,
    "properties": {
        "name": {"type": "string", "pattern": r"^[a-z_]+(\.[a-z_0-9]+)+$"},
        "status": {"enum": [s.value for s in Status]},
        "method": {"type": "string"},
        "message": {"type": "string"},
        "cells": {"type": "array", "items": {"type": "integer", "minimum": 0}},
        "evidence": {"type": "object"},
    },
}

#: A per-cell check (``cells[i].checks``): its ``method`` and ``message`` are left out where they
#: are the document's ``cell_checks[name]`` text, and ``cells`` where it is ``[i]``.
_CELL_CHECK = {
    "type": "object",
    "required": ["name", "status", "evidence"],
    "additionalProperties": False,
    "properties": dict(_CHECK["properties"]),
}

_NUM = {"type": ["number", "string"]}  # non-finite numbers are strings
_OPT_NUM = {"type": ["number", "string", "null"]}
_STATE = {"type": ["object", "null"], "required": ["q", "qdot"],
          "properties": {"q": {"$ref": "#/$defs/point"}, "qdot": {"$ref": "#/$defs/point"}}}
_FRACTION = {"type": "number", "minimum": 0, "maximum": 1}
_SAVABLE = {
    "type": "object",
    "required": ["status", "U_max", "V_max", "label_method", "label_margin", "n_train", "savable_fraction",
                 "exact_fraction", "braking_fraction", "label_agreement", "degree", "solver", "solver_status",
                 "sos_status", "eig_tol", "res_tol", "margin", "level", "min_eigs", "residuals",
                 "n_fresh", "n_inside", "coverage", "coverage_braking", "false_positives", "fp_upper",
                 "confidence", "counterexample"],
    "properties": {
        "status": {"enum": [s.value for s in Status]},
        "label_method": {"enum": ["closed_form", "simulation"]},
        "n_train": {"type": "integer", "minimum": 1},
        "savable_fraction": _FRACTION, "exact_fraction": _FRACTION, "braking_fraction": _FRACTION,
        "label_agreement": _FRACTION,
        "degree": {"type": "integer", "minimum": 2},
        "solver": {"type": "string"}, "solver_status": {"type": "string"},
        "sos_status": {"enum": ["certified", "uncertified", "failed"]},
        "eig_tol": {"type": "number"}, "res_tol": {"type": "number"},
        "min_eigs": {"type": "array", "items": _NUM, "minItems": 1},
        "residuals": {"type": "array", "items": _NUM, "minItems": 1},
        "n_fresh": {"type": ["integer", "null"], "minimum": 0},
        "n_inside": {"type": ["integer", "null"], "minimum": 0},
        "false_positives": {"type": ["integer", "null"], "minimum": 0},
        "coverage": _OPT_NUM, "coverage_braking": _OPT_NUM, "fp_upper": _OPT_NUM, "confidence": _OPT_NUM,
        "counterexample": _STATE,
        "figure": {"type": "string"},
        "gram": {"$ref": "#/$defs/gram"},
    },
}
_GRAM = {  # verify.savable._gram_entry: numbers as strings of exact reprs
    "type": "object",
    "required": ["exponents", "center", "scale", "V_max", "p", "targets", "grams"],
    "additionalProperties": False,
    "properties": {
        "exponents": {"type": "string", "pattern": r"^[0-9]+(,[0-9]+){3}(;[0-9]+(,[0-9]+){3})*$"},
        "center": {"$ref": "#/$defs/point"}, "scale": {"type": "number", "exclusiveMinimum": 0},
        "V_max": {"type": "number", "exclusiveMinimum": 0}, "p": {"type": "string"},
        "targets": {"type": "array", "minItems": 2, "items": {"type": "string"}},
        "grams": {"type": "array", "minItems": 2, "items": {"type": "string"}},
    },
}
_PIECE_NUM = {"type": ["number", "string"]}  # an enclosure bound may be non-finite (a string)
_PROOF = {  # verify.checks.handoff.OutletProof.as_dict
    "type": ["object", "null"],
    "required": ["proven", "outlet", "excluded", "U_max", "V_max", "tol", "angle_slack", "edges", "X", "margin",
                 "worst", "pieces_evaluated"],
    "additionalProperties": False,
    "properties": {
        "proven": {"type": "boolean"},
        "outlet": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"$ref": "#/$defs/point"}},
        "excluded": {"type": "array", "minItems": 2, "maxItems": 2, "items": {
            "type": "object", "required": ["vertex", "radius", "t"], "additionalProperties": False,
            "properties": {"vertex": {"$ref": "#/$defs/point"}, "radius": {"type": "number", "minimum": 0},
                           "t": {"type": "number", "minimum": 0, "maximum": 1}}}},
        "U_max": {"type": "number", "exclusiveMinimum": 0}, "V_max": {"type": "number", "exclusiveMinimum": 0},
        "tol": {"type": "number", "minimum": 0}, "angle_slack": {"type": "number", "minimum": 0},
        "edges": {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1}},
        "X": {"type": "array", "items": {"type": "array", "minItems": 4, "maxItems": 4, "items": _PIECE_NUM}},
        "margin": {"type": "array", "items": _PIECE_NUM},
        "worst": _PIECE_NUM,
        "pieces_evaluated": {"type": "integer", "minimum": 0},
        "field": {"type": "object", "required": ["center", "rotation", "m", "g", "epsilon", "E", "k"]},
    },
}
_DOMAIN = {
    "type": "object",
    "required": ["status", "hits", "misses", "miss_upper"],
    "properties": {
        "status": {"enum": ["proven", "estimated", "falsified"]},
        "hits": {"type": "integer", "minimum": 0},
        "misses": {"type": "integer", "minimum": 0},
        "miss_upper": {"type": "number", "minimum": 0, "maximum": 1},
        "state": _STATE,
        "face": {"type": "integer", "minimum": 0},
    },
}
_HANDOFF = {
    "type": "object",
    "required": ["status", "target", "face", "landing", "domains", "n_samples", "misses", "miss_upper", "state"],
    "properties": {
        "status": {"enum": ["proven", "estimated", "falsified"]},
        "target": {"type": "integer", "minimum": 0},
        "face": {"type": "integer", "minimum": 0},
        "landing": {
            "type": "object",
            "required": ["none", "save", "intermediate", "nominal"],
            "additionalProperties": False,
            "properties": {k: {"type": "integer", "minimum": 0} for k in ("none", "save", "intermediate", "nominal")},
        },
        "domains": {
            "type": "object",
            "required": ["save", "intermediate", "nominal"],
            "additionalProperties": False,
            "properties": {k: {"$ref": "#/$defs/domain"} for k in ("save", "intermediate", "nominal")},
        },
        "n_samples": {"type": "integer", "minimum": 0},
        "misses": {"type": "integer", "minimum": 0},
        "miss_upper": {"type": "number", "minimum": 0, "maximum": 1},
        "state": _STATE,
        "proof": {"$ref": "#/$defs/proof"},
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
        "cell_check": _CELL_CHECK,
        "savable": _SAVABLE,
        "handoff": _HANDOFF,
        "domain": _DOMAIN,
        "gram": _GRAM,
        "proof": _PROOF,
        "gain": {
            "type": "object",
            "required": ["K_min", "K_found", "gap", "field", "domain", "method", "status", "seconds"],
            "properties": {
                "K_min": {"type": ["number", "string"]},
                "K_found": {"type": ["number", "string"]},
                "gap": {"type": ["number", "string"]},
                "field": {"enum": ["gradient", "unit", "speed"]},
                "status": {"enum": ["proven", "unknown", "failed"]},
                "method": {"type": "string"},
                "seconds": {"type": "number", "minimum": 0, "description": "recorded only, never a budget"},
                "boxes": {"type": "integer", "minimum": 0, "description": "boxes evaluated"},
                "max_boxes": {"type": ["integer", "null"], "minimum": 0,
                              "description": "the search's work budget in boxes (absent in older certificates)"},
                "tree": _TREE,
                "field_parameters": {"type": "object", "description": "the floats the field is evaluated from "
                                     "(verify.checks.handoff.field_parameters), for verify.recheck"},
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
                        "goal_delta": {"type": "number", "exclusiveMinimum": 0},
                    },
                },
            },
        },
    },
    "properties": {
        "limits": {
            "type": "object",
            "required": ["V_max", "U_max", "K", "field_kind", "savable_sampling", "figures", "figures_note"],
            "additionalProperties": False,
            "properties": {
                "V_max": {"type": "number", "exclusiveMinimum": 0},
                "U_max": {"type": "number", "exclusiveMinimum": 0},
                "K": {"type": "number", "exclusiveMinimum": 0},
                "field_kind": {"type": "string"},
                "savable_sampling": {"type": "object"},
                "figures": {"type": "array", "items": {"type": "string"}},
                "figures_note": {"type": "string"},
                "speed_profile": {"type": "object", "required": ["name", "claim", "handoff_speed", "cells"]},
                "hybrid_figure": {"type": "string"},
            },
        },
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
                "attractor": {"$ref": "#/$defs/point",
                              "description": "the goal cell's attractor, where deploy moved the goal (on or too near "
                                             "a face of its cell) strictly inside; the goal cell is built with it"},
                "K": {"type": "number", "description": "the deployment's gain K of the dynamic policy"},
                "field_kind": {"type": "string", "description": "the field the per-cell checks are for"},
                "map": {"type": "object"},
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
                    "edecay": {
                        "type": "object",
                        "required": ["status", "field", "method", "domain", "m_lo", "m_found", "gap", "seconds"],
                        "properties": {
                            "status": {"enum": ["proven", "failed"]},
                            "field": {"const": "gradient"},
                            "domain": {"type": "object", "required": ["delta_e", "levels"]},
                            "m_lo": {"type": "array", "items": {"type": ["number", "string"]}},
                            "m_found": {"type": "array", "items": {"type": ["number", "string"]}},
                            "max_boxes": {"type": ["integer", "null"], "minimum": 0,
                                          "description": "the search's work budget in boxes"},
                            "tree": _TREE,
                        },
                    },
                    "savable": {"$ref": "#/$defs/savable"},
                    "handoff": {"$ref": "#/$defs/handoff"},
                    "id": {"type": "integer", "minimum": 0},
                    "vertices": {"type": "array", "minItems": 3, "items": {"$ref": "#/$defs/point"}},
                    "outlet": {"type": ["integer", "null"], "minimum": 0},
                    "target": {"type": ["integer", "null"], "minimum": 0},
                    "checks": {"type": "array", "items": {"$ref": "#/$defs/cell_check"}},
                },
            },
        },
        "cell_checks": {
            "type": "object",
            "description": "per check name, the method and message its per-cell results share (written once)",
            "additionalProperties": {"type": "object", "required": ["method", "message"], "additionalProperties": False,
                                     "properties": {"method": {"type": "string"}, "message": {"type": "string"}}},
        },
        "checks": {"type": "array", "items": {"$ref": "#/$defs/check"}},
        "summary": {
            "type": "object",
            "required": ["holds", "counts"],
            "additionalProperties": False,
            "properties": {
                "holds": {"type": "boolean"},
                "counts": {"type": "object", "additionalProperties": {"type": "integer", "minimum": 0}},
                "message": {"type": "string"},
                "unreachable": {
                    "type": "object",
                    "required": ["components", "area", "cells"],
                    "additionalProperties": False,
                    "properties": {
                        "components": {"type": "array", "items": {"type": "integer", "minimum": 0}},
                        "area": {"type": "number", "minimum": 0},
                        "cells": {"type": "array", "items": {"type": "integer", "minimum": 0}},
                    },
                },
            },
        },
        "free_space": {
            "type": "object",
            "required": ["parts"],
            "additionalProperties": False,
            "properties": {"parts": {"type": "array", "items": {
                "type": "object", "required": ["component", "rings"], "additionalProperties": False,
                "properties": {"component": {"type": "integer", "minimum": 0},
                               "rings": {"type": "array", "minItems": 1, "items": {
                                   "type": "array", "minItems": 3, "items": {"$ref": "#/$defs/point"}}}}}}},
        },
        "components": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["component", "status", "area", "cells", "unreachable_cells"],
                "additionalProperties": False,
                "properties": {
                    "component": {"type": "integer", "minimum": 0},
                    "status": {"enum": ["reachable", "unreachable"]},
                    "area": {"type": "number", "minimum": 0},
                    "cells": {"type": "array", "items": {"type": "integer", "minimum": 0}},
                    "unreachable_cells": {"type": "array", "items": {"type": "integer", "minimum": 0}},
                },
            },
        },
        "unreachable_cells": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["id", "vertices", "component"],
                "additionalProperties": False,
                "properties": {
                    "id": {"type": "integer", "minimum": 0},
                    "vertices": {"type": "array", "minItems": 3, "items": {"$ref": "#/$defs/point"}},
                    "component": {"type": "integer", "minimum": 0},
                },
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
                "sha256": {"type": "object", "additionalProperties": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
                           "description": "file name -> sha256 of automaton.json (or automaton.json.gz: the "
                                          "gzip-compressed one-line JSON of a map above 1000 cells)"},
                "spaceex": {"type": "string", "minLength": 1,
                            "description": "what the SpaceEx export encodes of the automaton's semantics, "
                                           "or why it was not written"},
            },
        },
    },
}


def validate_certificate(doc, *, name: str = "certificate.json") -> None:
    """Raise :class:`~potnav.errors.FormatError` (one line) unless ``doc`` follows the schema.

    Parameters
    ----------
    doc : dict
        A certificate document (parsed ``certificate.json``).
    name : str, keyword-only
        Its name in error messages.

    Examples
    --------
    >>> validate_certificate({"format": "potnav-certificate"})
    Traceback (most recent call last):
    ...
    potnav.errors.FormatError: certificate.json: $: missing required key 'version'
    """
    validate(doc, CERTIFICATE_SCHEMA, name=name)


def compact_cell_checks(cells: list[list[dict]]) -> tuple[list[list[dict]], dict]:
    """Return the per-cell checks without their shared text, and that text (``cell_checks``).

    ``cells[i]`` are cell ``i``'s checks as :meth:`verify.result.CheckResult.to_dict` gives them.
    Per name, the shared ``method`` and ``message`` are the most frequent ones (ties: the
    smallest text), so the result depends on the checks only.

    Parameters
    ----------
    cells : list of list of dict
        Per cell, its checks (``name``, ``status``, ``method``, ``message``, ``cells``, ``evidence``).

    Examples
    --------
    >>> a = {"name": "f.x", "status": "proven", "method": "m", "message": "ok", "cells": [0], "evidence": {}}
    >>> b = dict(a, message="odd", cells=[1])
    >>> per, shared = compact_cell_checks([[a], [b], [dict(a, cells=[2])]])
    >>> shared, per[1]
    ({'f.x': {'method': 'm', 'message': 'ok'}}, [{'name': 'f.x', 'status': 'proven', 'message': 'odd', 'evidence': {}}])
    >>> cell_checks({"cell_checks": shared, "cells": [{"id": 1, "checks": per[1]}]}, 0) == [b]
    True
    """
    counts: dict = {}
    for checks in cells:
        for c in checks:
            for key in ("method", "message"):
                tally = counts.setdefault(c["name"], {"method": {}, "message": {}})[key]
                tally[c[key]] = tally.get(c[key], 0) + 1
    shared = {name: {key: min(t[key], key=lambda v, t=t[key]: (-t[v], v)) for key in ("method", "message")}
              for name, t in sorted(counts.items())}
    out = []
    for i, checks in enumerate(cells):
        out.append([{k: v for k, v in c.items()
                     if not (k == "cells" and v == [i]) and not (k in ("method", "message") and v == shared[c["name"]][k])}
                    for c in checks])
    return out, shared


def cell_checks(doc: dict, k: int) -> list[dict]:
    """Return the checks of ``doc["cells"][k]`` whole (``method``, ``message`` and ``cells`` put back).

    Parameters
    ----------
    doc : dict
        A certificate document.
    k : int
        Position of the cell in ``doc["cells"]``.
    """
    cell = doc["cells"][k]
    shared = doc.get("cell_checks") or {}
    out = []
    for c in cell.get("checks", []):
        full = {"cells": [cell["id"]], **shared.get(c["name"], {}), **c}
        out.append({key: full[key] for key in ("name", "status", "method", "message", "cells", "evidence") if key in full})
    return out


def write_certificate_schema(path):
    """Write the schema as JSON (sorted keys) to ``path``.

    Parameters
    ----------
    path : str or path-like
        File to write the JSON Schema to (atomically).
    """
    return atomic_write_text(path, json.dumps(CERTIFICATE_SCHEMA, indent=1, sort_keys=True) + "\n")
