"""Settings of ``franka-icem execute``: how a validated trajectory is run on an FR3."""

from __future__ import annotations

import ipaddress
import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from franka_icem.errors import ConfigError

__all__ = ["DEFAULT_STIFFNESS", "MOTION_TYPES", "ExecuteConfig", "MotionType", "is_loopback"]

MotionType = Literal["stream", "waypoints"]
MOTION_TYPES: tuple[str, ...] = get_args(MotionType)

DEFAULT_STIFFNESS: tuple[float, ...] = (1500.0, 1500.0, 1500.0, 1500.0, 600.0, 400.0, 150.0)
"""Joint stiffness [Nm/rad] of the streamed joint impedance controller (damping critical). With the
inertia feed-forward it tracks our exports within about 3 mrad on franky-sim (docs/execution.md);
it is a fraction of the FR3's internal joint impedance range (up to 14250 Nm/rad)."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` is an IPv4/IPv6 loopback address literal (127.x.y.z, ::1)."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


@dataclass(frozen=True)
class ExecuteConfig:
    """How ``execute`` runs a trajectory.

    Attributes:
        host: FCI address of the robot (the Franka Hand is reached at the same address).
        speed_factor: time scaling in (0, 1]: the file is played ``1 / speed_factor`` times slower
            (positions unchanged, velocities times ``f``, accelerations times ``f^2``).
        dry_run: connect and run every check, move nothing.
        assume_yes: move to the trajectory's start without asking when the robot is elsewhere.
        force: run a file whose manifest is missing, not ``validated`` or does not match; warned
            about and recorded in the log and the report.
        motion: ``"stream"``: every 1 kHz sample as the reference of a joint impedance
            controller (franky ``JointImpedanceTrackingMotion``, torque interface);
            ``"waypoints"``: a franky ``JointWaypointMotion`` (Ruckig, joint position interface)
            through every ``waypoint_step``-th sample with its velocity.
        waypoint_step: [ms] spacing of the waypoints in ``"waypoints"`` mode.
        stiffness: (7,) [Nm/rad] joint stiffness of ``"stream"`` (damping is critical).
        start_tolerance: [rad] largest joint difference to the trajectory's start accepted without
            moving there first.
        approach_speed: relative dynamics factor in (0, 1] of the joint motion to the start.
        settle_tolerance: [rad] a segment has ended when every joint is this close to its last
            sample (and the arm is at rest) ...
        settle_velocity: [rad/s] ... with every joint slower than this ...
        settle_timeout: [s] ... or this long after the last sample was commanded.
        hand_timeout: [s] extra time a hand call may take beyond its expected duration.
    """

    host: str
    speed_factor: float = 1.0
    dry_run: bool = False
    assume_yes: bool = False
    force: bool = False
    motion: MotionType = "stream"
    waypoint_step: int = 10
    stiffness: tuple[float, ...] = field(default=DEFAULT_STIFFNESS)
    start_tolerance: float = 0.01
    approach_speed: float = 0.1
    settle_tolerance: float = 0.002
    settle_velocity: float = 0.01
    settle_timeout: float = 1.0
    hand_timeout: float = 10.0

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host.strip():
            raise ConfigError(f"--host must name the robot's FCI address, got {self.host!r}")
        if not (math.isfinite(self.speed_factor) and 0.0 < self.speed_factor <= 1.0):
            raise ConfigError(f"--speed-factor must lie in (0, 1], got {self.speed_factor!r}")
        if self.motion not in MOTION_TYPES:
            raise ConfigError(f"--motion {self.motion!r} is not a motion type; valid: "
                              f"{', '.join(MOTION_TYPES)}")
        if not (isinstance(self.waypoint_step, int) and 1 <= self.waypoint_step <= 1000):
            raise ConfigError(f"--waypoint-step must be an integer in [1, 1000] ms, "
                              f"got {self.waypoint_step!r}")
        k = np.asarray(self.stiffness, dtype=np.float64)
        if k.shape != (7,) or not np.all(np.isfinite(k)) or np.any(k <= 0) or np.any(k > 14250.0):
            raise ConfigError(f"stiffness must be 7 numbers in (0, 14250] Nm/rad, got {self.stiffness!r}")
        for name, value, high in (("start_tolerance", self.start_tolerance, 0.5),
                                  ("settle_tolerance", self.settle_tolerance, 0.1),
                                  ("settle_velocity", self.settle_velocity, 1.0),
                                  ("settle_timeout", self.settle_timeout, 60.0),
                                  ("hand_timeout", self.hand_timeout, 600.0)):
            if not (math.isfinite(value) and 0.0 < value <= high):
                raise ConfigError(f"{name} must lie in (0, {high}], got {value!r}")
        if not (math.isfinite(self.approach_speed) and 0.0 < self.approach_speed <= 1.0):
            raise ConfigError(f"approach_speed must lie in (0, 1], got {self.approach_speed!r}")

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dictionary (for the report and the log header)."""
        return {
            "host": self.host, "speed_factor": self.speed_factor, "dry_run": self.dry_run,
            "assume_yes": self.assume_yes, "force": self.force, "motion": self.motion,
            "waypoint_step": self.waypoint_step, "stiffness": list(self.stiffness),
            "start_tolerance": self.start_tolerance, "approach_speed": self.approach_speed,
            "settle_tolerance": self.settle_tolerance, "settle_velocity": self.settle_velocity,
            "settle_timeout": self.settle_timeout, "hand_timeout": self.hand_timeout,
        }
