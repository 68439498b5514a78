r"""Speed and acceleration limits: the Save policy, its savable set, and the policies above it.

Paper §III-D ("Constrained Dynamics") and MATH.md §5.  The robot is the double integrator
:math:`\ddot q = u` with the limits :math:`\|\dot q\| \le V_{\max}` and :math:`\|u\| \le U_{\max}`.

Notation
--------
=================  ===================================================================
symbol             meaning
=================  ===================================================================
``q``              position ``(..., 2)``
``qdot``           velocity ``(..., 2)`` (:math:`\dot q`); a state is ``(q, qdot)``
``U_max``          acceleration limit, :math:`\|u\| \le U_{\max}`
``V_max``          speed limit, :math:`\|\dot q\| \le V_{\max}`
``n_i, d_i``       unit inward normal of supporting line ``i``, :math:`d_i(q) = n_i^T q - c_i`
``inlet lines``    supporting lines of the faces other than the outlet face (all lines
                   in the goal cell)
``s``              braking stopping point :math:`s = q + \|\dot q\|\dot q/(2U_{\max})`
``X, DX``          the cell's field and its Jacobian (:mod:`potnav.cell`)
``e``              velocity error :math:`e = \dot q - X(q)`
``kappa``          curvature of the integral curves, :math:`\kappa = \|D\hat X\,\hat X\|`
=================  ===================================================================

Braking and its savable set
---------------------------
Full braking :math:`u = -U_{\max}\dot q/\|\dot q\|` (``u = 0`` at rest) keeps the direction
:math:`w = \dot q/\|\dot q\|` fixed and lowers the speed at the constant rate
:math:`U_{\max}`: :math:`\dot q(t) = (\|\dot q_0\| - U_{\max} t)\,w` until
:math:`t^* = \|\dot q_0\|/U_{\max}`.  The path is therefore the straight segment from ``q``
to the stopping point

.. math::

    s = q + \frac{\|\dot q\|}{2U_{\max}}\,\dot q, \qquad
    \|s - q\| = \frac{\|\dot q\|^2}{2U_{\max}},

and :math:`d_i(s) = d_i(q) + \frac{\|\dot q\|}{2U_{\max}} n_i^T\dot q`, because
:math:`d_i` is affine.  A half-plane is convex, so if both ends of the segment lie in the
inlet half-planes :math:`\{d_i \ge 0\}` the whole segment does.  Hence the MATH §5 set

.. math::

    B = \{(q, \dot q):\ d_i(q) + \tfrac{\|\dot q\|}{2U_{\max}} n_i^T\dot q \ge 0
        \ \text{for every inlet line } i\}

(:func:`braking_savable`, with ``q`` in the closed cell) is exactly the set of states whose
whole braking path stays in every inlet half-plane.  For such a state, either the stopping
point is in the closed cell (the path never leaves it), or the path crosses the outlet line
at a point that satisfies every inlet inequality, i.e. a point of the outlet face: the path
leaves through the outlet.  **Leaving through the outlet is allowed** (the state is then
in the next cell, whose own policies take over).

The outlet line itself is *not* constrained in ``B`` (unless it also supports an inlet
face, with collinear vertices, in which case it is an inlet line too and ``B`` is smaller).

``B`` is exact for the savability of braking *on paths that do not reach the outlet line*.
With the convention "savable = the braking path never crosses an inlet face before it
stops; leaving through the outlet first counts as savable" (:func:`braking_outcome`), ``B``
is an inner estimate: a state whose path leaves through the outlet first but whose stopping
point lies beyond an inlet line (extended past the outlet) is savable and not in ``B``.
:func:`braking_outcome` gives the exact first-exit classification in closed form.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from potnav.arrays import as_points, as_real, readonly
from potnav.bending import INDICATORS, bending
from potnav.errors import InputError
from potnav.policies import FIELD_KINDS, velocity_reference
from potnav.reprs import brief_repr

__all__ = [
    "STOPS",
    "OUTLET",
    "INLET",
    "inlet_lines",
    "braking_stop",
    "braking_margin",
    "braking_savable",
    "braking_outcome",
    "SavePolicy",
    "SteeringSavePolicy",
    "IntermediatePolicy",
    "NominalLimits",
    "nominal_limits",
    "unit_field",
    "curve_acceleration",
    "CurvatureSpeed",
]

log = logging.getLogger(__name__)

#: :func:`braking_outcome` codes: stops in the closed cell, leaves through the outlet face,
#: crosses an inlet face first.
STOPS, OUTLET, INLET = 0, 1, 2


def _state(q, qdot):
    q = as_points(q, name="q")
    qdot = as_points(qdot, name="qdot")
    try:
        q, qdot = np.broadcast_arrays(q, qdot)
    except ValueError as exc:
        raise InputError(f"q {q.shape} and qdot {qdot.shape} do not broadcast") from exc
    return q, qdot


def inlet_lines(cell) -> np.ndarray:
    """Which supporting lines hold an inlet face (every face but the outlet), ``(L,)`` bool.

    A line that supports the outlet face and also another (collinear) face counts as an
    inlet line.  In the goal cell every line is an inlet line.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell (its supporting lines and its outlet face).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> inlet_lines(Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)).tolist()
    [True, True, False, True]
    """
    fl = np.asarray(cell.face_line)
    L = len(cell.offsets)
    faces = np.arange(len(fl))
    if cell.outlet is None:
        mask = np.ones(L, dtype=bool)
    else:
        mask = np.zeros(L, dtype=bool)
        mask[fl[faces != cell.outlet]] = True
    return mask


def braking_stop(q, qdot, *, U_max: float) -> np.ndarray:
    r"""Return the stopping point :math:`s = q + \|\dot q\|\dot q/(2U_{\max})` of full braking, ``(..., 2)``.

    Parameters
    ----------
    q, qdot : array_like (..., 2)
    U_max : float, keyword-only

    Examples
    --------
    >>> braking_stop([0.0, 0.0], [2.0, 0.0], U_max=1.0).tolist()
    [2.0, 0.0]
    """
    U = as_real(U_max, name="U_max", positive=True)
    q, qdot = _state(q, qdot)
    speed = np.hypot(qdot[..., 0], qdot[..., 1])
    return q + (speed / (2.0 * U))[..., None] * qdot


def braking_margin(cell, q, qdot, *, U_max: float) -> np.ndarray:
    r"""Smallest inlet-line distance of the stopping point, :math:`\min_i d_i(s)`, ``(...,)``.

    Nonnegative exactly on the MATH §5 braking set ``B`` (module notes); ``+inf`` when the
    cell has no inlet line.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell whose inlet lines bound the braking set.
    q : array_like, shape (..., 2)
        Positions in the cell, map units.
    qdot : array_like, shape (..., 2)
        Velocities, map units/s (broadcast against ``q``).
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> float(braking_margin(cell, [0.5, 0.5], [1.0, 0.0], U_max=2.0))
    0.25
    """
    U = as_real(U_max, name="U_max", positive=True)
    q, qdot = _state(q, qdot)
    mask = inlet_lines(cell)
    if not mask.any():
        return np.full(q.shape[:-1], np.inf)
    s = q + (np.hypot(qdot[..., 0], qdot[..., 1]) / (2.0 * U))[..., None] * qdot
    return np.min(cell.distances(s)[..., mask], axis=-1)


def braking_savable(cell, q, qdot, *, U_max: float, tol: float = 0.0) -> np.ndarray:
    r"""Membership in the braking savable set ``B`` of MATH §5, ``(...,)`` bool.

    .. math:: d_i(q) + \frac{\|\dot q\|}{2U_{\max}} n_i^T\dot q \ge -\mathrm{tol}
              \quad\text{for every inlet line } i.

    ``q`` must lie in the closed cell (not checked: for outside points the answer says only
    where the stopping point is).  Leaving through the outlet is allowed; see the module
    notes for why this is exactly "the braking path stays in every inlet half-plane".

    Parameters
    ----------
    cell : Cell
    q, qdot : array_like (..., 2)
    U_max : float, keyword-only
    tol : float, keyword-only
        Slack (length) on every inequality; ``0`` is the exact set.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> braking_savable(cell, [[0.5, 0.5]] * 3, [[1.0, 0], [2.0, 0], [0, 9.0]], U_max=1.0).tolist()
    [True, False, True]
    """
    return braking_margin(cell, q, qdot, U_max=U_max) >= -float(tol)


def braking_outcome(cell, q, qdot, *, U_max: float) -> np.ndarray:
    r"""Exact first-exit classification of the braking path, ``(...,)`` int.

    The path is the segment :math:`q + \tau w`, :math:`0 \le \tau \le \ell = \|\dot q\|^2/(2U_{\max})`.
    Line ``i`` with :math:`r_i = n_i^T w < 0` is crossed at :math:`\tau_i = d_i(q)/(-r_i)`.
    With :math:`\tau_{in}` the first inlet crossing and :math:`\tau_{out}` the outlet one:

    * :data:`STOPS` if :math:`\min(\tau_{in}, \tau_{out}) \ge \ell` (stops in the closed cell);
    * :data:`OUTLET` if :math:`\tau_{out} < \min(\tau_{in}, \ell)` (leaves through the outlet face);
    * :data:`INLET` otherwise (crosses an inlet face first; ties at a vertex count as inlet,
      and so does ``q`` already outside an inlet line).

    Savable (leaving through the outlet allowed) is ``outcome != INLET``;
    :func:`braking_savable` is true exactly for ``STOPS`` and for the ``OUTLET`` states whose
    stopping point lies in every inlet half-plane.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell whose lines the braking path may cross.
    q : array_like, shape (..., 2)
        Positions in the cell, map units.
    qdot : array_like, shape (..., 2)
        Velocities, map units/s (broadcast against ``q``).
    U_max : float, keyword-only
        Acceleration limit, map units/s^2.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q = [[0.5, 0.5], [0.9, 0.95], [0.5, 0.5]]
    >>> v = [[0.5, 0.0], [2.0, 2.0], [3.0, 0.0]]
    >>> braking_outcome(cell, q, v, U_max=1.0).tolist()
    [0, 1, 2]
    >>> braking_savable(cell, q, v, U_max=1.0).tolist()  # B is an inner estimate
    [True, False, False]
    """
    U = as_real(U_max, name="U_max", positive=True)
    q, qdot = _state(q, qdot)
    speed = np.hypot(qdot[..., 0], qdot[..., 1])
    w = qdot / np.where(speed > 0, speed, 1.0)[..., None]
    ell = speed**2 / (2.0 * U)
    d = cell.distances(q)
    r = w @ np.asarray(cell.normals).T
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(r < 0, np.maximum(d, 0.0) / -r, np.inf)
    tau = np.where(d < 0, 0.0, tau)  # already outside that line
    mask = inlet_lines(cell)
    inf = np.full(q.shape[:-1], np.inf)
    t_in = np.min(tau[..., mask], axis=-1) if mask.any() else inf
    if cell.outlet is not None and not mask[cell.face_line[cell.outlet]]:
        t_out = tau[..., cell.face_line[cell.outlet]]
    else:
        t_out = inf
    out = np.full(q.shape[:-1], INLET, dtype=np.int64)
    out[np.minimum(t_in, t_out) >= ell] = STOPS
    out[(t_out < t_in) & (t_out < ell)] = OUTLET
    return out


def _unit(v, eps):
    """``v / max(|v|, eps)`` (``0`` at ``v = 0``) and ``|v|``."""
    n = np.hypot(v[..., 0], v[..., 1])
    den = np.maximum(n, eps) if eps > 0 else np.where(n > 0, n, 1.0)
    return v / den[..., None], n


class _SecondOrder:
    """``rhs`` from ``control`` for policies of the double integrator."""

    order: ClassVar[int] = 2

    def rhs(self, cell, y) -> np.ndarray:
        """Right-hand side ``(m, 4)`` for states ``y = (q, qdot)`` ``(m, 4)``."""
        y = np.asarray(y, dtype=float)
        q, v = y[..., :2], y[..., 2:]
        return np.concatenate([v, self.control(cell, q, v)], axis=-1)


@dataclass(frozen=True, kw_only=True)
class SavePolicy(_SecondOrder):
    r"""Full braking :math:`u = -U_{\max}\dot q/\|\dot q\|`, ``u = 0`` at rest (lowest policy).

    Parameters
    ----------
    U_max : float
        Acceleration limit.
    rest_speed : float
        ``0`` (default) is exact braking.  A positive value ``eps`` replaces the law by the
        linear :math:`u = -U_{\max}\dot q/\varepsilon` for :math:`\|\dot q\| < \varepsilon`,
        which keeps the right-hand side Lipschitz for numerical integration.  The direction
        is unchanged, so the path is the same straight segment, lengthened by exactly
        :math:`\varepsilon^2/(2U_{\max})` (the linear phase travels :math:`\varepsilon^2/U_{\max}`
        instead of :math:`\varepsilon^2/(2U_{\max})`); :math:`\|u\| \le U_{\max}` still holds.

    Examples
    --------
    >>> p = SavePolicy(U_max=2.0)
    >>> (p.control(None, [[0.0, 0.0]] * 2, [[3.0, 4.0], [0.0, 0.0]]) + 0.0).tolist()
    [[-1.2, -1.6], [0.0, 0.0]]
    >>> p.order
    2
    """

    U_max: float
    rest_speed: float = 0.0

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        object.__setattr__(self, "U_max", as_real(self.U_max, name="U_max", positive=True))
        eps = as_real(self.rest_speed, name="rest_speed")
        if eps < 0:
            raise InputError(f"rest_speed must be nonnegative, got {eps}")
        object.__setattr__(self, "rest_speed", eps)

    def control(self, cell, q, qdot) -> np.ndarray:
        """Acceleration ``(..., 2)`` at states ``(q, qdot)`` (``cell`` and ``q`` unused).

        Parameters
        ----------
        cell : potnav.cell.Cell
            The current cell (unused: braking needs only ``qdot``).
        q : array_like, shape (..., 2)
            Positions, map units (unused).
        qdot : array_like, shape (..., 2)
            Velocities, map units/s (broadcast against ``q``).
        """
        w, _ = _unit(as_points(qdot, name="qdot"), self.rest_speed)
        return -self.U_max * w


@dataclass(frozen=True, kw_only=True)
class SteeringSavePolicy(_SecondOrder):
    r"""Braking plus a push away from the threatened inlet lines.

    With :math:`w = \dot q/\|\dot q\|`, the braking stopping point ``s``, the approach rate
    :math:`c_k = \max(0, -n_k^T w)` and the threat weight
    :math:`\omega_k = \mathrm{clip}(1 - d_k(s)/\rho, 0, 1)` of every inlet line ``k``,

    .. math:: g = -w + \beta\sum_k \omega_k c_k\, n_k, \qquad u = U_{\max}\, g/\|g\|.

    :math:`-g^T w = 1 + \beta\sum_k\omega_k c_k^2 \ge 1`, so :math:`\|g\| \ge 1`, the speed
    strictly decreases (the robot stops in finite time) and the law is Lipschitz away from
    rest (the weights are continuous, which keeps numerical integration cheap).  The outward
    normal velocity towards a threatened line is killed faster than by braking (for one wall,
    :math:`u = U_{\max} n_k` is optimal).  ``beta = 0`` is :class:`SavePolicy`.  There is no
    closed-form savable set; it is measured by simulation (``verify.savable.estimate.label_by_simulation``).
    Measured on a pentagon (``U_max = 1``, ``V_max = 1.5``, ``beta = 2``, ``rho = 0.5``, 1000
    uniform states): savable fraction 0.772 against 0.744 for braking, no braking-savable
    state lost -- it enlarges the savable set, by about 4% relative.

    Parameters
    ----------
    U_max : float
    beta : float
        Weight of the lateral push (``>= 0``).
    rho : float
        Threat distance: lines whose stopping-point distance exceeds ``rho`` are ignored
        (positive; a length).
    rest_speed : float
        As in :class:`SavePolicy` (the push is scaled down with the speed below it).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> u = SteeringSavePolicy(U_max=1.0, rho=0.5).control(cell, [[0.9, 0.5]], [[1.0, 1.0]])
    >>> bool(abs(np.hypot(*u[0]) - 1) < 1e-12), u.round(3).tolist()  # braking: [-0.707, -0.707]
    (True, [[-0.894, -0.447]])
    """

    U_max: float
    beta: float = 1.0
    rho: float = 1.0
    rest_speed: float = 0.0

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        object.__setattr__(self, "U_max", as_real(self.U_max, name="U_max", positive=True))
        object.__setattr__(self, "rho", as_real(self.rho, name="rho", positive=True))
        for name in ("beta", "rest_speed"):
            val = as_real(getattr(self, name), name=name)
            if val < 0:
                raise InputError(f"{name} must be nonnegative, got {val}")
            object.__setattr__(self, name, val)

    def control(self, cell, q, qdot) -> np.ndarray:
        """Acceleration ``(..., 2)`` at states ``(q, qdot)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell whose field is used.
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        qdot : array_like, shape (..., 2)
            Velocities, map units/s (broadcast against ``q``).
        """
        q, qdot = _state(q, qdot)
        w, speed = _unit(qdot, 0.0)
        brake = -self.U_max * _unit(qdot, self.rest_speed)[0]
        mask = inlet_lines(cell)
        if not mask.any() or self.beta == 0:
            return brake
        n = np.asarray(cell.normals)[mask]
        s = q + (speed / (2.0 * self.U_max))[..., None] * qdot
        dk = s @ n.T - np.asarray(cell.offsets)[mask]
        om = np.clip(1.0 - dk / self.rho, 0.0, 1.0)
        c = np.maximum(0.0, -(w @ n.T))
        g = -w + self.beta * (om * c) @ n
        gn = np.hypot(g[..., 0], g[..., 1])
        u = self.U_max * g / np.maximum(gn, 1.0)[..., None]
        if self.rest_speed > 0:
            u = u * np.minimum(1.0, speed / self.rest_speed)[..., None]
        return np.where((speed > 0)[..., None], u, 0.0)


@dataclass(frozen=True, kw_only=True)
class IntermediatePolicy(_SecondOrder):
    r"""Full acceleration toward the nominal's domain: :math:`u = U_{\max}(X - \dot q)/\|X - \dot q\|`.

    For :math:`\|\dot q - X\| < e_{small}` the law is linear,
    :math:`u = U_{\max}(X - \dot q)/e_{small}`, so it is continuous and :math:`\|u\| \le U_{\max}`;
    the switch up to the nominal policy happens once :math:`\|e\|` is small (the
    hybrid automaton's in-cell guard), which this object does not decide.

    Parameters
    ----------
    U_max : float
    kind : {"gradient", "unit", "speed"}
    e_small : float
        Velocity-error radius of the linear zone (positive).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> u = IntermediatePolicy(U_max=2.0).control(cell, [[0.5, 0.5]], [[0.0, -3.0]])
    >>> bool(np.allclose(u, [[0.0, 2.0]]))
    True
    """

    U_max: float
    kind: str = "unit"
    e_small: float = 1e-3

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        object.__setattr__(self, "U_max", as_real(self.U_max, name="U_max", positive=True))
        object.__setattr__(self, "e_small", as_real(self.e_small, name="e_small", positive=True))
        if self.kind not in FIELD_KINDS:
            raise InputError(f"kind must be one of {FIELD_KINDS}, got {self.kind!r}")

    def control(self, cell, q, qdot) -> np.ndarray:
        """Acceleration ``(..., 2)`` at states ``(q, qdot)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            The cell whose field is used.
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        qdot : array_like, shape (..., 2)
            Velocities, map units/s (broadcast against ``q``).
        """
        q, qdot = _state(q, qdot)
        X = cell.field(q, kind=self.kind)
        w, _ = _unit(X - qdot, self.e_small)
        return self.U_max * w


@dataclass(frozen=True, eq=False)
class NominalLimits:
    r"""Where the nominal policy (eq. 3) respects the limits, per state.

    Attributes
    ----------
    u : ndarray (..., 2)
        Nominal acceleration :math:`K(X - \dot q) + DX\,\dot q`.
    u_norm, speed, field_speed : ndarray (...,)
        :math:`\|u\|`, :math:`\|\dot q\|`, :math:`\|X\|`.
    accel_ok, speed_ok, field_ok : ndarray (...,) bool
        :math:`\|u\| \le U_{\max}`, :math:`\|\dot q\| \le V_{\max}`, :math:`\|X\| \le V_{\max}`.
    ok : ndarray (...,) bool
        All three.
    """

    __repr__ = brief_repr

    u: np.ndarray
    u_norm: np.ndarray
    speed: np.ndarray
    field_speed: np.ndarray
    accel_ok: np.ndarray
    speed_ok: np.ndarray
    field_ok: np.ndarray
    ok: np.ndarray


def nominal_limits(cell, q, qdot, *, K: float, kind: str = "unit", U_max: float,
                   V_max: float) -> NominalLimits:
    r"""Evaluate the nominal policy against :math:`\|u\| \le U_{\max}`, :math:`\|\dot q\| \le V_{\max}`.

    Parameters
    ----------
    cell : Cell
    q, qdot : array_like (..., 2)
    K : float, keyword-only
    kind : str, keyword-only
    U_max, V_max : float, keyword-only

    Returns
    -------
    NominalLimits

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> lim = nominal_limits(cell, [[0.5, 0.5]] * 2, [[0.0, 1.0], [0.0, -1.0]], K=5.0, U_max=4.0,
    ...                      V_max=2.0)
    >>> lim.accel_ok.tolist(), lim.speed_ok.tolist()
    ([True, False], [True, True])
    """
    U = as_real(U_max, name="U_max", positive=True)
    V = as_real(V_max, name="V_max", positive=True)
    q, qdot = _state(q, qdot)
    X, DX = cell.field_and_jacobian(q, kind=kind)
    u = velocity_reference(X, DX, qdot, K=as_real(K, name="K", positive=True))
    un = np.hypot(u[..., 0], u[..., 1])
    sp = np.hypot(qdot[..., 0], qdot[..., 1])
    fs = np.hypot(X[..., 0], X[..., 1])
    a, b, c = un <= U, sp <= V, fs <= V
    return NominalLimits(*(readonly(x) for x in (u, un, sp, fs, a, b, c, a & b & c)))


def unit_field(cell, q) -> tuple[np.ndarray, np.ndarray]:
    r"""Direction field :math:`\hat X = X/\|X\|` of the gradient field and its exact Jacobian.

    :math:`D\hat X = (I - \hat X\hat X^T)\,DX/\|X\|`; both are ``0`` where ``X = 0``.

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell whose gradient field is normalised.
    q : array_like, shape (..., 2)
        Positions in the cell, map units.

    Returns
    -------
    Xh : ndarray (..., 2)
    DXh : ndarray (..., 2, 2)

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> Xh, DXh = unit_field(cell, [[0.5, 0.5]])
    >>> (Xh.round(12) + 0.0).tolist()
    [[0.0, 1.0]]
    """
    X, DX = cell.field_and_jacobian(q, kind="gradient")
    n = np.hypot(X[..., 0], X[..., 1])
    inv = np.divide(1.0, n, out=np.zeros_like(n), where=n > 0)
    Xh = X * inv[..., None]
    P = np.eye(2) - Xh[..., :, None] * Xh[..., None, :]
    DXh = (P @ DX) * inv[..., None, None]
    return Xh, DXh


def curve_acceleration(cell, q, v, grad_v) -> np.ndarray:
    r"""Acceleration :math:`DY\,Y` along the integral curves of :math:`Y = v\hat X`, ``(..., 2)``.

    :math:`DY = \hat X\nabla v^T + v D\hat X`, so
    :math:`DY\,Y = v(\nabla v^T\hat X)\hat X + v^2 D\hat X\hat X`: a tangential term and the
    normal (curvature) term :math:`v^2\kappa`, orthogonal to each other.

    Parameters
    ----------
    cell : Cell
    q : array_like (..., 2)
    v : ndarray (...,)
        Speed profile values.
    grad_v : ndarray (..., 2)
        Its gradient.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> a = curve_acceleration(cell, [[0.5, 0.5]], np.ones(1), np.zeros((1, 2)))
    >>> bool(np.hypot(*a[0]) < 1e-9)  # straight integral curve through the centre
    True
    """
    Xh, DXh = unit_field(cell, q)
    v = np.asarray(v, dtype=float)
    tang = np.einsum("...k,...k->...", np.asarray(grad_v, dtype=float), Xh)
    kap = np.einsum("...ik,...k->...i", DXh, Xh)
    return (v * tang)[..., None] * Xh + (v * v)[..., None] * kap


@dataclass(frozen=True, kw_only=True, eq=False)
class CurvatureSpeed:
    r"""Speed profile that slows down where the integral curves bend (the paper's sharp corners).

    .. math::

        v(q) = \frac{V_{\max}}{\sqrt{1 + c\,\kappa(q) V_{\max}^2/U_{\max}}}, \qquad
        \kappa = \|D\hat X\,\hat X\|,

    a smooth minimum of :math:`V_{\max}` and :math:`\sqrt{U_{\max}/(c\kappa)}`.  It bounds the
    normal (curvature) part of the along-curve acceleration (:func:`curve_acceleration`)
    exactly: :math:`v^2\kappa < U_{\max}/c`.  With ``c >= 1`` that part is within
    :math:`U_{\max}`.

    Limitations (documented, measured in the tests):

    * the tangential part :math:`v\,\nabla v^T\hat X` is *not* bounded by construction; it
      is small where :math:`\kappa` varies slowly along the curves, and must be checked
      (:func:`curve_acceleration`) -- it is not a certificate.  No pointwise profile can
      bound it: near the exit vertices the curves bend sharply right after leaving an inlet
      face, and the robot must brake *before*; :class:`potnav.envelope.EnvelopeSpeed`
      anticipates and bounds both parts;
    * ``grad_method="differences"`` (the default) takes :math:`\nabla\kappa` by fourth-order
      central differences with step ``h`` (the *value* is exact); ``grad_method="exact"``
      uses the exact :math:`\nabla\iota` of :func:`potnav.bending.bending`, from the third
      derivatives of the potential (:meth:`potnav.cell.Cell.field_jet`), so the ``speed``
      field's Jacobian is exact.  :math:`\kappa` itself is only Lipschitz where the
      curvature vector vanishes (its gradient jumps there);
    * ``indicator`` replaces :math:`\kappa` by the smoothed curvature
      :math:`\sqrt{\kappa^2 + \kappa_0^2}` or the Frobenius norm :math:`|D\hat X|_F \ge \kappa`
      (both still bound the normal part, since they are :math:`\ge \kappa`);
    * where ``X = 0`` (the goal, non-exit vertices) :math:`\kappa` is undefined and ``v = 0``.

    Measured on a pentagon (``U_max = 0.5``, ``V_max = 1``, ``c = 1``): the full
    :math:`\|DY\,Y\| \le U_{\max}` holds at 66% of uniform points, against 34% for the constant
    speed; raising ``c`` does not fix the tangential term where :math:`\kappa \approx 0` and
    :math:`\nabla\kappa` is large (99th percentile of :math:`\|DY\,Y\|/U_{\max}` grows with ``c``).
    With the exact gradient, 4000 uniform points: ``curvature`` 66% (99th percentile of
    :math:`\|DY\,Y\|/U_{\max}` 8.0, max 47), ``frobenius`` 87% (4.6, 47), ``smoothed`` with
    :math:`\kappa_0 = 1` 91% (2.3, 26, but it slows down everywhere: mean speed
    :math:`0.50 V_{\max}`); on the maze's cells ``frobenius`` reaches 27-92%, ``curvature``
    14-86%.  :class:`potnav.envelope.EnvelopeSpeed`: 100% (0.56, 0.67), and 99.7-100% on the
    maze's cells.

    Parameters
    ----------
    cell : Cell
        The cell whose gradient field defines :math:`\hat X` (its own speed profile is unused).
    U_max, V_max : float
    c : float
        Safety factor (``c >= 1`` bounds the normal term by :math:`U_{\max}`).
    h : float or None
        Difference step for :math:`\nabla\kappa` (default ``1e-4`` times the cell's size).
    indicator : {"curvature", "smoothed", "frobenius"}
        The bending indicator :math:`\iota` used in place of :math:`\kappa` (:mod:`potnav.bending`).
    kappa0 : float
        Floor of the ``smoothed`` indicator (positive for it, unused otherwise).
    grad_method : {"differences", "exact"}
        How :math:`\nabla\iota` is obtained.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> from potnav.speed import SpeedProfile
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> prof = CurvatureSpeed(cell=cell, U_max=1.0, V_max=2.0)
    >>> isinstance(prof, SpeedProfile), round(float(prof.value([0.5, 0.5])), 6)
    (True, 2.0)
    >>> exact = CurvatureSpeed(cell=cell, U_max=1.0, V_max=2.0, grad_method="exact")
    >>> bool(np.allclose(exact.gradient([[0.3, 0.4]]), prof.gradient([[0.3, 0.4]]), atol=1e-6))
    True
    """

    __repr__ = brief_repr

    cell: object
    U_max: float
    V_max: float
    c: float = 1.0
    h: float | None = None
    indicator: str = "curvature"
    kappa0: float = 0.0
    grad_method: str = "differences"

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        for name in ("U_max", "V_max", "c"):
            object.__setattr__(self, name, as_real(getattr(self, name), name=name, positive=True))
        if self.grad_method not in ("differences", "exact"):
            raise InputError(f"grad_method must be 'differences' or 'exact', got {self.grad_method!r}")
        if self.indicator not in INDICATORS:
            raise InputError(f"indicator must be one of {INDICATORS}, got {self.indicator!r}")
        object.__setattr__(self, "kappa0", as_real(self.kappa0, name="kappa0"))
        if self.indicator == "smoothed" and self.kappa0 <= 0:
            raise InputError(f"the smoothed curvature needs kappa0 > 0, got {self.kappa0}")
        if self.h is None:
            v = np.asarray(self.cell.vertices)
            object.__setattr__(self, "h", 1e-4 * float(np.ptp(v, axis=0).max()))
        else:
            object.__setattr__(self, "h", as_real(self.h, name="h", positive=True))

    def curvature(self, q) -> np.ndarray:
        r""":math:`\kappa(q)`, ``(...,)`` (``inf`` where ``X = 0``).

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        q = as_points(q)
        Xh, DXh = unit_field(self.cell, q)
        k = np.linalg.norm(np.einsum("...ik,...k->...i", DXh, Xh), axis=-1)
        return np.where(np.hypot(Xh[..., 0], Xh[..., 1]) > 0, k, np.inf)

    def _value(self, kappa):
        with np.errstate(invalid="ignore", over="ignore"):
            return self.V_max / np.sqrt(1.0 + self.c * kappa * self.V_max**2 / self.U_max)

    def _indicator(self, q) -> np.ndarray:
        """Return the indicator's value ``(...,)`` (``curvature`` through :meth:`curvature`)."""
        if self.indicator == "curvature":
            return self.curvature(q)
        return bending(self.cell, q, indicator=self.indicator, kappa0=self.kappa0)[0]

    def value(self, q) -> np.ndarray:
        """Speed ``(...,)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        return self._value(self._indicator(as_points(q)))

    def gradient(self, q) -> np.ndarray:
        """Gradient ``(..., 2)`` (differences or exact, see ``grad_method``).

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        return self.evaluate(q)[1]

    def evaluate(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Speed ``(...,)`` and gradient ``(..., 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        q = as_points(q)
        if self.grad_method == "exact":
            kap, gk = bending(self.cell, q, indicator=self.indicator, kappa0=self.kappa0)
        else:
            kap = self._indicator(q)
            h = self.h
            cols = []
            for a in range(2):
                e = np.zeros(2)
                e[a] = h
                k = [self._indicator(q + s * e) for s in (-2, -1, 1, 2)]
                cols.append((k[0] - 8 * k[1] + 8 * k[2] - k[3]) / (12 * h))
            with np.errstate(invalid="ignore"):
                gk = np.stack(cols, axis=-1)
        v = self._value(kap)
        with np.errstate(invalid="ignore"):
            s = self.c * self.V_max**2 / self.U_max
            dv = -0.5 * self.V_max * s * (1.0 + s * kap) ** -1.5
            g = dv[..., None] * gk
        g = np.where(np.isfinite(g) & np.isfinite(kap)[..., None], g, 0.0)
        return v, g
