r"""Small exact helpers on polygon vertex arrays (shared by deployment, simulation and checks).

Notation
--------
=========  ======================================================
``v``      vertices ``(n, 2)``, counter-clockwise
face f     the segment ``v[f] -> v[(f + 1) % n]``
``n_f``    inward unit normal of face f; ``o_f = n_f . v[f]``
=========  ======================================================
"""

from __future__ import annotations

import numpy as np

__all__ = ["polygon_area", "face_frame", "shortest_face"]


def polygon_area(vertices) -> float:
    """Area of a simple polygon ``(n, 2)`` (shoelace, about the vertex mean).

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        The polygon's vertices, in order, without the closing vertex.

    Examples
    --------
    >>> polygon_area([[0, 0], [2, 0], [2, 1], [0, 1]])
    2.0
    """
    v = np.asarray(vertices, dtype=float)
    r = v - v.mean(axis=0)
    return 0.5 * abs(float(np.sum(r[:, 0] * np.roll(r[:, 1], -1) - r[:, 1] * np.roll(r[:, 0], -1))))


def face_frame(vertices) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Per face of a CCW polygon: inward unit normal, offset, edge vector and length.

    The signed distance of ``q`` to face ``f``'s line is :math:`n_f\cdot q - o_f`
    (positive inside).

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        The polygon's vertices, counter-clockwise, without the closing vertex.

    Returns
    -------
    normals : ndarray (n, 2)
    offsets : ndarray (n,)
    edges : ndarray (n, 2)
    lengths : ndarray (n,)

    Examples
    --------
    >>> n, o, e, L = face_frame([[0, 0], [1, 0], [1, 1], [0, 1]])
    >>> n[0].tolist(), o.tolist()
    ([-0.0, 1.0], [0.0, -1.0, -1.0, 0.0])
    """
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    L = np.hypot(e[:, 0], e[:, 1])
    n = np.stack([-e[:, 1], e[:, 0]], axis=-1) / L[:, None]
    return n, np.einsum("fk,fk->f", n, v), e, L


def shortest_face(vertices) -> float:
    """Length of the shortest face of a polygon ``(n, 2)``.

    Parameters
    ----------
    vertices : array_like, shape (n, 2)
        The polygon's vertices, in order, without the closing vertex.

    Examples
    --------
    >>> shortest_face([[0, 0], [2, 0], [2, 1], [0, 1]])
    1.0
    """
    return float(np.min(face_frame(vertices)[3]))
