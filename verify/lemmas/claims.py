r"""The paper's lemmas and the construction's properties as executable, fuzzable claims.

Every :class:`Claim` has an id, the statement it tests, a Hypothesis strategy of
:class:`Case` inputs and a predicate ``check(case, construction=...)`` returning a frozen
:class:`ClaimResult` (``holds`` and the numbers that show why).  Lemmas 3.1-3.4 are
tested *as the paper states them*; variants (``-K``: "for this gain") sit beside them.
Mutants of the construction (:data:`MUTANTS`) are injected through ``construction=``.

Notation
--------
=================  ===================================================================
symbol             meaning
=================  ===================================================================
``q``              position ``(2,)`` or ``(k, 2)``
``qdot``           velocity; ``e = qdot - X(q)`` the velocity error
``X``, ``DX``      the cell's field and its Jacobian (``kind="gradient"``: paper eq. 1)
``theta``          orientation error :math:`\vartheta = \angle(\dot q, X)` (paper, before eq. 4)
``L``              cell length scale :math:`\sqrt{\text{area}}`
``T``              crossing time ``L / |X(c)|`` at the vertex mean ``c``
``k``, ``K``       dimensionless gain and gain ``K = k / T``
``s``, ``psi``     ``|qdot| = s |X|`` at angle ``psi`` from ``X``
=================  ===================================================================

Simulation.  The closed loop of paper eqs. 2-3 is integrated in the exact coordinates
``(q, e)``: :math:`\dot q = X(q) + e`, :math:`\dot e = u - D_qX\,\dot q`, with the
construction's :meth:`Construction.error_rate` giving :math:`\dot e` (``-K e`` for eq. 3,
since its feed-forward term is exactly :math:`D_qX\dot q`).  This keeps ``theta`` and
``|e|`` accurate down to any size of ``e``.  Classical RK4 with a step limited by the
field's length scale (distance to the nearest vertex), the cell size and ``1/K``; the run stops at the first
step leaving the closed cell (the crossing is placed on the segment by linear
interpolation of the distances) or is *inconclusive* when it times out.

Gains.  "There exists a lower bound on K" cannot be refuted by a finite test; a claim
with that quantifier is reported FALSIFIED for a (cell, state) when it fails for the very
large gain ``k_big`` (stated in the result).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from hypothesis import strategies as st

from verify.lemmas.cases import Case
from verify.lemmas.fuzz import (
    cells,
    exit_position_params,
    gains,
    grazing_velocity_params,
    outlet_cells,
    position_params,
    velocity_params,
)
from verify.lemmas.field_claims import (
    check_alpha_intervals,
    check_boundary_orthogonal,
    check_harmonic,
    check_no_critical_point,
    check_phi_diffeomorphism,
)
from verify.lemmas.predicates import (
    CERTIFIED_STATES,
    check_lemma_3_1,
    check_lemma_3_2,
    check_lemma_3_3,
    check_lemma_3_3_certified,
    check_lemma_3_3_K,
    check_lemma_3_4,
    check_lemma_3_4_K,
)

__all__ = ['case_strategy', 'Claim', 'claim_ids', 'CLAIMS', 'targeted_case_strategy']

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- claims
def case_strategy(pool=None, *, velocity=None, gain=None, extra=None, point=None, cell_options=None):
    """Strategy of :class:`Case`: a cell (random or from ``pool``) and the drawn parts.

    Parameters
    ----------
    pool : list of (ndarray, int), optional
    velocity, gain, extra, point : SearchStrategy, optional
        ``point`` defaults to :func:`verify.lemmas.fuzz.position_params`.
    cell_options : dict, optional
        Passed to :func:`verify.lemmas.fuzz.cells`.

    Examples
    --------
    >>> from hypothesis import find, settings
    >>> c = find(case_strategy(gain=st.just(2.0)), lambda c: True, settings=settings(database=None))
    >>> c.k
    2.0
    """
    polygons = cells(**(cell_options or {}))

    @st.composite
    def build(draw):
        v, o = draw(outlet_cells(pool=pool, polygons=polygons))
        pt = draw(point if point is not None else position_params())
        vel = draw(velocity) if velocity is not None else None
        k = draw(gain) if gain is not None else None
        ex = draw(extra) if extra is not None else ()
        return Case(vertices=tuple(map(tuple, np.asarray(v, float).tolist())), outlet=int(o), point=pt,
                    velocity=vel, k=k, extra=ex)

    return build()


def _interior():
    return position_params().filter(lambda p: p[0] != "face")


def _face():
    return position_params().map(lambda p: ("face",) + p[1:])


def targeted_case_strategy():
    """Interior points, half of them near the exit vertices and their inlet faces (shrinks toward those)."""
    return st.one_of(exit_position_params(), _interior())


def _certified_states():
    state = st.tuples(_interior(), _unit01, _unit01, st.sampled_from([-1.0, 1.0]))
    return st.tuples(*[state] * CERTIFIED_STATES)


@dataclass(frozen=True)
class Claim:
    r"""An executable claim.

    Attributes
    ----------
    id : str
    statement : str
    strategy : callable
        ``strategy(pool) -> SearchStrategy[Case]``; ``pool`` is ``None`` or a list of
        ``(vertices, outlet)`` (``--cell-from``).
    check : callable
        ``check(case, *, construction) -> ClaimResult``.
    original : bool
        A claim of the paper (else a variant or a property of our construction).
    expected_to_fail : bool
        A variant expected to be falsified (e.g. small gains).
    examples : int
        Default example count (``potnav fuzz --examples`` overrides).
    """

    id: str
    statement: str
    strategy: Callable
    check: Callable
    original: bool = True
    expected_to_fail: bool = False
    examples: int = 100


_VEL = velocity_params()
_TARGETED_VEL = st.one_of(_VEL, grazing_velocity_params())
_unit01 = st.floats(0.0, 1.0, allow_nan=False)


def _targeted_starts(pool):
    """Lemmas 3.3/3.4 at ``k_big``: targeted points, velocities with ``qdot^T X > 0``."""
    return case_strategy(pool, point=targeted_case_strategy(), velocity=_TARGETED_VEL)


def _gain_starts(pool):
    """Return the ``-K`` variants: interior points, ``qdot^T X > 0``, drawn gains."""
    return case_strategy(pool, point=_interior(), velocity=_VEL, gain=gains())


CLAIMS: dict[str, Claim] = {c.id: c for c in [
    Claim("lemma-3.1",
          "Lemma 3.1: the integral curves of X = -D_q gamma^T (qdot = X) go from any inlet or interior "
          "point to the exit zone, staying in the cell until they cross it.",
          lambda pool: case_strategy(pool), check_lemma_3_1),
    Claim("lemma-3.2",
          "Lemma 3.2: without constraints the integral curves of X attract the closed loop (2)+(3): "
          "|qdot - X| -> 0, exactly |e0| exp(-K t).",
          lambda pool: case_strategy(pool, point=_interior(), velocity=velocity_params(max_angle=math.pi),
                              gain=gains(exponents=(-1.0, 1.5))),
          check_lemma_3_2, examples=60),
    Claim("lemma-3.3",
          "Lemma 3.3: without acceleration constraints, for qdot^T X > 0 initially, there exists a lower "
          "bound on K such that the orientation error theta monotonically decreases "
          "(tested at K = 200/T: theta(t) non-increasing until exit; half the starts near the exit vertices).",
          _targeted_starts, check_lemma_3_3,
          examples=40),
    Claim("lemma-3.3-K",
          "Variant of Lemma 3.3 for the drawn gain K = k/T, k in [0.01, 100]: theta(t) non-increasing.",
          _gain_starts,
          check_lemma_3_3_K, original=False, expected_to_fail=True, examples=40),
    Claim("lemma-3.4",
          "Lemma 3.4: without acceleration constraints, with sufficiently large K (tested K = 200/T) and "
          "qdot^T X > 0 initially, the closed loop leaves the cell only through the exit zone "
          "(half the starts within 1e-6 L .. 0.1 L of an exit vertex or of its inlet face).",
          _targeted_starts, check_lemma_3_4,
          examples=25),
    Claim("lemma-3.4-K",
          "Variant of Lemma 3.4 for the drawn gain K = k/T, k in [0.01, 100].",
          _gain_starts,
          check_lemma_3_4_K, original=False, expected_to_fail=True, examples=25),
    Claim("lemma-3.3-certified",
          "Corrected Lemma 3.3 (what potnav certifies): on Omega = cell minus delta-discs at the vertices, "
          "theta in [0.2, 1.4], |qdot|/|X| in [0.8, 1.25], every K > K_min(Omega) (verify.gain) gives "
          "eta_u_dot < 0 (finite differences of sin^2 theta along the closed loop; 8 states per cell).",
          lambda pool: case_strategy(pool, point=st.just(("interior", 0, 0.0, 0.0, -1.0)),
                                     extra=_certified_states(),
                                     cell_options={"max_vertices": 6, "min_aspect": 0.3, "splits": "none"}),
          check_lemma_3_3_certified, original=False, examples=12),
    Claim("phi-diffeomorphism",
          "phi is a diffeomorphism onto the disk: |phi| < 1 inside, = 1 on the faces, det D phi > 0, "
          "injective (rays from the centre map monotonically onto rays).",
          lambda pool: case_strategy(pool, point=_interior(), extra=_face()), check_phi_diffeomorphism, original=False),
    Claim("no-critical-point",
          "The pulled-back potential has no critical point inside the cell: X(q) != 0.",
          lambda pool: case_strategy(pool, point=_interior()), check_no_critical_point),
    Claim("boundary-orthogonal",
          "X is orthogonal to the boundary: inward on inlet faces, outward on the outlet face.",
          lambda pool: case_strategy(pool, point=_face()), check_boundary_orthogonal),
    Claim("harmonic",
          "gamma_d solves Laplace's equation on the disk (finite-difference Laplacian ~ 0).",
          lambda pool: case_strategy(pool, extra=st.tuples(st.floats(0.0, 0.999), st.floats(-math.pi, math.pi))),
          check_harmonic),
    Claim("alpha-intervals",
          "Section III-A: alpha0 in (-pi, -pi/2) and alpha1 in (pi/2, pi) (with the outlet-midpoint "
          "rotation of MATH section 2).",
          lambda pool: case_strategy(pool), check_alpha_intervals, examples=400),
]}


def claim_ids() -> tuple[str, ...]:
    """Ids of every claim, in report order.

    Examples
    --------
    >>> "lemma-3.3" in claim_ids()
    True
    """
    return tuple(CLAIMS)


