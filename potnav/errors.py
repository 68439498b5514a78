"""Exceptions raised by potnav.

Every error the toolkit raises on purpose derives from :class:`PotnavError`;
each specific subclass also derives from the builtin that fits it, so that
``except ValueError`` in user code keeps working.

A *failed verification* is never an exception: checks return results.
"""

from __future__ import annotations

__all__ = [
    "PotnavError",
    "InputError",
    "FormatError",
    "GeometryError",
    "OutsideFreeSpaceError",
    "DecompositionError",
    "DeploymentError",
    "UnreachableError",
    "NumericalError",
]


class PotnavError(Exception):
    """Root of every error raised on purpose by potnav, verify and reports."""


class InputError(PotnavError, ValueError):
    """User input is invalid (values, shapes, ranges)."""


class FormatError(InputError):
    """A file or text could not be parsed in the announced format."""


class GeometryError(InputError):
    """A polygon or cell is invalid: self-intersecting, zero area, non-finite, ..."""


class OutsideFreeSpaceError(GeometryError):
    """A point (goal, start) lies outside the free space or inside a hole."""


class DecompositionError(PotnavError, RuntimeError):
    """A convex decomposition could not be built or is not exact."""


class DeploymentError(PotnavError, RuntimeError):
    """A deployment (cells, order, outlets) could not be built."""


class UnreachableError(DeploymentError):
    """A cell or start is not connected to the goal cell."""


class NumericalError(PotnavError, ArithmeticError):
    """A numerical procedure failed to converge or produced non-finite values."""
