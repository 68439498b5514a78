r"""Sum-of-squares machinery: monomials, Gram matrices, an independent recheck, and small SOS checks.

A polynomial :math:`f` of degree :math:`2d` in ``n`` variables is SOS iff
:math:`f = z^T Q z` for some :math:`Q \succeq 0`, with :math:`z` the monomials of degree
:math:`\le d` (the Gram basis).  Matching coefficients makes that a set of linear equality
constraints :math:`\mathrm{coef}(f) = A\,\mathrm{vec}(Q)` on the PSD variable ``Q``
(:func:`gram_map`).  The monomial bookkeeping is plain numpy on exponent tuples.

Notation
--------
==========  ===============================================================
symbol      meaning
==========  ===============================================================
``n``       number of variables
``E``       exponent table ``(M, n)`` int, graded (total degree, then lex)
``z``       Gram basis: the monomials of degree ``<= d``, ``(N, n)``
``Q``       Gram matrix ``(N, N)``, symmetric PSD
``A``       Gram map: ``coef = A @ vec(Q)``, ``(M, N*N)``
``p, g_i``  polynomials as coefficient vectors over ``E`` (see :mod:`verify.savable.fit`)
==========  ===============================================================

Certificates
------------
A solver status other than ``"optimal"`` is never a certificate (``"optimal_inaccurate"``
included).  Every SOS result is rechecked without the solver (:func:`recheck_gram`): the
smallest eigenvalue of each Gram matrix (``numpy.linalg.eigvalsh``) must be
``>= -eig_tol`` and the coefficient residual :math:`\|\mathrm{coef}(f) - A\,\mathrm{vec}(Q)\|_\infty`
must be ``<= res_tol``.  This is a numerical certificate within those tolerances, not an
exact-arithmetic proof.

cvxpy can emit warnings from inside the solver interfaces; the solve calls are wrapped in
``warnings.catch_warnings`` (only there), because such warnings concern the interface, not
the answer -- the answer is judged by the status and the recheck.
"""

from __future__ import annotations

import itertools
import logging
import math
import threading
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from potnav.arrays import readonly
from potnav.errors import InputError

__all__ = [
    "SOLVERS",
    "monomials",
    "monomial_index",
    "monomial_values",
    "poly_vector",
    "poly_product",
    "gram_map",
    "recheck_gram",
    "solve_problem",
    "SOSResult",
    "sos_feasible",
]

log = logging.getLogger(__name__)

#: Supported solvers, in the order ``certify`` tries them (``verify.certify.cells.SAVABLE_DEFAULTS``).
#: Measured on certify's own savable-set programs (``potnav bench --suite savable``,
#: :func:`verify.bench.savable_bench.compare_solvers`; maze cells 0, 1 and arena-merged cells 3, 10, 31,
#: degree 4, ``--V-max 1.5 --U-max 40``): Clarabel takes 1.4-1.9 CPU s and certified 4 of 5, each confirmed
#: by the exact recheck (maze cell 0: optimal_inaccurate, not certified); SCS at its default accuracy
#: (1e-4) takes 0.5-11x Clarabel's time for the same objective (to ~1e-3 relative) but its Gram
#: residuals never meet ``res_tol = 1e-6`` (optimal, never certified); at ``eps 1e-7`` it certified
#: 1 of 5 (0.9x) and took up to 28x, at ``eps 1e-9`` it mostly hit its iteration limit (~30x).
#: So Clarabel stays first and SCS is the fallback.
SOLVERS = ("CLARABEL", "SCS")


def monomials(nvars: int, degree: int) -> np.ndarray:
    """Exponents of every monomial of total degree ``<= degree``, graded order, ``(M, nvars)``.

    Parameters
    ----------
    nvars : int
        Number of variables ``n``.
    degree : int
        Largest total degree.

    Examples
    --------
    >>> monomials(2, 2).tolist()
    [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    >>> len(monomials(4, 4)) == math.comb(8, 4)
    True
    """
    if nvars < 1 or degree < 0:
        raise InputError(f"need nvars >= 1 and degree >= 0, got {nvars}, {degree}")
    rows = []
    for k in range(degree + 1):
        for c in itertools.combinations_with_replacement(range(nvars), k):
            e = [0] * nvars
            for i in c:
                e[i] += 1
            rows.append(e)
    # combinations_with_replacement gives x0 first: sort each degree block by descending lex
    E = np.array(rows, dtype=np.int64).reshape(-1, nvars)
    deg = E.sum(axis=1)
    order = np.lexsort(tuple(-E[:, i] for i in range(nvars - 1, -1, -1)) + (deg,))
    out = E[order]
    out.setflags(write=False)
    return out


def monomial_index(E) -> dict:
    """Return the row of every exponent tuple of an exponent table.

    Parameters
    ----------
    E : array_like of int, shape (M, n)
        Exponent table (:func:`monomials`).

    Returns
    -------
    dict
        Exponent tuple -> its row in ``E``.
    """
    return {tuple(int(v) for v in e): i for i, e in enumerate(np.asarray(E))}


def monomial_values(E, x) -> np.ndarray:
    r"""Values of the monomials ``E`` ``(M, n)`` at points ``x`` ``(..., n)``: ``(..., M)``.

    Parameters
    ----------
    E : numpy.ndarray of int, shape (M, n)
        Monomial exponents (:func:`monomials`).
    x : array_like, shape (..., n)
        Points.

    Examples
    --------
    >>> monomial_values(monomials(2, 1), [[2.0, 3.0]]).tolist()
    [[1.0, 2.0, 3.0]]
    """
    E = np.asarray(E)
    x = np.asarray(x, dtype=float)
    if x.shape[-1] != E.shape[1]:
        raise InputError(f"points must have {E.shape[1]} coordinates, got shape {x.shape}")
    dmax = int(E.max()) if E.size else 0
    powers = x[..., None, :] ** np.arange(dmax + 1)[:, None]  # (..., dmax+1, n)
    cols = [powers[..., E[:, i], i] for i in range(E.shape[1])]
    return np.prod(np.stack(cols, axis=-1), axis=-1)


def poly_vector(terms: dict, E) -> np.ndarray:
    """Coefficient vector over ``E`` of a polynomial given as ``{exponent tuple: coefficient}``.

    Parameters
    ----------
    terms : dict
        The polynomial, ``{exponent tuple: coefficient}``.
    E : numpy.ndarray of int, shape (M, n)
        Monomial exponents (:func:`monomials`).

    Raises
    ------
    InputError
        If a term is not in ``E``.

    Examples
    --------
    >>> poly_vector({(0, 0): 1.0, (1, 1): -2.0}, monomials(2, 2)).tolist()
    [1.0, 0.0, 0.0, 0.0, -2.0, 0.0]
    """
    idx = monomial_index(E)
    out = np.zeros(len(idx))
    for e, c in terms.items():
        key = tuple(int(v) for v in e)
        if key not in idx:
            raise InputError(f"monomial {key} is not in the exponent table (degree too high?)")
        out[idx[key]] += float(c)
    return out


def poly_product(a: dict, b: dict) -> dict:
    """Product of two polynomials given as ``{exponent tuple: coefficient}``.

    Parameters
    ----------
    a, b : dict
        The factors, ``{exponent tuple: coefficient}``.

    Examples
    --------
    >>> poly_product({(1,): 1.0, (0,): 1.0}, {(1,): 1.0, (0,): -1.0})
    {(2,): 1.0, (1,): 0.0, (0,): -1.0}
    """
    out: dict = {}
    for ea, ca in a.items():
        for eb, cb in b.items():
            e = tuple(int(x) + int(y) for x, y in zip(ea, eb))
            out[e] = out.get(e, 0.0) + float(ca) * float(cb)
    return out


def gram_map(basis, E) -> sp.csr_matrix:
    r"""Sparse ``A`` ``(M, N*N)`` with :math:`\mathrm{coef}_E(z^T Q z) = A\,\mathrm{vec}(Q)`.

    ``vec`` may be either order because ``Q`` is symmetric and ``A`` treats ``(a, b)`` and
    ``(b, a)`` alike.  Every product :math:`z_a z_b` must be in ``E``.

    Parameters
    ----------
    basis : numpy.ndarray of int, shape (N, n)
        Exponents of the Gram basis ``z``.
    E : numpy.ndarray of int, shape (M, n)
        Monomial exponents (:func:`monomials`).

    Examples
    --------
    >>> z = monomials(1, 1)                      # (1, x)
    >>> A = gram_map(z, monomials(1, 2))         # coefficients of 1, x, x^2
    >>> (A @ np.array([1.0, 2.0, 2.0, 3.0])).tolist()   # Q = [[1, 2], [2, 3]]
    [1.0, 4.0, 3.0]
    """
    basis = np.asarray(basis)
    idx = monomial_index(E)
    N = len(basis)
    prod = basis[:, None, :] + basis[None, :, :]
    rows = np.empty(N * N, dtype=np.int64)
    for k, e in enumerate(prod.reshape(N * N, -1)):
        key = tuple(int(v) for v in e)
        if key not in idx:
            raise InputError(f"product monomial {key} is not in the exponent table")
        rows[k] = idx[key]
    return sp.csr_matrix((np.ones(N * N), (rows, np.arange(N * N))), shape=(len(idx), N * N))


def recheck_gram(Q, target, A) -> tuple[float, float]:
    r"""Solver-independent check of :math:`f = z^T Q z`: ``(min eigenvalue, residual)``.

    Parameters
    ----------
    Q : array_like (N, N)
        Gram matrix (symmetrised before the eigenvalues are taken).
    target : array_like (M,)
        Coefficients of ``f``.
    A : sparse (M, N*N)
        From :func:`gram_map`.

    Returns
    -------
    min_eig : float
        Smallest eigenvalue of :math:`(Q + Q^T)/2` (``-inf`` if ``Q`` is not finite).
    residual : float
        :math:`\|\mathrm{target} - A\,\mathrm{vec}(Q)\|_\infty`.

    Examples
    --------
    >>> A = gram_map(monomials(1, 1), monomials(1, 2))
    >>> recheck_gram(np.eye(2), [1.0, 0.0, 1.0], A)   # 1 + x^2
    (1.0, 0.0)
    """
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or not np.all(np.isfinite(Q)):
        return -math.inf, math.inf
    Qs = 0.5 * (Q + Q.T)
    res = float(np.max(np.abs(np.asarray(target, dtype=float) - A @ Qs.reshape(-1))))
    return float(np.linalg.eigvalsh(Qs)[0]), res


_SOLVE_LOCK = threading.Lock()


def solve_problem(problem, *, solver: str = "CLARABEL", solver_options: dict | None = None) -> tuple[str, float]:
    """Solve a cvxpy problem with Clarabel or SCS; ``(status, seconds)``.

    Solver errors are reported as status ``"solver_error"`` (never raised).  Warnings from
    inside the solve are silenced here only (see the module notes).  ``warnings.catch_warnings``
    changes process-wide state, so solves are serialized by a lock: with several threads (a
    thread-pool executor) one thread's exit would otherwise restore the filters while another
    is still solving, and its warning would escape.

    Parameters
    ----------
    problem : cvxpy.Problem
    solver : {"CLARABEL", "SCS"}, keyword-only
        Case-insensitive.
    solver_options : dict, optional, keyword-only
        Passed to :meth:`cvxpy.Problem.solve` (the solver's own settings).
    """
    import cvxpy as cp

    solver = solver.upper()
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    t0 = time.perf_counter()
    with _SOLVE_LOCK, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            problem.solve(solver=getattr(cp, solver), **(solver_options or {}))
            status = str(problem.status)
        except cp.error.SolverError as exc:
            log.info("solver %s failed: %s", solver, exc)
            status = "solver_error"
    return status, time.perf_counter() - t0


@dataclass(frozen=True)
class SOSResult:
    r"""Outcome of :func:`sos_feasible`.

    Attributes
    ----------
    status : str
        ``"certified"`` (solver optimal and recheck passed), ``"infeasible"`` (the solver
        reports the SOS program infeasible: no Gram matrix exists), ``"uncertified"``
        (optimal, recheck failed), or ``"failed"`` (any other solver status).
    solver, solver_status : str
    min_eig, residual : float
        From :func:`recheck_gram` (``nan`` when there is no solution).
    eig_tol, res_tol : float
    gram : ndarray (N, N) or None
        Read-only Gram matrix.
    seconds : float
    """

    status: str
    solver: str
    solver_status: str
    min_eig: float
    residual: float
    eig_tol: float
    res_tol: float
    gram: np.ndarray | None
    seconds: float

    @property
    def certified(self) -> bool:
        """True only for a rechecked optimal solution."""
        return self.status == "certified"


def _classify(status: str, rechecks_ok: bool) -> str:
    if status == "optimal":
        return "certified" if rechecks_ok else "uncertified"
    if status == "infeasible":
        return "infeasible"
    return "failed"


def sos_feasible(terms: dict, *, nvars: int, solver: str = "CLARABEL", eig_tol: float = 1e-7,
                 res_tol: float = 1e-6) -> SOSResult:
    r"""Decide whether the polynomial ``terms`` (``{exponent: coefficient}``) is a sum of squares.

    Solves the Gram feasibility problem on the full basis of degree ``<= deg/2`` (odd
    degree: infeasible without solving) and rechecks the answer.

    Parameters
    ----------
    terms : dict
        The polynomial, ``{exponent tuple: coefficient}``.
    nvars : int, keyword-only
        Number of variables.
    solver : str, keyword-only
        CVXPY solver name.
    eig_tol : float, keyword-only
        Smallest eigenvalue of the Gram matrix accepted, ``>= -eig_tol``.
    res_tol : float, keyword-only
        Largest coefficient residual accepted.

    Examples
    --------
    >>> sos_feasible({(4, 0): 1.0, (2, 2): 2.0, (0, 4): 1.0}, nvars=2).status  # (x^2+y^2)^2
    'certified'
    >>> motzkin = {(4, 2): 1.0, (2, 4): 1.0, (2, 2): -3.0, (0, 0): 1.0}
    >>> sos_feasible(motzkin, nvars=2).status   # nonnegative, but not SOS
    'infeasible'
    """
    import cvxpy as cp

    deg = max((sum(e) for e, c in terms.items() if c != 0), default=0)
    if deg % 2:
        return SOSResult("infeasible", solver, "odd degree", math.nan, math.nan, eig_tol, res_tol, None, 0.0)
    E = monomials(nvars, deg)
    z = monomials(nvars, deg // 2)
    A = gram_map(z, E)
    f = poly_vector(terms, E)
    Q = cp.Variable((len(z), len(z)), symmetric=True)
    prob = cp.Problem(cp.Minimize(0), [Q >> 0, A @ cp.vec(Q, order="F") == f])
    status, secs = solve_problem(prob, solver=solver)
    if status == "optimal" and Q.value is not None:
        me, res = recheck_gram(Q.value, f, A)
        ok = me >= -eig_tol and res <= res_tol
        return SOSResult(_classify(status, ok), solver, status, me, res, eig_tol, res_tol,
                         readonly(Q.value), secs)
    return SOSResult(_classify(status, False), solver, status, math.nan, math.nan, eig_tol, res_tol,
                     None, secs)
