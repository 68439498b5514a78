r"""The certificate document of ``certify`` (but its per-cell run) and ``certificate.json``'s canonical text.

Its schema: :mod:`verify.model.certificate_schema`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import shapely

from reports.io import atomic_write_text
from verify.model.certificate_schema import compact_cell_checks
from verify.model.spaceex import SPACEEX_SEMANTICS
from verify.result import Status, plain

__all__ = ["CERTIFICATE_FORMAT", "automaton_part", "certificate_document", "certificate_text", "components_part",
           "write_certificate"]


CERTIFICATE_FORMAT = "potnav-certificate"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def components_part(checks, unreachable, n_spec: int) -> tuple[list, list, dict]:
    """Return the document's ``components`` and ``unreachable_cells``, and the summary's ``unreachable``.

    From the ``geometry.decomposition`` evidence: the free space's parts, the goal's marked
    ``reachable``; the others are unreachable (not a failure: no chain of cells leads to the goal).
    The cells of ``unreachable`` get the ids after the deployment's ``n_spec`` cells.

    Parameters
    ----------
    checks : list of CheckResult
        The order checks (``geometry.decomposition`` among them).
    unreachable : sequence of array_like
        Vertices of the cells not connected to the goal.
    n_spec : int
        Cells of the deployment.
    """
    dec = next(r for r in checks if r.name == "geometry.decomposition")
    comps = plain(dec.evidence["components"])
    owner = {i: c["component"] for c in comps for i in c["unreachable_cells"]}
    extra = [{"id": i, "vertices": plain(v), "component": owner[i]} for i, v in enumerate(unreachable, start=n_spec)]
    far = [c for c in comps if c["status"] == "unreachable"]
    return comps, extra, {"components": [c["component"] for c in far], "area": float(sum(c["area"] for c in far)),
                          "cells": sorted(i for c in far for i in c["cells"] + c["unreachable_cells"])}


def _free_space_part(free_space) -> dict:
    """Return the certificate's ``free_space``: every part's rings (exterior, then holes; input floats, no closing vertex)."""
    return {"parts": [{"component": k, "rings": [plain(np.asarray(r.coords, dtype=float)[:-1])
                                                  for r in (p.exterior, *p.interiors)]}
                      for k, p in enumerate(shapely.get_parts(free_space))]}


def _summary(checks, unreachable: dict) -> dict:
    holds = all(r.holds for r in checks)
    msg = "every check holds" if holds else "NOT every check holds"
    if unreachable["components"]:
        k = len(unreachable["components"])
        msg += (f" (on the goal's component); {k} component{'s' if k > 1 else ''} of the free space "
                f"(components {unreachable['components']}, area {unreachable['area']:g}, cells "
                f"{unreachable['cells']}) {'are' if k > 1 else 'is'} not connected to the goal: unreachable, "
                "not certified")
    return {"holds": holds, "counts": {s.value: sum(r.status == s for r in checks) for s in Status},
            "message": msg, "unreachable": unreachable}


def certificate_document(path: Path, spec, kind: str, map_source, checks, part, components, unreachable_cells, far, *,
                         K, field_kind) -> dict:
    """Return the certificate document but its ``automaton`` and ``limits`` parts.

    Parameters
    ----------
    path : pathlib.Path
        The input file (its name and sha256 are recorded).
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data.
    kind : str
        What the input was (``"deployment file"``, ``"free space (hm decomposition)"``).
    map_source : dict or None
        The map's provenance (:func:`potnav.mapload.load_map`).
    checks : list of CheckResult
        The document-level results.
    part : object or None
        The per-cell part (``per_cell``, ``entries``, ``dep``); None when the cells were not run.
    components, unreachable_cells, far : list, list, dict
        As :func:`components_part` returns them.
    K : float, keyword-only
        The deployment's gain.
    field_kind : str, keyword-only
        The field the checks are for.
    """
    per_cell = part.per_cell if part is not None else [[] for _ in spec.cells]
    entries = part.entries if part is not None else [{} for _ in spec.cells]
    cell_checks, shared = compact_cell_checks([[r.to_dict() for r in rs] for rs in per_cell])
    return {
        "format": CERTIFICATE_FORMAT,
        "version": 1,
        "inputs": {"path": path.name, "sha256": _sha256(path), "kind": kind,
                   "goal": plain(spec.goal), **_attractor(spec, part), "K": float(K), "field_kind": field_kind,
                   **({"map": plain(map_source)} if map_source else {})},
        "parameters": dict(sorted(spec.parameters.items())),
        "cells": [
            {"id": i, "vertices": plain(c), "outlet": o, "target": s,
             "checks": cell_checks[i], **entries[i]}
            for i, (c, o, s) in enumerate(zip(spec.cells, spec.outlet, spec.successor))
        ],
        "cell_checks": shared,
        "goal_cell": spec.goal_cell,
        "free_space": _free_space_part(spec.free_space),
        "components": components,
        "unreachable_cells": unreachable_cells,
        "checks": [r.to_dict() for r in checks],
        "summary": _summary(checks, far),
    }


def _attractor(spec, part) -> dict:
    """Return ``{"attractor": point}`` where deploy moved the goal inside its cell (on a face, or too near one), else ``{}``."""
    if part is None or np.array_equal(np.asarray(part.dep.attractor), np.asarray(spec.goal)):
        return {}
    return {"attractor": plain(part.dep.attractor)}


def automaton_part(automaton, refusal, a_file: tuple[str, bytes]) -> dict:
    """Return the document's ``automaton`` part: size, classes, files (the JSON's sha256) and the SpaceEx semantics.

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The automaton.
    refusal : str or None
        Why no SpaceEx export is written (None: it is).
    a_file : (str, bytes)
        The JSON file's name and bytes (:func:`verify.model.automaton_json.automaton_file`).
    """
    name, data = a_file
    return {"modes": len(automaton.modes), "transitions": len(automaton.transitions),
            "flow_classes": list(automaton.flow_classes), "analyses": list(automaton.analyses),
            "files": [name] + ([] if refusal else ["automaton.xml", "automaton.cfg"]),
            "sha256": {name: hashlib.sha256(data).hexdigest()},
            "spaceex": refusal or SPACEEX_SEMANTICS}


def certificate_text(doc: dict) -> str:
    r"""Return the canonical text of ``certificate.json``: a top-level key a line, and a cell a line.

    Keys sorted, no spaces, floats as ``repr``: deterministic bytes, written by the C encoder
    (an indented dump of a 20,000-cell document goes through the pure-Python one).

    Parameters
    ----------
    doc : dict
        The certificate document (plain data).

    Examples
    --------
    >>> print(certificate_text({"version": 1, "cells": [{"id": 0, "b": [1.5, 2]}, {"id": 1}]}), end="")
    {
    "cells":[
    {"b":[1.5,2],"id":0},
    {"id":1}
    ],
    "version":1
    }
    """
    def dump(v) -> str:
        return json.dumps(v, sort_keys=True, separators=(",", ":"))

    lines = []
    for key in sorted(doc):
        value = doc[key]
        if key == "cells" and isinstance(value, list):
            text = "[\n" + ",\n".join(dump(c) for c in value) + ("\n]" if value else "]")
        else:
            text = dump(value)
        lines.append(f"{dump(key)}:{text}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def write_certificate(doc: dict, out: Path) -> Path:
    """Write ``certificate.json`` (:func:`certificate_text`: canonical, a cell a line; atomic).

    Parameters
    ----------
    doc : dict
        The certificate document.
    out : path-like
        The output folder.
    """
    return atomic_write_text(Path(out) / "certificate.json", certificate_text(doc))
