"""Franka Hand actions: blocking calls that sit between arm segments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from franka_icem.errors import ConfigError

__all__ = [
    "HAND_MAX_FORCE",
    "HAND_MAX_SPEED",
    "HAND_MAX_WIDTH",
    "GripperAction",
    "GripperEventRecord",
    "gripper_events_from_metadata",
]

HAND_MAX_WIDTH = 0.08
"""Franka Hand stroke [m] (both fingers together)."""
HAND_MAX_SPEED = 0.1
"""Franka Hand speed limit [m/s]."""
HAND_MAX_FORCE = 70.0
"""Franka Hand continuous grasp force [N]."""


@dataclass(frozen=True)
class GripperAction:
    """One Franka Hand call: ``move(width, speed)`` or ``grasp(width, speed, force, eps_in, eps_out)``.

    Attributes:
        kind: ``"move"`` (open to a width) or ``"grasp"`` (close on an object with force).
        width: target opening [m], in [0, 0.08].
        speed: finger speed [m/s], in (0, 0.1].
        force: grasp force [N], in [0, 70]; 0 for ``move``.
        epsilon_inner, epsilon_outer: grasp tolerances [m] on the width.
        duration: expected duration [s] for which the arm holds still.
    """

    kind: Literal["move", "grasp"]
    width: float
    speed: float = 0.05
    force: float = 0.0
    epsilon_inner: float = 0.005
    epsilon_outer: float = 0.08
    duration: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ("move", "grasp"):
            raise ConfigError(f"gripper action kind must be 'move' or 'grasp', got {self.kind!r}")
        if not (np.isfinite(self.width) and 0.0 <= self.width <= HAND_MAX_WIDTH):
            raise ConfigError(f"gripper width must lie in [0, {HAND_MAX_WIDTH}] m, got {self.width!r}")
        if not (np.isfinite(self.speed) and 0.0 < self.speed <= HAND_MAX_SPEED):
            raise ConfigError(
                f"gripper speed must lie in (0, {HAND_MAX_SPEED}] m/s, got {self.speed!r}"
            )
        if not (np.isfinite(self.force) and 0.0 <= self.force <= HAND_MAX_FORCE):
            raise ConfigError(f"gripper force must lie in [0, {HAND_MAX_FORCE}] N, got {self.force!r}")
        if self.kind == "move" and self.force != 0.0:
            raise ConfigError(f"a 'move' action has no force, got force={self.force!r}")
        if not (np.isfinite(self.duration) and self.duration >= 0.0):
            raise ConfigError(f"gripper duration must be >= 0 s, got {self.duration!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {
            "kind": self.kind,
            "width": self.width,
            "speed": self.speed,
            "force": self.force,
            "epsilon_inner": self.epsilon_inner,
            "epsilon_outer": self.epsilon_outer,
            "duration": self.duration,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GripperAction:
        """Inverse of :meth:`to_dict`."""
        return cls(
            kind=data["kind"],
            width=float(data["width"]),
            speed=float(data.get("speed", 0.05)),
            force=float(data.get("force", 0.0)),
            epsilon_inner=float(data.get("epsilon_inner", 0.005)),
            epsilon_outer=float(data.get("epsilon_outer", 0.08)),
            duration=float(data.get("duration", 1.0)),
        )


@dataclass(frozen=True)
class GripperEventRecord:
    """Where the IK put a gripper action in the plan, as a joint path's metadata records it
    (``metadata["ik"]["events"]``, one per change of the gripper command).

    Attributes:
        waypoint: plan waypoint (row of the plan's ``tcp``) where the arm stops for the action.
        close: True for closing, False for opening; None where the record does not say.
        width: [m] target width of the action; None where the record does not say.
    """

    waypoint: int
    close: bool | None = None
    width: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The metadata entry (the on-disk form)."""
        return {"waypoint": self.waypoint, "close": self.close, "width": self.width}

    @classmethod
    def from_dict(cls, data: Any) -> GripperEventRecord:
        """Inverse of :meth:`to_dict`; only ``waypoint`` is required (an integer or anything
        ``int()`` takes); a ``close`` that is not a bool or a ``width`` that is not a number reads as None.

        Raises:
            KeyError, TypeError, ValueError: for an entry without a usable ``waypoint``.
        """
        waypoint = int(data["waypoint"])
        close = data.get("close")
        width = data.get("width")
        return cls(
            waypoint=waypoint,
            close=close if isinstance(close, bool) else None,
            width=width if isinstance(width, int | float) and not isinstance(width, bool) else None,
        )


def gripper_events_from_metadata(metadata: Any) -> tuple[GripperEventRecord, ...] | None:
    """The gripper events a trajectory's provenance records (``metadata["ik"]["events"]``), or
    None when it records none or an entry lacks a usable waypoint (files from before the IK
    recorded them, or written by other tools)."""
    ik = metadata.get("ik") if isinstance(metadata, dict) else None
    events = ik.get("events") if isinstance(ik, dict) else None
    if not isinstance(events, list):
        return None
    try:
        return tuple(GripperEventRecord.from_dict(e) for e in events)
    except (AttributeError, KeyError, TypeError, ValueError):
        return None
