r"""The hybrid automaton's data (MATH §5): linear constraints, modes, transitions, the automaton.

Frozen dataclasses and their evaluation on states ``(..., 4)``; the automaton of a deployment
is built by :func:`verify.model.automaton.build_automaton`, which re-exports every name here
(the notation and the expression grammar are in that module's docstring).

Examples
--------
>>> c = Linear((0.0, 1.0, 0.0, 0.0), -0.5, ">=")
>>> c.holds([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]).tolist()
[True, False]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from potnav.errors import InputError
from verify.model.expressions import RELATIONS, VARIABLES, evaluate_condition, linear_of, parse_condition, relation_holds

__all__ = ["Automaton", "FLOW_ANALYSES", "format_number", "Linear", "linear_from_text", "Mode", "POLICIES",
           "POLICY_ORDER", "policy_flow_class", "Transition"]

POLICIES = ("save", "intermediate", "nominal", "goal")
#: Flow class -> analyses that admit it.
FLOW_ANALYSES = {
    "linear": ("spaceex-lgg", "spaceex-supp", "phaver", "simulation", "interval"),
    "polynomial": ("flowstar", "sos", "simulation", "interval"),
    "algebraic": ("simulation", "interval"),
    "transcendental": ("simulation", "interval"),
}
POLICY_ORDER = {"save": 0, "intermediate": 1, "nominal": 2, "goal": 2}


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


class _Conditions:
    """What modes and transitions share: their conditions evaluated on states."""

    def holds(self, state, *, functions: dict | None = None, tol: float = 0.0) -> np.ndarray:
        """Evaluate a mode's invariant and domain, a transition's guard and target domain, at states ``(..., 4)``.

        Parameters
        ----------
        state : array_like, shape (..., 4)
            States ``(x, y, vx, vy)``: position, map units, and velocity, map units/s.
        functions : dict or None, keyword-only
            Cell functions by name (:func:`verify.model.expressions.cell_functions`), needed
            only when the conditions use them.
        tol : float, keyword-only
            Slack of every comparison (``>=`` holds down to ``-tol``).

        Returns
        -------
        numpy.ndarray of bool, shape (...,)
        """
        linears, condition = self._conditions()
        ok = evaluate_condition(condition, state, functions=functions, tol=tol)
        for c in linears:
            ok &= c.holds(state, tol=tol)
        return ok


@dataclass(frozen=True)
class Mode(_Conditions):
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

    def _conditions(self):
        return self.invariant, self.domain


@dataclass(frozen=True)
class Transition(_Conditions):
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

    def _conditions(self):
        return self.guard, self.guard_domain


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
