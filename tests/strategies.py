"""Hypothesis strategies that build valid convex cells and points in them directly.

Reusable across the test suite (no ``assume``-heavy filtering):

* :func:`convex_cells` -- random open convex CCW polygons ``(n, 2)``: sorted angles on an
  ellipse (every point of a strictly convex curve is in convex position), an affine map
  (rotation, aspect ratio), a scale spread over orders of magnitude, a translation, and
  optionally extra vertices inserted *on* faces (consecutive collinear vertices, as
  T-junction splits produce);
* :func:`outlet_cells` -- ``(vertices, outlet_face)``;
* :func:`interior_points` -- points strictly inside a given cell;
* :func:`face_points` -- points on the faces of a given cell, away from the vertices;
* :func:`cell_length` -- the cell's length scale (square root of its area).

The cell generator is :func:`verify.lemmas.fuzz.cells` (one generator for the fuzzer and the tests).

and two numerical oracles: :func:`central_diff` (finite differences) and
:func:`assert_close_per_point` (per-point relative comparison).

Every strategy documents what it guarantees; tests rely on those guarantees.
"""

from __future__ import annotations


import numpy as np
from hypothesis import strategies as st

from verify.lemmas.fuzz import cell_length, cells

__all__ = [
    "assert_close_per_point",
    "cell_length",
    "central_diff",
    "convex_cells",
    "face_points",
    "free_masks",
    "interior_points",
    "outlet_cells",
]

_unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


def central_diff(f, q: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central differences of ``f`` at points ``q`` ``(k, 2)``.

    The derivative axis is appended last.  The stencil reaches ``2 h`` from each point and
    the truncation error is ``O(h**4)``: it needs ``f`` to be C5 on the stencil.
    """
    cols = []
    for a in range(2):
        e = np.zeros(2)
        e[a] = h
        near = f(q + e) - f(q - e)
        far = f(q + 2 * e) - f(q - 2 * e)
        cols.append((8 * near - far) / (12 * h))
    return np.stack(cols, axis=-1)


def assert_close_per_point(analytic: np.ndarray, approx: np.ndarray, rtol: float, atol: float = 0.0) -> None:
    """Assert ``|analytic - approx| <= rtol * |analytic| + atol`` point by point (norms over trailing axes).

    ``atol`` should be ``rtol`` times the typical size of the quantity, for points where it vanishes.
    """
    k = analytic.shape[0]
    err = np.linalg.norm((analytic - approx).reshape(k, -1), axis=1)
    ref = np.linalg.norm(analytic.reshape(k, -1), axis=1)
    worst = float(np.max(err / np.maximum(ref, 1e-300)))
    assert np.all(err <= rtol * ref + atol), f"relative error {worst:.3e} > {rtol:.1e}"


def convex_cells(
    *,
    min_vertices: int = 3,
    max_vertices: int = 8,
    min_aspect: float = 0.3,
    scale_exponents: tuple[float, float] = (-2.0, 3.0),
    max_offset: float = 10.0,
    collinear: bool = True,
    max_gap_ratio: float = 3.0,
) -> st.SearchStrategy[np.ndarray]:
    """Random convex CCW polygon, shape ``(n, 2)``, float64: :func:`verify.lemmas.fuzz.cells` with test defaults.

    Parameters
    ----------
    min_vertices, max_vertices : int
        Number of *corner* vertices (before collinear insertions).
    min_aspect : float
        Smallest ratio of the ellipse's axes, in (0, 1].
    scale_exponents : (float, float)
        The size is ``10**k`` with ``k`` drawn in this range.
    max_offset : float
        Translation, in units of the size, per coordinate in ``[-max_offset, max_offset]``.
    collinear : bool
        Whether faces may receive an extra vertex at a fraction in [0.2, 0.8] of the face.
    max_gap_ratio : float
        Largest ratio between two angular gaps of the corners (bounds how thin the cell is).

    Guarantees: strictly convex at the corners, counter-clockwise, positive area, no
    duplicate consecutive vertices; inserted vertices lie on their face up to rounding.
    """
    return cells(min_vertices=min_vertices, max_vertices=max_vertices, min_aspect=min_aspect,
                 scale_exponents=scale_exponents, max_offset=max_offset, max_gap_ratio=max_gap_ratio,
                 splits="collinear" if collinear else "none")


@st.composite
def outlet_cells(draw, **cell_options) -> tuple[np.ndarray, int]:
    """``(vertices, outlet)``: a :func:`convex_cells` polygon and one of its face indices."""
    v = draw(convex_cells(**cell_options))
    return v, draw(st.integers(0, len(v) - 1))


def interior_points(
    vertices: np.ndarray, *, min_size: int = 1, max_size: int = 12, margin: float = 1e-3
) -> st.SearchStrategy[np.ndarray]:
    """Points strictly inside the convex cell ``vertices``, shape ``(k, 2)``.

    A point is drawn uniformly-ish in a fan triangle ``(centroid, v_i, v_{i+1})`` shrunk by
    the factor ``1 - margin`` about the vertex mean ``c``, so it lies strictly inside and at
    least ``margin * |v_j - c|`` away from every vertex ``v_j``; ``margin`` near 0 gives
    points close to the boundary.
    """
    v = np.asarray(vertices, dtype=float)
    c = v.mean(axis=0)
    m = len(v)

    def build(raw):
        out = []
        for i, a, b in raw:
            if a + b > 1.0:
                a, b = 1.0 - a, 1.0 - b
            out.append(c + (1.0 - margin) * (a * (v[i] - c) + b * (v[(i + 1) % m] - c)))
        return np.array(out)

    one = st.tuples(st.integers(0, m - 1), _unit, _unit)
    return st.lists(one, min_size=min_size, max_size=max_size).map(build)


def face_points(
    vertices: np.ndarray, *, min_size: int = 1, max_size: int = 12, vertex_margin: float = 0.05
) -> st.SearchStrategy[tuple[np.ndarray, np.ndarray]]:
    """``(faces, points)``: face indices ``(k,)`` and points ``(k, 2)`` on those faces.

    Face ``i`` is ``vertices[i] -> vertices[(i+1) % n]``; the point sits at a fraction in
    ``[vertex_margin, 1 - vertex_margin]`` of the face (on it up to rounding).
    """
    v = np.asarray(vertices, dtype=float)
    m = len(v)

    def build(raw):
        faces = np.array([i for i, _ in raw], dtype=np.int64)
        fr = np.array([f for _, f in raw])[:, None]
        return faces, v[faces] + fr * (v[(faces + 1) % m] - v[faces])

    one = st.tuples(st.integers(0, m - 1), st.floats(vertex_margin, 1.0 - vertex_margin))
    return st.lists(one, min_size=min_size, max_size=max_size).map(build)


@st.composite
def free_masks(draw, max_side: int = 9) -> np.ndarray:
    """Boolean ``(H, W)`` grids (1 <= H, W <= ``max_side``) with at least one True (free) pixel.

    Mixes random densities with patterns that stress the tracing: checkerboards (every free
    pixel touches others at corners only) and full grids.
    """
    H = draw(st.integers(1, max_side))
    W = draw(st.integers(1, max_side))
    kind = draw(st.sampled_from(["random", "random", "checker", "full"]))
    if kind == "checker":
        F = (np.add.outer(np.arange(H), np.arange(W)) % 2) == draw(st.integers(0, 1))
    elif kind == "full":
        F = np.ones((H, W), bool)
    else:
        bits = draw(st.lists(st.booleans(), min_size=H * W, max_size=H * W))
        F = np.array(bits, bool).reshape(H, W)
    if not F.any():
        F[draw(st.integers(0, H - 1)), draw(st.integers(0, W - 1))] = True
    return F
