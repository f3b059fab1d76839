"""Is the twin's workspace reachable by the real FR3 with the TCP pointing down?

:func:`check_workspace` solves differential IK (mink) on our FR3 model from the home pose, along
the straight TCP line, to every point of a grid over the twin's TCP workspace box, with the twin's
fixed hand orientation (TCP pointing down, hand axes as at home), and reports which points the arm
reaches inside its joint limits with a safety distance.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError
from franka_icem.limits import FR3_LIMITS, HOME_Q
from franka_icem.scene.config import TwinConfig

__all__ = ["HAND_DOWN_ROTATION", "WorkspaceConfig", "WorkspaceReport", "check_workspace"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

HAND_DOWN_ROTATION: Array = np.diag([1.0, -1.0, -1.0])
"""TCP orientation of the twin (and of the FR3 at home) in the base frame."""


@dataclass(frozen=True)
class WorkspaceConfig:
    """Settings of the reachability check.

    Attributes:
        grid: number of grid points along x, y, z (corners and faces included).
        limit_margin: least distance [rad] of every joint from its limit.
        position_tolerance: largest TCP position error [m] that counts as reached.
        rotation_tolerance: largest TCP orientation error [rad] that counts as reached.
        path_steps: waypoints on the straight line from the home TCP to each point.
        max_iterations: IK iterations at the point itself.
    """

    grid: tuple[int, int, int] = (5, 5, 4)
    limit_margin: float = 0.05
    position_tolerance: float = 1e-3
    rotation_tolerance: float = 1e-2
    path_steps: int = 20
    max_iterations: int = 200

    def __post_init__(self) -> None:
        if len(self.grid) != 3 or any(n < 2 for n in self.grid):
            raise ConfigError(f"grid needs at least 2 points per axis, got {self.grid!r}")
        if not self.limit_margin >= 0:
            raise ConfigError(f"limit_margin must be >= 0 [rad], got {self.limit_margin!r}")


@dataclass(frozen=True)
class WorkspaceReport:
    """Result of :func:`check_workspace`.

    Attributes:
        points: (N, 3) [m] grid points (TCP targets).
        reached: (N,) whether the arm reached each point within tolerance and limits.
        q: (N, 7) [rad] arm joint positions found.
        position_error: (N,) [m] remaining TCP position error.
        rotation_error: (N,) [rad] remaining TCP orientation error.
    """

    points: Array
    reached: NDArray[np.bool_]
    q: Array
    position_error: Array
    rotation_error: Array

    @property
    def passed(self) -> bool:
        """Every point was reached."""
        return bool(np.all(self.reached))

    @property
    def unreached(self) -> Array:
        """(M, 3) [m] the points that were not reached."""
        return self.points[~self.reached]


def check_workspace(cfg: TwinConfig, check: WorkspaceConfig | None = None) -> WorkspaceReport:
    """Check every grid point of the twin's TCP workspace for FR3 reachability (TCP down).

    Args:
        cfg: the twin description (its ``gripper.bounds_low/high``).
        check: grid, tolerances and joint-limit margin.

    Returns:
        The report; ``report.passed`` is True when every point is reachable.
    """
    import mink

    from franka_icem.robot import load_fr3_model

    wc = check or WorkspaceConfig()
    lo, hi = np.array(cfg.gripper.bounds_low), np.array(cfg.gripper.bounds_high)
    axes = [np.linspace(lo[i], hi[i], wc.grid[i]) for i in range(3)]
    points = np.array(list(itertools.product(*axes)))
    model = load_fr3_model()
    arm_qadr = np.array([model.joint(f"fr3_joint{i}").qposadr[0] for i in range(1, 8)])
    q_home = model.qpos0.copy()
    q_home[arm_qadr] = HOME_Q
    for name in ("fr3_finger_joint1", "fr3_finger_joint2"):  # mid-stroke, away from its limits
        joint = model.joint(name)
        q_home[joint.qposadr[0]] = float(np.mean(joint.range))
    configuration = mink.Configuration(model)
    frame = mink.FrameTask("tcp", "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3)
    posture = mink.PostureTask(model, cost=1e-3)
    posture.set_target(q_home)
    # mink applies one margin to every joint (the fingers' stroke is only 0.04 m), so the QP keeps
    # a small one and the arm's margin is checked on the result
    limits = [mink.ConfigurationLimit(model, min_distance_from_limits=1e-3)]
    q_min = FR3_LIMITS.q_min + wc.limit_margin - 1e-6
    q_max = FR3_LIMITS.q_max - wc.limit_margin + 1e-6
    rotation = mink.SO3.from_matrix(HAND_DOWN_ROTATION)
    n = len(points)
    reached = np.zeros(n, dtype=bool)
    qs = np.zeros((n, 7))
    pos_err = np.zeros(n)
    rot_err = np.zeros(n)
    dt = 0.05
    configuration.update(q_home)
    home_tcp = configuration.get_transform_frame_to_world("tcp", "site").translation()
    for k, p in enumerate(points):
        # follow the straight line from the home TCP to the point (continuation: no jumps to
        # another IK branch), then converge on the point
        configuration.update(q_home)
        waypoints = np.linspace(home_tcp, p, wc.path_steps + 1)[1:]
        for w_index, w in enumerate(waypoints):
            frame.set_target(mink.SE3.from_rotation_and_translation(rotation, w))
            last = w_index == len(waypoints) - 1
            for _ in range(wc.max_iterations if last else 5):
                vel = mink.solve_ik(configuration, [frame, posture], dt, solver="daqp", damping=1e-4,
                                    limits=limits)
                configuration.integrate_inplace(vel, dt)
                err = frame.compute_error(configuration)
                if (last and np.linalg.norm(err[:3]) < 0.2 * wc.position_tolerance
                        and np.linalg.norm(err[3:]) < 0.2 * wc.rotation_tolerance):
                    break
        q = configuration.q[arm_qadr]
        qs[k] = q
        pos_err[k] = float(np.linalg.norm(err[:3]))
        rot_err[k] = float(np.linalg.norm(err[3:]))
        reached[k] = (pos_err[k] <= wc.position_tolerance and rot_err[k] <= wc.rotation_tolerance
                      and bool(np.all(q >= q_min) and np.all(q <= q_max)))
    logger.info("workspace check: %d of %d points reached", int(reached.sum()), n)
    return WorkspaceReport(points=points, reached=reached, q=qs, position_error=pos_err,
                           rotation_error=rot_err)
