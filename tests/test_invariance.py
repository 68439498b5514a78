r"""Results do not depend on where the map sits or on its unit of length.

A map moved by ``o`` and scaled by ``s`` (:math:`q' = s q + o`) must give the same
deployment (cells, order, outlets, goal cell) and the same fields up to their units:

* :math:`\varphi` is scale-free: :math:`\rho_\varepsilon` and :math:`\tilde\beta = c\beta`
  are lengths (``c`` has units :math:`L^{1-L}`, :math:`\beta` :math:`L^L`), so
  :math:`\varphi(q') = \varphi(q)` and :math:`D\varphi' = D\varphi / s`;
* the gradient field :math:`X = -D\varphi^T\nabla\gamma_d(\varphi)` scales by
  :math:`s^{-1}` and its Jacobian by :math:`s^{-2}`;
* the unit field is scale-free (its Jacobian scales by :math:`s^{-1}`); in the goal cell
  the shaping :math:`S = D^2/(D^2 + a)` is scale-free too because the default ``goal_a``
  is a fixed fraction of the goal cell's area (:math:`s^2`).

Tolerance.  The moved map's coordinates carry a rounding error of about
:math:`\epsilon(|o| + s\,E)` (``E`` the map's extent, :math:`\epsilon = 2^{-52}`), a
relative error :math:`\delta = \epsilon(1 + (s|q|_{max} + |o|)/(sE))` of the geometry.  Fields are compared
per point with ``rtol = 1e-9 + 1e4 * delta`` at points at least 2 % of the cell's size
from its boundary and from the centre blend circle; statuses must be identical.  The
strategies draw ``s`` in ``[1e-4, 1e6]`` (log-uniform) and ``|o|`` up to ``1e6`` per
coordinate, so :math:`\delta` reaches about ``2e-7`` (a 10-unit maze at ``s = 1e-4``,
``o = 1e6``).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from potnav.deployment import deploy
from potnav.diskmap import DiskMap
from potnav.examples import maze
from potnav.geometry import FreeSpace
from strategies import assert_close_per_point, convex_cells

EPS = np.finfo(float).eps
# POLYGON ((909 625, 907 626, 910 624, 909 625)): aborted with "analytic centre did not
# converge" because of an absolute Newton tolerance; the same triangle at the origin passed.
TRIANGLE = np.array([[909.0, 625.0], [907.0, 626.0], [910.0, 624.0]])


def _rings(fs: FreeSpace):
    g = fs.geometry
    return np.array(g.exterior.coords)[:-1], [np.array(h.coords)[:-1] for h in g.interiors]


MAPS = {
    "triangle": (FreeSpace.from_vertices(TRIANGLE), TRIANGLE.mean(axis=0)),
    "maze": (maze().free_space, np.asarray(maze().goal, dtype=float)),
}


@pytest.fixture(scope="module")
def reference():
    """The deployment of each map where it is given, and sample points of each cell."""
    out = {}
    rng = np.random.default_rng(7)
    for name, (fs, goal) in MAPS.items():
        dep = deploy(fs, goal)
        weights = []
        for cell in dep.cells:
            w = rng.dirichlet(np.ones(len(cell.vertices)), size=100)
            q = w @ cell.vertices
            keep = _away_from_edges(cell, q)
            weights.append(w[keep])
        assert sum(len(w) for w in weights) >= 10, name
        out[name] = (dep, weights)
    return out


def _away_from_edges(cell, q) -> np.ndarray:
    """Points at least 2 % of the cell's size from its faces, its centre blend circle and its goal."""
    size = float(np.ptp(cell.vertices, axis=0).max())
    dm = cell.diskmap
    ok = cell.distances(q).min(axis=-1) > 0.02 * size
    ok &= np.abs(np.hypot(*(q - dm.center).T) - dm.epsilon) > 0.02 * size
    if cell.is_goal:
        ok &= np.hypot(*(q - cell.goal).T) > 0.02 * size
    return ok


placements = st.tuples(
    st.floats(-4.0, 6.0),  # log10 of the scale
    st.floats(-1e6, 1e6, allow_nan=False),
    st.floats(-1e6, 1e6, allow_nan=False),
)


def _moved(name: str, log_scale: float, ox: float, oy: float):
    fs, goal = MAPS[name]
    s, o = 10.0**log_scale, np.array([ox, oy])
    shell, holes = _rings(fs)
    moved = FreeSpace.from_vertices(shell * s + o, holes=[h * s + o for h in holes])
    extent = float(np.ptp(shell, axis=0).max())
    delta = EPS * (1.0 + (float(np.abs(shell).max()) * s + float(np.abs(o).max())) / (s * extent))
    return moved, goal * s + o, s, o, delta, extent


@pytest.mark.parametrize("name", sorted(MAPS))
@settings(max_examples=25)
@given(placement=placements)
def test_deployment_and_fields_do_not_depend_on_placement(reference, name, placement):
    base, weights = reference[name]
    fs, goal, s, o, delta, extent = _moved(name, *placement)
    dep = deploy(fs, goal)
    # statuses: the same cells (as vertex lists, mapped back), order, outlets and goal cell
    assert len(dep.cells) == len(base.cells)
    assert dep.successor == base.successor and dep.outlets == base.outlets
    assert dep.goal_cell == base.goal_cell
    for c, c0 in zip(dep.cells, base.cells):
        assert c.vertices.shape == c0.vertices.shape
        np.testing.assert_allclose((c.vertices - o) / s, c0.vertices, rtol=0, atol=8 * delta * extent)
    # fields, in their units
    rtol = 1e-9 + 1e4 * delta
    for c, c0, w in zip(dep.cells, base.cells, weights):
        if len(w) == 0:
            continue
        q0, q = w @ c0.vertices, w @ c.vertices
        np.testing.assert_allclose(c.phi(q), c0.phi(q0), rtol=0, atol=rtol)
        for kind, power in (("gradient", -1.0), ("unit", 0.0)):
            X0, DX0 = c0.field_and_jacobian(q0, kind=kind)
            X, DX = c.field_and_jacobian(q, kind=kind)
            assert_close_per_point(X * s**-power, X0, rtol, rtol * np.abs(X0).max())
            assert_close_per_point(DX * s ** (1.0 - power), DX0, rtol, rtol * np.abs(DX0).max())


@given(v=convex_cells(collinear=False), log_scale=st.floats(-4.0, 4.0),
       shift=st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)))
def test_disk_map_centre_and_map_move_with_the_cell(v, log_scale, shift):
    """The analytic centre is equivariant and phi invariant, wherever the cell sits.

    Without collinear vertices: rounding the moved coordinates turns a straight angle into
    a slight bend or a slight reflex angle once ``delta`` exceeds ``collinear_tol``.
    """
    s, o = 10.0**log_scale, np.array(shift)
    dm0 = DiskMap.from_cell(v, outlet=0)
    dm = DiskMap.from_cell(v * s + o, outlet=0)
    size = float(np.ptp(v, axis=0).max())
    delta = EPS * (1.0 + (np.abs(v).max() + np.abs(o).max() / s) / size)
    np.testing.assert_allclose((dm.center - o) / s, dm0.center, rtol=0, atol=1e3 * delta * size)
    assert dm.log_scale - dm0.log_scale == pytest.approx((1 - len(dm.center_distances)) * np.log(s),
                                                         abs=1e3 * delta * len(v) + 1e-9 * abs(dm0.log_scale))
    q0 = 0.25 * v[0] + 0.25 * v[1] + 0.5 * dm0.center
    np.testing.assert_allclose(dm.phi(q0 * s + o), dm0.phi(q0), rtol=0, atol=1e5 * delta)


@pytest.mark.parametrize("shift", [0.0, 26.3, -909.0, 1e3, 1e5, 1e6])
def test_the_triangle_builds_wherever_it_sits(shift):
    """Every start vertex and a range of shifts, including the one that failed (26.3)."""
    for k in range(3):
        v = np.roll(TRIANGLE, k, axis=0) + shift  # CCW as given
        dm = DiskMap.from_cell(v, outlet=0)
        assert np.all(dm.distances(dm.center) > 0)
