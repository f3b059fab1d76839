"""Time-optimal path following with toppra: the velocity- and acceleration-limited reference.

toppra (reachability analysis on a grid along the path) finds the fastest timing of a geometric
joint path under velocity and acceleration limits. It has no jerk limit and its acceleration
steps between grid intervals, so its output is a *reference* that
:mod:`franka_icem.timing.jerk_filter` turns into the commanded 1 kHz samples.

Two references: :func:`toppra_reference` times the path alone (parameterised by arc length),
as fast as the limits allow; :func:`plan_timed_reference` follows the plan's own timing and slows
down only where a limit requires it. For the latter the path is parameterised by *plan time*
and carries plan time as an eighth coordinate whose velocity bound is 1: toppra then runs the
path no faster than the plan, and at the plan's speed wherever the FR3's limits allow.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from numpy.typing import NDArray

from franka_icem.errors import TimeParameterizationError
from franka_icem.joint_trajectory import SAMPLE_PERIOD
from franka_icem.limits import ARM_JOINT_NAMES, FR3Limits

__all__ = ["ToppraReference", "arc_length", "plan_time_spline", "plan_timed_reference", "toppra_reference"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

_DUPLICATE = 1e-10
"""Waypoints closer than this [rad] to their predecessor are dropped before fitting the spline."""


@dataclass(frozen=True)
class ToppraReference:
    """toppra's timing of a path: a C2 cubic spline q(t) from rest to rest.

    Attributes:
        spline: the time spline (a ``scipy.interpolate.CubicSpline`` with knots ``spline.x``
            [s] and values (7,) [rad]); ``spline(t, nu)`` is the nu-th time derivative. Its
            velocity is zero at both ends, its acceleration is not (toppra starts and stops at
            full acceleration).
        duration: [s] the spline's end time (not a multiple of 1 ms).
        q_end: (7,) [rad] the path's last waypoint, exactly.
        gridpoints: number of toppra gridpoints used.
    """

    spline: Any
    duration: float
    q_end: Array
    gridpoints: int

    def sample(self) -> tuple[Array, Array, Array]:
        """The spline at t = k * 1 ms up to the end, the last row exactly at rest at ``q_end``.

        Returns:
            (q, dq, ddq), each (N, 7), N = ceil(duration / 1 ms) + 1.
        """
        n = int(np.ceil(self.duration / SAMPLE_PERIOD - 1e-9)) + 1
        if self.duration == 0.0:
            zero = np.zeros((1, 7))
            return self.q_end[None, :].copy(), zero, zero.copy()
        t = np.minimum(np.arange(n) * SAMPLE_PERIOD, self.duration)
        q = np.asarray(self.spline(t), dtype=np.float64)
        dq = np.asarray(self.spline(t, 1), dtype=np.float64)
        ddq = np.asarray(self.spline(t, 2), dtype=np.float64)
        q[-1] = self.q_end
        dq[0] = dq[-1] = 0.0
        ddq[-1] = 0.0
        return q, dq, ddq


def arc_length(q: Array) -> Array:
    """(M,) [rad] cumulative joint-space (Euclidean) arc length of the waypoints ``q`` (M, 7)."""
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def _stall_message(q_grid: Array, dq_ds: Array, lower: Array, upper: Array) -> str | None:
    """Describe a grid point where the path must move a joint whose velocity bound is zero."""
    blocked = ((dq_ds > 1e-9) & (upper <= 0.0)) | ((dq_ds < -1e-9) & (lower >= 0.0))
    if not np.any(blocked):
        return None
    i, j = np.argwhere(blocked)[0]
    return (
        f"the path moves {ARM_JOINT_NAMES[j]} towards its position limit at q = {q_grid[i, j]:.4f} rad, "
        "inside the zone where the FR3's position-dependent velocity limit is zero "
        f"(bounds [{lower[i, j]:.3g}, {upper[i, j]:.3g}] rad/s); keep the IK further from the limit"
    )


def toppra_reference(
    q: Array,
    limits: FR3Limits,
    *,
    speed_scale: float,
    accel_scale: float,
    grid_step: float,
    min_gridpoints: int,
    max_gridpoints: int,
) -> ToppraReference:
    """Time-optimal timing of the joint path through ``q`` from rest to rest.

    The path is a cubic spline through the waypoints, parameterised by joint-space arc length.
    Constraints: ``speed_scale`` times the position-dependent velocity limit of ``limits``
    (which includes ``dq_max``), evaluated at every gridpoint, and ``accel_scale * ddq_max``,
    both with toppra's interpolation discretisation; the result is parameterised as a spline
    (``ParametrizeSpline``).

    Args:
        q: (M, 7) [rad] waypoints, M >= 2.
        limits: the limits to scale (the retiming envelope).
        speed_scale: fraction of the velocity limits to plan with.
        accel_scale: fraction of the acceleration limits to plan with.
        grid_step: gridpoint spacing [rad of arc length].
        min_gridpoints: fewest gridpoints.
        max_gridpoints: most gridpoints.

    Returns:
        The reference timing.

    Raises:
        TimeParameterizationError: if toppra finds no feasible timing.
    """
    q = np.asarray(q, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(q, axis=0), axis=1) > _DUPLICATE])
    q = q[keep]
    if q.shape[0] < 2:
        return ToppraReference(spline=None, duration=0.0, q_end=q[0].copy(), gridpoints=0)
    s = arc_length(q)
    length = float(s[-1])
    path = toppra.SplineInterpolator(s, q)
    n_grid = int(np.clip(np.ceil(length / grid_step), min_gridpoints - 1, max_gridpoints - 1)) + 1
    # the spline's second derivative is extreme at its knots: put gridpoints there as well
    grid = np.union1d(np.linspace(0.0, length, n_grid), s)
    grid = grid[np.concatenate([[True], np.diff(grid) > 1e-9 * max(length, 1.0)])]
    grid[-1] = length
    q_grid = np.asarray(path(grid))
    dq_ds = np.asarray(path(grid, 1))
    vlim_grid = _velocity_bounds(q_grid, dq_ds, limits, speed_scale)
    traj = _solve(path, grid, vlim_grid, limits.ddq_max * accel_scale)
    if traj is None:
        raise TimeParameterizationError(
            f"toppra found no feasible timing for a path of {q.shape[0]} waypoints "
            f"({length:.4f} rad long) with speed_scale={speed_scale:g}, accel_scale={accel_scale:g}"
        )
    duration = float(traj.duration)
    logger.debug("toppra: %d waypoints, %.4f rad, %d gridpoints, %.3f s", q.shape[0], length,
                 grid.shape[0], duration)
    return ToppraReference(spline=traj.cspl, duration=duration, q_end=q[-1].copy(),
                           gridpoints=grid.shape[0])


_TIME_AXIS_ACCEL = 1e6
"""[1/s] acceleration bound of the plan-time coordinate: none in practice."""


def plan_time_spline(q: Array, t: Array) -> Any:
    """The path :func:`plan_timed_reference` times: a cubic spline through ``(t[k], q[k])`` with
    plan time itself as an eighth coordinate, at rest at both ends (joint velocity 0, plan time
    advancing at 1). ``t`` [s] starts at 0; evaluated at ``t`` it gives the plan's own timing."""
    ends = np.concatenate([np.zeros(7), [1.0]])
    return toppra.SplineInterpolator(t, np.column_stack([q, t]), bc_type=((1, ends), (1, ends)))


def plan_timed_reference(
    q: Array,
    plan_time: Array,
    limits: FR3Limits,
    *,
    speed_scale: float,
    accel_scale: float,
    plan_speed: float,
    grid_period: float,
    min_gridpoints: int,
    max_gridpoints: int,
) -> ToppraReference:
    """The plan's own timing of the joint path through ``q``, slowed only where a limit binds.

    The path is a cubic spline through ``(plan_time[k], q[k])`` with zero joint velocity at both
    ends, extended by plan time itself as an eighth coordinate. toppra bounds that coordinate's
    velocity by ``plan_speed`` (1: never faster than the plan), the joints' by ``speed_scale``
    times the position-dependent velocity limit and their accelerations by
    ``accel_scale * ddq_max``, from rest to rest. Where no joint limit binds, the result moves
    at ``plan_speed`` times the plan's speed, and its duration is ``plan_time[-1] -
    plan_time[0]`` divided by ``plan_speed`` plus what the limits and the start and stop from
    rest add.

    Args:
        q: (M, 7) [rad] waypoints, M >= 2.
        plan_time: (M,) [s] the plan's time of each waypoint, strictly increasing.
        limits: the limits to scale (the retiming envelope).
        speed_scale: fraction of the velocity limits to plan with.
        accel_scale: fraction of the acceleration limits to plan with.
        plan_speed: largest fraction (0, 1] of the plan's speed.
        grid_period: gridpoint spacing [s of plan time].
        min_gridpoints: fewest gridpoints.
        max_gridpoints: most gridpoints.

    Returns:
        The reference timing (its spline has the seven joints only).

    Raises:
        TimeParameterizationError: on bad plan times, or if toppra finds no feasible timing.
    """
    q = np.asarray(q, dtype=np.float64)
    t = np.asarray(plan_time, dtype=np.float64)
    if t.shape != (q.shape[0],) or q.shape[0] < 2 or not np.all(np.diff(t) > 0.0):
        raise TimeParameterizationError(
            f"plan times must be {q.shape[0]} strictly increasing values, got shape {t.shape}")
    t = t - t[0]
    span = float(t[-1])
    path = plan_time_spline(q, t)
    n_grid = int(np.clip(np.ceil(span / grid_period), min_gridpoints - 1, max_gridpoints - 1)) + 1
    grid = np.union1d(np.linspace(0.0, span, n_grid), t)
    grid = grid[np.concatenate([[True], np.diff(grid) > 1e-9 * max(span, 1.0)])]
    grid[-1] = span
    q_grid = np.asarray(path(grid))[:, :7]
    dq_ds = np.asarray(path(grid, 1))[:, :7]
    joints = _velocity_bounds(q_grid, dq_ds, limits, speed_scale)
    clock = np.broadcast_to(np.array([[-plan_speed, plan_speed]]), (grid.shape[0], 1, 2))
    vlim_grid = np.concatenate([joints, clock], axis=1)  # (G, 8, 2)
    alim = np.concatenate([limits.ddq_max * accel_scale, [_TIME_AXIS_ACCEL]])
    traj = _solve(path, grid, vlim_grid, alim)
    if traj is None:
        raise TimeParameterizationError(
            f"toppra found no feasible timing at the plan's pace for a path of {q.shape[0]} "
            f"waypoints ({span:.3f} s of plan) with speed_scale={speed_scale:g}, "
            f"accel_scale={accel_scale:g}"
        )
    duration = float(traj.duration)
    spline = traj.cspl
    logger.debug("plan-timed toppra: %d waypoints, %.3f s of plan -> %.3f s, %d gridpoints",
                 q.shape[0], span, duration, grid.shape[0])
    return ToppraReference(spline=_JointsOf(spline), duration=duration, q_end=q[-1].copy(),
                           gridpoints=grid.shape[0])


class _JointsOf:
    """The first seven coordinates of an eight-coordinate time spline."""

    def __init__(self, spline: Any) -> None:
        self._spline = spline
        self.x = spline.x

    def __call__(self, t: Any, nu: int = 0) -> Array:
        return np.asarray(self._spline(t, nu))[..., :7]

    def antiderivative(self) -> _JointsOf:
        """The joints of the spline's antiderivative."""
        return _JointsOf(self._spline.antiderivative())


def _velocity_bounds(q_grid: Array, dq_ds: Array, limits: FR3Limits, speed_scale: float) -> Array:
    """(G, 7, 2) [rad/s] scaled position-dependent velocity bounds at the gridpoints."""
    lower, upper = limits.velocity_bounds(q_grid)
    stall = _stall_message(q_grid, dq_ds, lower, upper)
    if stall is not None:
        raise TimeParameterizationError(stall)
    return np.stack([lower * speed_scale, upper * speed_scale], axis=2)


def _solve(path: Any, grid: Array, vlim_grid: Array, alim: Array) -> Any:
    """toppra's rest-to-rest timing of ``path`` under per-gridpoint velocity bounds (G, dof, 2)
    and acceleration bounds (dof,); None where infeasible."""
    n_grid = grid.shape[0]
    by_point = {float(g): vlim_grid[i] for i, g in enumerate(grid)}

    def vlim(x: float) -> Array:  # toppra asks at the gridpoints; anything else: the next one
        found = by_point.get(float(x))
        if found is not None:
            return found
        return vlim_grid[min(int(np.searchsorted(grid, x)), n_grid - 1)]

    constraints = [
        toppra.constraint.JointVelocityConstraintVarying(vlim),
        toppra.constraint.JointAccelerationConstraint(
            alim, discretization_scheme=toppra.constraint.DiscretizationType.Interpolation,
        ),
    ]
    algo = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeSpline")
    return algo.compute_trajectory(0.0, 0.0)
