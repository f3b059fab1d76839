"""State-to-state joint moves with ruckig (jerk-limited, straight in joint space)."""

from __future__ import annotations

import numpy as np
import ruckig
from numpy.typing import NDArray

from franka_icem.errors import TimeParameterizationError
from franka_icem.joint_trajectory import SAMPLE_PERIOD

__all__ = ["ruckig_move"]

Array = NDArray[np.float64]


def ruckig_move(
    q_start: Array,
    q_goal: Array,
    *,
    max_velocity: Array,
    max_acceleration: Array,
    max_jerk: Array,
) -> tuple[Array, Array, Array]:
    """Time-optimal jerk-limited move from rest at ``q_start`` to rest at ``q_goal``.

    Ruckig's phase synchronisation scales every joint's profile from one shape, so the motion
    runs along the straight joint-space line; its duration is a whole number of 1 ms samples.

    Args:
        q_start: (7,) [rad] start configuration.
        q_goal: (7,) [rad] goal configuration.
        max_velocity: (7,) [rad/s] velocity limit.
        max_acceleration: (7,) [rad/s^2] acceleration limit.
        max_jerk: (7,) [rad/s^3] jerk limit.

    Returns:
        (q, dq, ddq), each (N, 7), sampled every 1 ms from ``q_start`` to exactly ``q_goal``.

    Raises:
        TimeParameterizationError: if ruckig rejects the input or fails.
    """
    q_start = np.asarray(q_start, dtype=np.float64)
    q_goal = np.asarray(q_goal, dtype=np.float64)
    if np.max(np.abs(q_goal - q_start)) < 1e-12:
        zero = np.zeros((1, 7))
        return q_start[None, :].copy(), zero, zero.copy()
    otg = ruckig.Ruckig(7, SAMPLE_PERIOD)
    inp = ruckig.InputParameter(7)
    inp.current_position = q_start.tolist()
    inp.current_velocity = [0.0] * 7
    inp.current_acceleration = [0.0] * 7
    inp.target_position = q_goal.tolist()
    inp.target_velocity = [0.0] * 7
    inp.target_acceleration = [0.0] * 7
    inp.max_velocity = np.asarray(max_velocity, dtype=np.float64).tolist()
    inp.max_acceleration = np.asarray(max_acceleration, dtype=np.float64).tolist()
    inp.max_jerk = np.asarray(max_jerk, dtype=np.float64).tolist()
    inp.synchronization = ruckig.Synchronization.Phase
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    traj = ruckig.Trajectory(7)
    try:
        result = otg.calculate(inp, traj)
    except ruckig.RuckigError as exc:
        raise TimeParameterizationError(f"ruckig rejected the move: {exc}") from exc
    if result != ruckig.Result.Working:
        raise TimeParameterizationError(f"ruckig failed to plan the move: {result}")
    n = round(traj.duration / SAMPLE_PERIOD) + 1
    q = np.empty((n, 7))
    dq = np.empty((n, 7))
    ddq = np.empty((n, 7))
    for k in range(n):
        p, v, a = traj.at_time(min(k * SAMPLE_PERIOD, traj.duration))
        q[k], dq[k], ddq[k] = p, v, a
    q[-1] = q_goal
    q[0] = q_start
    dq[0] = dq[-1] = 0.0
    ddq[0] = ddq[-1] = 0.0
    return q, dq, ddq
