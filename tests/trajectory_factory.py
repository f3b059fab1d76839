"""Valid FR3 trajectories for tests, built independently of the generator with ruckig.

Each arm segment is a jerk-limited state-to-state move (rest to rest) between safe
configurations, sampled every 1 ms; the last sample is taken at or after the move's end, where
ruckig returns the target state exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from ruckig import InputParameter, Result, Ruckig, Trajectory

from franka_icem.gripper import GripperAction
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory, TrajectorySegment
from franka_icem.limits import FR3_LIMITS, HOME_Q

Array = NDArray[np.float64]

# Safe configurations well inside the limits; TCP above the table.
SAFE_Q: tuple[Array, ...] = (
    HOME_Q.copy(),
    np.array([0.45, -0.30, 0.15, -2.10, 0.10, 1.85, 0.95]),
    np.array([-0.40, -0.10, -0.20, -2.30, -0.15, 2.20, 0.40]),
    np.array([0.10, -0.55, 0.05, -2.60, 0.05, 2.05, 0.70]),
)


def ruckig_segment(q0: Array, q1: Array, scale: float = 0.5) -> TrajectorySegment:
    """Rest-to-rest move from ``q0`` to ``q1`` under ``scale`` times the FR3 limits."""
    otg = Ruckig(7)
    inp = InputParameter(7)
    inp.current_position = list(q0)
    inp.target_position = list(q1)
    inp.max_velocity = list(scale * FR3_LIMITS.dq_max)
    inp.max_acceleration = list(scale * FR3_LIMITS.ddq_max)
    inp.max_jerk = list(scale * FR3_LIMITS.dddq_max)
    traj = Trajectory(7)
    result = otg.calculate(inp, traj)
    if result != Result.Working:
        raise RuntimeError(f"ruckig failed: {result}")
    n = math.ceil(traj.duration / SAMPLE_PERIOD - 1e-9) + 1
    q = np.empty((n, 7))
    dq = np.empty((n, 7))
    ddq = np.empty((n, 7))
    for k in range(n):
        p, v, a = traj.at_time(min(k * SAMPLE_PERIOD, traj.duration))
        q[k], dq[k], ddq[k] = p, v, a
    q[-1], dq[-1], ddq[-1] = q1, 0.0, 0.0
    return TrajectorySegment(q=q, dq=dq, ddq=ddq)


def pick_place_trajectory(scale: float = 0.5, grasp_duration: float = 0.5) -> JointTrajectory:
    """Three segments between the safe configurations with a grasp and a release between."""
    segs = tuple(ruckig_segment(SAFE_Q[i], SAFE_Q[i + 1], scale) for i in range(3))
    actions = (
        GripperAction(kind="grasp", width=0.04, speed=0.05, force=20.0, duration=grasp_duration),
        GripperAction(kind="move", width=0.08, speed=0.05, duration=grasp_duration),
    )
    return JointTrajectory(segments=segs, gripper_actions=actions, initial_gripper_width=0.08,
                           metadata={"source": "tests/trajectory_factory.py"})
