r"""A speed profile that keeps the along-curve acceleration within :math:`U_{\max}` (MATH.md §3, §5).

On the integral curves of :math:`Y = v\hat X` the acceleration is
:math:`DY\,Y = \tfrac12\partial_s(v^2)\,\hat X + v^2 k` (:func:`potnav.save.curve_acceleration`;
``s`` arclength, :math:`k = D\hat X\hat X`, :math:`|k| = \kappa`).  A pointwise profile such as
:math:`v^2 \approx U_{\max}/\kappa` bounds the normal part but not the tangential one: the
curves that leave an inlet face near an exit vertex start almost straight and then bend
sharply (on a pentagon :math:`\kappa` rises from 1 to 20 within 0.05 of arclength), so the
robot would have to brake harder than :math:`U_{\max}` to get there slowly enough.  The
profile must *anticipate*.  :class:`EnvelopeSpeed` sets

.. math::

    v^2 = w(\rho) = \frac{V_{\max}^2\,U_{\max}\rho}{c\,V_{\max}^2 + U_{\max}\rho},
    \qquad c = \sqrt{1 + L^2/4},

with :math:`\rho` an ``L``-Lipschitz minorant of the radius of curvature :math:`1/\kappa`:

.. math::

    \rho = \Big(\sum_j h_j^{-p}\Big)^{-1/p}, \qquad
    h_j = L\,|q - q_j|\ \text{(corners)}, \qquad
    h_i = \sqrt{R_i^2 + L^2|q - q_i|^2}\ \text{(samples, } R_i = 1/\kappa(q_i)).

Notation
--------
=============  ====================================================================
symbol         meaning
=============  ====================================================================
``q``          point of the cell ``(..., 2)``
``kappa``      curvature of the integral curves of :math:`\hat X` (:mod:`potnav.bending`)
``R_i, q_i``   radius of curvature :math:`1/\kappa` at calibration sample ``i``
``h_j``        cone ``j``: of a corner or of a sample, each ``L``-Lipschitz
``p``          exponent of the smooth minimum (:math:`\rho \le \min_j h_j`)
``rho``        the minorant, ``L``-Lipschitz, 0 at the corners
``L``          Lipschitz constant of ``rho`` (dimensionless)
``c``          :math:`\sqrt{1 + L^2/4}`
``w``          :math:`v^2`
``U_max``      acceleration limit, ``V_max`` speed limit
=============  ====================================================================

What is proven (for every ``q`` of the open cell, exactly, by the construction):
:math:`|\nabla\rho| \le L` (the gradient of the smooth minimum is a combination of the
cones' gradients with weights :math:`(\rho/h_j)^{p+1}` summing to at most
:math:`\sum_j(\rho/h_j)^p = 1`),
:math:`v \le V_{\max}`, :math:`w \le U_{\max}\rho/c` and
:math:`|\nabla w| = U_{\max}cV_{\max}^4|\nabla\rho|/(cV_{\max}^2 + U_{\max}\rho)^2 \le U_{\max}L/c`.
Hence, on the integral curves of :math:`v\hat X` (the outlet cell's ``speed`` field),

.. math::

    |DY\,Y| = \sqrt{(\tfrac12\partial_s w)^2 + (w\kappa)^2}
    \le \frac{U_{\max}}{c}\sqrt{\frac{L^2}{4} + (\rho\kappa)^2}

(:meth:`EnvelopeSpeed.acceleration_bound`), which is :math:`\le U_{\max}` wherever
:math:`\rho\kappa \le 1`.

What is only estimated: :math:`\rho\kappa \le 1` holds at every calibration sample (each
sample's own cone is :math:`R_i` there; a pruned sample's dominating cone is smaller), and
between samples it is checked on fresh uniform points after refinement (``check_violations``
of ``check_samples``, with a 95% upper confidence bound ``violation_bound`` on the area
fraction where it fails).  Not covered:
the goal cell's extra factor ``S`` (its field is :math:`vS\hat X`), and the corners, where
``v = 0`` and :math:`\nabla v` is unbounded (``v`` grows like the square root of the
distance: constant deceleration).  This is an engineering profile; the guarantee of the
hybrid controller is its domain check, not this profile.

Measured on the pentagon ``(0,0), (2,0), (2.5,1.2), (1,2), (-0.3,1)`` (outlet 2) and on
the eleven cells of :func:`potnav.examples.maze`, against constant speed and
:class:`potnav.save.CurvatureSpeed`: see :class:`EnvelopeSpeed`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import beta as beta_dist

from potnav.arrays import as_points, as_real, chunked_apply, readonly
from potnav.bending import bending
from potnav.errors import InputError
from potnav.polygon import polygon_area
from potnav.reprs import brief_repr

__all__ = ["EnvelopeSpeed", "corners", "sample_cell"]

logger = logging.getLogger(__name__)

#: Points per block when evaluating the cones (points x cones temporaries).
_CHUNK = 512


def corners(cell) -> np.ndarray:
    r"""Return the vertices where :math:`\kappa` can blow up: true corners and the exit vertices, ``(m, 2)``.

    Consecutive collinear vertices (T-junction splits) are not corners, unless they end the
    outlet face (the boundary data of the potential jumps there).

    Parameters
    ----------
    cell : potnav.cell.Cell
        The cell (its vertices, CCW, and its outlet face).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> corners(Cell.build([[0, 0], [1, 0], [2, 0], [1, 1]], outlet=2)).tolist()
    [[0.0, 0.0], [2.0, 0.0], [1.0, 1.0]]
    """
    v = np.asarray(cell.vertices)
    fl = np.asarray(cell.face_line)
    keep = fl != np.roll(fl, 1)  # vertex i joins face i-1 and face i
    if cell.outlet is not None:
        keep[[cell.outlet, (cell.outlet + 1) % len(v)]] = True
    return v[keep]


def sample_cell(cell, n: int, rng: np.random.Generator, *, graded: bool = False,
                r_min: float = 1e-4) -> np.ndarray:
    r"""Random points strictly inside a convex cell, ``(k, 2)`` with ``k <= n``.

    Parameters
    ----------
    cell : potnav.cell.Cell
    n : int
        Number of draws.
    rng : numpy.random.Generator
    graded : bool
        ``False``: uniform (fan triangulation, exact).  ``True``: around random corners
        (:func:`corners`) at log-uniform distances from ``r_min`` to 1 times the cell's
        size :math:`\sqrt{\mathrm{area}}`, uniform directions; draws outside are dropped.
    r_min : float
        Smallest relative distance of the graded draws.

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> q = sample_cell(cell, 100, np.random.default_rng(0))
    >>> q.shape, bool(np.all(cell.distances(q) > 0))
    ((100, 2), True)
    """
    v = np.asarray(cell.vertices)
    if graded:
        cv = corners(cell)
        size = math.sqrt(polygon_area(v))
        r = size * np.exp(rng.uniform(math.log(r_min), 0.0, n))
        t = rng.uniform(-math.pi, math.pi, n)
        q = cv[rng.integers(0, len(cv), n)] + r[:, None] * np.stack([np.cos(t), np.sin(t)], axis=-1)
    else:
        a, b, c = v[0], v[1:-1], v[2:]
        areas = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        tri = rng.choice(len(areas), size=n, p=areas / areas.sum())
        u = rng.uniform(size=(n, 2))
        flip = u.sum(axis=1) > 1
        u[flip] = 1.0 - u[flip]
        q = a + u[:, :1] * (b[tri] - a) + u[:, 1:] * (c[tri] - a)
    return q[np.all(cell.distances(q) > 0, axis=-1)]


def _int_power(x: np.ndarray, n: int) -> np.ndarray:
    """``x**n`` for an integer ``n >= 1`` by repeated squaring (much faster than ``pow``)."""
    out = None
    while True:
        if n & 1:
            out = x if out is None else out * x
        n >>= 1
        if not n:
            return out
        x = x * x


def _radius_of_curvature(cell, q):
    """``(q, 1/kappa)`` at the points where ``0 < kappa < inf``."""
    kappa = bending(cell, q, indicator="curvature")[0]
    ok = np.isfinite(kappa) & (kappa > 0)
    return q[ok], 1.0 / kappa[ok]


def _prune(q, R, cv, L):
    r"""Drop the samples whose cone is dominated: :math:`R_i \ge R_j + L|q_i - q_j|` or :math:`R_i \ge L D`.

    Domination is transitive, so every dropped sample has a kept (or corner) dominator ``j``,
    and then :math:`\rho(q_i) \le h_j(q_i) \le R_j + L|q_i - q_j| \le R_i`: the constraint
    :math:`\rho \le R` still holds at the dropped samples.
    """
    D = np.min(np.linalg.norm(q[:, None, :] - cv[None], axis=-1), axis=1)
    alive = R < L * D
    q, R = q[alive], R[alive]
    dominated = np.zeros(len(R), dtype=bool)
    idx = np.arange(len(R))
    for start in range(0, len(R), _CHUNK):
        sl = slice(start, start + _CHUNK)
        d = np.linalg.norm(q[sl, None, :] - q[None], axis=-1)
        dom = (R[sl, None] >= R[None] + L * d) & ((d > 0) | (idx[None] < idx[sl, None]))
        dom[np.arange(d.shape[0]), idx[sl]] = False
        dominated[sl] = dom.any(axis=1)
    return q[~dominated], R[~dominated]


@dataclass(frozen=True, kw_only=True, eq=False)
class EnvelopeSpeed:
    r"""Speed :math:`v = \sqrt{w(\rho)}` from a Lipschitz minorant of the radius of curvature.

    Build with :meth:`build`; the formulas and what they guarantee are in the module notes.
    Usable as a cell's ``speed_profile`` (``cell.with_speed_profile(profile)``): ``evaluate``
    gives the exact gradient, so the ``speed`` field's Jacobian is exact.

    Measured with the defaults (``L = 1``, ``p = 8``), ``U_max = 0.5``, ``V_max = 1``, on 4000
    fresh uniform points per cell, :math:`r = |DY\,Y|/U_{\max}` from the cell's own ``speed``
    field (``tests/test_envelope.py`` re-measures the pentagon and maze cells 0, 3, 7 and
    the goal cell).  Each entry: fraction with :math:`r \le 1` / 99th percentile / max of
    ``r`` / mean :math:`v/V_{\max}`.

    ======================  ==========================  ===============================
    profile                 pentagon                    maze, 11 cells (ranges)
    ======================  ==========================  ===============================
    constant ``V_max``      0.35 / 19 / 80 / 1.0        0.21-0.41, p99 9-43
    constant ``0.35``       0.96 / 2.3 / 9.8 / 0.35     0.86-0.98, max 5-39 (5 cells)
    ``CurvatureSpeed``      0.66 / 8.1 / 47 / 0.63      0.14-0.86, p99 3.4-27
    ... ``frobenius``       0.87 / 4.6 / 47 / 0.50      0.27-0.92, p99 2.1-16
    ... ``smoothed`` k0=1   0.91 / 2.3 / 26 / 0.50      0.55-0.97, p99 1.4-4.9
    this profile            1.00 / 0.56 / 0.67 / 0.35   0.997-1.00, p99 0.52-0.81,
                                                        max 0.67-1.3 (3.1 in cell 7),
                                                        mean v 0.28-0.45
    ======================  ==========================  ===============================

    Along simulated integral curves of the kinematic flow :math:`\dot q = Y` through the
    maze (``potnav.simulation``, its five default starts, all reach the goal; states in the
    outlet cells): 100% of the 452 recorded states within :math:`U_{\max}` (max
    :math:`r = 0.70`), against 51% (max 30) for constant speed and 54% (max 122) for
    ``CurvatureSpeed``.  The price is time: 58-78 s to the goal against 21-27 s (constant
    ``V_max``) and 33-43 s (``CurvatureSpeed``); the robot crawls near every corner and
    brakes early before the sharp bends near the exit vertices.  The few points where
    :math:`\rho\kappa \le 1` fails between samples lie in long slivers (maze cell 7:
    20 of 4000 check points), where :math:`\kappa` reaches 20 in a narrow channel.  Build:
    about 1 s per cell (some 400-600 cones).

    Attributes
    ----------
    cell : potnav.cell.Cell
        The cell whose gradient field defines :math:`\hat X`.
    U_max, V_max : float
    L : float
        Lipschitz constant of :math:`\rho`.
    p : int
        Smooth-minimum exponent.
    corner_points : numpy.ndarray, shape (m, 2)
        Apexes of the corner cones (:func:`corners`).
    centers : numpy.ndarray, shape (k, 2)
        Kept calibration samples :math:`q_i`.
    radii : numpy.ndarray, shape (k,)
        Their radii of curvature :math:`R_i`.
    check_samples, check_violations : int
        Fresh uniform points of the final check and how many had :math:`\rho\kappa > 1`.
    violation_bound : float
        One-sided 95% Clopper-Pearson upper bound on the area fraction with
        :math:`\rho\kappa > 1` (an estimate, not a proof).

    Examples
    --------
    >>> from potnav.cell import Cell
    >>> from potnav.speed import SpeedProfile
    >>> cell = Cell.build([[0, 0], [2, 0], [2.5, 1.2], [1, 2], [-0.3, 1]], outlet=2)
    >>> prof = EnvelopeSpeed.build(cell, U_max=0.5, V_max=1.0, n_check=500)
    >>> isinstance(prof, SpeedProfile), prof.check_violations
    (True, 0)
    >>> v, gv = prof.evaluate([[1.0, 1.0]])
    >>> bool(0 < v[0] <= 1.0), gv.shape
    (True, (1, 2))
    """

    __repr__ = brief_repr

    cell: object
    U_max: float
    V_max: float
    L: float
    p: int
    corner_points: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    check_samples: int
    check_violations: int
    violation_bound: float

    @classmethod
    def build(cls, cell, *, U_max: float, V_max: float, L: float = 1.0, p: int = 8,
              n_uniform: int = 2000, n_graded: int = 4000, n_refine: int = 4000,
              refine_rounds: int = 4, n_check: int = 4000, seed: int = 0) -> EnvelopeSpeed:
        r"""Calibrate the minorant on the cell's curvature and check it on fresh points.

        Samples: ``n_uniform`` uniform and ``n_graded`` graded draws (:func:`sample_cell`).
        Then up to ``refine_rounds`` rounds of ``n_refine`` fresh draws (half uniform, half
        graded) whose points with :math:`\rho\kappa > 1` become samples too (a round
        without any stops the refinement).  Finally ``n_check`` fresh uniform points give
        ``check_violations`` and ``violation_bound``.

        Parameters
        ----------
        cell : potnav.cell.Cell
        U_max, V_max : float
            Positive limits.
        L : float
            Positive Lipschitz constant of :math:`\rho`.
        p : int
            Smooth-minimum exponent, ``>= 1`` (larger: closer to the minimum, faster).
        n_uniform, n_graded, n_refine, refine_rounds, n_check : int
            Sample sizes (nonnegative; ``n_check >= 1``).
        seed : int
            Seed of the calibration's random generator (the result is deterministic).

        Returns
        -------
        EnvelopeSpeed

        Raises
        ------
        InputError
            Invalid limits or options.
        """
        U = as_real(U_max, name="U_max", positive=True)
        V = as_real(V_max, name="V_max", positive=True)
        L = as_real(L, name="L", positive=True)
        if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 1:
            raise InputError(f"p must be an integer >= 1, got {p!r}")
        p = int(p)
        sizes = {"n_uniform": n_uniform, "n_graded": n_graded, "n_refine": n_refine,
                 "refine_rounds": refine_rounds, "n_check": n_check}
        for name, val in sizes.items():
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < (name == "n_check"):
                raise InputError(f"{name} must be an integer >= {int(name == 'n_check')}, got {val!r}")
        rng = np.random.default_rng(seed)
        cv = readonly(corners(cell))
        q0 = np.concatenate([sample_cell(cell, n_uniform, rng), sample_cell(cell, n_graded, rng, graded=True)])
        centers, radii = _prune(*_radius_of_curvature(cell, q0), cv, L)

        def make(c, r, n=0, k=0, bound=1.0):
            return cls(cell=cell, U_max=U, V_max=V, L=L, p=p, corner_points=cv, centers=readonly(c),
                       radii=readonly(r), check_samples=n, check_violations=k, violation_bound=bound)

        prof = make(centers, radii)
        for _ in range(refine_rounds):
            half = n_refine // 2
            q = np.concatenate([sample_cell(cell, half, rng),
                                sample_cell(cell, n_refine - half, rng, graded=True)])
            bad = prof.curvature_ratio(q) > 1.0
            if not bad.any():
                break
            qb, Rb = _radius_of_curvature(cell, q[bad])
            centers, radii = _prune(np.concatenate([centers, qb]), np.concatenate([radii, Rb]), cv, L)
            prof = make(centers, radii)
        q = sample_cell(cell, n_check, rng)
        k = int(np.sum(prof.curvature_ratio(q) > 1.0))
        n = len(q)
        bound = 1.0 if k >= n else float(beta_dist.ppf(0.95, k + 1, n - k))
        logger.debug("EnvelopeSpeed: %d cones, %d of %d check points with rho*kappa > 1", len(radii), k, n)
        return make(centers, radii, n, k, bound)

    @property
    def c(self) -> float:
        r""":math:`c = \sqrt{1 + L^2/4}`."""
        return math.sqrt(1.0 + 0.25 * self.L * self.L)

    def radius(self, q) -> tuple[np.ndarray, np.ndarray]:
        r"""Return the minorant :math:`\rho` ``(...,)`` and its exact gradient ``(..., 2)``.

        :math:`\nabla\rho = \sum_j (\rho/h_j)^{p+1}\nabla h_j`; both are 0 at a corner.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.

        Examples
        --------
        >>> from potnav.cell import Cell
        >>> cell = Cell.build([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> prof = EnvelopeSpeed.build(cell, U_max=1.0, V_max=1.0, n_check=100)
        >>> rho, g = prof.radius([[0.5, 0.5], [0.0, 0.0]])
        >>> bool(rho[0] <= prof.L * np.hypot(0.5, 0.5)), rho[1], g[1].tolist()
        (True, np.float64(0.0), [0.0, 0.0])
        """
        q = as_points(q)
        L, p = self.L, self.p
        apex = np.concatenate([self.corner_points, self.centers])
        R2 = np.concatenate([np.zeros(len(self.corner_points)), self.radii**2])

        def kernel(x, y, outs):
            dx = x[:, None] - apex[None, :, 0]
            dy = y[:, None] - apex[None, :, 1]
            hj = np.sqrt(R2 + (L * L) * (dx * dx + dy * dy))
            cm = hj.min(axis=1)
            pos = cm > 0
            inv = np.divide(1.0, hj, out=np.zeros_like(hj), where=hj > 0)
            ratio = np.where(pos, cm, 0.0)[:, None] * inv  # in [0, 1]
            rp = _int_power(ratio, p)
            total = np.where(pos, rp.sum(axis=1), 1.0)  # >= 1: the minimum's own term
            shrink = total ** (-1.0 / p)  # rho / cm
            rho = cm * shrink
            # grad h_j = L^2 (q - q_j) / h_j, weight (rho / h_j)^(p+1) = ratio^(p+1) shrink^(p+1)
            wgt = rp * ratio * ((L * L) * _int_power(shrink, p + 1))[:, None] * inv
            outs[0][:] = rho
            outs[1][:, 0] = np.sum(wgt * dx, axis=1)
            outs[1][:, 1] = np.sum(wgt * dy, axis=1)

        return tuple(chunked_apply(q, kernel, [(), (2,)], chunk=_CHUNK))

    def curvature_ratio(self, q) -> np.ndarray:
        r""":math:`\rho\kappa` ``(...,)``: the bound needs it :math:`\le 1` (``inf`` where ``X = 0``).

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        q = as_points(q)
        kappa = bending(self.cell, q, indicator="curvature")[0]
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(kappa), self.radius(q)[0] * kappa, np.inf)

    def acceleration_bound(self, q) -> np.ndarray:
        r"""Return the proven pointwise bound on :math:`|DY\,Y|`, ``(...,)``.

        :math:`(U_{\max}/c)\sqrt{L^2/4 + (\rho\kappa)^2}` (module notes).

        For the outlet cell's ``speed`` field :math:`Y = v\hat X`; ``inf`` where ``X = 0``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        return (self.U_max / self.c) * np.hypot(0.5 * self.L, self.curvature_ratio(q))

    def evaluate(self, q) -> tuple[np.ndarray, np.ndarray]:
        r"""Speed ``(...,)`` and exact gradient ``(..., 2)``; both 0 at a corner.

        :math:`\nabla v = \nabla w/(2v)`,
        :math:`\nabla w = U_{\max}cV_{\max}^4\nabla\rho/(cV_{\max}^2 + U_{\max}\rho)^2`.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        rho, g = self.radius(q)
        U, V, c = self.U_max, self.V_max, self.c
        den = c * V * V + U * rho
        v = np.sqrt(V * V * U * rho / den)
        scale = np.divide(U * c * V**4 / (den * den), 2.0 * v, out=np.zeros_like(v), where=v > 0)
        return v, scale[..., None] * g

    def value(self, q) -> np.ndarray:
        """Speed ``(...,)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        return self.evaluate(q)[0]

    def gradient(self, q) -> np.ndarray:
        """Exact gradient ``(..., 2)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Positions in the cell, map units.
        """
        return self.evaluate(q)[1]
