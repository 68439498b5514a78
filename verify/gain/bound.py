r"""A sound minimum gain K for a cell: :math:`K_{\min}(\Omega) = \sup_\Omega A/B` (MATH.md section 6).

Along the closed loop :math:`\ddot q = K(X - \dot q) + DX\,\dot q` the orientation error
obeys :math:`\dot\eta_u = A - KB` (:mod:`verify.gain.symbolic`, which also shows that the
paper's eq. (5) agrees with the derivation).  On ``Omega`` (below) ``B > 0``, so every
:math:`K > K_{\min}` makes :math:`\dot\eta_u < 0` on ``Omega``.

Notation
--------
==============  ===========================================================================
symbol          meaning
==============  ===========================================================================
``eta_u``       :math:`\sin^2\vartheta` (paper eq. 4)
``theta``       orientation error :math:`\vartheta`, the angle between :math:`\dot q` and X
``A, B``        :math:`\dot\eta_u = A - KB`
``K_min``       certified upper bound of :math:`\sup_\Omega A/B` (branch and bound)
``K_found``     largest :math:`A/B` found at explicit states of ``Omega`` (falsifier)
``Omega``       :math:`\{(q,\dot q)\}`: ``q`` in the closed cell with
                :math:`|q - v_j| \ge \delta` for every vertex (and, in the goal cell,
                :math:`|q - q_{goal}| \ge \delta_g`), :math:`\vartheta \in
                [\vartheta_{lo}, \vartheta_{hi}]`, :math:`|\dot q|/|X| \in [s_{lo}, s_{hi}]`
``delta``       radius of the excluded vertex neighbourhoods (a length)
``goal_delta``  :math:`\delta_g`, radius of the excluded ball around the goal (goal cell)
``m``           multiplier of the ``unit``/``speed`` fields :math:`Y = m\hat X` (1, ``v``,
                ``S`` or ``v S``; ``S`` the goal shaping, ``v`` the speed profile)
``s, sigma``    speed ratio and turn sign, :math:`\dot q = s|X|R(\sigma\vartheta)X/|X|`
``M_ab``        :math:`a^TDX\,b`, ``a, b`` in ``{e = X/|X|, p = e_perp}``
==============  ===========================================================================

The reduction used (derived and checked by :func:`verify.gain.symbolic.derived_facts`):

.. math::

    A/B = s\,P_\sigma + s^2 Q_\sigma,\quad
    P_\sigma = c(M_{pp}-M_{ee}) + \sigma(c^2M_{pe}-\varsigma^2M_{ep})/\varsigma,\quad
    Q_\sigma = -\sigma cM_{pe}/\varsigma - M_{pp}

(:math:`c = \cos\vartheta`, :math:`\varsigma = \sin\vartheta`), independent of
:math:`|X|`.  The derivation takes ``X`` and all four entries of ``DX`` as independent
symbols, so it holds for any C1 field: the goal cell's, and :math:`Y = m\hat X`, whose
frame is that of ``X`` (for ``m > 0``) with
:math:`M_{ee} = \nabla m\cdot e`, :math:`M_{ep} = \nabla m\cdot p`,
:math:`M_{pe} = m\hat M_{pe}`, :math:`M_{pp} = m\hat M_{pp}` (``M-hat`` of
:math:`\hat X`, i.e. of ``DX`` divided by ``|X|``), from
:math:`DY = e\nabla m^T + m(I - ee^T)DX/|X|`.  Hence: the supremum over the speed ratio is the maximum of a quadratic in
``s`` (computed exactly per box; it is *not* at the top of the range in general), and as
:math:`\vartheta_{lo}\to 0` the supremum grows like
:math:`\max s|1-s|\,|M_{pe}|/\vartheta_{lo}` unless the speed range is ``{1}`` or the flow
lines are straight.  At :math:`\vartheta = 0` both ``A`` and ``B`` vanish, and the set
:math:`\vartheta = 0` is invariant only where :math:`s = 1` or :math:`M_{pe} = 0`.

Soundness statement (:func:`gain_bound`): the boxes are Cartesian ``[x] x [y]`` away from
the excluded balls and polar ``[r] x [phi]`` (``r >= delta``) within ``polar_factor`` radii
of each vertex (in the cell's interior wedge there) and of the goal, so that no box reaches
into an excluded ball.  Every box is bounded as follows,
with outward rounding on every floating-point operation (:mod:`verify.interval.arithmetic`): the
frame entries ``M`` by a mean-value enclosure in the box's coordinates (value at the box
midpoint plus an interval Jacobian of the whole closed-form pipeline over the box, every
intermediate quantity itself re-enclosed in mean-value form,
:func:`verify.interval.arithmetic.field_pipeline_seeded`: outlet potential or goal Moebius potential,
goal shaping ``S``, speed profiles ``ConstantSpeed`` and ``CornerSlowdown``); in :math:`\vartheta`,
per slice, by the value at the slice midpoint plus half-width times an enclosure of
:math:`|\partial_\vartheta(A/B)|` (derivatives checked by sympy); the quadratic in ``s``
is maximized exactly with rounded interval operations, on each side of ``s = cos(theta)``
with every ``M`` at the end its coefficient's sign selects (:func:`value_bound`).  Every
box of the initial cover is either dropped as provably outside ``Omega`` (conservative test:
outside a face line, inside one excluded ball: a vertex ball or, in the goal cell, the goal
ball; or, for a Cartesian box, inside the disk of a polar sector, which covers ``Omega``
there because the cell is convex), or bounded, split,
or discarded with its bound recorded; ``K_min`` is the largest bound of all leaves, so it
bounds the supremum of the exact closed-form field with the cell's stored float
parameters, whatever the falsifier finds.  The reduction to :math:`sP + s^2Q` and the
statement ``B > 0`` on ``Omega`` are symbolic facts (:func:`verify.gain.symbolic.derived_facts`).  Not covered: the difference
between that exact field and its floating-point evaluation in :class:`potnav.cell.Cell`
(rounding, measured at most 2e-14 relative, near the vertices too: ``python -m verify.gain.mpfield``), libm's ``cos``/``sin`` for the exit-angle constants (taken
as parameters), the points of ``Omega`` where the ``speed`` field vanishes (a zero of the
profile: no state has a speed ratio there; the bound covers every other point), and speed
profiles other than ``ConstantSpeed`` and ``CornerSlowdown`` (no interval version: the
result is ``unknown`` with ``K_min = inf`` and says so).  In the goal cell the ball
:math:`|q - q_{goal}| < \delta_g` is excluded (``X`` vanishes at the goal, so the frame is
undefined there); it is part of the stated domain (``domain["goal_delta"]``).

The search is the shared best-first driver :func:`verify.interval.bnb.best_first` (boxes,
bounds and splits: :mod:`verify.gain.boxes`; falsifier: :mod:`verify.gain.falsifier`).  Its
bisection tree is recorded in the result (``tree``: every evaluated box, one byte per node
breadth-first plus the root boxes, zlib and base64; :func:`verify.interval.bnb.tree_to_dict`,
format in :mod:`verify.model.certificate_schema`), so that an independent checker can rebuild
every leaf (:func:`verify.gain.boxes.decode_boxes`), re-evaluate its bound, and confirm that
``K_min`` is the largest and that every dropped box is outside ``Omega``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from potnav.arrays import as_real
from verify.gain import falsifier
from verify.gain.boxes import OUTSIDE, BoxSearch, halve
from verify.gain.domain import check_domain, domain_dict, empty_domain_error, no_interval_reason
from verify.gain.ratio import ratio_at, velocity_at
from verify.interval.bnb import LEAF, SPLIT, Problem, best_first, contradicts, tree_to_dict
from verify.result import Status, plain

__all__ = ['gain_bound', 'GainBound', 'DEFAULT_MAX_BOXES']

#: Default work budget of :func:`gain_bound` (boxes evaluated).  On ``arena-merged.mesh``
#: (``--gain``'s default domain, unit field) the median cell needs 42,894 boxes, the next
#: worst 688,296 and the worst, cell 46, 2,089,538 (150 s CPU; ``K_min = 326``), so the budget
#: is about 5 times the worst; being counted in boxes, not seconds, no machine's speed or load
#: changes a status.
DEFAULT_MAX_BOXES = 10_000_000

#: Default ``round_boxes`` of :func:`gain_bound` (deep rounds below this many boxes).
DEFAULT_ROUND_BOXES = 512

logger = logging.getLogger(__name__)


# ------------------------------------------------------------------- the result
@dataclass(frozen=True)
class GainBound:
    r"""A certified minimum gain for one cell and field variant.

    Attributes
    ----------
    K_min : float
        Sound upper bound of :math:`\sup_\Omega A/B` (``inf`` if none was obtained).
    K_found : float
        Largest :math:`A/B` the falsifier found at a state of ``Omega``.
    field : str
        ``"gradient"``, ``"unit"`` or ``"speed"``.
    domain : mapping
        ``delta``, ``theta_lo``, ``theta_hi`` (radians), ``speed_ratio`` ``[lo, hi]``, and
        ``goal_delta`` for the goal cell.
    method : str
    status : Status
        ``proven`` (closed to tolerance), ``unknown`` (budget ran out; ``K_min`` is the
        best sound bound so far; or no interval version of the field: ``K_min = inf``) or ``failed`` (``K_found > K_min``: the certificate is
        wrong).
    boxes : int
        Boxes evaluated.
    seconds : float
        Recorded only (the search budget is ``max_boxes``, never time).
    worst_state : numpy.ndarray, shape (2, 2)
        ``[q, q_dot]`` of ``K_found``.
    rtol : float
        Requested relative gap.
    message : str
    cell : int or None
        Cell index, when known.
    extra : mapping
        Search statistics.
    max_boxes : int or None
        The work budget of the search (boxes), when known.
    tree : dict or None
        Every box the search evaluated, as a bisection tree
        (:func:`verify.interval.bnb.tree_to_dict`; decoded by :func:`verify.gain.boxes.decode_boxes`):
        ``K_min`` is the largest bound of its leaves.
    """

    K_min: float
    K_found: float
    field: str
    domain: MappingProxyType
    method: str
    status: Status
    boxes: int
    seconds: float
    worst_state: np.ndarray
    rtol: float
    message: str = ""
    cell: int | None = None
    extra: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    max_boxes: int | None = None
    tree: MappingProxyType | None = None

    def __post_init__(self):
        """Validate and normalise the fields."""
        object.__setattr__(self, "status", Status.parse(self.status))
        object.__setattr__(self, "domain", MappingProxyType(dict(self.domain)))
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))
        if self.tree is not None:
            object.__setattr__(self, "tree", MappingProxyType(dict(self.tree)))
        w = np.array(self.worst_state, dtype=float)
        w.setflags(write=False)
        object.__setattr__(self, "worst_state", w)

    @property
    def gap(self) -> float:
        """Relative gap ``(K_min - K_found) / |K_found|``."""
        return (self.K_min - self.K_found) / max(abs(self.K_found), 1e-300)

    @property
    def holds(self) -> bool:
        """True when the bound is proven (:attr:`Status.holds`)."""
        return self.status.holds

    @classmethod
    def from_dict(cls, doc: dict) -> "GainBound":
        """Return the bound of :meth:`to_dict`'s plain data (non-finite numbers written as strings).

        Parameters
        ----------
        doc : dict
            A mapping as written by :meth:`to_dict` (e.g. parsed JSON): keys ``K_min``,
            ``K_found``, ``field``, ``domain``, ``method``, ``status``, ``boxes``, ``seconds``,
            ``worst_state`` (``{"q", "q_dot"}``) and ``rtol``; ``message``, ``cell``,
            ``extra``, ``max_boxes`` and ``tree`` are optional.

        Returns
        -------
        GainBound

        Examples
        --------
        >>> g = GainBound(2.0, 1.9, "gradient", {"delta": 0.1}, "bb", "proven", 3, 0.5,
        ...               [[0.1, 0.2], [1.0, 0.0]], 0.05)
        >>> GainBound.from_dict(g.to_dict()).to_dict() == g.to_dict()
        True
        """
        w = doc["worst_state"]
        return cls(K_min=float(doc["K_min"]), K_found=float(doc["K_found"]), field=doc["field"],
                   domain=dict(doc["domain"]), method=doc["method"], status=doc["status"], boxes=int(doc["boxes"]),
                   seconds=float(doc["seconds"]), worst_state=np.array([w["q"], w["q_dot"]], dtype=float),
                   rtol=float(doc["rtol"]), message=doc.get("message", ""), cell=doc.get("cell"),
                   extra=doc.get("extra", {}), max_boxes=doc.get("max_boxes"), tree=doc.get("tree"))

    def to_dict(self) -> dict:
        """Plain data: ``K_min, K_found, field, domain{delta, theta_lo, theta_hi, speed_ratio}, ...``."""
        return plain(
            {
                "K_min": self.K_min,
                "K_found": self.K_found,
                "gap": self.gap,
                "field": self.field,
                "domain": dict(self.domain),
                "method": self.method,
                "status": self.status,
                "boxes": self.boxes,
                "max_boxes": self.max_boxes,
                "seconds": self.seconds,
                "worst_state": {"q": self.worst_state[0], "q_dot": self.worst_state[1]},
                "rtol": self.rtol,
                "message": self.message,
                "cell": self.cell,
                "extra": dict(self.extra),
                "tree": None if self.tree is None else dict(self.tree),
            }
        )


class _Hooks:
    """The gain search as the hooks of :class:`verify.interval.bnb.Problem`, with its incumbent.

    A leaf's values are ``(ub, score_x, score_y, score_theta)`` (:meth:`BoxSearch.bound`).
    The incumbent is the largest float ``A/B`` sampled in any evaluated box; the initial
    cover's best samples also seed the falsifier (``top``).
    """

    def __init__(self, search: BoxSearch, *, rtol: float, atol: float, sound: bool, starts: int):
        self.search, self.rtol, self.atol, self.sound, self.starts = search, rtol, atol, sound, starts
        self.best_val, self.best_state, self.top = -np.inf, None, None
        self.split_counts = np.zeros(3, dtype=np.int64)

    def problem(self) -> Problem:
        return Problem(evaluate=self.evaluate, final=self.final, key=self.key, split=self.split, inherit=self.inherit,
                       prune=self.search.meets_omega)

    def evaluate(self, boxes):
        keep = self.search.meets_omega(boxes)
        codes = np.where(keep, LEAF, OUTSIDE).astype(np.uint8)
        boxes = boxes[keep]
        if boxes.shape[0] == 0:
            return codes, np.zeros((0, 4)), 0
        if self.sound:
            ub, score = self.search.bound(*boxes.T)
        else:  # no interval version of the field: no bound, no work counted
            ub, score = np.full(boxes.shape[0], np.inf), np.zeros((boxes.shape[0], 3))
        kb, kq, kst = self.search.sample(*boxes.T)
        if self.top is None:
            self.top = [(float(kb[i]), kq[i].copy(), *kst[i].tolist()) for i in np.argsort(kb)[::-1][:self.starts]]
        j = int(np.argmax(kb))
        if self.best_state is None or kb[j] > self.best_val:
            self.best_val, self.best_state = float(kb[j]), (kq[j].copy(), *kst[j].tolist())
        return codes, np.column_stack([ub, score]), boxes.shape[0] if self.sound else 0

    def final(self, boxes, values):
        best = self.best_val
        thr = best + self.rtol * abs(best) + self.atol if np.isfinite(best) else -np.inf
        return values[:, 0] <= thr

    def key(self, boxes, values):
        return -values[:, 0]

    def inherit(self, values, codes):
        """Estimated values of both halves (child-major): the parent's, the split side's score halved."""
        kid = values.copy()
        kid[np.arange(len(codes)), 1 + codes.astype(np.int64) - SPLIT] *= 0.5
        return np.concatenate([kid, kid])

    def split(self, parent, values):
        """Halve each box along the coordinate with the largest score (:func:`halve`)."""
        dim = np.argmax(values[:, 1:], axis=1)
        self.split_counts += np.bincount(dim, minlength=3)
        return halve(parent, dim), (SPLIT + dim).astype(np.uint8)


def _theta_edges(theta_lo: float, theta_hi: float, theta_grid: int) -> np.ndarray:
    """Geometric edges of the initial orientation pieces."""
    if theta_hi <= theta_lo:
        return np.array([theta_lo, theta_hi])
    gt = np.geomspace(theta_lo, theta_hi, theta_grid + 1)
    gt[0], gt[-1] = theta_lo, theta_hi
    return gt


def _worst(cell, kind, hooks: _Hooks, f_val, f_state):
    """Return ``(K_found, state)``: the falsifier's value or the incumbent's, re-evaluated symbolically."""
    q_b, th_b, s_b, sg_b = hooks.best_state
    b_val = (float(ratio_at(cell, q_b[None], [th_b], [s_b], [sg_b], kind=kind)[0])
             if np.isfinite(hooks.best_val) else -np.inf)
    if b_val > f_val or f_state is None:
        return b_val, (q_b, th_b, s_b, sg_b)
    return f_val, f_state


def _verdict(status, K_min, K_found, *, consistency_rtol, atol, rtol, no_interval, max_boxes, n_eval):
    """Return the final status and message: ``failed`` when the falsifier beats the proven bound."""
    msg = f"K_min={K_min:.6g} (sound bound), K_found={K_found:.6g}"
    if contradicts(K_found, K_min, upper=True, rtol=consistency_rtol, atol=atol):
        return "failed", f"falsifier value {K_found:.17g} exceeds the certified bound {K_min:.17g}: certificate wrong"
    if status == "proven":
        return status, msg + f", gap closed to rtol={rtol}"
    if no_interval:
        return status, f"no sound bound (K_min = inf): {no_interval}; falsifier K_found={K_found:.6g}"
    return status, msg + f", budget of {max_boxes} boxes exhausted ({n_eval} evaluated): K_min is the best bound so far"


def gain_bound(
    cell,
    *,
    delta: float,
    theta_lo: float,
    theta_hi: float = np.pi / 2,
    speed_ratio=(0.5, 2.0),
    kind: str = "gradient",
    goal_delta: float | None = None,
    rtol: float = 0.05,
    atol: float = 1e-9,
    max_boxes: int = DEFAULT_MAX_BOXES,
    batch: int = 4096,
    round_boxes: int = DEFAULT_ROUND_BOXES,
    grid: int = 8,
    theta_grid: int = 1,
    polar_factor: float = 3.0,
    theta_slices: int = 16,
    falsifier_starts: int = 12,
    falsifier_maxiter: int = 40,
    consistency_rtol: float = 1e-9,
    seed: int = 0,
    cell_index: int | None = None,
    quad_max=None,
) -> GainBound:
    r"""Certify :math:`K_{\min} \ge \sup_\Omega A/B` by branch and bound, beside a falsifier.

    Boxes in :math:`(q_x, q_y, \vartheta)`; the speed ratio and the sign :math:`\sigma` are
    handled exactly per box (see the module notes).  Best-first: each iteration splits the
    ``batch`` boxes with the largest bounds (along the coordinate that contributes most to
    the bound's width) and evaluates all children at once.  A box is dropped when its
    bound is at most ``best + rtol*|best| + atol``; ``K_min`` is the largest bound of any
    dropped or remaining box, so it is sound whatever ``best`` is.

    Parameters
    ----------
    cell : potnav.cell.Cell
        An outlet cell or the goal cell.  Any object with ``vertices``, ``normals``, ``offsets``,
        ``is_goal``, ``contains``, ``distances``, ``field``, ``field_and_jacobian`` and an
        ``interval_pipeline(x, y) -> (X, DX)`` on the interval types (the gradient field)
        also works (tests use closed-form fields this way).
    delta : float, keyword-only
        Radius of the excluded vertex neighbourhoods.
    theta_lo, theta_hi : float, keyword-only
        Orientation range in radians, ``0 < theta_lo <= theta_hi <= pi/2``.
    speed_ratio : (float, float), keyword-only
        Range of :math:`|\dot q|/|X|`.
    kind : {"gradient", "unit", "speed"}, keyword-only
        Field variant (``"speed"`` uses ``cell.speed_profile``; a profile without interval
        version gives status ``unknown``, ``K_min = inf``).
    goal_delta : float or None, keyword-only
        Goal cell only: radius of the excluded ball around the goal (default ``delta``).
    rtol, atol : float, keyword-only
        Stop when ``K_min - best <= rtol * |best| + atol``.
    max_boxes : int, keyword-only
        Work budget: boxes evaluated (the search stops at the first iteration that starts
        with at least this many, status ``unknown``).  Counted in work, never in seconds, so
        the same inputs give the same status and bytes on any machine; the time is only
        recorded (``seconds``).
    batch : int, keyword-only
        Boxes split per iteration.
    round_boxes : int, keyword-only
        Deep rounds: while an iteration would evaluate fewer boxes than this, the halves are
        halved again before the evaluation (up to three levels; the second split of each
        half along the side its parent's scores then favour), so that the fixed cost of each
        vectorized evaluation is paid less often (:func:`verify.interval.bnb.best_first`).
        Counted in boxes, so the result does not depend on the machine; 0 turns it off.
    grid, theta_grid : int, keyword-only
        Initial subdivision of the bounding box and of the orientation range (geometric).
    polar_factor : float, keyword-only
        Within ``polar_factor * delta`` of each vertex (``polar_factor * goal_delta`` of the
        goal) boxes are polar, ``[r] x [phi]`` with ``r >= delta``, so that none reaches into
        an excluded ball; ``<= 1`` turns this off (Cartesian boxes only).
    theta_slices : int, keyword-only
        Geometric slices of each box's orientation range, bounded separately (the field
        enclosure is computed once per box).
    falsifier_starts, falsifier_maxiter : int, keyword-only
        Local optimizations (per sign, from the best samples and random states).
    consistency_rtol : float, keyword-only
        ``K_found > K_min * (1 + consistency_rtol)`` (float evaluation) marks ``failed``.
    seed : int, keyword-only
    cell_index : int or None, keyword-only
        Recorded in the result.
    quad_max : callable or None, keyword-only
        ``quad_max(P, Q, s_lo, s_hi)``, the upper bound of :math:`Ps + Qs^2` on ``[s_lo, s_hi]``
        in the box bound (default :func:`verify.gain.ratio.quad_max`).  An injection point for
        tests: with a wrong one the falsifier finds ``K_found > K_min`` and the status is ``failed``.

    Returns
    -------
    GainBound

    Raises
    ------
    InputError
        Bad domain or options (``goal_delta`` given for an outlet cell); a domain ``Omega``
        that is empty (``delta`` so large that the discs around the vertices cover the cell).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> g = gain_bound(cell, delta=0.3, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.2),
    ...                rtol=0.2, falsifier_starts=2)
    >>> g.status, bool(g.K_found <= g.K_min <= 1.2 * g.K_found + 1e-9)
    ('proven', True)
    >>> goal = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], goal=[0.5, 0.5])
    >>> g = gain_bound(goal, delta=0.3, goal_delta=0.2, theta_lo=0.4, theta_hi=1.2, speed_ratio=(0.8, 1.2),
    ...                kind="unit", rtol=0.2, falsifier_starts=2)
    >>> g.status, g.domain["goal_delta"], bool(g.K_found <= g.K_min)
    ('proven', 0.2, True)
    """
    t0 = time.perf_counter()
    delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta = check_domain(cell, delta, theta_lo, theta_hi, speed_ratio,
                                                                      kind, goal_delta)
    rtol = as_real(rtol, name="rtol", positive=True)
    atol = as_real(atol, name="atol")
    no_interval = no_interval_reason(cell, kind)
    if no_interval:  # no sound bound: say so, and still run the falsifier
        max_boxes = 0
    search = BoxSearch(cell, kind, s_lo, s_hi, delta, theta_slices, goal_delta, polar_factor, quad_max=quad_max)
    boxes = search.initial(grid, _theta_edges(theta_lo, theta_hi, theta_grid))
    if boxes.shape[0] == 0:
        raise empty_domain_error(delta, goal_delta)
    hooks = _Hooks(search, rtol=rtol, atol=atol, sound=not no_interval, starts=falsifier_starts)
    res = best_first(hooks.problem(), boxes, max_boxes=max_boxes, batch=batch, round_boxes=round_boxes)
    K_min = float(res.values[:, 0].max()) if res.values.shape[0] else -np.inf
    status = "proven" if res.converged else "unknown"
    if status == "proven" and K_min == -np.inf and hooks.best_val == -np.inf:  # every box proven outside Omega
        raise empty_domain_error(delta, goal_delta)
    bb_seconds = time.perf_counter() - t0
    # falsifier: local optimization from the best samples and random states of Omega
    seeds = falsifier.seeds(cell, hooks.top, hooks.best_state, delta=delta, goal_delta=goal_delta,
                            theta=(theta_lo, theta_hi), speed=(s_lo, s_hi), starts=falsifier_starts, seed=seed)
    f_val, f_state = falsifier.falsify(cell, kind, seeds, delta, theta_lo, theta_hi, s_lo, s_hi,
                                       maxiter=falsifier_maxiter, goal_delta=goal_delta)
    K_found, (q_w, th_w, s_w, sg_w) = _worst(cell, kind, hooks, f_val, f_state)
    worst = np.stack([q_w, velocity_at(cell.field(q_w, kind=kind), th_w, s_w, sg_w)])
    status, msg = _verdict(status, K_min, K_found, consistency_rtol=consistency_rtol, atol=atol, rtol=rtol,
                           no_interval=no_interval, max_boxes=max_boxes, n_eval=res.evaluated)
    seconds = time.perf_counter() - t0
    logger.info("cell %s %s: %s", cell_index, kind, msg)
    return GainBound(
        K_min=float(K_min),
        K_found=float(K_found),
        field=kind,
        domain=domain_dict(delta, theta_lo, theta_hi, s_lo, s_hi, goal_delta),
        method="branch and bound on (q, theta) boxes, mean-value interval enclosures with outward "
        "rounding, exact maximization over speed ratio and sign; falsifier L-BFGS-B on symbolic A/B",
        status=status,
        boxes=int(res.evaluated),
        seconds=float(seconds),
        worst_state=worst,
        rtol=rtol,
        message=msg,
        cell=cell_index,
        max_boxes=int(max_boxes),
        tree=tree_to_dict(res.tree),
        extra={"iterations": res.iterations, "splits_x_y_theta": hooks.split_counts.tolist(),
               "bb_seconds": bb_seconds, "best_sample": hooks.best_val,
               "worst_theta": th_w, "worst_s": s_w, "worst_sigma": sg_w},
    )
