"""The one-point float path (potnav.pointfield, the Controller's) against the vectorised Cell."""

import numpy as np
import pytest

from potnav import Controller, FreeSpace, deploy
from potnav.cell import FIELD_KINDS, Cell
from potnav.examples import data_path, maze
from potnav.pointfield import PointField
from potnav.speed import CornerSlowdown

RTOL = 1e-12


def _points(cell, rng, n=60):
    """Interior points, points 1e-10 .. 1e-2 from the vertices (inside), and the vertices themselves."""
    v = cell.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    p = rng.uniform(lo, hi, size=(4 * n, 2))
    p = p[cell.contains(p)][:n]
    near = v[rng.integers(len(v), size=4 * n)] + rng.normal(size=(4 * n, 2)) * 10.0 ** rng.uniform(-10, -2, (4 * n, 1))
    near = near[cell.contains(near)][:n]
    return p, np.concatenate([p, near, v])


def _summands(cell, q):
    r"""Size of the terms the gradient field sums, :math:`|D\varphi||\nabla\gamma_d|` and its Jacobian's, ``(m,)`` each."""
    phi, J, Hp = cell.diskmap.evaluate(q)
    with np.errstate(all="ignore"):  # inf at the exit vertices
        _, g, H = cell.disk_potential.evaluate(phi)
    nJ, ng = np.linalg.norm(J, axis=(1, 2)), np.hypot(*g.T)
    return nJ * ng, nJ**2 * np.linalg.norm(H, axis=(1, 2)) + ng * np.linalg.norm(Hp.reshape(-1, 8), axis=1)


def _check_cell(cell, rng):
    r"""Every kind at every point: relative 1e-12, plus the round-off of the gradient field's summands.

    The two paths differ in the last bits (transcendental functions, a few sums; numpy's complex
    products are fused multiply-adds and Python's are not).  That matters only where the
    gradient field cancels (its summands much larger than X: near the vertices of the goal cell,
    which has no exit frame, or where ``D phi`` is nearly singular): there both are wrong by about
    ``1e-15`` of the summands.  The ``unit``/``speed`` fields are then checked beyond what that
    difference of the gradient field propagates to (to first order, :math:`m\,\Delta X/|X|` and
    :math:`m(\Delta DX/|X| + 2|DX||\Delta X|/|X|^2)`), off the vertices (where X = 0 and X/|X| is
    noise in both) and where the propagated error is below 1e-3.
    """
    pf = PointField(cell)
    inner, pts = _points(cell, rng)
    fX, fD = _summands(cell, pts)
    vertex = np.arange(len(pts)) >= len(pts) - len(cell.vertices)
    eX = eD = None
    for kind in FIELD_KINDS:  # "gradient" first
        X, DX = cell.field_and_jacobian(pts, kind=kind)
        got = np.array([pf.field_and_jacobian(float(x), float(y), kind) for x, y in pts])
        nan = ~np.isfinite(X).all(axis=1)
        assert np.array_equal(~np.isfinite(got).all(axis=1), nan)  # the exit vertices, in both
        nX, nD = np.hypot(*X.T), np.linalg.norm(DX, axis=(1, 2))
        dX = np.where(nan, 0.0, np.hypot(*(got[:, :2] - X).T))
        dD = np.where(nan, 0.0, np.linalg.norm(got[:, 2:].reshape(-1, 2, 2) - DX, axis=(1, 2)))
        if kind == "gradient":
            tX, tD, keep = RTOL * nX + 1e-15 * fX, RTOL * nD + 1e-15 * fD, ~nan
            eX, eD, nXg, nDg = dX, dD, nX, nD
        else:
            with np.errstate(all="ignore"):
                rel = eX / nXg
                m = nX  # |m X/|X|| = m
                tX = RTOL * nX + 2.0 * m * rel
                tD = RTOL * nD + 2.0 * m * (eD / nXg + 2.0 * nDg * eX / nXg**2)
            keep = ~nan & ~vertex & (rel < 1e-3)
        assert np.all((dX <= tX)[keep]) and np.all((dD <= tD)[keep]), kind
        assert keep[: len(inner)].all() and keep.sum() > len(inner)
    return pf


@pytest.mark.parametrize("name", ["maze", "arena"])
def test_point_field_agrees_with_the_cell(name):
    rng = np.random.default_rng(7)
    if name == "maze":
        ex = maze()
        dep = deploy(ex.free_space, ex.goal)
    else:
        dep = deploy(FreeSpace.from_mesh(data_path("arena.mesh")), (24.5, 24.5))
    cells = list(range(len(dep.cells)))[:: max(1, len(dep.cells) // 12)] + [dep.goal_cell]
    for ci in cells:
        _check_cell(dep.cells[ci], rng)


def test_point_field_many_faces_speed_profile_and_far_points():
    """A 40-gon (the boundary product renormalised, as in DiskMap), a corner slow-down, points outside."""
    rng = np.random.default_rng(3)
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    v = 1000.0 * np.c_[np.cos(t), np.sin(t)] + [3e4, -2e4]
    for kw in (dict(outlet=5), dict(goal=v.mean(axis=0) + [100.0, -50.0])):
        cell = Cell.build(v, **kw)
        cell = cell.with_speed_profile(CornerSlowdown(v_max=2.0, radius=50.0, vertices=v[::7]))
        pf = _check_cell(cell, rng)
        assert len(pf._m) == 40
        with np.errstate(all="ignore"):  # far outside: the float path gives the cell's own numbers
            X, DX = cell.field_and_jacobian([[1e200, 3.0]], kind="unit")
        got = pf.field_and_jacobian(1e200, 3.0, "unit")
        assert np.array_equal(np.isfinite(got), np.isfinite(np.r_[X[0], DX[0].ravel()]))


def test_one_robot_path_gives_the_batch_commands():
    """One robot (the float path) and the same robot twice (the array path): the same commands, cells, modes."""
    ex = maze()
    dep = deploy(ex.free_space, ex.goal)
    seen = []
    for lim in (dict(K=5.0, U_max=20.0, V_max=1.5), dict(K=5.0, U_max=3.0, V_max=1.0, kind="speed"), dict(K=5.0)):
        one, two = Controller(dep, **lim), Controller(dep, **lim)
        q, v = np.array(ex.starts[1], dtype=float), np.array([0.0, -2.0])
        events = set()
        for _ in range(500):
            u, u2 = one.step(q, v), two.step(np.stack([q, q]), np.stack([v, v]))
            assert np.allclose(u, u2[0], rtol=1e-12, atol=1e-12)
            assert (one.cell, one.rank, one.event) == (two.cell[0], two.rank[0], two.event[0])
            events.add((one.event, one.rank))
            q, v = q + 0.01 * v + 0.5e-4 * u, v + 0.01 * u
        assert np.array_equal(one.counts, two.counts[:1]) and {"start", "handoff"} <= {e for e, _ in events}
        assert np.allclose(one.velocity(q), two.velocity(np.stack([q, q]))[0], rtol=1e-12, atol=1e-15)
        seen.append(events)
    assert {("left_domain", 0), ("switch_up", 1), ("outside", 0)} <= seen[1]  # save and intermediate run too
