"""Validation and shaping of array inputs shared by the potnav modules.

Notation
--------
=========  ===============================================
``q``      points, shape ``(..., 2)``
``k``      points in one block of a component kernel
=========  ===============================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from potnav.errors import InputError

__all__ = ["as_points", "as_finite_points", "as_real", "chunked_apply", "readonly"]

#: Points per block in the vectorised kernels (keeps temporaries in cache).
_CHUNK = 16384


def readonly(a, dtype=None) -> np.ndarray:
    """Return a read-only copy of ``a``.

    Parameters
    ----------
    a : array_like
        The data.
    dtype : data-type, optional
        The copy's dtype (default: inferred from ``a``).

    Returns
    -------
    numpy.ndarray
        The copy, not writeable.

    Examples
    --------
    >>> readonly([1.0, 2.0]).flags.writeable
    False
    """
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def as_finite_points(q, *, name: str = "points") -> np.ndarray:
    """:func:`as_points`, also rejecting NaN and infinite coordinates.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Points.
    name : str, keyword-only, optional
        What the points are, for the error message (default ``"points"``).

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        The points as floats.

    Examples
    --------
    >>> as_finite_points([[0.0, float("nan")]])
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: points must be finite (no NaN or infinity)
    """
    arr = as_points(q, name=name)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite (no NaN or infinity)")
    return arr


def as_points(q, *, name: str = "q") -> np.ndarray:
    """Convert ``q`` to a float array of points with last dimension 2.

    Parameters
    ----------
    q : array_like, shape (..., 2)
        Points.
    name : str
        Name used in the error message.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``q`` as float64 (not copied when already float64).

    Raises
    ------
    InputError
        If ``q`` is not numeric or its last dimension is not 2.

    Examples
    --------
    >>> as_points([1, 2]).dtype
    dtype('float64')
    >>> as_points([[1.0, 2.0, 3.0]])
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: q must have shape (..., 2), got (1, 3)
    """
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array of shape (..., 2)") from exc
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise InputError(f"{name} must have shape (..., 2), got {arr.shape}")
    return arr


def as_real(value, *, name: str, positive: bool = False) -> float:
    """Convert ``value`` to a finite float (positive if asked).

    Parameters
    ----------
    value : object
        A real number.
    name : str
        Name used in the error message.
    positive : bool
        Require ``value > 0``.

    Returns
    -------
    float

    Raises
    ------
    InputError
        If ``value`` is not a finite real number (or not positive).

    Examples
    --------
    >>> as_real("2.5", name="V_b", positive=True)
    2.5
    >>> as_real(0, name="V_b", positive=True)
    Traceback (most recent call last):
    ...
    potnav.errors.InputError: V_b must be positive and finite, got 0
    """
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(out) or (positive and out <= 0):
        raise InputError(f"{name} must be {'positive and ' if positive else ''}finite, got {value!r}")
    return out


def chunked_apply(
    q: np.ndarray,
    kernel: Callable[[np.ndarray, np.ndarray, list[np.ndarray]], None],
    trailing: Sequence[tuple[int, ...]],
    *,
    chunk: int = _CHUNK,
) -> list[np.ndarray]:
    """Run a component kernel over blocks of points and collect its outputs.

    Parameters
    ----------
    q : numpy.ndarray, shape (..., 2)
        Points (already validated, see :func:`as_points`).
    kernel : callable
        ``kernel(x, y, outs)`` with ``x, y`` of shape ``(k,)`` and ``outs`` the list of
        output blocks, of shapes ``(k,) + trailing[j]``, that it must fill.
    trailing : sequence of tuple of int
        Trailing shape of each output.
    chunk : int
        Block size.

    Returns
    -------
    list of numpy.ndarray
        Output ``j`` has shape ``q.shape[:-1] + trailing[j]``.

    Examples
    --------
    >>> def norm2(x, y, outs):
    ...     outs[0][:] = x * x + y * y
    >>> chunked_apply(np.array([[3.0, 4.0], [1.0, 0.0]]), norm2, [()])[0]
    array([25.,  1.])
    """
    lead = q.shape[:-1]
    flat = q.reshape(-1, 2)
    n = flat.shape[0]
    outs = [np.empty((n,) + tuple(shape)) for shape in trailing]
    for start in range(0, n, chunk):
        sl = slice(start, min(start + chunk, n))
        block = flat[sl]
        kernel(block[:, 0], block[:, 1], [out[sl] for out in outs])
    return [out.reshape(lead + tuple(shape)) for out, shape in zip(outs, trailing)]


