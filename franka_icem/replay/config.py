"""ReplayConfig: how a trajectory is played in the FR3 scene and what counts as a failure."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from franka_icem.arguments import check_positive
from franka_icem.contact_rules import MIN_CONTACT_FORCE, MIN_PENETRATION, PUSHING_TASKS, SETTLE_TIME
from franka_icem.errors import ConfigError

__all__ = ["FEEDFORWARD_MODES", "ReplayConfig"]

FEEDFORWARD_MODES: tuple[str, ...] = ("velocity", "none")
"""``velocity``: ``ctrl = q_ref + (kv + damping) / kp * dq_ref`` (no lag on the model's servos);
``none``: ``ctrl = q_ref`` (what a plain position interface does; the servo lags)."""


def _nonnegative(name: str, value: float) -> None:
    if not (np.isfinite(value) and value >= 0.0):
        raise ConfigError(f"ReplayConfig.{name} must be a number >= 0, got {value!r}")


@dataclass(frozen=True)
class ReplayConfig:
    """Settings of :func:`franka_icem.replay.replay_trajectory`.

    Servo command:
        feedforward: one of :data:`FEEDFORWARD_MODES` (default ``"velocity"``).

    Franka Hand model (see docs/replay.md):
        hand_force: [N] force limit of the width servo while the fingers move freely (the hand's
            70 N; with the model's finger damping this allows 0.1 m/s, so ``speed`` is met).
        gripper_ramp: whether the width command moves to the target at the action's ``speed``
            (True, as the hand does) or jumps there (False).

    Timing:
        settle_time: [s] the arm holds its last sample this long after the trajectory (and its
            final gripper action) before the task's success test, so objects come to rest.
        gripper_delay: [s] every hand call starts this late while the arm keeps the file's timing
            (as a streamed libfranka or ROS 2 trajectory would; franky's blocking hand calls make
            the arm wait instead). Its outcome is judged as late. 0 in a plain replay; the
            robustness trials draw it (``RobustnessEnvelope.gripper_delay``).
        tracking_delay: [s] the arm's servos receive each sample this late (rounded to whole
            1 ms samples); the tracking checks still compare with the file's timing. 0 in a
            plain replay.

    Contacts (see :mod:`franka_icem.replay.contacts`):
        allowed_contacts: (robot body, other geom or body) name pairs that are never reported;
            ``fnmatch`` patterns. Default: the base ``fr3_link0`` standing on the table / floor.
        finger_static_contact_unsafe: whether fingers touching the table or shelf are unplanned
            (True: the fingertips 9.5 mm beyond the TCP must stay clear of static geometry).
        pushing_tasks: tasks whose fingers may touch the task's objects at any time (the fingers
            push them); in other tasks fingers may only touch the object of the current grasp.
        grasp_target_radius: [m] an object is the target of a closing gripper action when its
            centre lies within this distance of the TCP as the action starts (the nearest wins).
        min_contact_force: [N] contacts with a smaller normal force and a penetration below
            ``min_penetration`` are ignored (numerical touching). Default 0.05 N and 0.05 mm:
            with 0 and 0 a finger resting against a block at "0.0 mm deep, 0.0 N" for 459 ms
            (shelf1 seed 4) was an unplanned contact.
        min_penetration: [m] see ``min_contact_force``.
        max_contact_events: how many unplanned contact events the report lists in detail.

    Tolerances (a failure when exceeded):
        joint_tracking_tolerance: [rad] largest |q_sim - q_ref| on any joint.
        tcp_tracking_tolerance: [m] largest distance of the simulated TCP from the commanded TCP
            (forward kinematics of ``q_ref``).
        torque_saturation: fraction of ``tau_max`` at which a joint torque (servo plus gravity
            compensation) counts as saturated.
        joint_limit_margin: [rad] a simulated joint closer than this to its range limit fails.

    Tolerances (a warning when exceeded):
        plan_tolerance: [m] largest distance of the simulated TCP from the plan's TCP path during
            the segments that follow the plan.

    Recording:
        record_qpos: keep the full ``qpos`` of every step (needed for video).
    """

    feedforward: Literal["velocity", "none"] = "velocity"
    hand_force: float = 70.0
    gripper_ramp: bool = True
    settle_time: float = SETTLE_TIME
    gripper_delay: float = 0.0
    tracking_delay: float = 0.0
    allowed_contacts: tuple[tuple[str, str], ...] = (("fr3_link0", "table"), ("fr3_link0", "floor"))
    finger_static_contact_unsafe: bool = True
    pushing_tasks: tuple[str, ...] = PUSHING_TASKS
    grasp_target_radius: float = 0.03
    min_contact_force: float = MIN_CONTACT_FORCE
    min_penetration: float = MIN_PENETRATION
    max_contact_events: int = 50
    joint_tracking_tolerance: float = 0.01
    tcp_tracking_tolerance: float = 0.005
    torque_saturation: float = 0.99
    joint_limit_margin: float = 0.0
    plan_tolerance: float = 0.01
    record_qpos: bool = True

    def __post_init__(self) -> None:
        if self.feedforward not in FEEDFORWARD_MODES:
            raise ConfigError(f"ReplayConfig.feedforward must be one of {', '.join(FEEDFORWARD_MODES)}, "
                              f"got {self.feedforward!r}")
        check_positive("ReplayConfig.hand_force", self.hand_force)
        for name in ("settle_time", "gripper_delay", "tracking_delay", "grasp_target_radius",
                     "min_contact_force", "min_penetration", "joint_tracking_tolerance",
                     "tcp_tracking_tolerance", "joint_limit_margin", "plan_tolerance"):
            _nonnegative(name, getattr(self, name))
        if not (np.isfinite(self.torque_saturation) and 0.0 < self.torque_saturation <= 1.0):
            raise ConfigError(f"ReplayConfig.torque_saturation must lie in (0, 1], got "
                              f"{self.torque_saturation!r}")
        if self.max_contact_events < 0:
            raise ConfigError(f"ReplayConfig.max_contact_events must be >= 0, got {self.max_contact_events}")
        for pair in self.allowed_contacts:
            if len(pair) != 2 or not all(isinstance(p, str) and p for p in pair):
                raise ConfigError(
                    f"ReplayConfig.allowed_contacts entries must be pairs of names, got {pair!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy."""
        out = asdict(self)
        out["allowed_contacts"] = [list(p) for p in self.allowed_contacts]
        out["pushing_tasks"] = list(self.pushing_tasks)
        return out
