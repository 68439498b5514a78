"""Order and automaton claims: ``order.in_tree``, ``order.complete``, ``order.outlets``, ``automaton.*``.

The prepares graph is walked in linear time; shared segments are the exact collinear overlaps of
:mod:`verify.recheck.geometry`; the automaton claims read ``automaton.json`` beside the certificate.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from verify.recheck.base import CONFIRMED, NOT_RECHECKABLE, REJECTED, BadCertificate, Geo, cell_index, targets
from verify.recheck.geometry import by_line, cell_segments, contacts, line

__all__ = ["CLAIMS"]


def _in_tree(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
    gc, succ = cell_index(geo.goal_cell, geo.n, "goal_cell"), targets(geo)
    if succ[gc] is not None:
        return REJECTED, f"the goal cell {gc} has a successor ({succ[gc]})"
    roots = [i for i, s in enumerate(succ) if s is None and i != gc]
    if roots:
        return REJECTED, f"cells without a successor other than the goal cell: {roots[:10]}"
    depth = _depths(succ, gc)
    if None in depth:
        i = depth.index(None)
        walk = [i]
        while succ[walk[-1]] not in walk:
            walk.append(succ[walk[-1]])
        loop = walk[walk.index(succ[walk[-1]]):]
        return REJECTED, "the prepares graph has a cycle " + " -> ".join(map(str, loop + loop[:1]))
    return CONFIRMED, f"every cell's successor walk ends at the goal cell {gc} (depth {max(depth)})"


def _depths(succ: list, gc: int) -> list:
    """Successor steps from each cell to the goal cell (``None``: never reaches it); linear time."""
    depth: list = [None] * len(succ)
    depth[gc] = 0
    state = [0] * len(succ)  # 0 new, 1 on the current walk, 2 done
    for start in range(len(succ)):
        walk, i = [], start
        while i is not None and state[i] == 0 and depth[i] is None:
            state[i] = 1
            walk.append(i)
            i = succ[i]
        d = None if i is None or state[i] == 1 and depth[i] is None else depth[i]
        for j in reversed(walk):
            d = None if d is None else d + 1
            depth[j], state[j] = d, 2
    return depth


def _complete(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
    gc = cell_index(geo.goal_cell, geo.n, "goal_cell")
    depth = _depths(targets(geo), gc)
    parent = list(range(len(geo.cells)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in contacts(by_line(cell_segments(geo))):
        parent[find(i)] = find(j)
    comp = [i for i in range(len(geo.cells)) if find(i) == find(gc)]
    stranded = [i for i in comp if i >= geo.n or depth[i] is None]
    if stranded:
        return REJECTED, f"cells {stranded[:10]} share a segment chain with the goal cell but do not reach it"
    return CONFIRMED, (f"the {len(comp)} cells sharing a segment chain with the goal cell all reach it "
                       "(exact collinear overlaps)")


def _outlet_defect(i: int, s: int, f: int, geo: Geo, shared: dict) -> str | None:
    pairs = shared.get((min(i, s), max(i, s)), [])
    mine = [(a, lo, hi) if i < s else (b, lo, hi) for a, b, lo, hi in pairs]
    others = sorted({g for g, _, _ in mine if g != f})
    if others:
        return f"cell {i} also shares face(s) {others} with its target {s}"
    c = geo.cells[i]
    _, tp, tq, _ = line(c[f], c[(f + 1) % len(c)])
    at = min(tp, tq)
    for lo, hi in sorted((lo, hi) for _, lo, hi in mine):
        if lo > at:
            break
        at = max(at, hi)
    if at < max(tp, tq):
        return f"outlet face {f} of cell {i} is not wholly shared with its target {s}"
    return None


def _outlets(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
    succ, shared, bad, n_out = targets(geo), None, [], 0
    for i, (s, f) in enumerate(zip(succ, geo.outlet)):
        if (s is None) != (f is None):
            bad.append(f"cell {i}: target {s} but outlet {f}")
        elif s is not None:
            n_out += 1
            f = cell_index(f, len(geo.cells[i]), f"cell {i} outlet")
            shared = contacts(by_line(cell_segments(geo))) if shared is None else shared
            why = _outlet_defect(i, s, f, geo, shared)
            if why is not None:
                bad.append(why)
    if bad:
        return REJECTED, f"{bad[0]} ({len(bad)} bad outlets)"
    return CONFIRMED, f"{n_out} outlets are each exactly the segment shared with the target (exact)"


def _automaton_doc(doc: dict, base) -> dict | None:
    """Return the automaton file the certificate lists (``automaton.json``, or ``automaton.json.gz``), parsed."""
    files = (doc.get("automaton") or {}).get("files") or []
    name = next((f for f in ("automaton.json", "automaton.json.gz") if f in files), None)
    if base is None or name is None or not (Path(base) / name).is_file():
        return None
    try:
        data = (Path(base) / name).read_bytes()
        a = json.loads(gzip.decompress(data) if name.endswith(".gz") else data)
    except (OSError, EOFError, ValueError, RecursionError) as exc:
        raise BadCertificate(f"{name}: {exc}") from None
    if not isinstance(a, dict) or not isinstance(a.get("modes"), list) or not isinstance(a.get("transitions"), list):
        raise BadCertificate(f"{name}: not a potnav automaton")
    return a


def _automaton(kind: str):
    def check(geo: Geo, doc: dict, claim: dict, base=None) -> tuple[str, str]:
        a = _automaton_doc(doc, base)
        if a is None:
            return NOT_RECHECKABLE, "automaton.json is not next to the certificate"
        rec = doc["automaton"]
        if (len(a["modes"]), len(a["transitions"])) != (rec.get("modes"), rec.get("transitions")):
            return NOT_RECHECKABLE, (f"automaton.json ({len(a['modes'])} modes, {len(a['transitions'])} "
                                     f"transitions) is not the certificate's ({rec.get('modes')}, "
                                     f"{rec.get('transitions')})")
        modes = {m.get("id"): m for m in a["modes"] if isinstance(m, dict)}
        succ = targets(geo)
        for t in a["transitions"]:
            src, dst = modes.get(t.get("source")), modes.get(t.get("target"))
            if src is None or dst is None:
                return REJECTED, f"transition {t.get('source')} -> {t.get('target')} refers to a missing mode"
            if kind == "order" and src.get("cell") == dst.get("cell") and not dst.get("rank") > src.get("rank"):
                return REJECTED, f"switch {t['source']} -> {t['target']} does not go up the partial order"
            if kind == "guards" and src.get("cell") != dst.get("cell") and succ[src["cell"]] != dst.get("cell"):
                return REJECTED, f"outlet jump {t['source']} -> {t['target']} does not lead into the target cell"
        if kind == "order":
            return CONFIRMED, "every in-cell switch of automaton.json goes strictly up in rank (so no cycle)"
        return CONFIRMED, "every transition of automaton.json joins existing modes; jumps go to the target cell"
    return check


def not_recorded(what: str):
    """Return a claim check answering ``not re-checkable`` with the reason ``what``."""
    def check(geo: Geo, doc: dict, claim: dict) -> tuple[str, str]:
        return NOT_RECHECKABLE, what
    return check


CLAIMS = {"order.in_tree": _in_tree, "order.complete": _complete, "order.outlets": _outlets,
          "automaton.partial_order": _automaton("order"), "automaton.guards": _automaton("guards")}
