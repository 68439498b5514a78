r"""The verdict of a certificate: whether this deployment, with this K (and these limits), does its job.

A pure function of the certificate document (plain data) and, when the document does not
record them, the deployment's gain ``K`` and field kind.

Notation
--------
==============  ==================================================================
``doc``         the certificate (``certificate.json`` parsed)
``K``           the deployment's velocity-regulation gain
``K_min``       a cell's sound upper bound on sup A/B over its domain Omega
                (``gain.orientation``): for ``K > K_min`` the orientation error
                decreases at every state of Omega
``K_found``     the largest A/B a falsifier found (``K_found <= K_min``)
``status``      proven / estimated / falsified / failed / unknown (worst first:
                falsified, failed, unknown, estimated, proven)
``answer``      ``proven`` (every check proven, K sufficient), ``estimated`` (every
                check holds, some only on samples), ``unknown`` (nothing fails,
                something is not decided), ``no`` (a check fails or K < a proven K_min)
==============  ==================================================================
"""

from __future__ import annotations

from reports.text import STATUS_RANK, num, plural, worst_status

__all__ = ["cell_status", "gain_verdict", "verdict", "verdict_lines"]

_ANSWERS = ("no", "unknown", "estimated", "proven")


def cell_status(doc: dict) -> dict[int, tuple[str, str | None]]:
    """Per cell id: the worst status over all of its checks and the check that has it.

    A cell's checks are its own (``cell["checks"]``), its hand-off (``handoff``) and every
    document-level check that names the cell among its ``cells`` (e.g. ``hybrid.runs``,
    ``savable.handoff``) unless the cell has its own entry of that name (a merged check carries
    the worst status over all cells). A cell without any check is ``unknown``.

    Parameters
    ----------
    doc : dict
        The certificate document.

    Returns
    -------
    dict
        Cell id -> ``(status, check name)``; the name is ``None`` for a cell without checks.

    Examples
    --------
    >>> doc = {"cells": [{"id": 0, "checks": [{"name": "a", "status": "estimated"}],
    ...                   "handoff": {"status": "falsified"}}, {"id": 1, "checks": []}],
    ...        "checks": [{"name": "hybrid.runs", "status": "falsified", "cells": [1]}]}
    >>> cell_status(doc)
    {0: ('falsified', 'savable.handoff'), 1: ('falsified', 'hybrid.runs')}
    """
    named: dict[int, list[tuple[str, str]]] = {c["id"]: [] for c in doc["cells"]}
    for c in doc["cells"]:
        named[c["id"]] += [(ch["status"], ch["name"]) for ch in c.get("checks", [])]
        if c.get("handoff"):
            named[c["id"]].append((c["handoff"]["status"], "savable.handoff"))
    for ch in doc.get("checks", []):  # a merged check's status is its worst cell's: a cell's own entry wins
        for i in ch.get("cells") or ():
            if i in named and all(n != ch["name"] for _, n in named[i]):
                named[i].append((ch["status"], ch["name"]))
    out = {}
    for i, pairs in named.items():
        if not pairs:
            out[i] = ("unknown", None)
            continue
        worst = worst_status(s for s, _ in pairs)
        out[i] = (worst, next(n for s, n in pairs if s == worst))
    return out


def gain_verdict(gain: dict | None, K: float | None) -> str | None:
    """``sufficient`` (K > a proven K_min), ``insufficient`` (K <= a proven K_min) or ``unknown``.

    ``None`` when the cell has no gain entry.

    Parameters
    ----------
    gain : dict or None
        The cell's ``gain`` entry (``K_min``, ``status``, ...).
    K : float or None
        The deployment's gain.

    Returns
    -------
    str or None
        The verdict.

    Examples
    --------
    >>> g = {"K_min": 200.0, "K_found": 190.0, "status": "proven"}
    >>> gain_verdict(g, 20.0), gain_verdict(g, 250.0), gain_verdict(g, None), gain_verdict(None, 20.0)
    ('insufficient', 'sufficient', 'unknown', None)
    """
    if gain is None:
        return None
    k_min = gain.get("K_min")
    if K is None or gain.get("status") != "proven" or isinstance(k_min, str) or k_min is None:
        return "unknown"
    return "sufficient" if K > k_min else "insufficient"


def _recorded(doc: dict, K, field_kind):
    """K and the field kind: given, else as the document records them (limits, e-decay entries)."""
    lim = doc.get("limits") or {}
    inp = doc.get("inputs") or {}
    if K is None:
        K = inp.get("K", lim.get("K"))
    if K is None:
        K = next((c["edecay"]["K"] for c in doc["cells"] if (c.get("edecay") or {}).get("K") is not None), None)
    return (None if K is None else float(K)), field_kind or inp.get("field_kind") or lim.get("field_kind")


def _fields(doc: dict, field_kind) -> list[dict]:
    """Return the field each part of the certificate is about (from the data), with a note where it differs."""
    parts = [{"part": "deployment", "field": field_kind or "not recorded",
              "note": "the nominal modes' field X (automaton, simulation)"}]
    for key, part in (("gain", "gain.orientation"), ("edecay", "gain.edecay")):
        kinds = sorted({c[key]["field"] for c in doc["cells"] if (c.get(key) or {}).get("field")})
        for k in kinds:
            note = "Lemma 3.3's orientation error" if key == "gain" else "Lemma 3.4 by the velocity-error route"
            if field_kind and k != field_kind:
                note += f"; computed on the {k} field inside a {field_kind}-field certificate"
            parts.append({"part": part, "field": k, "note": note})
    if doc.get("limits"):
        parts.append({"part": "savable, savable.handoff, hybrid.runs", "field": doc["limits"]["field_kind"],
                      "note": "under the limits V_max, U_max"})
    return parts


def _cells(doc: dict, K) -> list[dict]:
    status = cell_status(doc)
    rows = []
    for c in doc["cells"]:
        s, name = status[c["id"]]
        g = c.get("gain")
        gv = gain_verdict(g, K)
        rows.append({"id": c["id"], "status": s, "worst_check": name,
                     "K_min": None if g is None else g.get("K_min"),
                     "K_found": None if g is None else g.get("K_found"), "gain": gv,
                     "below_found": bool(gv == "insufficient" and isinstance(g.get("K_found"), float)
                                         and K < g["K_found"])})
    return rows


def _gain_part(cells: list[dict], K) -> dict | None:
    with_gain = [c for c in cells if c["gain"] is not None]
    if not with_gain:
        return None
    numeric = [c for c in with_gain if isinstance(c["K_min"], (int, float))]
    top = max(numeric, key=lambda c: (c["K_min"], -c["id"])) if numeric else None
    bad = [c["id"] for c in with_gain if c["gain"] == "insufficient"]
    unk = [c["id"] for c in with_gain if c["gain"] == "unknown"]
    v = "insufficient" if bad else ("unknown" if unk else "sufficient")
    return {"K": K, "verdict": v, "K_min_max": None if top is None else top["K_min"],
            "cell": None if top is None else top["id"], "insufficient": bad, "unknown": unk,
            "below_found": [c["id"] for c in with_gain if c["below_found"]], "cells": len(with_gain)}


def _answer(doc: dict, cells: list[dict], gain: dict | None, loose: list[dict]) -> str:
    statuses = [c["status"] for c in cells] + [c["status"] for c in loose]
    worst = worst_status(statuses, empty="unknown")
    if worst in ("falsified", "failed") or (gain and gain["verdict"] == "insufficient"):
        return "no"
    if worst == "unknown" or (gain and gain["verdict"] == "unknown") or not doc["summary"].get("holds", False):
        return "unknown"
    return worst


def _headline(v: dict) -> str:
    n = len(v["cells"])
    bits = []
    w = v["worst_cell"]
    if w is not None and w["gain"] == "insufficient":
        bits.append(f"worst cell {w['id']}: K_min = {num(w['K_min'])} >= K, checks at worst {w['status']}")
    elif w is not None and w["status"] != "proven":
        bits.append(f"worst cell {w['id']}: {w['status']}" + (f" ({w['check']})" if w["check"] else ""))
    bits += [f"{c['name']} {c['status']}" for c in v["deployment_checks"]]
    g = v["gain"]
    if g is not None:
        K = "K not recorded" if g["K"] is None else f"K = {num(g['K'])}"
        if g["verdict"] == "insufficient":
            bits.append(f"{K} is insufficient in {len(g['insufficient'])} of {plural(g['cells'], 'cell')} "
                        f"(largest K_min = {num(g['K_min_max'])} in cell {g['cell']})")
        elif g["verdict"] == "sufficient":
            bits.append(f"{K} > K_min in {plural(g['cells'], 'cell', every=True)} (largest {num(g['K_min_max'])}, "
                        f"cell {g['cell']})")
        else:
            bits.append(f"{K}: sufficiency unknown in {len(g['unknown'])} of {plural(g['cells'], 'cell')}")
    cells = plural(n, "cell")
    head = {"proven": f"YES, proven in {plural(n, 'cell', every=True)}", "estimated": f"YES, but only estimated ({cells})",
            "unknown": f"NOT DECIDED ({cells})", "no": f"NO ({cells})"}[v["answer"]]
    return head + (": " + "; ".join(bits) if bits else "")


def verdict(certificate: dict, *, K: float | None = None, field_kind: str | None = None) -> dict:
    """Answer what a user asks of a certificate: whether the deployment, with its K and limits, does its job.

    Parameters
    ----------
    certificate : dict
        The certificate document.
    K : float, optional, keyword-only
        The deployment's gain; default: as recorded (``inputs.K``, else ``limits.K``, else the
        e-decay entries' ``K``), else not known (every gain verdict is then ``unknown``).
    field_kind : str, optional, keyword-only
        The deployment's field; default ``inputs.field_kind``, else ``limits.field_kind``, when recorded.

    Returns
    -------
    dict
        Plain data: ``answer`` (see the notation), ``headline`` (one line), ``exit_code`` (0 when
        the answer is proven or estimated, else 1), ``K``, ``field_kind``, ``limits``
        (``V_max``, ``U_max`` or ``None``), ``cells`` (per cell ``id``, ``status``, ``worst_check``,
        ``K_min``, ``K_found``, ``gain`` and ``below_found``: K below the falsifier's value, so a
        state of Omega where the orientation error grows at this K is known), ``worst_cell``,
        ``counts`` (cells per status), ``deployment_checks`` (failing checks tied to no cell),
        ``gain`` (``None`` without gain entries) and ``fields`` (the field each part is for).

    Examples
    --------
    >>> doc = {"summary": {"holds": True}, "checks": [], "cells": [
    ...     {"id": 0, "checks": [{"name": "gain.orientation", "status": "proven"}],
    ...      "gain": {"K_min": 200.5, "K_found": 190.9, "status": "proven", "field": "unit"}},
    ...     {"id": 1, "checks": [{"name": "gain.orientation", "status": "proven"}],
    ...      "gain": {"K_min": 1763.3, "K_found": 1700.0, "status": "proven", "field": "unit"}}]}
    >>> v = verdict(doc, K=20.0, field_kind="unit")
    >>> v["answer"], v["exit_code"], v["gain"]["cell"], v["gain"]["insufficient"]
    ('no', 1, 1, [0, 1])
    >>> v["headline"]
    'NO (2 cells): worst cell 1: K_min = 1763 >= K, checks at worst proven; K = 20 is insufficient in 2 of 2 cells (largest K_min = 1763 in cell 1)'
    """
    doc = certificate
    K, field_kind = _recorded(doc, K, field_kind)
    cells = _cells(doc, K)
    gain = _gain_part(cells, K)
    tied = {n for c in doc["cells"] for n in (ch["name"] for ch in c.get("checks", []))}
    loose = [{"name": ch["name"], "status": ch["status"]} for ch in doc.get("checks", [])
             if ch["status"] not in ("proven", "estimated") and not ch.get("cells") and ch["name"] not in tied]
    counts = {s: sum(1 for c in cells if c["status"] == s) for s in STATUS_RANK}
    worst = min(cells, key=lambda c: (STATUS_RANK[c["status"]], c["gain"] != "insufficient",
                                      -(c["K_min"] if isinstance(c["K_min"], (int, float)) else -1.0), c["id"]),
                default=None)
    lim = doc.get("limits")
    v = {"answer": _answer(doc, cells, gain, loose), "K": K, "field_kind": field_kind,
         "limits": None if not lim else {"V_max": lim["V_max"], "U_max": lim["U_max"]}, "cells": cells,
         "worst_cell": None if worst is None else {"id": worst["id"], "status": worst["status"],
                                                   "check": worst["worst_check"], "gain": worst["gain"],
                                                   "K_min": worst["K_min"]},
         "counts": counts, "deployment_checks": loose, "gain": gain, "fields": _fields(doc, field_kind)}
    v["headline"] = _headline(v)
    v["exit_code"] = 0 if v["answer"] in ("proven", "estimated") else 1
    return v


def verdict_lines(v: dict) -> list[str]:
    """Return the verdict as plain text lines (the CLI summary and the report's opening).

    Parameters
    ----------
    v : dict
        The verdict (:func:`verdict`).

    Returns
    -------
    list of str
        The lines.

    Examples
    --------
    >>> v = verdict({"summary": {"holds": True}, "checks": [],
    ...              "cells": [{"id": 0, "checks": [{"name": "a", "status": "proven"}]}]}, K=20.0)
    >>> verdict_lines(v)[0]
    'Verdict: YES, proven in the one cell.'
    """
    lines = [f"Verdict: {v['headline']}."]
    K = "not recorded" if v["K"] is None else num(v["K"])
    lim = v["limits"]
    lines.append(f"K = {K}, field {v['field_kind'] or 'not recorded'}, limits "
                 + ("none" if lim is None else f"V_max = {num(lim['V_max'], 'm/s')}, U_max = {num(lim['U_max'], 'm/s^2')}")
                 + "; cells by worst status: " + ", ".join(f"{s} {n}" for s, n in v["counts"].items() if n) + ".")
    for f in v["fields"]:
        if f["part"] != "deployment" and "computed on" in f["note"]:
            lines.append(f"{f['part']}: {f['note']}.")
    g = v["gain"]
    if g is not None and g["below_found"]:
        lines.append(f"K is below the falsifier's value in cells {', '.join(map(str, g['below_found']))}: "
                     "a state of Omega where the orientation error grows at this K is known.")
    return lines
