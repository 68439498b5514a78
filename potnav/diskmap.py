r"""The map :math:`\varphi` from a convex cell onto the open unit disk (MATH.md section 2).

Notation
--------
=================  =====================================================================
symbol             meaning
=================  =====================================================================
``q``              point of the cell, array ``(..., 2)``
``n_i, d_i``       unit inward normal of supporting line *i*, ``d_i(q) = n_i.q - offset_i``
``L``              number of supporting lines (collinear consecutive faces share one)
``beta``           boundary function :math:`\beta(q) = \prod_i d_i(q)`
``q_x``            analytic centre :math:`\arg\max \sum_i \log d_i` (``center``)
``c``              scale :math:`\beta(q_x)^{1/L-1}`, so :math:`\tilde\beta = c\beta` is a length
``R``              rotation taking the direction q_x -> outlet midpoint to angle pi
``s``              :math:`s = R(q - q_x)`, ``t = |s|``
``rho_eps``        C2 blend of ``t`` near the centre, ``eps = eps_frac * min_i d_i(q_x)``
``w``              :math:`w(q) = \rho_\varepsilon(|q - q_x|) + \tilde\beta(q)`
``phi``            :math:`\varphi(q) = s / w(q)`
=================  =====================================================================

The derivatives are exact.  With :math:`r = q - q_x` one has
:math:`\nabla\rho = a\,r` and :math:`\nabla^2\rho = a I + b\, r r^T` where
:math:`a = 1/t,\ b = -1/t^3` for :math:`t \ge \varepsilon` and
:math:`a = 3/(2\varepsilon) - t^2/(2\varepsilon^3),\ b = -1/\varepsilon^3` inside.
The product :math:`\tilde\beta` and its gradient and Hessian are accumulated factor
by factor (forward mode), which equals the exclusive-product formulas
:math:`\nabla\beta = \sum_i n_i \prod_{j\ne i} d_j` and
:math:`\nabla^2\beta = \sum_{i\ne j} n_i n_j^T \prod_{k\ne i,j} d_k`, so everything
stays finite and exact on the faces, where some :math:`d_i = 0`.
Then, with :math:`w_a = \partial_a w`,

.. math::

    \partial_a\varphi_k = (R_{ka} - \varphi_k w_a)/w, \qquad
    \partial_{ab}\varphi_k = -(\partial_b\varphi_k\, w_a + \partial_a\varphi_k\, w_b
                              + \varphi_k\, w_{ab})/w .

Third derivatives (:meth:`DiskMap.third_derivatives`, ``order=3`` of
:meth:`DiskMap.components`): differentiating :math:`\varphi_k w = s_k` three times
(:math:`s` is affine) gives

.. math::

    \partial_{abc}\varphi_k = -\big(\textstyle\sum_{3} \partial_{ab}\varphi_k\, w_c
        + \sum_{3} \partial_a\varphi_k\, w_{bc} + \varphi_k\, w_{abc}\big)/w ,

the sums over the three ways of splitting ``abc``.  The blend gives
:math:`\partial_{abc}\rho = b\,(\delta_{ab}r_c + \delta_{ac}r_b + \delta_{bc}r_a)
+ c_3\, r_a r_b r_c` with :math:`c_3 = 3/t^5` for :math:`t \ge \varepsilon` and ``0``
inside (``b`` is constant there), and :math:`\tilde\beta` gains
:math:`T' = T d + \sum_3 m_a h_{bc}` per affine factor ``d`` with gradient ``m``.
The product is carried as a mantissa and a binary exponent per point: every
``_RENORM_EVERY`` factors the partial product and its derivatives are divided by a
common power of two (exact), so a cell with thousands of faces neither overflows nor
underflows midway, and :math:`\beta(q_x)` and ``c`` are kept as logarithms
(``log_beta_center``, ``log_scale``): :math:`\beta(q_x)` of a 512-gon of radius 1000
is about :math:`10^{1500}`.
:math:`\rho_\varepsilon` is only C2 at ``t = eps`` (:math:`\rho_\varepsilon'''` jumps from
:math:`-3/\varepsilon^2` to 0), so :math:`D^3\varphi` is exact on each side of the circle
:math:`|q - q_x| = \varepsilon` and one-sided on it (the outer formula is used there).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_points, as_real, chunked_apply  # noqa: F401 (re-exported)
from potnav.errors import GeometryError, InputError, NumericalError
from potnav.reprs import brief_repr

__all__ = [
    "DiskMap",
    "MapComponents",
    "fill_symmetric3",
    "rho_eps",
    "validate_cell_vertices",
]

logger = logging.getLogger(__name__)


def _rho_terms(u: np.ndarray, e: float):
    r"""``(rho, a, b)`` of the blend at squared radius ``u = t**2``.

    :math:`\nabla\rho = a\,r` and :math:`\nabla^2\rho = aI + b\,rr^T` (``r = q - q_x``), so
    :math:`\rho' = at` and :math:`\rho'' = a + bt^2`.  Polynomial in ``u`` for ``t < e``,
    so smooth at the centre.
    """
    t = np.sqrt(u)
    inner = t < e
    rho = np.where(inner, u * (3.0 / (4.0 * e) - u / (8.0 * e**3)) + 3.0 * e / 8.0, t)
    inv_t = 1.0 / np.maximum(t, e)
    a = np.where(inner, 3.0 / (2.0 * e) - u / (2.0 * e**3), inv_t)
    b = np.where(inner, -1.0 / e**3, -(inv_t * inv_t * inv_t))
    return rho, a, b


def _rho_third(u: np.ndarray, e: float) -> np.ndarray:
    r"""``c3`` of :math:`\partial_{abc}\rho = b\,\mathrm{sym}(\delta r) + c_3 r_a r_b r_c`.

    ``3/t**5`` outside the blend radius, 0 inside (``b`` is constant there).
    """
    t = np.maximum(np.sqrt(u), e)
    return np.where(u < e * e, 0.0, 3.0 / (t * t * t * t * t))


#: Factors of the boundary product between two renormalisations (module notes).  Each
#: factor ``d_i(q)/d_i(q_x)`` of a point of the cell is at most a few units, so 16 of them
#: cannot overflow; with many faces (a 512-gon) the full product would.
_RENORM_EVERY = 16
#: How many of (f, gx, gy, hxx, hxy, hyy, txxx, txxy, txyy, tyyy) each derivative order uses.
_N_PARTS = {0: 1, 1: 3, 2: 6, 3: 10}


def _exp(x: float) -> float:
    """``exp(x)``, ``inf`` past the float range instead of raising."""
    return math.exp(x) if x < 709.0 else math.inf


def _renormalise(parts: list) -> list:
    """Divide the arrays ``parts`` by a common power of two per point, exactly.

    Returns the scaled arrays followed by the integer exponent array ``e``
    (``part = scaled * 2**e``).  Power-of-two scaling is exact, so carrying
    ``e`` changes no bit of the result unless the unscaled product would have
    overflowed or underflowed.
    """
    big = np.abs(parts[0])
    for part in parts[1:]:
        big = np.maximum(big, np.abs(part))
    _, e = np.frexp(big)
    e = np.where(np.isfinite(big), e, 0)
    return [np.ldexp(part, -e) for part in parts] + [e]


def fill_symmetric3(out: np.ndarray, t000, t001, t011, t111) -> None:
    r"""Fill the symmetric third-order block ``out[..., a, b, c]`` from its four distinct entries.

    Parameters
    ----------
    out : numpy.ndarray, shape (..., 2, 2, 2)
        Written in place.
    t000, t001, t011, t111 : array_like, broadcastable to ``out.shape[:-3]``
        :math:`T_{xxx}, T_{xxy}, T_{xyy}, T_{yyy}`.

    Examples
    --------
    >>> out = np.empty((2, 2, 2))
    >>> fill_symmetric3(out, 1.0, 2.0, 3.0, 4.0)
    >>> out[1, 0, 1], out[0, 1, 1], out[1, 1, 0]
    (np.float64(3.0), np.float64(3.0), np.float64(3.0))
    """
    out[..., 0, 0, 0] = t000
    out[..., 0, 0, 1] = out[..., 0, 1, 0] = out[..., 1, 0, 0] = t001
    out[..., 0, 1, 1] = out[..., 1, 0, 1] = out[..., 1, 1, 0] = t011
    out[..., 1, 1, 1] = t111


def rho_eps(t, epsilon: float):
    r"""Return the C2 centre blend :math:`\rho_\varepsilon` and its first two derivatives.

    .. math::

        \rho_\varepsilon(t) = \begin{cases} t & t \ge \varepsilon \\
        -t^4/(8\varepsilon^3) + 3t^2/(4\varepsilon) + 3\varepsilon/8 & t < \varepsilon
        \end{cases}

    This is the formula :meth:`DiskMap.components` uses.

    Parameters
    ----------
    t : array_like, shape (...,)
        Non-negative radii.
    epsilon : float
        Blend radius, positive.

    Returns
    -------
    tuple of numpy.ndarray, each shape (...,)
        :math:`\rho_\varepsilon(t)`, :math:`\rho_\varepsilon'(t)`, :math:`\rho_\varepsilon''(t)`.

    Examples
    --------
    >>> [float(v[0]) for v in rho_eps([1.0], 1.0)]
    [1.0, 1.0, 0.0]
    >>> float(rho_eps(0.0, 2.0)[0])
    0.75
    """
    t = np.asarray(t, dtype=float)
    u = t * t
    rho, a, b = _rho_terms(u, float(epsilon))
    return rho, a * t, a + b * u


def validate_cell_vertices(vertices, *, collinear_tol: float = 1e-9) -> np.ndarray:
    """Check that ``vertices`` describe an open convex CCW polygon.

    Consecutive collinear vertices are allowed (T-junction splits); duplicate
    consecutive vertices, reversals, clockwise order, zero area, non-convex or
    self-overlapping (winding twice) vertex lists are rejected.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        Polygon vertices, ``n >= 3``.
    collinear_tol : float
        Relative tolerance: a turn whose sine is within ``collinear_tol`` is
        collinear; an edge shorter than ``collinear_tol`` times the longest edge
        is a duplicate.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        A float64 copy of the vertices.

    Raises
    ------
    InputError
        Wrong shape.
    GeometryError
        Non-finite, duplicate, clockwise, zero-area or non-convex vertices.

    Examples
    --------
    >>> validate_cell_vertices([[0, 0], [1, 0], [0, 1]]).shape
    (3, 2)
    >>> validate_cell_vertices([[0, 0], [0, 1], [1, 0]])
    Traceback (most recent call last):
    ...
    potnav.errors.GeometryError: cell vertices are clockwise; expected counter-clockwise
    """
    collinear_tol = as_real(collinear_tol, name="collinear_tol")
    if not 0.0 <= collinear_tol < 1.0:
        raise InputError(f"collinear_tol must be in [0, 1), got {collinear_tol}")
    try:
        v = np.array(vertices, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError("cell vertices must be a numeric array of shape (n, 2)") from exc
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise InputError(f"cell vertices must have shape (n, 2) with n >= 3, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise GeometryError("cell vertices must be finite")
    nxt = np.arange(1, len(v) + 1) % len(v)  # np.roll(., -1) by indexing: same values, less overhead
    prv = np.arange(-1, len(v) - 1) % len(v)
    edges = v[nxt] - v
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    short = np.flatnonzero(lengths <= collinear_tol * lengths.max())
    if len(short):
        k = int(short[0])
        raise GeometryError(f"cell has duplicate consecutive vertices {k} and {(k + 1) % len(v)} "
                            f"at {v[k].tolist()}")
    rel = v - v.mean(axis=0)
    area = 0.5 * float(np.sum(rel[:, 0] * rel[nxt, 1] - rel[:, 1] * rel[nxt, 0]))
    if abs(area) <= collinear_tol * float(lengths.max()) ** 2:
        raise GeometryError("cell has zero area")
    if area < 0:
        raise GeometryError("cell vertices are clockwise; expected counter-clockwise")
    unit = edges / lengths[:, None]
    prev = unit[prv]
    sin_turn = prev[:, 0] * unit[:, 1] - prev[:, 1] * unit[:, 0]
    cos_turn = np.sum(prev * unit, axis=1)
    reflex = np.flatnonzero((sin_turn < -collinear_tol) | ((np.abs(sin_turn) <= collinear_tol) & (cos_turn < 0)))
    if len(reflex):
        k = int(reflex[0])
        raise GeometryError(f"cell is not convex at vertex {k} {v[k].tolist()}")
    winding = float(np.sum(np.arctan2(sin_turn, cos_turn)))
    if abs(winding - 2 * math.pi) > 1e-6:  # radians: a count of turns, scale-free
        raise GeometryError("cell boundary winds more than once (self-overlapping polygon)")
    return v


def _supporting_lines(v: np.ndarray, collinear_tol: float):
    """Group faces into supporting lines; return (normals, offsets, face_line, anchors).

    ``anchors[j]`` is the index of the vertex through which line ``j`` is drawn.
    """
    n = v.shape[0]
    edges = v[np.arange(1, n + 1) % n] - v
    unit = edges / np.hypot(edges[:, 0], edges[:, 1])[:, None]
    prev = unit[np.arange(-1, n - 1) % n]
    # collinear[i]: the turn at vertex i is straight, so face i-1 and face i share a line.
    collinear = np.abs(prev[:, 0] * unit[:, 1] - prev[:, 1] * unit[:, 0]) <= collinear_tol
    start = int(np.flatnonzero(~collinear)[0])
    face_line = np.empty(n, dtype=np.int64)
    groups: list[list[int]] = []
    for k in range(n):
        i = (start + k) % n
        if not collinear[i] or not groups:
            groups.append([])
        groups[-1].append(i)
        face_line[i] = len(groups) - 1
    # number the lines in face order, the line of face 0 first
    shift = int(face_line[0])
    groups = groups[shift:] + groups[:shift]
    face_line = (face_line - shift) % len(groups)
    normals = np.empty((len(groups), 2))
    offsets = np.empty(len(groups))
    anchors = np.array([faces[0] for faces in groups], dtype=np.int64)
    for j, faces in enumerate(groups):
        a, b = v[faces[0]], v[(faces[-1] + 1) % n]
        e = (b - a) / math.hypot(*(b - a))
        normals[j] = (-e[1], e[0])
        offsets[j] = float(normals[j] @ a)
    return normals, offsets, face_line, anchors


def _analytic_center(normals, offsets, x0, *, tol: float, max_iter: int, size: float) -> np.ndarray:
    r"""Damped Newton method for :math:`\min -\sum_i \log d_i(q)`.

    The barrier is self-concordant, so the step :math:`1/(1+\lambda)` (Newton decrement
    :math:`\lambda`) keeps the iterate strictly inside.  Stop when :math:`\lambda \le`
    ``tol`` (:math:`\lambda` is dimensionless: invariant under moving, rotating and scaling
    the cell), or when a full Newton step is shorter than 64 rounding units of ``size``
    (the cell's diameter): the iterate has then converged to the resolution of the
    coordinates, which a thin cell's :math:`\lambda` may never go below ``tol``.  Call it
    in coordinates centred on the cell (``x0`` near 0) so that ``d_i`` has no cancellation.
    """
    q = np.array(x0, dtype=float)
    floor = 64.0 * np.finfo(float).eps * size
    for _ in range(max_iter):
        d = normals @ q - offsets
        if not (d.min() > 0 and d.max() < math.inf):  # every d_i positive and finite (NaN fails too)
            raise NumericalError(f"analytic centre iterate left the cell across supporting line "
                                 f"{int(np.argmin(np.where(np.isfinite(d), d, -np.inf)))}")
        m = normals / d[:, None]
        grad = -m.sum(axis=0)
        hess = m.T @ m
        step = -np.linalg.solve(hess, grad)
        lam = math.sqrt(max(float(-grad @ step), 0.0))
        q = q + (step if lam <= 0.25 else step / (1.0 + lam))
        if lam <= tol or (lam <= 0.25 and math.hypot(*step) <= floor):
            d = normals @ q - offsets
            if np.all(d > 0):
                return q
            raise NumericalError(f"analytic centre iterate left the cell across supporting line "
                                 f"{int(np.argmin(d))}")
    raise NumericalError(f"analytic centre did not converge in {max_iter} Newton steps "
                         f"(Newton decrement {lam:.3g} > tol={tol})")


@dataclass(frozen=True, eq=False)
class MapComponents:
    r"""Component arrays of :math:`\varphi` and its derivatives at a block of points.

    Attributes
    ----------
    phi : tuple of 2 numpy.ndarray, each shape (k,)
        :math:`(\varphi_0, \varphi_1)`.
    jac : tuple of 2 tuples of 2 numpy.ndarray, or None
        ``jac[k][a]`` :math:`= \partial\varphi_k/\partial q_a` (order >= 1).
    hess : tuple of 2 tuples of 3 numpy.ndarray, or None
        ``hess[k] = (h_00, h_01, h_11)``, second derivatives of :math:`\varphi_k` (order >= 2).
    third : tuple of 2 tuples of 4 numpy.ndarray, or None
        ``third[k] = (t_000, t_001, t_011, t_111)``, third derivatives of :math:`\varphi_k`
        (order 3).

    Examples
    --------
    >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> comp = dm.components(np.array([0.5]), np.array([0.5]), order=0)
    >>> [float(p[0]) for p in comp.phi], comp.jac is None
    ([0.0, 0.0], True)
    """

    __repr__ = brief_repr

    phi: tuple
    jac: tuple | None = None
    hess: tuple | None = None
    third: tuple | None = None


@dataclass(frozen=True, eq=False)
class DiskMap:
    r"""The C2 map :math:`\varphi(q) = R(q-q_x)/(\rho_\varepsilon(|q-q_x|) + c\,\beta(q))`.

    Build with :meth:`from_cell`.  All evaluation methods broadcast over ``(..., 2)``.

    Attributes
    ----------
    vertices : numpy.ndarray, shape (n, 2)
        CCW cell vertices (read-only).
    normals : numpy.ndarray, shape (L, 2)
        Unit inward normals of the supporting lines.
    offsets : numpy.ndarray, shape (L,)
        ``d_i(q) = normals[i] @ q - offsets[i]``.
    face_line : numpy.ndarray of int, shape (n,)
        Line index of face ``i`` (``vertices[i] -> vertices[(i+1) % n]``).
    center : numpy.ndarray, shape (2,)
        Analytic centre :math:`q_x`.
    center_distances : numpy.ndarray, shape (L,)
        :math:`d_i(q_x)`.
    log_beta_center : float
        :math:`\log\beta(q_x) = \sum_i \log d_i(q_x)` (see :attr:`beta_center`).
    log_scale : float
        :math:`\log c = (1/L - 1)\log\beta(q_x)` (see :attr:`scale`).
    rotation : numpy.ndarray, shape (2, 2)
        :math:`R`.
    rotation_angle : float
        Angle of :math:`R`.
    epsilon : float
        Blend radius :math:`\varepsilon`.
    outlet : int or None
        Outlet face used for the rotation.

    Examples
    --------
    >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
    >>> dm.center.round(6).tolist(), round(dm.beta_center, 6)
    ([0.5, 0.5], 0.0625)
    >>> float(np.hypot(*dm.phi([0.5, 1.0])))  # a face point lands on the circle
    1.0
    """

    __repr__ = brief_repr

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    face_line: np.ndarray
    center: np.ndarray
    center_distances: np.ndarray
    log_beta_center: float
    log_scale: float
    rotation: np.ndarray
    rotation_angle: float
    epsilon: float
    outlet: int | None = None

    @classmethod
    def from_cell(
        cls,
        vertices,
        *,
        outlet: int | None = None,
        eps_frac: float = 0.5,
        collinear_tol: float = 1e-9,
        center_tol: float = 1e-12,
        center_max_iter: int = 100,
    ) -> DiskMap:
        r"""Build the map of a convex cell.

        Parameters
        ----------
        vertices : array_like, shape (n, 2)
            CCW vertices of a convex cell (collinear consecutive vertices allowed).
        outlet : int or None
            Outlet face index; ``None`` (goal cell) makes the rotation the identity.
        eps_frac : float
            Blend radius as a fraction of :math:`\min_i d_i(q_x)`, in (0, 1).
        collinear_tol : float
            Relative tolerance for collinear turns and duplicate vertices.
        center_tol : float
            Newton-decrement tolerance of the analytic-centre iteration (dimensionless:
            the decrement does not change when the cell is moved or scaled).
        center_max_iter : int
            Newton step budget.

        Returns
        -------
        DiskMap

        Raises
        ------
        InputError, GeometryError
            Invalid vertices or options.
        NumericalError
            The analytic-centre iteration failed.

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [2, 0], [1, 1]])
        >>> dm.face_line.tolist(), dm.normals.shape
        ([0, 0, 1, 2], (3, 2))
        """
        v = validate_cell_vertices(vertices, collinear_tol=collinear_tol)
        n = v.shape[0]
        eps_frac = as_real(eps_frac, name="eps_frac")
        if not 0.0 < eps_frac < 1.0:
            raise InputError(f"eps_frac must be in (0, 1), got {eps_frac}")
        center_tol = as_real(center_tol, name="center_tol", positive=True)
        if outlet is not None:
            if isinstance(outlet, bool) or not isinstance(outlet, (int, np.integer)):
                raise InputError(f"outlet must be a face index or None, got {outlet!r}")
            if not 0 <= outlet < n:
                raise InputError(f"outlet face {outlet} out of range for a cell with {n} faces")
            outlet = int(outlet)
        normals, offsets, face_line, anchors = _supporting_lines(v, collinear_tol)
        # Newton in coordinates centred on the cell: d_i has no cancellation however far
        # from the origin the cell sits (the result does not depend on where the map is).
        origin = v.mean(axis=0)
        local = v - origin
        size = float(np.ptp(local, axis=0).max())
        local_offsets = np.sum(normals * local[anchors], axis=1)
        center_local = _analytic_center(normals, local_offsets, np.zeros(2), tol=center_tol,
                                        max_iter=center_max_iter, size=size)
        center = origin + center_local
        dc = normals @ center_local - local_offsets
        n_lines = len(dc)
        log_beta = float(np.sum(np.log(dc)))
        if outlet is None:
            angle = 0.0
        else:
            mid = 0.5 * (v[outlet] + v[(outlet + 1) % n]) - center
            angle = math.pi - math.atan2(mid[1], mid[0])
        co, si = math.cos(angle), math.sin(angle)
        arrays = {
            "vertices": v,
            "normals": normals,
            "offsets": offsets,
            "face_line": face_line,
            "center": center,
            "center_distances": dc,
            "rotation": np.array([[co, -si], [si, co]]),
        }
        for arr in arrays.values():
            arr.setflags(write=False)
        dm = cls(
            **arrays,
            log_beta_center=log_beta,
            log_scale=(1.0 / n_lines - 1.0) * log_beta,
            rotation_angle=angle,
            epsilon=float(eps_frac * dc.min()),
            outlet=outlet,
        )
        logger.debug("DiskMap: %d faces, %d lines, centre %s", n, n_lines, center)
        return dm

    @property
    def beta_center(self) -> float:
        r""":math:`\beta(q_x)`; ``inf`` or ``0.0`` where it leaves the float range (many faces).

        Examples
        --------
        >>> t = np.linspace(0, 2 * np.pi, 512, endpoint=False)
        >>> dm = DiskMap.from_cell(1000 * np.c_[np.cos(t), np.sin(t)])
        >>> dm.beta_center, round(dm.log_beta_center / math.log(10))
        (inf, 1536)
        """
        return _exp(self.log_beta_center)

    @property
    def scale(self) -> float:
        r""":math:`c = \beta(q_x)^{1/L - 1}`; ``inf`` or ``0.0`` outside the float range."""
        return _exp(self.log_scale)

    # ------------------------------------------------------------------ kernels
    def components(self, x: np.ndarray, y: np.ndarray, *, order: int = 2) -> MapComponents:
        r"""Evaluate :math:`\varphi` and derivatives on component arrays (hot path).

        Parameters
        ----------
        x, y : numpy.ndarray, shape (k,)
            Point coordinates.
        order : {0, 1, 2, 3}
            Highest derivative order.

        Returns
        -------
        MapComponents
        """
        rx = x - self.center[0]
        ry = y - self.center[1]
        (r00, r01), (r10, r11) = self.rotation.tolist()
        sx = r00 * rx + r01 * ry
        sy = r10 * rx + r11 * ry
        # beta~ = g * prod(d_i / d_i(q_x)), g = beta(q_x)^(1/L) = c * beta(q_x).
        m = self.normals / self.center_distances[:, None]
        g = math.exp(float(np.mean(np.log(self.center_distances))))
        f = g * (1.0 + m[0, 0] * rx + m[0, 1] * ry)
        gx, gy = g * m[0, 0], g * m[0, 1]
        hxx = hxy = hyy = 0.0
        txxx = txxy = txyy = tyyy = 0.0
        exponent = None  # binary exponent carried out of the product (module notes)
        for k, (mx, my) in enumerate(m[1:].tolist(), start=1):
            d = 1.0 + mx * rx + my * ry
            if order >= 3:  # (F d)_abc = F_abc d + F_ab m_c + F_ac m_b + F_bc m_a
                txxx = txxx * d + (3.0 * mx) * hxx
                txxy = txxy * d + (2.0 * mx) * hxy + my * hxx
                txyy = txyy * d + mx * hyy + (2.0 * my) * hxy
                tyyy = tyyy * d + (3.0 * my) * hyy
            if order >= 2:
                hxx = hxx * d + (2.0 * mx) * gx
                hxy = hxy * d + my * gx + mx * gy
                hyy = hyy * d + (2.0 * my) * gy
            if order >= 1:
                gx = gx * d + mx * f
                gy = gy * d + my * f
            f = f * d
            if k % _RENORM_EVERY == 0:
                parts = _renormalise([f, gx, gy, hxx, hxy, hyy, txxx, txxy, txyy, tyyy][: _N_PARTS[order]])
                exponent = parts.pop() if exponent is None else exponent + parts.pop()
                f, gx, gy, hxx, hxy, hyy, txxx, txxy, txyy, tyyy = parts + [0.0] * (10 - len(parts))
        if exponent is not None:
            f, gx, gy, hxx, hxy, hyy, txxx, txxy, txyy, tyyy = (
                np.ldexp(part, exponent) if k < _N_PARTS[order] else part
                for k, part in enumerate((f, gx, gy, hxx, hxy, hyy, txxx, txxy, txyy, tyyy))
            )
        u = rx * rx + ry * ry
        rho, a, b = _rho_terms(u, self.epsilon)
        inv_w = 1.0 / (f + rho)
        p0 = sx * inv_w
        p1 = sy * inv_w
        if order == 0:
            return MapComponents(phi=(p0, p1))
        wx = a * rx + gx
        wy = a * ry + gy
        j00 = (r00 - p0 * wx) * inv_w
        j01 = (r01 - p0 * wy) * inv_w
        j10 = (r10 - p1 * wx) * inv_w
        j11 = (r11 - p1 * wy) * inv_w
        jac = ((j00, j01), (j10, j11))
        if order == 1:
            return MapComponents(phi=(p0, p1), jac=jac)
        brx = b * rx
        wxx = a + brx * rx + hxx
        wxy = brx * ry + hxy
        wyy = a + b * ry * ry + hyy
        hess = tuple(
            (
                -(2.0 * jx * wx + pk * wxx) * inv_w,
                -(jy * wx + jx * wy + pk * wxy) * inv_w,
                -(2.0 * jy * wy + pk * wyy) * inv_w,
            )
            for pk, (jx, jy) in ((p0, jac[0]), (p1, jac[1]))
        )
        if order == 2:
            return MapComponents(phi=(p0, p1), jac=jac, hess=hess)
        c3 = _rho_third(u, self.epsilon)
        wxxx = 3.0 * brx + c3 * rx * rx * rx + txxx
        wxxy = b * ry + c3 * rx * rx * ry + txxy
        wxyy = brx + c3 * rx * ry * ry + txyy
        wyyy = 3.0 * b * ry + c3 * ry * ry * ry + tyyy
        third = tuple(
            (
                -(3.0 * (hxx_k * wx + jx * wxx) + pk * wxxx) * inv_w,
                -(hxx_k * wy + 2.0 * (hxy_k * wx + jx * wxy) + jy * wxx + pk * wxxy) * inv_w,
                -(hyy_k * wx + 2.0 * (hxy_k * wy + jy * wxy) + jx * wyy + pk * wxyy) * inv_w,
                -(3.0 * (hyy_k * wy + jy * wyy) + pk * wyyy) * inv_w,
            )
            for pk, (jx, jy), (hxx_k, hxy_k, hyy_k) in ((p0, jac[0], hess[0]), (p1, jac[1], hess[1]))
        )
        return MapComponents(phi=(p0, p1), jac=jac, hess=hess, third=third)

    # ------------------------------------------------------------ public API
    def distances(self, q) -> np.ndarray:
        """Signed distances to the supporting lines, positive inside.

        Parameters
        ----------
        q : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (..., L)

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> dm.distances([0.25, 0.5]).tolist()
        [0.5, 0.75, 0.5, 0.25]
        """
        q = as_points(q)
        return (q - self.center) @ self.normals.T + self.center_distances

    def beta(self, q) -> np.ndarray:
        r"""Boundary function :math:`\beta(q) = \prod_i d_i(q)` (unscaled).

        Parameters
        ----------
        q : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (...,)

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> float(dm.beta([0.5, 0.5]))
        0.0625
        """
        return np.prod(self.distances(q), axis=-1)

    def evaluate(self, q, *, order: int = 2):
        r"""Evaluate :math:`\varphi`, :math:`D\varphi` and :math:`D^2\varphi` in one pass.

        Parameters
        ----------
        q : array_like, shape (..., 2)
        order : {0, 1, 2}
            Highest derivative computed; the others are ``None``.

        Returns
        -------
        phi : numpy.ndarray, shape (..., 2)
        jacobian : numpy.ndarray, shape (..., 2, 2) or None
            ``[..., k, a]`` :math:`= \partial\varphi_k/\partial q_a`.
        hessian : numpy.ndarray, shape (..., 2, 2, 2) or None
            ``[..., k, a, b]`` :math:`= \partial^2\varphi_k/\partial q_a\partial q_b`.

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> p, J, H = dm.evaluate([[0.5, 0.5]])
        >>> p.shape, J.shape, H.shape
        ((1, 2), (1, 2, 2), (1, 2, 2, 2))
        """
        if order not in (0, 1, 2):
            raise InputError(f"order must be 0, 1 or 2, got {order!r}")
        q = as_points(q)

        def kernel(x, y, outs):
            c = self.components(x, y, order=order)
            outs[0][:, 0], outs[0][:, 1] = c.phi
            if order >= 1:
                for k in range(2):
                    outs[1][:, k, 0], outs[1][:, k, 1] = c.jac[k]
            if order == 2:
                for k in range(2):
                    h00, h01, h11 = c.hess[k]
                    outs[2][:, k, 0, 0] = h00
                    outs[2][:, k, 0, 1] = h01
                    outs[2][:, k, 1, 0] = h01
                    outs[2][:, k, 1, 1] = h11

        shapes = [(2,), (2, 2), (2, 2, 2)][: order + 1]
        res = chunked_apply(q, kernel, shapes)
        return tuple(res) + (None,) * (2 - order)

    def third_derivatives(self, q) -> np.ndarray:
        r"""Exact third derivatives ``[..., k, a, b, c]`` :math:`= \partial_{abc}\varphi_k`.

        Symmetric in ``a, b, c``; one-sided on the blend circle :math:`|q - q_x| = \varepsilon`
        (module notes).

        Parameters
        ----------
        q : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2, 2, 2)

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> T = dm.third_derivatives([[0.3, 0.6]])
        >>> T.shape, bool(np.allclose(T, T.transpose(0, 1, 3, 2, 4)))
        ((1, 2, 2, 2, 2), True)
        """
        q = as_points(q)

        def kernel(x, y, outs):
            c = self.components(x, y, order=3)
            for k in range(2):
                fill_symmetric3(outs[0][:, k], *c.third[k])

        return chunked_apply(q, kernel, [(2, 2, 2, 2)])[0]

    def phi(self, q) -> np.ndarray:
        r"""Return the map :math:`\varphi(q)`.

        Parameters
        ----------
        q : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (..., 2)

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> dm.phi([0.5, 0.5]).tolist()
        [0.0, 0.0]
        """
        return self.evaluate(q, order=0)[0]

    def jacobian(self, q) -> np.ndarray:
        r"""Jacobian :math:`D_q\varphi`, row ``k`` the gradient of :math:`\varphi_k`.

        Parameters
        ----------
        q : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2)

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> bool(np.linalg.det(dm.jacobian([0.3, 0.6])) > 0)
        True
        """
        return self.evaluate(q, order=1)[1]

    def hessian(self, q) -> np.ndarray:
        r"""Second derivatives, ``[..., k, a, b]`` :math:`= \partial^2\varphi_k/\partial q_a\partial q_b`.

        Parameters
        ----------
        q : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2, 2)

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]])
        >>> H = dm.hessian([0.3, 0.6])
        >>> bool(np.allclose(H, H.swapaxes(-1, -2)))
        True
        """
        return self.evaluate(q, order=2)[2]

    def angle_of(self, point) -> np.ndarray:
        r"""Polar angle, in the rotated frame, of ``point`` seen from the centre.

        Because :math:`\varphi` keeps rays from :math:`q_x`, this is also the angle of
        :math:`\varphi(` ``point`` :math:`)`.

        Parameters
        ----------
        point : array_like, shape (..., 2)

        Returns
        -------
        numpy.ndarray, shape (...,), values in (-pi, pi]

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> round(float(dm.angle_of([0.5, 1.0])), 9)  # outlet midpoint
        3.141592654
        """
        s = (as_points(point, name="point") - self.center) @ self.rotation.T
        return np.arctan2(s[..., 1], s[..., 0])

    @property
    def exit_angles(self) -> tuple[float, float] | None:
        r"""Exit-vertex angles :math:`(\alpha_0, \alpha_1)`, or ``None`` without outlet.

        :math:`\alpha_0 \in (-\pi, 0)` is the angle of the outlet's end vertex
        ``vertices[(outlet+1) % n]`` and :math:`\alpha_1 \in (0, \pi)` that of its start
        vertex ``vertices[outlet]``; the inlet arc :math:`[\alpha_0, \alpha_1]` passes
        through angle 0.

        Examples
        --------
        >>> dm = DiskMap.from_cell([[0, 0], [1, 0], [1, 1], [0, 1]], outlet=2)
        >>> [round(a / np.pi, 12) for a in dm.exit_angles]
        [-0.75, 0.75]
        """
        if self.outlet is None:
            return None
        n = self.vertices.shape[0]
        a1, a0 = self.angle_of(self.vertices[[self.outlet, (self.outlet + 1) % n]]).tolist()
        return (a0, a1)
