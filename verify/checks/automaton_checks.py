r"""Checks of the hybrid automaton's structure: switches go up each cell's partial order, guards lead to real modes.

Each takes an :class:`~verify.model.automaton.Automaton` and returns a
:class:`~verify.result.CheckResult` with its evidence.  They are re-exported by
:mod:`verify.checks.order`, beside the deployment's graph checks.
"""

from __future__ import annotations

import networkx as nx

from verify.result import CheckResult

__all__ = ["check_guards", "check_mode_order"]


def check_mode_order(automaton) -> CheckResult:
    r"""Inside each cell, switches go only up the cell's partial order (no cycle).

    A cycle among a cell's modes would permit infinitely fast switching; the
    paper rules it out by the partial order (§I, §III-D).

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The hybrid automaton of the deployment.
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
    r"""Every transition leads from and to modes that exist; outlet jumps go to the target cell.

    Parameters
    ----------
    automaton : verify.model.automaton.Automaton
        The hybrid automaton of the deployment.
    spec : verify.model.deployfile.DeploymentSpec, optional
        When given, outlet jumps must go to the cell's successor in it.
    """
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
