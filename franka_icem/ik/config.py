"""IKConfig: how the differential IK tracks a CartesianPlan."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from franka_icem.arguments import check_positive
from franka_icem.contact_rules import CLEARANCE
from franka_icem.errors import ConfigError
from franka_icem.gripper import HAND_MAX_FORCE, HAND_MAX_SPEED, HAND_MAX_WIDTH
from franka_icem.limits import FR3_LIMITS, FR3Limits

__all__ = ["IK_BACKENDS", "HandActionConfig", "IKConfig"]

IK_BACKENDS = ("mink", "placo")
"""Available differential-IK backends."""


@dataclass(frozen=True)
class HandActionConfig:
    """How the plan's gripper commands become Franka Hand calls between arm segments.

    A gripper event is a change of the plan's command sign (> 0 opens, <= 0 closes) that then
    holds for at least ``min_hold_steps`` control steps (shorter flickers are ignored).

    Attributes:
        open_width: [m] width of a ``move`` that opens the hand.
        speed: [m/s] finger speed of every action.
        grasp_force: [N] force of a ``grasp``.
        epsilon_inner: [m] how much narrower than the expected width a grasp may end.
        epsilon_outer: [m] how much wider than the expected width a grasp may end.
        settle_time: [s] added to the finger travel time in each action's expected duration.
        min_hold_steps: control steps a new command must hold to count as an event (default 3,
            0.12 s at 25 Hz: the twin's fingers need 2-3 steps to close, so a shorter flicker of
            the planner's gripper command moves nothing in the twin, while on the FR3 it would
            become a whole blocking grasp).
    """

    open_width: float = HAND_MAX_WIDTH
    speed: float = 0.05
    grasp_force: float = 20.0
    epsilon_inner: float = 0.005
    epsilon_outer: float = 0.01
    settle_time: float = 0.3
    min_hold_steps: int = 3

    def __post_init__(self) -> None:
        if not (np.isfinite(self.open_width) and 0.0 < self.open_width <= HAND_MAX_WIDTH):
            raise ConfigError(f"open_width must lie in (0, {HAND_MAX_WIDTH}] m, got {self.open_width!r}")
        if not (np.isfinite(self.speed) and 0.0 < self.speed <= HAND_MAX_SPEED):
            raise ConfigError(f"gripper speed must lie in (0, {HAND_MAX_SPEED}] m/s, got {self.speed!r}")
        if not (np.isfinite(self.grasp_force) and 0.0 < self.grasp_force <= HAND_MAX_FORCE):
            raise ConfigError(
                f"grasp_force must lie in (0, {HAND_MAX_FORCE}] N, got {self.grasp_force!r}"
            )
        for name in ("epsilon_inner", "epsilon_outer", "settle_time"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigError(f"{name} must be >= 0, got {value!r}")
        if self.min_hold_steps < 1:
            raise ConfigError(f"min_hold_steps must be >= 1, got {self.min_hold_steps}")


@dataclass(frozen=True)
class IKConfig:
    """Settings of :func:`franka_icem.ik.plan_to_joint_path`.

    Attributes:
        backend: ``"mink"`` (on the FR3 MJCF) or ``"placo"`` (on the FR3 URDF).
        tolerance_pos: largest TCP position error [m] at any waypoint (default 2 mm).
        tolerance_rot_deg: largest TCP orientation error [deg] at any waypoint (default 1 deg).
        obstacle_tolerance_pos: largest TCP position error [m] accepted at a target the obstacle
            constraint holds back (the arm within ``collision_margin + 2 mm`` of an obstacle):
            clearance wins over tracking there, by at most this much; every such waypoint is
            reported. The validator's plan tolerance (10 mm by default) still bounds it. Set it
            to ``tolerance_pos`` to treat a held-back target as missed.
        yaw: TCP yaw [rad] about the base z axis; the TCP points straight down and its x axis
            makes this angle with the base x axis (0 is the ready pose's orientation).
        densify_step: largest TCP distance [m] between successive IK targets; the plan's
            waypoints are always targets themselves.
        min_densify_step: [m] the smallest target spacing adaptive refinement may reach before a
            joint jump is reported as an error.
        max_joint_step: largest change of any joint [rad] between successive waypoints of the
            joint path; a larger step is refined by halving the Cartesian step.
        interpolation_tolerance: largest TCP error [m] of the joint-space midpoint between two
            successive waypoints (checked by forward kinematics; refined like a joint jump).
        position_cost: frame task position cost [1/m].
        orientation_cost: frame task orientation cost [1/rad].
        posture_cost: posture task cost [1/rad] towards ``posture``; small, so it only resolves
            the redundancy (keeps the elbow near the ready pose) and costs no tracking accuracy.
        posture: (7,) [rad] posture target; None means the model's ``home`` keyframe.
        margin: safety factor of :meth:`FR3Limits.with_margin` for the IK's position limits.
        position_padding: [rad] largest inward shift of the position limits (with ``margin``).
        min_distance_from_limits: [rad] distance mink's / placo's joint-limit constraint keeps
            from the (already padded) position limits; must exceed the FR3's zero-velocity zone
            ``dq_offset^2 / (2 ddq_dec)`` (0.036 rad for joint 1) so the path stays retimable.
        velocity_scale: fraction of the FR3 velocity limits used by the IK velocity limit.
        step_dt: IK integration step [s]: each iteration moves a joint at most
            ``velocity_scale * dq_max * step_dt``.
        max_iterations: iterations per target before the target counts as missed.
        convergence: fraction of the tolerances at which a target counts as reached.
        collision_margin: [m] smallest distance kept between the arm and the obstacles.
        collision_detection_distance: [m] distance at which the collision constraint activates.
        damping: Levenberg-Marquardt damping of the IK least-squares problem.
        solver: QP solver name for mink (qpsolvers).
        gripper: how gripper events become Franka Hand actions.
    """

    backend: Literal["mink", "placo"] = "mink"
    tolerance_pos: float = 2e-3
    tolerance_rot_deg: float = 1.0
    obstacle_tolerance_pos: float = 5e-3
    yaw: float = 0.0
    densify_step: float = 0.005
    min_densify_step: float = 2.5e-4
    max_joint_step: float = 0.1
    interpolation_tolerance: float = 5e-4
    position_cost: float = 1.0
    orientation_cost: float = 1.0
    posture_cost: float = 1e-3
    posture: tuple[float, ...] | None = None
    margin: float = 0.9
    position_padding: float = 0.02
    min_distance_from_limits: float = 0.05
    velocity_scale: float = 1.0
    step_dt: float = 0.01
    max_iterations: int = 50
    convergence: float = 0.25
    collision_margin: float = CLEARANCE
    collision_detection_distance: float = 0.05
    damping: float = 1e-9
    solver: str = "daqp"
    gripper: HandActionConfig = field(default_factory=lambda: HandActionConfig())

    def __post_init__(self) -> None:
        if self.backend not in IK_BACKENDS:
            raise ConfigError(f"IK backend must be one of {', '.join(IK_BACKENDS)}, got {self.backend!r}")
        for name in ("tolerance_pos", "tolerance_rot_deg", "densify_step", "min_densify_step",
                     "max_joint_step", "interpolation_tolerance", "position_cost",
                     "orientation_cost", "min_distance_from_limits", "step_dt",
                     "collision_detection_distance"):
            check_positive(name, getattr(self, name))
        if not (np.isfinite(self.obstacle_tolerance_pos)
                and self.obstacle_tolerance_pos >= self.tolerance_pos):
            raise ConfigError(
                f"obstacle_tolerance_pos must be >= tolerance_pos ({self.tolerance_pos} m), got "
                f"{self.obstacle_tolerance_pos!r}"
            )
        if not (np.isfinite(self.posture_cost) and self.posture_cost >= 0.0):
            raise ConfigError(f"posture_cost must be >= 0, got {self.posture_cost!r}")
        if not np.isfinite(self.yaw):
            raise ConfigError(f"yaw must be a finite angle [rad], got {self.yaw!r}")
        if self.min_densify_step > self.densify_step:
            raise ConfigError(
                f"min_densify_step ({self.min_densify_step}) must not exceed densify_step "
                f"({self.densify_step})"
            )
        if not (np.isfinite(self.velocity_scale) and 0.0 < self.velocity_scale <= 1.0):
            raise ConfigError(f"velocity_scale must lie in (0, 1], got {self.velocity_scale!r}")
        if not (np.isfinite(self.convergence) and 0.0 < self.convergence <= 1.0):
            raise ConfigError(f"convergence must lie in (0, 1], got {self.convergence!r}")
        if self.max_iterations < 1:
            raise ConfigError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if not (np.isfinite(self.collision_margin) and self.collision_margin >= 0.0):
            raise ConfigError(f"collision_margin must be >= 0 [m], got {self.collision_margin!r}")
        if self.posture is not None and len(self.posture) != 7:
            raise ConfigError(f"posture must have 7 joint values, got {len(self.posture)}")
        limits = self.limits()
        zone = FR3_LIMITS.dq_offset**2 / (2.0 * limits.ddq_dec)
        if self.min_distance_from_limits <= float(np.max(zone)):
            raise ConfigError(
                f"min_distance_from_limits must exceed {float(np.max(zone)):.4f} rad, where the "
                f"FR3's position-dependent velocity limit reaches zero; got "
                f"{self.min_distance_from_limits!r}"
            )

    @property
    def tolerance_rot(self) -> float:
        """Orientation tolerance [rad]."""
        return float(np.deg2rad(self.tolerance_rot_deg))

    def limits(self) -> FR3Limits:
        """FR3 limits with this config's margin (the IK's position limits before
        ``min_distance_from_limits``)."""
        if self.margin == 1.0 and self.position_padding == 0.0:
            return FR3_LIMITS
        return FR3_LIMITS.with_margin(self.margin, self.position_padding)

    def joint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_min, q_max) [rad] the IK keeps to: the padded limits less
        ``min_distance_from_limits``."""
        lim = self.limits()
        return lim.q_min + self.min_distance_from_limits, lim.q_max - self.min_distance_from_limits

    def target_rotation(self) -> np.ndarray:
        """(3, 3) TCP orientation in the base frame: z axis straight down, x axis at ``yaw``."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])

    def to_dict(self) -> dict[str, Any]:
        """Plain copy for metadata."""
        out = {name: getattr(self, name) for name in self.__dataclass_fields__}
        out["posture"] = None if self.posture is None else list(self.posture)
        out["gripper"] = {name: getattr(self.gripper, name) for name in self.gripper.__dataclass_fields__}
        return out
