r"""Graph and geometry checks of a deployment (networkx, shapely).

The geometry checks are decided exactly on the input floats (rational
arithmetic, :mod:`verify.checks.exact_geometry`); no tolerance relative to the map's
size or area is used.  Every check takes a :class:`~verify.model.deployfile.DeploymentSpec` (plain data, so
a broken deployment made elsewhere can be checked) and returns a
:class:`~verify.result.CheckResult` with its evidence: the cycle, the cells
that do not reach the goal, the outlet that is not the shared segment, the
overlapping pair and its area, ...

Notation
--------
=============  ==========================================================
prepares       directed graph ``i -> succ(i)`` (paper §II-A)
adjacency      undirected graph of cells sharing a segment of positive length
``atol``       tolerance in map units (only where asked for; the default 0 is exact)
=============  ==========================================================
"""

from __future__ import annotations

from fractions import Fraction

import networkx as nx
import numpy as np
import shapely

from potnav.errors import InputError
from verify.checks.exact_geometry import (
    convex_overlap,
    convexity_defects_exact,
    oriented_rings,
    point_location,
    twice_area_exact,
)
from verify.checks.exact_partition import face_contacts, partition_residual, shared_lengths
from verify.checks.automaton_checks import check_guards, check_mode_order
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


def prepares_graph(spec) -> nx.DiGraph:
    """Directed graph with an edge ``i -> successor[i]`` for every cell that has one.

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).
    """
    g = nx.DiGraph()
    g.add_nodes_from(range(len(spec.cells)))
    g.add_edges_from((i, s) for i, s in enumerate(spec.successor) if s is not None)
    return g


def adjacency_graph(spec) -> nx.Graph:
    """Cells sharing a segment of positive length, decided exactly (edge attribute ``length``).

    See :func:`verify.checks.exact_partition.face_contacts` (complete on a partition of the free space).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).

    Examples
    --------
    >>> from verify.model.deployfile import DeploymentSpec
    >>> sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]], [[2, 1], [3, 1], [3, 2], [2, 2]]]
    >>> spec = DeploymentSpec.from_parts(sq, successor=[1, None, 1], outlet=[1, None, 3], goal=(1.5, .5), goal_cell=1)
    >>> sorted(adjacency_graph(spec).edges)  # cells 1 and 2 touch at one point only
    [(0, 1)]
    """
    pairs, length = face_contacts(spec.cells)
    g = nx.Graph()
    g.add_nodes_from(range(len(spec.cells)))
    g.add_edges_from((int(i), int(j), {"length": float(L)}) for (i, j), L in zip(pairs, length))
    return g


def _shared_length(faces: dict) -> float:
    """Total length of the shared pieces ``faces`` (from :func:`shared_lengths`)."""
    return float(sum(d["length"] for d in faces.values()))


def _successor_cycle(successor) -> list[int]:
    """Return a cycle of the functional graph ``i -> successor[i]`` (its cells in order), or ``[]``; linear time.

    (``networkx.find_cycle`` took quadratic time on deep in-trees: 22 s for 10,000 cells.)

    Examples
    --------
    >>> _successor_cycle([1, 2, 0, None]), _successor_cycle([1, None, 1])
    ([0, 1, 2], [])
    """
    state = [0] * len(successor)  # 0 new, 1 on the current walk, 2 done
    for start in range(len(successor)):
        walk, i = [], start
        while i is not None and state[i] == 0:
            state[i] = 1
            walk.append(i)
            i = successor[i]
        if i is not None and state[i] == 1:
            return walk[walk.index(i):]
        for j in walk:
            state[j] = 2
    return []


def check_in_tree(spec) -> CheckResult:
    r"""Return the prepares graph is an in-tree rooted at the goal cell.

    The goal cell has no successor, every other cell exactly one, and the
    graph has no cycle (a cycle would let a robot circulate forever).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).

    Examples
    --------
    >>> from verify.model.deployfile import DeploymentSpec
    >>> sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1, 0], [2, 0], [2, 1], [1, 1]]]
    >>> spec = DeploymentSpec.from_parts(sq, successor=[1, 0], outlet=[1, 3], goal=(1.5, .5), goal_cell=1)
    >>> r = check_in_tree(spec)
    >>> r.status, r.evidence["cycle"]
    ('falsified', [0, 1])
    """
    name, method = "order.in_tree", "successor walk (each cell has at most one successor) on the prepares graph"
    g = prepares_graph(spec)
    cells = _successor_cycle(spec.successor)
    if cells:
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


def check_complete(spec) -> CheckResult:
    r"""Every cell of the goal's connected component reaches the goal cell.

    Cells of the adjacency component of the goal cell (cells sharing a
    segment of positive length, decided exactly) that do not reach it along
    successors are listed as ``stranded``; cells in other components as
    ``other_component`` (reported, not a failure: no chain of cells connects
    them to the goal).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).
    """
    name = "order.complete"
    method = "networkx: exact face-sharing component of the goal cell vs ancestors in the prepares graph"
    adj = adjacency_graph(spec)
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


def _outlet_defect(v, f, faces: dict) -> str | None:
    """Why face ``f`` of cell ``v`` is not exactly the part of its boundary shared with the target."""
    if f not in faces:
        return "outlet is not the shared segment (the target does not touch it along a segment)"
    if not faces[f]["whole"]:
        return "outlet is not the shared segment (the target shares only part of it)"
    others = sorted(g for g in faces if g != f)
    if others:
        return f"outlet is not the shared segment (the target also shares face(s) {others})"
    return None


def check_outlets(spec) -> CheckResult:
    r"""Each outlet face is exactly the segment the cell shares with its target (decided exactly).

    The outlet face must lie wholly on edges of the target, and no other face
    of the cell may share a segment of positive length with it (collinearity
    and overlaps on exact rationals, :func:`verify.checks.exact_partition.shared_lengths`).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).
    """
    name, method = "order.outlets", "exact: outlet face vs the faces shared with the target (rational arithmetic)"
    bad, pairs, rows = [], [], []
    for i, (s, f) in enumerate(zip(spec.successor, spec.outlet)):
        if s is None and f is not None:
            bad.append({"cell": i, "reason": "cell without a target has an outlet", "face": f})
        elif s is not None and f is None:
            bad.append({"cell": i, "reason": "cell has a target but no outlet face", "target": s})
        elif s is not None:
            pairs.append((i, s))
            rows.append((i, s, f))
    for (i, s, f), faces in zip(rows, shared_lengths(spec.cells, pairs)):
        v = spec.cells[i]
        why = _outlet_defect(v, f, faces)
        if why is not None:
            shared = _shared_length(faces)
            bad.append({"cell": i, "target": s, "face": f, "reason": why,
                        "outlet": [v[f].tolist(), v[(f + 1) % len(v)].tolist()], "shared_length": shared,
                        "shared_faces": sorted(faces)})
    bad.sort(key=lambda b: b["cell"])
    if bad:
        b = bad[0]
        return CheckResult(name, "falsified", method,
                           f"cell {b['cell']}: {b['reason']}" + (f" ({len(bad)} cells)" if len(bad) > 1 else ""),
                           {"bad": bad, "exact": True}, cells=[x["cell"] for x in bad])
    return CheckResult(name, "proven", method, "every outlet is exactly the segment shared with the target",
                       {"bad": [], "outlets": len(rows), "exact": True})


def _components(spec):
    """Return the free space's parts (shapely polygons), their oriented rings and exact areas, the goal's part."""
    parts = list(shapely.get_parts(spec.free_space))
    rings = oriented_rings(parts)
    twice = twice_area_exact([r for r, _ in rings])
    area = [Fraction(0)] * len(parts)
    for (_, k), a in zip(rings, twice):
        area[k] += a / 2
    goal_part = next((k for k in range(len(parts))
                      if point_location(spec.goal, [r for r, o in rings if o == k]) == "inside"), None)
    return parts, rings, area, goal_part


def _cell_parts(parts, cells) -> np.ndarray:
    """Return the part holding each cell, by its vertex mean (inside a convex cell); else the nearest part.

    Only selects which parts' boundaries the cells' chain is compared with: a wrong
    choice cannot make the exact comparison succeed.
    """
    if len(parts) == 1:
        return np.zeros(len(cells), dtype=np.int64)
    v = np.concatenate(cells)
    n = np.array([len(c) for c in cells])
    pts = shapely.points(np.add.reduceat(v, np.cumsum(n) - n) / n[:, None])
    tree = shapely.STRtree(parts)
    where = np.full(len(cells), -1, dtype=np.int64)
    ip, ik = tree.query(pts, predicate="intersects")
    where[ip[::-1]] = ik[::-1]  # the first hit wins
    lost = np.flatnonzero(where < 0)
    if len(lost):
        where[lost] = tree.query_nearest(pts[lost], all_matches=False)[1]
    return where


def _overlapping_pairs(cells, suspects, convex_ok) -> list[list[int]]:
    """Exactly overlapping pairs of convex cells among those touching a suspect cell."""
    if not suspects:
        return []
    tree = shapely.STRtree([shapely.Polygon(c) for c in cells])
    out = set()
    for i in suspects:
        for j in tree.query(shapely.Polygon(cells[i])).tolist():
            if j != i and convex_ok[i] and convex_ok[j] and convex_overlap(cells[i], cells[j]):
                out.add((min(i, j), max(i, j)))
    return [list(p) for p in sorted(out)]


def _defect_width(pieces, cells, parts, atol: float) -> tuple[float, bool]:
    """Decide, with tolerance, whether the cell-count defects are thin.

    Tolerance mode (floats): the faces of the arrangement of the non-cancelling pieces where the
    cell count differs from the free space, and whether each one's largest inscribed circle has
    radius ``<= atol`` (shapely, to ``atol / 10``).  Returns the largest radius and the verdict;
    no such face found is not thin (never proven by default).
    """
    lines = shapely.linestrings([np.asarray(p.segment, float) for p in pieces])
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(shapely.union_all(lines))))
    if not len(faces):
        return float("inf"), False
    fs = shapely.union_all(parts)
    tree = shapely.STRtree([shapely.Polygon(c) for c in cells])
    worst, found = 0.0, False
    for face in faces:
        p = shapely.point_on_surface(face)
        excess = len(tree.query(p, predicate="contains")) - int(fs.contains(p))
        if excess == 0:
            continue
        found = True
        r = float(shapely.maximum_inscribed_circle(face, tolerance=atol / 10).length) if atol > 0 else float("inf")
        worst = max(worst, r)
    return worst, found and worst <= atol


def check_decomposition(spec, *, atol: float = 0.0, unreachable_cells=(), max_pieces: int = 20) -> CheckResult:
    r"""Cells are convex and partition the free space: decided exactly.

    * convexity: every turn ``>= 0`` exactly (collinear allowed, no spike, one
      turn around; :func:`verify.checks.exact_geometry.convexity_defects_exact`);
    * partition: the cells' edge chain equals the boundary chain of the parts
      of the free space they lie in, piece by piece on exact rationals, and the
      cells' areas sum exactly to those parts' area (the module docstring of
      :mod:`verify.checks.exact_geometry` proves that this is an exact partition:
      coverage and pairwise interior-disjointness);
    * several components: the goal's part is certified; parts that do not hold
      the goal are *unreachable* (listed in ``components`` with their area and
      cells, the cells of ``unreachable_cells`` numbered after the spec's).

    Parameters
    ----------
    spec : DeploymentSpec
    atol : float, keyword-only
        Map units.  ``0`` (default): only an exact partition is proven.  If
        positive and the chains differ, every region where the cell count
        differs from the free space (bounded by the non-cancelling pieces) must
        have an inscribed circle of radius ``<= atol`` (floats); a larger gap or
        overlap is falsified.  Recorded in the evidence.
    unreachable_cells : sequence of array_like (n_i, 2), keyword-only
        Cells of other components (:attr:`potnav.deployment.Deployment.unreachable`).
    max_pieces : int, keyword-only
        How many non-cancelling pieces the evidence lists.

    Examples
    --------
    >>> from verify.model.deployfile import DeploymentSpec
    >>> sq = [[[0, 0], [1, 0], [1, 1], [0, 1]], [[1 + 1e-9, 0], [2, 0], [2, 1], [1 + 1e-9, 1]]]
    >>> fs = shapely.box(0, 0, 2, 1)
    >>> spec = DeploymentSpec.from_parts(sq, successor=[1, None], outlet=[1, None], goal=(1.5, .5), goal_cell=1,
    ...                                  free_space=fs)
    >>> r = check_decomposition(spec)
    >>> r.status, r.evidence["partition"], r.cells
    ('falsified', 'no', (0, 1))
    >>> check_decomposition(spec, atol=1e-6).evidence["partition"]
    'within_atol'
    """
    name = "geometry.decomposition"
    method = ("exact rational arithmetic: convexity by orientation signs; partition by cancelling the cells' "
              "edge chain against the free-space boundary and equal exact areas")
    if not (np.isfinite(atol) and atol >= 0):
        raise InputError(f"atol must be a finite number >= 0, got {atol}")
    cells = [np.asarray(c, float) for c in spec.cells] + [np.asarray(c, float) for c in unreachable_cells]
    n_spec = len(spec.cells)
    parts, rings, area, goal_part = _components(spec)
    defects = convexity_defects_exact(cells)
    convex_ok = np.ones(len(cells), bool)
    convex_ok[[d["cell"] for d in defects]] = False
    where = _cell_parts(parts, cells)
    covered = sorted(set(where.tolist()) | ({goal_part} if goal_part is not None else set()))
    pieces, n_pieces = partition_residual(cells, [r for r, k in rings if k in covered], max_pieces=max_pieces)
    cells_area = sum(twice_area_exact(cells), Fraction(0)) / 2
    free_area = sum((area[k] for k in covered), Fraction(0))
    suspects = sorted({c for p in pieces for c in p.cells})
    overlaps = _overlapping_pairs(cells, suspects, convex_ok) if n_pieces else []
    partition = "exact" if n_pieces == 0 and cells_area == free_area else "no"
    width = 0.0
    if partition == "no" and atol > 0 and not defects:
        all_pieces, _ = partition_residual(cells, [r for r, k in rings if k in covered])
        width, thin = _defect_width(all_pieces, cells, [parts[k] for k in covered], atol)
        partition = "within_atol" if thin else "no"
    comps = _component_entries(parts, area, where, goal_part, n_spec)
    ev = {"convex": not defects, "nonconvex": [d["cell"] for d in defects], "nonconvex_detail": defects,
          "edges_pair_up": n_pieces == 0, "unmatched_pieces": n_pieces, "unmatched": [p.to_dict() for p in pieces],
          "overlaps": overlaps, "areas_equal": cells_area == free_area, "cells_area": float(cells_area),
          "free_area": float(free_area), "missing_area": float(free_area - cells_area), "partition": partition,
          "atol": float(atol), "defect_inradius": width, "components": comps, "goal_component": goal_part}
    return _decomposition_result(name, method, ev, defects, pieces, overlaps, comps)


def _component_entries(parts, area, where, goal_part, n_spec: int) -> list[dict]:
    out = []
    for k in range(len(parts)):
        ids = np.flatnonzero(where == k).tolist()
        out.append({"component": k, "area": float(area[k]), "status": "reachable" if k == goal_part else "unreachable",
                    "cells": [i for i in ids if i < n_spec], "unreachable_cells": [i for i in ids if i >= n_spec]})
    return out


def _unreachable_note(comps) -> str:
    far = [c for c in comps if c["status"] == "unreachable"]
    if not far:
        return ""
    what = ", ".join(f"component {c['component']} (area {c['area']:g}, cells {c['cells'] + c['unreachable_cells']})"
                     for c in far)
    return f"; not connected to the goal, unreachable: {what}"


def _decomposition_result(name, method, ev, defects, pieces, overlaps, comps) -> CheckResult:
    note = _unreachable_note(comps)
    if ev["partition"] != "no" and not defects:
        msg = ("cells are convex and partition the free space exactly (every edge piece is matched, areas equal)"
               if ev["partition"] == "exact" else
               f"cells are convex and partition the free space up to defects of inradius <= {ev['atol']:g} "
               "(not exact)")
        return CheckResult(name, "proven", method, msg + note, ev)
    if defects:
        d = defects[0]
        first = f"cell {d['cell']} is not convex: {d['reason']}" + (
            f" at vertex {d['vertex']}" if d["vertex"] is not None else "")
    elif overlaps:
        first = f"cells {overlaps[0][0]} and {overlaps[0][1]} overlap"
    elif pieces:
        p = pieces[0]
        who = f"cell(s) {list(p.cells)}" if p.cells else "the free-space boundary"
        first = (f"the edge piece {p.segment[0]} - {p.segment[1]} of {who} is matched neither by another cell "
                 f"nor by the free-space boundary ({ev['unmatched_pieces']} such pieces; missing area "
                 f"{ev['missing_area']:.6g})")
    else:
        first = f"the cells' areas do not sum to the free space's (missing area {ev['missing_area']:.6g})"
    cells = sorted({d["cell"] for d in defects} | {c for p in overlaps for c in p}
                   | {c for p in pieces for c in p.cells})
    return CheckResult(name, "falsified", method, first + note, ev, cells=cells)


def check_goal(spec) -> CheckResult:
    r"""Return the goal lies in the free space (not on its boundary) and in the closure of the goal cell (exactly).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).
    """
    name, method = "geometry.goal", "exact point location (rational crossing number) in the free space and goal cell"
    rings = [r for r, _ in oriented_rings(shapely.get_parts(spec.free_space))]
    ev = {"goal": spec.goal.tolist(), "goal_cell": spec.goal_cell}
    where = point_location(spec.goal, rings)
    ev["free_space"] = where
    if where != "inside":
        return CheckResult(name, "falsified", method,
                           f"goal {tuple(spec.goal.tolist())} is outside the free space (or on its boundary)", ev)
    ev["goal_cell_location"] = point_location(spec.goal, [np.asarray(spec.cells[spec.goal_cell], float)])
    if ev["goal_cell_location"] == "outside":
        return CheckResult(name, "falsified", method,
                           f"goal {tuple(spec.goal.tolist())} is not in its goal cell {spec.goal_cell}", ev,
                           cells=(spec.goal_cell,))
    return CheckResult(name, "proven", method, "the goal is in the free space and in the goal cell", ev)


def run_order_checks(spec, *, atol: float = 0.0, unreachable_cells=()) -> tuple[CheckResult, ...]:
    """All graph and geometry checks, in a fixed order (``atol``: see :func:`check_decomposition`).

    Parameters
    ----------
    spec : verify.model.deployfile.DeploymentSpec
        The deployment as plain data (cells, successors, outlets, goal).
    atol : float, keyword-only
        Gap and overlap tolerance of the partition check, map units (:func:`check_decomposition`).
    unreachable_cells : sequence of array_like (n_i, 2), keyword-only
        Cells not connected to the goal, checked with the partition.
    """
    return (
        check_goal(spec),
        check_decomposition(spec, atol=atol, unreachable_cells=unreachable_cells),
        check_in_tree(spec),
        check_complete(spec),
        check_outlets(spec),
    )
