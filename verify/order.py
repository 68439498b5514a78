r"""Graph and geometry checks of a deployment (networkx, shapely).

Every check takes a :class:`~verify.deployfile.DeploymentSpec` (plain data, so
a broken deployment made elsewhere can be checked) and returns a
:class:`~verify.result.CheckResult` with its evidence: the cycle, the cells
that do not reach the goal, the outlet that is not the shared segment, the
overlapping pair and its area, ...

Notation
--------
=============  ==========================================================
prepares       directed graph ``i -> succ(i)`` (paper §II-A)
adjacency      undirected graph of cells sharing a segment of positive length
``tol``        relative tolerance (lengths: times the extent; areas: times
               the total area)
=============  ==========================================================
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import shapely

from potnav.decompose import check_exact
from verify.result import CheckResult

__all__ = [
    "prepares_graph",
    "adjacency_graph",
    "check_in_tree",
    "check_complete",
    "check_outlets",
    "check_decomposition",
    "check_goal",
    "run_order_checks",
    "check_mode_order",
    "check_guards",
]


def _extent(spec) -> float:
    allv = np.concatenate(spec.cells)
    return float(np.ptp(allv, axis=0).max()) or 1.0


def prepares_graph(spec) -> nx.DiGraph:
    """Directed graph with an edge ``i -> successor[i]`` for every cell that has one."""
    g = nx.DiGraph()
    g.add_nodes_from(range(len(spec.cells)))
    g.add_edges_from((i, s) for i, s in enumerate(spec.successor) if s is not None)
    return g


def adjacency_graph(spec, *, tol: float = 1e-9) -> nx.Graph:
    """Cells sharing a segment of positive length (edge attribute ``length``)."""
    polys = [shapely.Polygon(c) for c in spec.cells]
    tree = shapely.STRtree(polys)
    a, b = tree.query(polys, predicate="intersects")
    g = nx.Graph()
    g.add_nodes_from(range(len(polys)))
    min_len = tol * _extent(spec)
    for i, j in zip(a.tolist(), b.tolist()):
        if i < j:
            shared = polys[i].boundary.intersection(polys[j].boundary).length
            if shared > min_len:
                g.add_edge(i, j, length=float(shared))
    return g


def check_in_tree(spec) -> CheckResult:
    r"""The prepares graph is an in-tree rooted at the goal cell.

    The goal cell has no successor, every other cell exactly one, and the
    graph has no cycle (a cycle would let a robot circulate forever).

    Examples
    --------
    >>> from verify.deployfile import DeploymentSpec
    >>> sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    >>> spec = DeploymentSpec.from_parts(sq, successor=[1, 0], outlet=[1, 3], goal=(1.5, .5), goal_cell=1)
    >>> r = check_in_tree(spec)
    >>> r.status, r.evidence["cycle"]
    ('falsified', [0, 1])
    """
    name, method = "order.in_tree", "networkx.find_cycle on the prepares graph"
    g = prepares_graph(spec)
    try:
        cyc = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        cyc = None
    if cyc is not None:
        cells = [int(u) for u, _ in cyc]
        loop = " -> ".join(str(c) for c in cells + cells[:1])
        return CheckResult(name, "falsified", method, f"the prepares graph has a cycle {loop}",
                           {"cycle": cells}, cells=cells)
    if spec.successor[spec.goal_cell] is not None:
        return CheckResult(name, "falsified", method,
                           f"the goal cell {spec.goal_cell} has a successor ({spec.successor[spec.goal_cell]})",
                           {"goal_cell": spec.goal_cell}, cells=(spec.goal_cell,))
    roots = [i for i, s in enumerate(spec.successor) if s is None and i != spec.goal_cell]
    if roots:
        return CheckResult(name, "falsified", method,
                           f"cells without a successor other than the goal cell: {roots}",
                           {"roots": roots}, cells=roots)
    depth = nx.shortest_path_length(g.reverse(copy=False), source=spec.goal_cell)
    return CheckResult(name, "proven", method, "the prepares graph is an in-tree rooted at the goal cell",
                       {"cells": len(spec.cells), "depth": max(depth.values())})


def check_complete(spec, *, tol: float = 1e-9) -> CheckResult:
    r"""Every cell of the goal's connected component reaches the goal cell.

    Cells of the adjacency component of the goal cell that do not reach it
    along successors are listed as ``stranded``; cells in other components
    as ``other_component`` (reported, not a failure: no chain of cells
    connects them to the goal).
    """
    name = "order.complete"
    method = "networkx: adjacency component of the goal cell vs ancestors in the prepares graph"
    adj = adjacency_graph(spec, tol=tol)
    comp = nx.node_connected_component(adj, spec.goal_cell)
    g = prepares_graph(spec)
    reach = nx.ancestors(g, spec.goal_cell) | {spec.goal_cell}
    stranded = sorted(int(i) for i in comp - reach)
    other = sorted(int(i) for i in set(range(len(spec.cells))) - comp)
    ev = {"component_cells": len(comp), "stranded": stranded, "other_component": other}
    if stranded:
        return CheckResult(name, "falsified", method,
                           f"cells {stranded} are connected to the goal but do not reach it", ev, cells=stranded)
    msg = "every cell of the goal's component reaches the goal"
    if other:
        msg += f"; {len(other)} cells lie in other components (unreachable)"
    return CheckResult(name, "proven", method, msg, ev)


def check_outlets(spec, *, tol: float = 1e-9) -> CheckResult:
    r"""Each outlet face is exactly the segment the cell shares with its target."""
    name, method = "order.outlets", "shapely: outlet segment vs intersection of the cells' boundaries"
    atol = tol * _extent(spec)
    bad = []
    worst = 0.0
    for i, (s, f) in enumerate(zip(spec.successor, spec.outlet)):
        if s is None:
            if f is not None:
                bad.append({"cell": i, "reason": "cell without a target has an outlet", "face": f})
            continue
        if f is None:
            bad.append({"cell": i, "reason": "cell has a target but no outlet face", "target": s})
            continue
        v = spec.cells[i]
        seg = shapely.LineString([v[f], v[(f + 1) % len(v)]])
        shared = shapely.Polygon(v).boundary.intersection(shapely.Polygon(spec.cells[s]).boundary)
        shared = shapely.line_merge(shapely.union_all([g for g in shapely.get_parts(shared) if g.length > 0])) \
            if shared.length > 0 else shapely.LineString()
        diff = float(seg.symmetric_difference(shared).length) if shared.length > 0 else float(seg.length)
        worst = max(worst, diff)
        if diff > atol:
            bad.append({"cell": i, "target": s, "face": f, "reason": "outlet is not the shared segment",
                        "outlet": [v[f].tolist(), v[(f + 1) % len(v)].tolist()],
                        "shared_length": float(shared.length), "mismatch_length": diff})
    if bad:
        b = bad[0]
        return CheckResult(name, "falsified", method,
                           f"cell {b['cell']}: {b['reason']}" + (f" ({len(bad)} cells)" if len(bad) > 1 else ""),
                           {"bad": bad}, cells=[x["cell"] for x in bad])
    return CheckResult(name, "proven", method, "every outlet is exactly the segment shared with the target",
                       {"max_mismatch_length": worst, "tolerance": atol})


def check_decomposition(spec, *, tol: float = 1e-9) -> CheckResult:
    r"""Cells are convex, pairwise interior-disjoint, and cover the free space."""
    name, method = "geometry.decomposition", "potnav.decompose.check_exact (shapely areas, turns)"
    rep = check_exact(spec.free_space, spec.cells, tol=tol)
    ev = {
        "coverage_error": rep.coverage_error,
        "overlaps": [list(p) for p in rep.overlaps],
        "nonconvex": list(rep.nonconvex),
        "partial_contacts": [list(p) for p in rep.partial_contacts],
        "messages": list(rep.messages),
    }
    # T-junctions are split by the deployment; they are reported, not a failure.
    bad = bool(rep.overlaps) or bool(rep.nonconvex) or rep.coverage_error > tol * max(spec.free_space.area, 1e-300)
    if bad:
        cells = sorted({c for p in rep.overlaps for c in p} | set(rep.nonconvex))
        first = next((m for m in rep.messages), "the decomposition is not exact")
        return CheckResult(name, "falsified", method, first, ev, cells=cells)
    return CheckResult(name, "proven", method, "cells are convex, disjoint and cover the free space", ev)


def check_goal(spec) -> CheckResult:
    r"""The goal lies in the free space and in the closure of the goal cell."""
    name, method = "geometry.goal", "shapely contains (free space) and covers (goal cell)"
    p = shapely.Point(*spec.goal)
    ev = {"goal": spec.goal.tolist(), "goal_cell": spec.goal_cell}
    if not spec.free_space.contains(p):
        return CheckResult(name, "falsified", method,
                           f"goal {tuple(spec.goal.tolist())} is outside the free space (or on its boundary)", ev)
    if not shapely.Polygon(spec.cells[spec.goal_cell]).covers(p):
        return CheckResult(name, "falsified", method,
                           f"goal {tuple(spec.goal.tolist())} is not in its goal cell {spec.goal_cell}", ev,
                           cells=(spec.goal_cell,))
    return CheckResult(name, "proven", method, "the goal is in the free space and in the goal cell", ev)


def run_order_checks(spec, *, tol: float = 1e-9) -> tuple[CheckResult, ...]:
    """All graph and geometry checks, in a fixed order."""
    return (
        check_goal(spec),
        check_decomposition(spec, tol=tol),
        check_in_tree(spec),
        check_complete(spec, tol=tol),
        check_outlets(spec, tol=tol),
    )


def check_mode_order(automaton) -> CheckResult:
    r"""Inside each cell, switches go only up the cell's partial order (no cycle).

    A cycle among a cell's modes would permit infinitely fast switching; the
    paper rules it out by the partial order (§I, §III-D).
    """
    name, method = "automaton.partial_order", "networkx: in-cell switch graph is a DAG with increasing rank"
    rank = {m.id: m.rank for m in automaton.modes}
    g = nx.DiGraph()
    g.add_nodes_from(rank)
    down = []
    for t in automaton.transitions:
        if t.kind != "switch" or t.source not in rank or t.target not in rank:
            continue
        g.add_edge(t.source, t.target)
        if rank[t.target] <= rank[t.source]:
            down.append([t.source, t.target])
    try:
        cyc = [u for u, _ in nx.find_cycle(g)]
    except nx.NetworkXNoCycle:
        cyc = []
    ev = {"modes": len(rank), "switches": g.number_of_edges(), "down_switches": down, "cycle": cyc}
    if cyc or down:
        what = f"a cycle {' -> '.join(cyc + cyc[:1])}" if cyc else f"a switch down the order {down[0]}"
        return CheckResult(name, "falsified", method, f"the mode graph has {what}", ev)
    return CheckResult(name, "proven", method, "switches inside every cell go only up the partial order", ev)


def check_guards(automaton, spec=None) -> CheckResult:
    r"""Every transition leads from and to modes that exist; outlet jumps go to the target cell."""
    name, method = "automaton.guards", "mode lookup for every transition; outlet jumps vs the prepares graph"
    ids = {m.id for m in automaton.modes}
    cell_of = {m.id: m.cell for m in automaton.modes}
    missing, wrong = [], []
    for t in automaton.transitions:
        if t.source not in ids or t.target not in ids:
            missing.append([t.source, t.target])
            continue
        if spec is not None and t.kind == "outlet":
            i, j = cell_of[t.source], cell_of[t.target]
            if spec.successor[i] != j:
                wrong.append([t.source, t.target])
    ev = {"transitions": len(automaton.transitions), "missing": missing, "not_to_target": wrong}
    if missing:
        return CheckResult(name, "falsified", method, f"transition {missing[0][0]} -> {missing[0][1]} "
                           "refers to a mode that does not exist", ev)
    if wrong:
        return CheckResult(name, "falsified", method, f"outlet jump {wrong[0][0]} -> {wrong[0][1]} does not "
                           "lead into the cell's target", ev)
    return CheckResult(name, "proven", method, "every guard leads to an existing mode of the right cell", ev)
