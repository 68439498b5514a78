r"""A sampled-data loop around a :class:`potnav.controller.Controller`: zero-order hold, bounded noise.

The robot is the double integrator :math:`\ddot q = u` (or the kinematic :math:`\dot q = v_{cmd}`);
every ``dt`` the controller reads a measurement and its command is held until the next sample.
Under the hold the motion is exact (no integration error):

.. math::

    q_{k+1} = q_k + \dot q_k\,dt + \tfrac12 u_k\,dt^2, \qquad \dot q_{k+1} = \dot q_k + u_k\,dt

(kinematic: :math:`q_{k+1} = q_k + v_k\,dt`).  Measurements are the true state plus noise drawn
uniformly in the disks of radius ``noise_q`` (position) and ``noise_v`` (velocity), so the
error is bounded by those radii.

Notation
--------
========  =================================================================
``k``     sample index, ``t_k = k dt``
``M``     robots run at once (one batched controller)
``dt``    sample period (the control rate is ``1/dt``)
========  =================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from potnav.arrays import as_real, readonly
from potnav.errors import InputError

__all__ = ["SampledRun", "run_sampled", "disk_noise"]


@dataclass(frozen=True, eq=False)
class SampledRun:
    """Recorded samples of :func:`run_sampled`.

    Attributes
    ----------
    t : ndarray (k,)
        Sample times.
    q, qdot : ndarray (k, M, 2)
        True states at the samples (``qdot`` is the commanded velocity when kinematic).
    u : ndarray (k, M, 2)
        Commands held from each sample to the next (``nan`` after arrival).
    cell : ndarray (k, M) int
        The controller's cell at each sample.
    reached : ndarray (M,) bool
        Entered the goal ball (checked at the samples).
    arrival : ndarray (M,)
        First sample time in the goal ball (``nan`` if never).
    counts : ndarray (M, n_events) int
        The controller's event totals (:data:`potnav.controller.EVENTS`).
    dt : float
    kinematic : bool
    modes : ndarray (k, M) of str or None
        The controller's mode ids at each sample (with ``record_modes=True``).
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    u: np.ndarray
    cell: np.ndarray
    reached: np.ndarray
    arrival: np.ndarray
    counts: np.ndarray
    dt: float
    kinematic: bool
    modes: np.ndarray | None = None


def disk_noise(rng, shape, radius: float) -> np.ndarray:
    """Points uniform in the disk of ``radius``, ``shape + (2,)``; zeros when ``radius == 0``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random source.
    shape : tuple of int
        The shape of the batch of points.
    radius : float
        The disk's radius (0: no noise).

    Returns
    -------
    numpy.ndarray, shape ``shape + (2,)``
        The offsets.

    Examples
    --------
    >>> e = disk_noise(np.random.default_rng(0), (1000,), 0.1)
    >>> bool(np.hypot(*e.T).max() <= 0.1)
    True
    """
    if radius == 0:
        return np.zeros(tuple(shape) + (2,))
    r = radius * np.sqrt(rng.random(shape))
    a = 2 * np.pi * rng.random(shape)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)


def run_sampled(ctrl, q0, qdot0=None, *, dt: float, t_max: float, noise_q: float = 0.0, noise_v: float = 0.0,
                seed: int = 0, kinematic: bool = False, record_modes: bool = False) -> SampledRun:
    """Run robots from ``q0`` under ``ctrl`` at the rate ``1/dt`` until all arrive or ``t_max``.

    Parameters
    ----------
    ctrl : Controller
        Reset here; its batch is the ``M`` robots.
    q0 : array_like (M, 2)
    qdot0 : array_like (M, 2), optional
        Start velocities (dynamic; default at rest).
    dt, t_max : float, keyword-only
        Sample period and time limit.
    noise_q, noise_v : float, keyword-only
        Radii of the bounded measurement noise.
    seed : int, keyword-only
    kinematic : bool, keyword-only
        Command the velocity :meth:`Controller.velocity` instead of ``step``.
    record_modes : bool, keyword-only
        Keep the mode ids (:attr:`Controller.mode`) of every sample.

    Returns
    -------
    SampledRun
        A robot that enters the goal ball is held there (its command is ``nan`` afterwards).
    """
    dt = as_real(dt, name="dt", positive=True)
    t_max = as_real(t_max, name="t_max", positive=True)
    if noise_q < 0 or noise_v < 0:
        raise InputError("noise radii must be nonnegative")
    q = np.array(q0, dtype=float).reshape(-1, 2)
    v = np.zeros_like(q) if qdot0 is None else np.array(qdot0, dtype=float).reshape(q.shape)
    rng = np.random.default_rng(seed)
    dep = ctrl.deployment
    goal, r_goal = np.asarray(dep.goal), dep.goal_radius
    ctrl.reset()
    M = len(q)
    arrival = np.full(M, np.nan)
    ts, qs, vs, us, cs, ms = [], [], [], [], [], []
    n_steps = int(np.ceil(t_max / dt))
    for k in range(n_steps + 1):
        t = k * dt
        done = np.hypot(*(q - goal).T) <= r_goal
        arrival[done & np.isnan(arrival)] = t
        qm = q + disk_noise(rng, (M,), noise_q)
        if kinematic:
            u = ctrl.velocity(qm)
        else:
            u = ctrl.step(qm, v + disk_noise(rng, (M,), noise_v))
        u = np.where(done[:, None], np.nan, u)
        ts.append(t), qs.append(q.copy()), vs.append(u.copy() if kinematic else v.copy()), us.append(u)
        cs.append(np.asarray(ctrl.cell).reshape(M).copy())
        if record_modes:
            ms.append(np.asarray(ctrl.mode, dtype=object).reshape(M))
        if done.all() or k == n_steps:
            break
        hold = np.where(done[:, None], 0.0, u)
        if kinematic:
            q = q + dt * hold
        else:
            q = q + dt * np.where(done[:, None], 0.0, v) + 0.5 * dt * dt * hold
            v = np.where(done[:, None], 0.0, v + dt * hold)
    return SampledRun(t=readonly(np.array(ts)), q=readonly(np.array(qs)), qdot=readonly(np.array(vs)),
                      u=readonly(np.array(us)), cell=readonly(np.array(cs)), reached=readonly(~np.isnan(arrival)),
                      arrival=readonly(arrival), counts=readonly(ctrl.counts.copy()), dt=dt, kinematic=kinematic,
                      modes=np.array(ms, dtype=object) if record_modes else None)
