r"""The ``.cfg`` of the SpaceEx export: initial states, the forbidden set, the time horizon, the notes.

Examples
--------
>>> from potnav.geometry import FreeSpace
>>> from potnav.deployment import deploy
>>> from verify.model.automaton import build_automaton
>>> dep = deploy(FreeSpace.from_vertices([[0, 0], [2, 0], [2, 1], [0, 1]]), (1.5, 0.5))
>>> q, v, names = start_locations([[0.5, 0.5]], None, dep, build_automaton(dep, K=3.0))
>>> names
['c0_goal']
"""

from __future__ import annotations

import numpy as np

from potnav.errors import InputError
from verify.model.automaton import Automaton
from verify.model.closed_form import spaceex_number
from verify.model.expressions import VARIABLES
from verify.model.spaceex_names import SPACEEX_SEMANTICS, location_name

__all__: list = []

_META = ("name", "field_kind", "K", "V_max", "U_max", "V_b", "goal", "goal_radius", "goal_cell", "n_cells")


def cfg_value(v) -> str:
    if isinstance(v, tuple):
        return " ".join(repr(float(c)) for c in v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def start_locations(starts, velocities, dep, A: Automaton):
    """Return the validated starts ``(M, 2)``, velocities ``(M, 2)`` and the location of each."""
    from potnav.hybrid import highest_mode, mode_policy

    try:
        q = np.array(starts, dtype=float)
        v = np.zeros_like(q) if velocities is None else np.array(velocities, dtype=float)
    except (TypeError, ValueError):
        raise InputError("starts and start velocities must be numeric arrays of shape (M, 2)") from None
    q, v = np.atleast_2d(q), np.atleast_2d(v)
    if q.ndim != 2 or q.shape[1] != 2 or len(q) == 0 or v.shape != q.shape:
        raise InputError(f"starts must have shape (M, 2) with velocities of the same shape, got {q.shape}, {v.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise InputError("starts and start velocities must be finite")
    cells = dep.locate(q)
    names = []
    for k, (ci, qk, vk) in enumerate(zip(cells.tolist(), q, v)):
        if ci < 0:
            raise InputError(f"start {qk.tolist()} is not in a cell of the deployment")
        cell = dep.cells[ci]
        if A.U_max is None:
            pol = A.modes_of(ci)[-1].policy
        else:
            r = int(highest_mode(cell, qk, vk, K=A.K, kind=A.field_kind, U_max=A.U_max, V_max=A.V_max))
            if r < 0:
                raise InputError(f"start state {qk.tolist() + vk.tolist()} lies in no domain of cell {ci}")
            pol = mode_policy(cell, r)
        piece = None if pol == "save" else (
            "centre" if float(np.hypot(*(qk - cell.diskmap.center))) <= cell.diskmap.epsilon else "outer")
        names.append(location_name(f"c{ci}.{pol}", piece))
    return q, v, names


def point_state(inst: str, loc: str, state) -> str:
    vals = " & ".join(f"{n} == {spaceex_number(c)}" for n, c in zip(VARIABLES, state))
    return f"loc({inst}) == {loc} & {vals}"


def default_initial(inst: str, locs: list, dep, V_max) -> str:
    """Return the default initial set: each cell's box in every location.

    Each cell's bounding box in every location (the invariants select): at rest, or in Save
    with ``|vx|, |vy| <= 2 V_max`` (at rest the intermediate domain holds).
    """
    parts = []
    for loc in locs:
        lo, hi = np.min(dep.cells[loc.mode.cell].vertices, axis=0), np.max(dep.cells[loc.mode.cell].vertices, axis=0)
        box = (f"x >= {spaceex_number(lo[0])} & x <= {spaceex_number(hi[0])} & y >= {spaceex_number(lo[1])} & "
               f"y <= {spaceex_number(hi[1])}")
        if loc.mode.policy == "save":
            b = spaceex_number(2.0 * V_max)
            vel = f"vx >= -{b} & vx <= {b} & vy >= -{b} & vy <= {b}"
        else:
            vel = "vx == 0.0 & vy == 0.0"
        parts.append(f"loc({inst}) == {loc.name} & {box} & {vel}")
    return " | ".join(parts)


def forbidden_set(inst: str, locs: list, dep, modes) -> str:
    """On a face other than the outlet: leaving the free space (boundary) or crossing back (inlet)."""
    parts = []
    for loc in locs:
        if loc.piece == "centre" or (modes is not None and loc.mode.id not in modes):
            continue
        cell = dep.cells[loc.mode.cell]
        V = np.asarray(cell.vertices, dtype=float)
        for f in range(len(V)):
            if f == cell.outlet:
                continue
            a, b = V[f], V[(f + 1) % len(V)]
            line = int(cell.face_line[f])
            n, o = np.asarray(cell.normals[line], dtype=float), float(cell.offsets[line])
            t = (b - a) / np.linalg.norm(b - a)
            conds = [f"{spaceex_number(n[0])}*x + {spaceex_number(n[1])}*y + {spaceex_number(-o)} <= 0",
                     f"{spaceex_number(t[0])}*x + {spaceex_number(t[1])}*y + {spaceex_number(-t @ a)} >= 0",
                     f"{spaceex_number(-t[0])}*x + {spaceex_number(-t[1])}*y + {spaceex_number(t @ b)} >= 0"]
            parts.append(f"loc({inst}) == {loc.name} & " + " & ".join(conds))
    return " | ".join(parts)


def time_horizon_of(A: Automaton, dep, q, v, *, margin: float) -> tuple[float, str]:
    """Return the simulated worst arrival time from the starts times ``margin``, else a crossing-time bound."""
    from potnav.hybrid import simulate_hybrid
    from potnav.simulation import default_t_max, simulate

    if q is not None:
        if A.U_max is None:
            res = simulate(dep, q, velocities=v, dynamic=True, K=A.K, kind=A.field_kind, record=False)
        else:
            res = simulate_hybrid(dep, q, v, K=A.K, U_max=A.U_max, V_max=A.V_max, kind=A.field_kind, record=False)
        ok = res.status == "reached_goal"
        if np.any(ok):
            worst = float(np.max(res.time[ok]))
            return margin * worst, (f"{margin:g} x the worst simulated arrival time {worst:.6g} of the "
                                    f"{int(ok.sum())}/{len(ok)} starts that reach the goal")
    t = default_t_max(dep, kind=A.field_kind, factor=margin)
    return t, f"{margin:g} x the time to cross every cell once at the field's speed (no simulated arrival)"



def cfg_text(A: Automaton, *, n_locs: int, n_trans: int, analysable: bool, given_starts: bool, modes, why: str,
             initially: str, forbidden: str, scenario: str, sampling_time: float, time_horizon: float,
             jumps: int) -> str:
    """Return the ``.cfg`` text: notes (``#``), the ``# potnav.*`` values, then SpaceEx's settings."""
    lines = [
        "# potnav hybrid automaton (Conner, Rizzi, Choset 2003; MATH §5), written by verify.spaceex",
        f"# {n_locs} locations ({len(A.modes)} modes; the field's centre blend is a location of its own), "
        f"{n_trans} transitions",
        f"# flow classes: {', '.join(A.flow_classes)}",
        "# flows are closed form in x, y, vx, vy (+ - * / ^ sqrt): nonlinear, so SpaceEx LGG/supp and PHAVer "
        "(affine only) do not apply; Flow* (nonpoly ode), dReach, HyComp, HyST's pysim take them"
        if not analysable else "# flows are affine",
        f"# analyses admitted by every flow: {', '.join(A.analyses) or 'none'}",
        f"# semantics: {SPACEEX_SEMANTICS}",
        "# initially: " + ("the given start states, each in the location potnav starts in" if given_starts else
                           "each cell's bounding box in every location, at rest (Save: |vx|, |vy| <= 2 V_max)"),
        "# forbidden: on a face other than the outlet (a boundary face: leaving the free space; an inlet: "
        "crossing back)" + ("" if modes is None else f", in the locations of {', '.join(modes)} only"),
        f"# time-horizon: {why}",
    ]
    meta = {k: getattr(A, k) for k in _META}
    lines += [f"# potnav.{k} = {cfg_value(meta[k])}" for k in _META if meta[k] is not None]
    unset = [k for k in _META if meta[k] is None]
    if unset:
        lines.append(f"# not set: {', '.join(f'potnav.{k}' for k in unset)}")
    lines += [
        f'system = "{A.name}_sys"',
        f'initially = "{initially}"',
        f'forbidden = "{forbidden}"',
        f'scenario = "{scenario}"',
        'directions = "oct"',
        f"sampling-time = {float(sampling_time)!r}",
        f"time-horizon = {float(time_horizon)!r}",
        f"iter-max = {jumps}",
        'output-variables = "x,y"',
        'output-format = "GEN"',
    ]
    return "\n".join(lines) + "\n"
