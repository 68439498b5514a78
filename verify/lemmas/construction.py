r"""The construction under test: the paper's (PAPER) and deliberately broken ones (MUTANTS).

Notation as in :mod:`verify.lemmas.claims`, whose docstring holds the table and the notes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from potnav.cell import Cell
from potnav.potential import OutletPotential

__all__ = ['Construction', 'MUTANTS', 'PAPER']


# ----------------------------------------------------------------------------- construction
@dataclass(frozen=True)
class Construction:
    r"""How cells, maps and the control law are built; the paper's by default.

    Parameters
    ----------
    name : str
    kind : {"gradient", "unit", "speed"}
        Field variant; the paper's lemmas are about ``"gradient"``.
    feedforward : bool
        Keep the feed-forward term :math:`D_qX\dot q` of eq. 3 (mutant: drop it).
    alpha_shift : float
        Rotate the exit angles by this many radians (mutant: the outlet arc misses the outlet).
    fold : float
        Compose :math:`\varphi` with the radial map :math:`p \mapsto g(|p|)p`,
        :math:`g(r) = (1+f)r - f` (mutant for ``f > 0``: not injective).
    V_b, eps_frac : float
        Passed to :meth:`potnav.cell.Cell.build`.

    Examples
    --------
    >>> cell = PAPER.cell([[0, 0], [1, 0], [1, 1], [0, 1]], 2)
    >>> PAPER.error_rate(np.zeros(2), np.zeros((2, 2)), np.array([1.0, 0.0]), K=3.0).tolist()
    [-3.0, -0.0]
    """

    name: str = "paper"
    kind: str = "gradient"
    feedforward: bool = True
    alpha_shift: float = 0.0
    fold: float = 0.0
    V_b: float = 1.0
    eps_frac: float = 0.5

    def cell(self, vertices, outlet: int) -> Cell:
        """Return the cell of ``vertices`` ``(n, 2)`` with face ``outlet`` as outlet.

        Parameters
        ----------
        vertices : array_like, shape (n, 2)
            The cell's vertices, counter-clockwise.
        outlet : int
            Index of the outlet face.
        """
        cell = Cell.build(vertices, outlet=int(outlet), V_b=self.V_b, eps_frac=self.eps_frac)
        if self.alpha_shift == 0.0:
            return cell
        a0, a1 = cell.alpha
        d = self.alpha_shift if a1 + self.alpha_shift < math.pi else -self.alpha_shift
        pot = OutletPotential(a0 + d, a1 + d, self.V_b)  # InputError if it leaves (-pi, pi)
        return dataclasses.replace(cell, disk_potential=pot, alpha=(a0 + d, a1 + d))

    def phi(self, cell: Cell, q) -> tuple[np.ndarray, np.ndarray]:
        r""":math:`\varphi(q)` ``(..., 2)`` and :math:`D\varphi` ``(..., 2, 2)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            A cell built by :meth:`cell`.
        q : array_like, shape (..., 2)
            Positions, map units.
        """
        p, J = cell.phi(q), cell.phi_jacobian(q)
        if self.fold == 0.0:
            return p, J
        r = np.linalg.norm(p, axis=-1, keepdims=True)
        g = (1 + self.fold) * r - self.fold
        # D(g p) = g Dp + p (g'(r) p^T / r) Dp
        ur = np.divide(p, r, out=np.zeros_like(p), where=r > 0)
        Jg = g[..., None] * J + (1 + self.fold) * p[..., :, None] * np.einsum("...k,...ka->...a", ur, J)[..., None, :]
        return g * p, Jg

    def field(self, cell: Cell, q) -> np.ndarray:
        """Return the field ``(..., 2)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            A cell built by :meth:`cell`.
        q : array_like, shape (..., 2)
            Positions, map units.
        """
        return cell.field(q, kind=self.kind)

    def field_and_jacobian(self, cell: Cell, q) -> tuple[np.ndarray, np.ndarray]:
        """Return the field ``(..., 2)`` and its Jacobian ``(..., 2, 2)``.

        Parameters
        ----------
        cell : potnav.cell.Cell
            A cell built by :meth:`cell`.
        q : array_like, shape (..., 2)
            Positions, map units.
        """
        return cell.field_and_jacobian(q, kind=self.kind)

    def error_rate(self, X, DX, e, *, K: float) -> np.ndarray:
        r""":math:`\dot e = u - D_qX\,\dot q` for the control law, ``(2,)``.

        Eq. 3 gives :math:`u - D_qX\dot q = K(X - \dot q) = -Ke` exactly; without the
        feed-forward term it is :math:`-Ke - D_qX(X + e)`.

        Parameters
        ----------
        X : numpy.ndarray, shape (2,)
            Field at the position.
        DX : numpy.ndarray, shape (2, 2) or None
            Its Jacobian (unused with feed-forward).
        e : numpy.ndarray, shape (2,)
            Velocity error ``qdot - X``, map units/s.
        K : float, keyword-only
            Gain, 1/s.
        """
        if self.feedforward:
            return -K * e
        return -K * e - DX @ (X + e)


#: The paper's construction.
PAPER = Construction()


#: Deliberately broken constructions; the fuzzer must falsify claims on each.
MUTANTS = {
    "no-feedforward": Construction(name="no-feedforward", feedforward=False),
    "wrong-outlet-angle": Construction(name="wrong-outlet-angle", alpha_shift=0.5),
    "folded-phi": Construction(name="folded-phi", fold=1.5),
}
