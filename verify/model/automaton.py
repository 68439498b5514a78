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
from dataclasses import dataclass
from typing import Callable

import numpy as np

from potnav.errors import InputError
from potnav.policies import FIELD_KINDS
from verify.model.expressions import (
    RELATIONS,
    VARIABLES,
    evaluate_condition,
    linear_of,
    parse_condition,
    relation_holds,
)

__all__ = ["Automaton", "build_automaton", "cell_functions", "FLOW_ANALYSES", "format_number", "Linear", "linear_from_text",
           "Mode", "POLICIES", "POLICY_ORDER", "policy_flow_class", "Transition"]

log = logging.getLogger(__name__)

#: Policy names; ``nominal`` and ``goal`` are the top of their cell's chain.
POLICIES = ("save", "intermediate", "nominal", "goal")
#: Flow class -> analyses that admit it.
FLOW_ANALYSES = {
    "linear": ("spaceex-lgg", "spaceex-supp", "phaver", "simulation", "interval"),
    "polynomial": ("flowstar", "sos", "simulation", "interval"),
    "algebraic": ("simulation", "interval"),
    "transcendental": ("simulation", "interval"),
}
POLICY_ORDER = {"save": 0, "intermediate": 1, "nominal": 2, "goal": 2}
_ID = re.compile(r"c(0|[1-9][0-9]*)\.(save|intermediate|nominal|goal)")


def policy_flow_class(policy: str) -> str:
    """Flow class of a policy's closed loop (see :data:`FLOW_ANALYSES`).

    Parameters
    ----------
    policy : str
        Policy name: ``"save"``, ``"intermediate"``, ``"nominal"`` or ``"goal"``.

    Examples
    --------
    >>> policy_flow_class("save"), policy_flow_class("nominal")
    ('algebraic', 'transcendental')
    """
    if policy not in POLICIES:
        raise InputError(f"unknown policy {policy!r}; expected one of {POLICIES}")
    return "algebraic" if policy == "save" else "transcendental"


# ----------------------------------------------------------------- data model
def format_number(v: float) -> str:
    """Return the shortest text that reads back as the float ``v`` (``repr``).

    Parameters
    ----------
    v : float
        The number.
    """
    return repr(float(v))


@dataclass(frozen=True)
class Linear:
    r"""A linear constraint ``coeffs . (x, y, vx, vy) + const  REL  0``.

    Attributes
    ----------
    coeffs : tuple of 4 float
    const : float
    rel : {">=", ">", "==", "<=", "<"}

    Examples
    --------
    >>> c = Linear((1.0, 0.0, 0.0, -2.0), 0.5, ">=")
    >>> c.text()
    '1.0*x + -2.0*vy + 0.5 >= 0'
    >>> linear_from_text(c.text()) == c
    True
    >>> c.holds([[0, 0, 0, 0], [0, 0, 0, 1]]).tolist()
    [True, False]
    """

    coeffs: tuple
    const: float
    rel: str

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        co = tuple(float(c) for c in self.coeffs)
        if len(co) != 4 or not all(math.isfinite(c) for c in co) or not math.isfinite(float(self.const)):
            raise InputError(f"Linear needs 4 finite coefficients and a finite constant, got {self.coeffs}")
        if self.rel not in RELATIONS:
            raise InputError(f"rel must be one of {RELATIONS}, got {self.rel!r}")
        object.__setattr__(self, "coeffs", co)
        object.__setattr__(self, "const", float(self.const))

    def text(self) -> str:
        """Return the constraint in the module's grammar (exact, ``repr`` floats)."""
        terms = [f"{format_number(c)}*{v}" for c, v in zip(self.coeffs, VARIABLES) if c != 0.0]
        if self.const != 0.0 or not terms:
            terms.append(format_number(self.const))
        return f"{' + '.join(terms)} {self.rel} 0"

    def value(self, state) -> np.ndarray:
        """``coeffs . s + const`` at states ``(..., 4)``; shape ``(...,)``.

        Parameters
        ----------
        state : array_like, shape (..., 4)
            States ``(x, y, vx, vy)``: position, map units, and velocity, map units/s.
        """
        return np.asarray(state, dtype=float) @ np.asarray(self.coeffs) + self.const

    def holds(self, state, *, tol: float = 0.0) -> np.ndarray:
        """Whether the constraint holds (relaxed by ``tol``) at states ``(..., 4)``.

        Parameters
        ----------
        state : array_like, shape (..., 4)
            States ``(x, y, vx, vy)``: position, map units, and velocity, map units/s.
        tol : float, keyword-only
            Slack of every comparison (``>=`` holds down to ``-tol``).
        """
        return relation_holds(self.value(state), self.rel, tol)


def linear_from_text(text: str) -> Linear | None:
    """Return the :class:`Linear` a comparison denotes, or ``None`` if it is not affine.

    The relation is kept and the comparison rewritten as ``lhs - rhs REL 0``;
    text written by :meth:`Linear.text` comes back exactly.

    Parameters
    ----------
    text : str
        A condition in the automaton's grammar.

    Examples
    --------
    >>> linear_from_text("2.0*x + -1.0 >= 0").coeffs
    (2.0, 0.0, 0.0, 0.0)
    >>> linear_from_text("vx^2 <= 1.0") is None
    True
    """
    comps = parse_condition(text)
    if len(comps) != 1:
        return None
    _, rel, lhs, rhs = comps[0]
    if rhs != ("num", 0.0):
        rhs_lin = linear_of(rhs)
        lhs = ("bin", "-", lhs, rhs)
    else:
        rhs_lin = ({}, 0.0)
    lin = linear_of(lhs)
    if lin is None or rhs_lin is None:
        return None
    return Linear(tuple(lin[0].get(v, 0.0) for v in VARIABLES), lin[1], rel)


def _all_hold(linears, condition: str, state, *, functions: dict | None, tol: float) -> np.ndarray:
    """Every linear constraint and the condition text at states ``(..., 4)``."""
    ok = evaluate_condition(condition, state, functions=functions, tol=tol)
    for c in linears:
        ok &= c.holds(state, tol=tol)
    return ok


@dataclass(frozen=True)
class Mode:
    r"""One (cell, policy) mode.

    Attributes
    ----------
    id : str
        ``"c<cell>.<policy>"``.
    cell : int
    policy : {"save", "intermediate", "nominal", "goal"}
    rank : int
        Position in the cell's chain, 0 = lowest.
    flow : tuple of 4 str
        Right-hand sides of ``x' , y', vx', vy'``.
    invariant : tuple of Linear
        ``n_l . q - o_l >= 0`` for every supporting line of the cell (closure).
    domain : str
        The policy's domain as a condition (``"true"`` without limits).
    flow_class : {"linear", "polynomial", "algebraic", "transcendental"}
    analyses : tuple of str
        Analyses admitting the flow (:data:`FLOW_ANALYSES`).
    """

    id: str
    cell: int
    policy: str
    rank: int
    flow: tuple
    invariant: tuple
    domain: str
    flow_class: str
    analyses: tuple

    def holds(self, state, *, functions: dict | None = None, tol: float = 0.0) -> np.ndarray:
        """Invariant and domain at states ``(..., 4)``; bool ``(...,)``.

        Parameters
        ----------
        state : array_like, shape (..., 4)
            States ``(x, y, vx, vy)``: position, map units, and velocity, map units/s.
        functions : dict or None, keyword-only
            Cell functions by name (:func:`verify.model.expressions.cell_functions`), needed
            only when the conditions use them.
        tol : float, keyword-only
            Slack of every comparison (``>=`` holds down to ``-tol``).
        """
        return _all_hold(self.invariant, self.domain, state, functions=functions, tol=tol)


@dataclass(frozen=True)
class Transition:
    r"""A guarded jump with identity reset.

    Attributes
    ----------
    source, target : str
        Mode ids.
    guard : tuple of Linear
        Outlet jumps: ``q`` on the outlet line (``==``), two bounds along it,
        and ``n_out . v < 0``; empty for in-cell switches.
    guard_domain : str
        The target mode's domain (``"true"`` without limits).
    reset : str
        Always ``"identity"``.
    """

    source: str
    target: str
    guard: tuple
    guard_domain: str
    reset: str = "identity"

    @property
    def kind(self) -> str:
        """``"outlet"`` between cells, ``"switch"`` inside one."""
        return "outlet" if self.source.split(".")[0] != self.target.split(".")[0] else "switch"

    @property
    def label(self) -> str:
        """Synchronisation label, e.g. ``"c3_nominal__c5_save"``."""
        return f"{self.source.replace('.', '_')}__{self.target.replace('.', '_')}"

    def segment(self) -> np.ndarray:
        """Endpoints ``(2, 2)`` of an outlet guard's segment (from its constraints)."""
        eq = [c for c in self.guard if c.rel == "=="]
        bounds = [c for c in self.guard if c.rel == ">=" and c.coeffs[2:] == (0.0, 0.0)]
        if self.kind != "outlet" or len(eq) != 1 or len(bounds) != 2:
            raise InputError(f"transition {self.label} has no outlet segment")
        n = np.array(eq[0].coeffs[:2])
        base = -eq[0].const * n
        t = np.array(bounds[0].coeffs[:2])
        return np.stack([base - bounds[0].const * t, base + bounds[1].const * t])

    def holds(self, state, *, functions: dict | None = None, tol: float = 0.0) -> np.ndarray:
        """Guard (linear part and target domain) at states ``(..., 4)``.

        Parameters
        ----------
        state : array_like, shape (..., 4)
            States ``(x, y, vx, vy)``: position, map units, and velocity, map units/s.
        functions : dict or None, keyword-only
            Cell functions by name (:func:`verify.model.expressions.cell_functions`), needed
            only when the conditions use them.
        tol : float, keyword-only
            Slack of every comparison (``>=`` holds down to ``-tol``).
        """
        return _all_hold(self.guard, self.guard_domain, state, functions=functions, tol=tol)


@dataclass(frozen=True)
class Automaton:
    r"""The hybrid automaton of a deployment.

    Attributes
    ----------
    name : str
    field_kind : {"gradient", "unit", "speed"}
    K : float
    V_max, U_max : float or None
    V_b : float or None
        Inlet value of the outlet potentials the fields were built with.
    goal : tuple of 2 float
    goal_radius : float
    goal_cell : int
    n_cells : int
    modes : tuple of Mode
        Sorted by cell, then rank.
    transitions : tuple of Transition
        Grouped by source mode; within a source, in priority order.
    """

    name: str
    field_kind: str
    K: float
    V_max: float | None
    U_max: float | None
    V_b: float | None
    goal: tuple
    goal_radius: float
    goal_cell: int
    n_cells: int
    modes: tuple
    transitions: tuple

    def mode(self, mode_id: str) -> Mode:
        """Return the mode with this id (``InputError`` if none).

        Parameters
        ----------
        mode_id : str
            A mode's id (e.g. ``"c3.nominal"``).
        """
        for m in self.modes:
            if m.id == mode_id:
                return m
        raise InputError(f"no mode {mode_id!r}")

    def modes_of(self, cell: int) -> tuple:
        """Modes of one cell, lowest rank first.

        Parameters
        ----------
        cell : int
            A cell index.
        """
        return tuple(sorted((m for m in self.modes if m.cell == cell), key=lambda m: m.rank))

    def transitions_from(self, mode_id: str) -> tuple:
        """Transitions leaving a mode, in priority order.

        Parameters
        ----------
        mode_id : str
            A mode's id (e.g. ``"c3.nominal"``).
        """
        return tuple(t for t in self.transitions if t.source == mode_id)

    @property
    def flow_classes(self) -> tuple:
        """Sorted distinct flow classes of the modes."""
        return tuple(sorted({m.flow_class for m in self.modes}))

    @property
    def analyses(self) -> tuple:
        """Analyses admitting every mode's flow (sorted)."""
        sets = [set(m.analyses) for m in self.modes]
        return tuple(sorted(set.intersection(*sets))) if sets else ()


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


