"""JointTrajectory: 1 kHz joint samples per arm segment, with gripper actions between segments."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction

__all__ = ["SAMPLE_PERIOD", "JointTrajectory", "TrajectorySegment"]

SAMPLE_PERIOD = 0.001
"""The FR3's command period [s] (1 kHz)."""

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TrajectorySegment:
    """One timed arm segment, sampled every 1 ms from rest to rest.

    Attributes:
        q: (N, 7) [rad] commanded positions; row k is at time k * 1 ms from the segment start.
        dq: (N, 7) [rad/s] commanded velocities.
        ddq: (N, 7) [rad/s^2] commanded accelerations.
    """

    q: Array
    dq: Array
    ddq: Array

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("q", "dq", "ddq"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 7 or arr.shape[0] < 1:
                raise TrajectoryFormatError(f"segment {name} must have shape (N, 7), got {arr.shape}")
            arrays[name] = arr
        if not arrays["q"].shape == arrays["dq"].shape == arrays["ddq"].shape:
            raise TrajectoryFormatError(
                "segment q, dq, ddq must have one shape, got "
                f"{arrays['q'].shape}, {arrays['dq'].shape}, {arrays['ddq'].shape}"
            )
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def num_samples(self) -> int:
        """N."""
        return int(self.q.shape[0])

    @property
    def duration(self) -> float:
        """(N - 1) * 1 ms [s]."""
        return (self.num_samples - 1) * SAMPLE_PERIOD


@dataclass(frozen=True)
class JointTrajectory:
    """An executable FR3 trajectory: timed arm segments and the gripper actions between them.

    ``gripper_actions[i]`` runs after ``segments[i]``; while it runs the arm holds the last sample
    of segment i, and segment i + 1 starts from that same configuration.

    Attributes:
        segments: the 1 kHz arm segments, each starting and ending at rest.
        gripper_actions: Franka Hand calls between segments (``len(segments) - 1`` or
            ``len(segments)`` of them).
        initial_gripper_width: finger opening [m] at the start.
        metadata: provenance (source plan and its hash, limits and margins, retiming settings).
    """

    segments: tuple[TrajectorySegment, ...]
    gripper_actions: tuple[GripperAction, ...] = ()
    initial_gripper_width: float = 0.08
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.segments:
            raise TrajectoryFormatError("a trajectory needs at least one segment")
        n = len(self.segments)
        if len(self.gripper_actions) not in (n - 1, n):
            raise TrajectoryFormatError(
                f"{n} segments need {n - 1} or {n} gripper actions, got {len(self.gripper_actions)}"
            )

    @property
    def duration(self) -> float:
        """Arm motion time plus gripper action time [s]."""
        return sum(s.duration for s in self.segments) + sum(
            g.duration for g in self.gripper_actions
        )

    @property
    def start_q(self) -> Array:
        """(7,) [rad] the first commanded configuration."""
        return self.segments[0].q[0]

    def concatenated(self) -> tuple[Array, Array, Array, Array]:
        """All arm samples back to back with a global 1 ms time base.

        Gripper actions take no samples here (the arm is at rest before and after each); see the
        exporters for timelines that hold the arm still during gripper actions.

        Returns:
            (t (N,) [s], q (N, 7) [rad], dq (N, 7) [rad/s], ddq (N, 7) [rad/s^2]).
        """
        q: Array = np.concatenate([s.q for s in self.segments])
        dq: Array = np.concatenate([s.dq for s in self.segments])
        ddq: Array = np.concatenate([s.ddq for s in self.segments])
        t = np.arange(q.shape[0], dtype=np.float64) * SAMPLE_PERIOD
        return t, q, dq, ddq
