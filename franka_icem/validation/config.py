"""ValidationConfig: limits, margins, tolerances and which checks run."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from franka_icem.contact_rules import CLEARANCE
from franka_icem.errors import ConfigError
from franka_icem.limits import FR3_LIMITS, FR3Limits
from franka_icem.validation.robot_model import RobotModelSpec

__all__ = ["CHECK_FAMILIES", "ValidationConfig"]

Array = NDArray[np.float64]

CHECK_FAMILIES: tuple[str, ...] = (
    "kinematics",
    "dynamics",
    "self_collision",
    "obstacles",
    "cartesian",
    "plan",
)
"""Families of checks that :class:`ValidationConfig.checks` can switch on and off."""


@dataclass(frozen=True)
class ValidationConfig:
    """What the validator holds a trajectory to.

    Defaults are conservative: every limit is scaled by ``margin`` = 0.9 and position limits are
    moved 0.02 rad inwards (see :meth:`FR3Limits.with_margin`).

    Attributes:
        limits: raw limits the margins are applied to (default: :data:`FR3_LIMITS`).
        margin: factor in (0, 1] on joint velocity, acceleration, jerk and on the
            position-dependent velocity limit.
        position_padding: inward shift of the position limits [rad].
        torque_margin: factor on torque and torque-rate limits (default: ``margin``).
        cartesian_margin: factor on TCP and elbow limits (default: ``margin``).
        start_q: (7,) [rad] configuration the robot will be in; the first sample must equal it
            within ``start_tolerance``. None skips that check.
        start_tolerance: largest joint deviation [rad] of the first sample from ``start_q``.
        time_tolerance: largest deviation [s] of a time step from 1 ms.
        rest_velocity_tolerance: largest commanded |dq| [rad/s] at a segment's first and last
            sample that still counts as rest.
        rest_acceleration_tolerance: same for commanded |ddq| [rad/s^2].
        continuity_tolerance: largest jump [rad] between the end of one segment and the start
            of the next (and inside gripper holds).
        velocity_consistency_tolerance: largest difference [rad/s] between a commanded velocity
            and the central difference of the positions (a jerk-limited profile sampled at
            1 kHz differs by at most about ``dddq_max * dt^2 / 3`` = 1.7e-3 rad/s).
        acceleration_consistency_tolerance: same for accelerations [rad/s^2]; the second central
            difference of a jerk-limited profile differs from its acceleration by up to
            ``2 * dddq_max * dt / 6`` = 1.67 rad/s^2 where the jerk flips sign between samples,
            hence the default 2.0.
        payload_mass: mass [kg] of a grasped object, added at the TCP while it is held. None:
            the heaviest object in the scene, or ``default_payload_mass`` without a scene.
        default_payload_mass: payload [kg] when neither ``payload_mass`` nor scene objects say.
        self_collision_clearance: smallest allowed distance [m] between link collision
            geometries (pairs disabled in the SRDF are skipped). Every sample is covered (see
            :mod:`franka_icem.validation.collision_checks`).
        obstacle_clearance: smallest allowed distance [m] between the arm and an obstacle.
        finger_object_contact: let the fingers touch the scene's objects (grasping and pushing
            them is the task). The plan does not carry the objects' poses over time, so a pushed
            object's pose here is a guess; finger/object contact is checked physically by
            ``franka-icem replay`` instead (contacts outside a grasp window fail there). The
            hand, the arm and the fingers still keep the clearance to the table and the shelf,
            and the hand and the arm to the objects. False checks the fingers against objects
            outside their grasp window (approach and retreat) too.
        plan_tolerance: largest distance [m] of the TCP path from the plan's TCP path.
        plan_gripper_min_hold: control steps a change of the plan's gripper command must hold to
            count as a hand call (shorter flickers move nothing in the twin).
        checks: the check families to run (subset of :data:`CHECK_FAMILIES`).
        robot: the URDF to validate against (default: our FR3 + Franka Hand,
            :func:`franka_icem.validation.robot_model.default_model_spec`).
        max_violations_per_check: violations reported per (kind, joint); the rest are counted.
    """

    limits: FR3Limits = field(default_factory=lambda: FR3_LIMITS)
    margin: float = 0.9
    position_padding: float = 0.02
    torque_margin: float | None = None
    cartesian_margin: float | None = None
    start_q: Array | None = None
    start_tolerance: float = 1e-3
    time_tolerance: float = 1e-6
    rest_velocity_tolerance: float = 1e-4
    rest_acceleration_tolerance: float = 1e-3
    continuity_tolerance: float = 1e-6
    velocity_consistency_tolerance: float = 0.01
    acceleration_consistency_tolerance: float = 2.0
    payload_mass: float | None = None
    default_payload_mass: float = 0.5
    self_collision_clearance: float = 0.005
    obstacle_clearance: float = CLEARANCE
    finger_object_contact: bool = True
    plan_tolerance: float = 0.01
    plan_gripper_min_hold: int = 3
    checks: tuple[str, ...] = CHECK_FAMILIES
    max_violations_per_check: int = 20
    robot: RobotModelSpec | None = None

    def __post_init__(self) -> None:
        for name in ("margin", "torque_margin", "cartesian_margin"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and 0.0 < value <= 1.0):
                raise ConfigError(f"{name} must lie in (0, 1], got {value!r}")
        if isinstance(self.plan_gripper_min_hold, bool) or not (
                isinstance(self.plan_gripper_min_hold, int) and self.plan_gripper_min_hold >= 1):
            raise ConfigError(f"plan_gripper_min_hold must be an integer >= 1, got "
                              f"{self.plan_gripper_min_hold!r}")
        for name in ("position_padding", "start_tolerance", "time_tolerance",
                     "rest_velocity_tolerance", "rest_acceleration_tolerance",
                     "continuity_tolerance", "velocity_consistency_tolerance",
                     "acceleration_consistency_tolerance", "default_payload_mass",
                     "self_collision_clearance", "obstacle_clearance", "plan_tolerance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigError(f"{name} must be a number >= 0, got {value!r}")
        if self.payload_mass is not None and not (np.isfinite(self.payload_mass) and self.payload_mass >= 0):
            raise ConfigError(f"payload_mass must be >= 0 kg or None, got {self.payload_mass!r}")
        if self.max_violations_per_check < 1:
            raise ConfigError(
                f"max_violations_per_check must be >= 1, got {self.max_violations_per_check!r}"
            )
        unknown = [c for c in self.checks if c not in CHECK_FAMILIES]
        if unknown:
            raise ConfigError(f"unknown check families {unknown}; valid: {', '.join(CHECK_FAMILIES)}")
        if self.start_q is not None:
            q = np.asarray(self.start_q, dtype=np.float64)
            if q.shape != (7,) or not np.all(np.isfinite(q)):
                raise ConfigError(f"start_q must be 7 finite numbers [rad], got {self.start_q!r}")
            q.setflags(write=False)
            object.__setattr__(self, "start_q", q)

    @property
    def joint_limits(self) -> FR3Limits:
        """Joint limits with ``margin`` and ``position_padding`` applied."""
        return self.limits.with_margin(self.margin, self.position_padding)

    @property
    def torque_limits(self) -> tuple[Array, Array]:
        """(tau_max [Nm], dtau_max [Nm/s]) with ``torque_margin`` applied."""
        m = self.margin if self.torque_margin is None else self.torque_margin
        return self.limits.tau_max * m, self.limits.dtau_max * m

    @property
    def cartesian_limits(self) -> tuple[tuple[float, float, float], ...]:
        """(translation, rotation, elbow) (velocity, acceleration, jerk) with the margin applied."""
        m = self.margin if self.cartesian_margin is None else self.cartesian_margin
        c = self.limits.cartesian.scaled(m)
        return c.translation, c.rotation, c.elbow

    def enabled(self, family: str) -> bool:
        """Whether a check family runs."""
        return family in self.checks

    def to_dict(self) -> dict[str, object]:
        """Plain-Python copy for reports and manifests."""
        return {
            "margin": self.margin,
            "position_padding": self.position_padding,
            "torque_margin": self.margin if self.torque_margin is None else self.torque_margin,
            "cartesian_margin": self.margin if self.cartesian_margin is None else self.cartesian_margin,
            "start_q": None if self.start_q is None else self.start_q.tolist(),
            "start_tolerance": self.start_tolerance,
            "time_tolerance": self.time_tolerance,
            "rest_velocity_tolerance": self.rest_velocity_tolerance,
            "rest_acceleration_tolerance": self.rest_acceleration_tolerance,
            "continuity_tolerance": self.continuity_tolerance,
            "velocity_consistency_tolerance": self.velocity_consistency_tolerance,
            "acceleration_consistency_tolerance": self.acceleration_consistency_tolerance,
            "payload_mass": self.payload_mass,
            "default_payload_mass": self.default_payload_mass,
            "self_collision_clearance": self.self_collision_clearance,
            "obstacle_clearance": self.obstacle_clearance,
            "finger_object_contact": self.finger_object_contact,
            "plan_tolerance": self.plan_tolerance,
            "plan_gripper_min_hold": self.plan_gripper_min_hold,
            "checks": list(self.checks),
            "robot_urdf": None if self.robot is None else str(self.robot.urdf),
            "limits_used": self.joint_limits.to_dict(),
        }
