r"""The hybrid automaton of a deployment (MATH §5) and its JSON export.

One *mode* per (cell, policy).  Within a cell the policies form a chain (the
cell's partial order), lowest first:

=================  ==========================================================
rank               policy
=================  ==========================================================
0                  ``save``: full braking :math:`u = -U_{max} v/|v|`
1                  ``intermediate``: full acceleration toward the reference
                   velocity, :math:`u = U_{max}(X - v)/|X - v|`
2                  ``nominal`` (paper eq. 3), or ``goal`` in the goal cell
=================  ==========================================================

**Choice (documented):** limits ``V_max`` and ``U_max`` are given together or
not at all.  Without limits (both ``None``) every cell has one mode only, its
nominal (or goal) policy with rank 0 and domain ``true``: Save and the
intermediate policies need ``U_max``.  With limits every cell, the goal cell
included, has the three modes above; the goal cell's Save and intermediate
modes keep the robot in the goal cell (it has no outlet).

Domains nest by construction, :math:`D(\text{nominal}) \subset
D(\text{intermediate}) \subset S` (the braking savable set):

* ``save``: :math:`S = \{d_l(q) + \tfrac{|v|}{2U_{max}} n_l^T v \ge 0\}` for every
  *inlet line* ``l`` (a supporting line carrying a face other than the outlet;
  every line of the goal cell): the braking stopping point
  :math:`q + v|v|/(2U_{max})` stays behind that line;
* ``intermediate``: :math:`S` and :math:`|v|^2 \le V_{max}^2`;
* ``nominal``/``goal``: that and :math:`|u_{nom}|^2 \le U_{max}^2`.

Notation
--------
==================  ============================================================
``x, y, vx, vy``    the state: position ``q = (x, y)``, velocity ``v = (vx, vy)``
``X1, X2``          the mode's cell field :math:`X(q)` (``kind = field_kind``)
``DX11 .. DX22``    its Jacobian, ``DXij`` :math:`= \partial X_i/\partial q_j`
``d_l(q)``          :math:`n_l^T q - o_l`, inward unit normal ``n_l``, offset ``o_l``
``Linear``          ``a . (x, y, vx, vy) + c  REL  0``, ``REL`` in ``>= > == <= <``
==================  ============================================================

Flows are :math:`\dot q = v`, :math:`\dot v = u_{mode}`; invariants are
:math:`q \in \overline{P}` (the cell's linear inequalities) together with the
domain condition.  Guards on the outlet face: ``q`` on the outlet segment (one
equality, two bounds) and :math:`n_{out}^T v < 0` (inward normals: leaving means
:math:`n^T v < 0`), identity reset, into *each* mode of the target cell, the
target's domain in the guard, listed highest rank first.  In-cell guards switch
*up* the chain when the state enters a higher domain.  **Semantics:** the
transitions leaving a mode are listed in priority order; the first enabled one
is taken.  A state leaving through an outlet that lies in no domain of the
target blocks the automaton: that is the hand-off condition to be certified.

Expression grammar (flows, domains, guards): no ``eval``; a recursive-descent
parser (:func:`parse_expression`, :func:`parse_condition`)::

    condition  := "true" | comparison ("&" comparison)*
    comparison := expr ("<=" | ">=" | "==" | "<" | ">") expr
    expr       := term (("+" | "-") term)*
    term       := factor (("*" | "/") factor)*
    factor     := "-" factor | atom ("^" factor)?
    atom       := NUMBER | VAR | FUNC "(" expr ("," expr)* ")" | "(" expr ")"

``VAR`` is one of ``x y vx vy``; ``FUNC`` is ``sqrt``, ``abs`` (one argument) or a
cell function ``X1 X2 DX11 DX12 DX21 DX22`` (arguments ``x, y``) bound to the
mode's cell (of the *target* cell in a guard's domain).  Numbers are written
with ``repr`` so that text round-trips exactly.

Flow classes and the analyses they admit: the potential fields are nonlinear
(disk map and outlet/goal potentials: analytic, not polynomial), hence
``transcendental``; the Save flow :math:`-U_{max}v/|v|` is ``algebraic``.  Neither
is admitted by linear reachability (SpaceEx LGG/supp, PHAVer); see
:data:`FLOW_ANALYSES`.

Examples
--------
>>> from potnav.geometry import FreeSpace
>>> from potnav.deployment import deploy
>>> fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
>>> A = build_automaton(deploy(fs, (0.5, 2.5)), K=5.0, V_max=1.0, U_max=2.0)
>>> [m.id for m in A.modes_of(1)]
['c1.save', 'c1.intermediate', 'c1.nominal']
>>> from verify.model.automaton_json import automaton_from_json, automaton_to_json
>>> automaton_from_json(automaton_to_json(A)) == A
True
"""

from __future__ import annotations

import logging
import math
import re
from typing import Callable

import numpy as np

from potnav.errors import InputError
from potnav.policies import FIELD_KINDS
from verify.model.automaton_types import (
    FLOW_ANALYSES,
    POLICIES,
    POLICY_ORDER,
    Automaton,
    Linear,
    Mode,
    Transition,
    format_number,
    linear_from_text,
    policy_flow_class,
)

__all__ = ["Automaton", "build_automaton", "cell_functions", "FLOW_ANALYSES", "format_number", "Linear", "linear_from_text",
           "Mode", "POLICIES", "POLICY_ORDER", "policy_flow_class", "Transition"]

log = logging.getLogger(__name__)


# ----------------------------------------------------------------- build
def _positive(name: str, v, *, allow_none: bool) -> float | None:
    if v is None and allow_none:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive finite number, got {v!r}") from None
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"{name} must be a positive finite number, got {v!r}")
    return f


def _lin_q(n, c) -> str:
    return Linear((n[0], n[1], 0.0, 0.0), c, ">=").text()[: -len(" >= 0")]


def _lin_v(n) -> str:
    return Linear((0.0, 0.0, n[0], n[1]), 0.0, ">=").text()[: -len(" >= 0")]


def _u_nominal(K: float) -> tuple[str, str]:
    k = format_number(K)
    return (
        f"{k}*(X1(x, y) - vx) + DX11(x, y)*vx + DX12(x, y)*vy",
        f"{k}*(X2(x, y) - vy) + DX21(x, y)*vx + DX22(x, y)*vy",
    )


def _flows(policy: str, K: float, U: float | None) -> tuple:
    if policy == "save":
        u = format_number(U)
        return ("vx", "vy", f"-{u}*vx/sqrt(vx^2 + vy^2)", f"-{u}*vy/sqrt(vx^2 + vy^2)")
    if policy == "intermediate":
        u, r = format_number(U), "sqrt((X1(x, y) - vx)^2 + (X2(x, y) - vy)^2)"
        return ("vx", "vy", f"{u}*(X1(x, y) - vx)/{r}", f"{u}*(X2(x, y) - vy)/{r}")
    u1, u2 = _u_nominal(K)
    return ("vx", "vy", u1, u2)


def _inlet_lines(cell) -> list[int]:
    fl = [int(l) for l in cell.face_line]
    return sorted({fl[f] for f in range(len(fl)) if f != cell.outlet})


def _domains(cell, K: float, V: float | None, U: float | None) -> dict:
    top = "goal" if cell.is_goal else "nominal"
    if U is None:
        return {top: "true"}
    N, O = np.asarray(cell.normals, dtype=float), np.asarray(cell.offsets, dtype=float)
    half = format_number(2.0 * U)
    save = " & ".join(
        f"{_lin_q(N[l], -O[l])} + sqrt(vx^2 + vy^2)*({_lin_v(N[l])})/{half} >= 0" for l in _inlet_lines(cell)
    )
    inter = f"{save} & vx^2 + vy^2 <= {format_number(V * V)}"
    u1, u2 = _u_nominal(K)
    return {"save": save, "intermediate": inter, top: f"{inter} & ({u1})^2 + ({u2})^2 <= {format_number(U * U)}"}


def _options(deployment, *, K, V_max, U_max, V_b, field_kind: str, name: str):
    """Return ``K``, ``V_max``, ``U_max`` and ``V_b`` checked (see :func:`build_automaton`)."""
    K = _positive("K", K, allow_none=False)
    V = _positive("V_max", V_max, allow_none=True)
    U = _positive("U_max", U_max, allow_none=True)
    if (V is None) != (U is None):
        raise InputError(f"V_max and U_max must be given together (got V_max={V_max}, U_max={U_max})")
    if field_kind not in FIELD_KINDS:
        raise InputError(f"field_kind must be one of {FIELD_KINDS}, got {field_kind!r}")
    if not (isinstance(name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name)):
        raise InputError(f"name must be an identifier, got {name!r}")
    dep_vb = deployment.parameters.get("V_b")
    if V_b is not None and dep_vb is not None and float(V_b) != float(dep_vb):
        raise InputError(f"V_b={V_b} differs from the deployment's V_b={dep_vb}")
    vb = float(V_b) if V_b is not None else (None if dep_vb is None else float(dep_vb))
    return K, V, U, vb


def _cell_modes(i: int, cell, K: float, V, U) -> list[Mode]:
    """Return cell ``i``'s modes in chain order (rank 0 first), each with the cell as invariant."""
    doms = _domains(cell, K, V, U)
    chain = sorted(doms, key=POLICY_ORDER.__getitem__)
    N, O = np.asarray(cell.normals, dtype=float), np.asarray(cell.offsets, dtype=float)
    inv = tuple(Linear((N[l, 0], N[l, 1], 0.0, 0.0), -O[l], ">=") for l in range(len(O)))
    out = []
    for rank, pol in enumerate(chain):
        fc = policy_flow_class(pol)
        out.append(Mode(f"c{i}.{pol}", i, pol, rank, _flows(pol, K, U), inv, doms[pol], fc, FLOW_ANALYSES[fc]))
    return out


def _exit_guard(deployment, i: int) -> list[Linear]:
    """Return the guard of leaving cell ``i`` through its outlet: on the segment, moving out."""
    cell = deployment.cells[i]
    a, b = np.asarray(deployment.outlet_segment(i), dtype=float)
    line = int(cell.face_line[cell.outlet])
    n, o = np.asarray(cell.normals[line], dtype=float), float(cell.offsets[line])
    t = (b - a) / np.linalg.norm(b - a)
    return [
        Linear((n[0], n[1], 0.0, 0.0), -o, "=="),
        Linear((t[0], t[1], 0.0, 0.0), -float(t @ a), ">="),
        Linear((-t[0], -t[1], 0.0, 0.0), float(t @ b), ">="),
        Linear((0.0, 0.0, n[0], n[1]), 0.0, "<"),
    ]


def build_automaton(
    deployment,
    *,
    K: float,
    V_max: float | None = None,
    U_max: float | None = None,
    V_b: float | None = None,
    field_kind: str = "unit",
    name: str = "potnav",
) -> Automaton:
    r"""Return the hybrid automaton of a deployment (MATH §5).

    Parameters
    ----------
    deployment : potnav.deployment.Deployment
    K : float, keyword-only
        Gain of the nominal/goal policies, positive.
    V_max, U_max : float or None, keyword-only
        Speed and acceleration limits, both given or both ``None`` (see the
        module docstring for the modes each choice gives).
    V_b : float or None, keyword-only
        Inlet potential value; defaults to the deployment's, must equal it if given.
    field_kind : {"gradient", "unit", "speed"}, keyword-only
        Field the cell functions ``X1, X2, DX..`` stand for.
    name : str, keyword-only
        Identifier-like name (also the SpaceEx component id).

    Returns
    -------
    Automaton

    Raises
    ------
    InputError
        Non-positive gain or limits, only one limit, unknown field kind, a
        ``V_b`` different from the deployment's, a bad name.

    Examples
    --------
    >>> from potnav.geometry import FreeSpace
    >>> from potnav.deployment import deploy
    >>> fs = FreeSpace.from_vertices([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]])
    >>> dep = deploy(fs, (0.5, 2.5))
    >>> A = build_automaton(dep, K=5.0)
    >>> [(m.id, m.rank) for m in A.modes]
    [('c0.goal', 0), ('c1.nominal', 0)]
    >>> [t.kind for t in A.transitions]
    ['outlet']
    >>> build_automaton(dep, K=5.0, V_max=1.0)
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: V_max and U_max must be given together (got V_max=1.0, U_max=None)
    """
    K, V, U, vb = _options(deployment, K=K, V_max=V_max, U_max=U_max, V_b=V_b, field_kind=field_kind, name=name)

    modes, by_cell = [], {}
    for i, cell in enumerate(deployment.cells):
        by_cell[i] = _cell_modes(i, cell, K, V, U)
        modes += by_cell[i]

    transitions = []
    for i, cell in enumerate(deployment.cells):
        if cell.outlet is not None:
            j, out = deployment.successor[i], _exit_guard(deployment, i)
        for src in by_cell[i]:
            for dst in reversed(by_cell[i]):
                if dst.rank > src.rank:
                    transitions.append(Transition(src.id, dst.id, (), dst.domain))
            if cell.outlet is not None:
                for dst in reversed(by_cell[j]):
                    transitions.append(Transition(src.id, dst.id, tuple(out), dst.domain))

    g = np.asarray(deployment.goal, dtype=float)
    A = Automaton(
        name, field_kind, K, V, U, vb, (float(g[0]), float(g[1])), float(deployment.goal_radius),
        int(deployment.goal_cell), len(deployment.cells), tuple(modes), tuple(transitions),
    )
    log.debug("automaton %s: %d modes, %d transitions", name, len(modes), len(transitions))
    return A


def cell_functions(cell, *, kind: str = "unit") -> dict[str, Callable]:
    """Return the grammar's cell functions ``X1 .. DX22`` of one cell, as callables ``f(x, y)``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    kind : str, keyword-only
        Field kind (the automaton's ``field_kind``).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> f = cell_functions(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2))
    >>> bool(f["X2"](0.5, 0.5) > 0)
    True
    """

    def make(k: int, jac: bool):
        def fn(x, y):
            q = np.stack(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float)), axis=-1)
            X, DX = cell.field_and_jacobian(q, kind=kind)
            return DX[..., k // 2, k % 2] if jac else X[..., k]

        return fn

    out = {"X1": make(0, False), "X2": make(1, False)}
    for k, nm in enumerate(("DX11", "DX12", "DX21", "DX22")):
        out[nm] = make(k, True)
    return out


