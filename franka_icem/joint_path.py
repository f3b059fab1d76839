"""JointPath: the IK's output, a geometric joint path cut into arm segments at gripper events."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction

__all__ = ["JointPath", "PathSegment"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PathSegment:
    """One arm motion between two rests, not yet timed.

    Attributes:
        q: (M, 7) [rad] joint waypoints, densified so successive rows are close.
        kind: ``"move"`` (state-to-state move, e.g. from the start configuration to the plan's
            first pose; retimed point-to-point) or ``"follow"`` (path following; retimed along
            the whole path).
        tcp_target: (M, 3) [m] the TCP position each waypoint was asked to reach (NaN rows for
            waypoints with no Cartesian target, e.g. inside a joint-space move).
        plan_index: (M,) [-] the plan step (fractional while densified) each waypoint belongs to.
    """

    q: Array
    kind: Literal["move", "follow"]
    tcp_target: Array
    plan_index: Array

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 7 or q.shape[0] < 2:
            raise TrajectoryFormatError(f"segment q must have shape (M>=2, 7), got {q.shape}")
        tgt = np.asarray(self.tcp_target, dtype=np.float64)
        idx = np.asarray(self.plan_index, dtype=np.float64)
        if tgt.shape != (q.shape[0], 3):
            raise TrajectoryFormatError(f"tcp_target must have shape ({q.shape[0]}, 3), got {tgt.shape}")
        if idx.shape != (q.shape[0],):
            raise TrajectoryFormatError(f"plan_index must have shape ({q.shape[0]},), got {idx.shape}")
        if self.kind not in ("move", "follow"):
            raise TrajectoryFormatError(f"segment kind must be 'move' or 'follow', got {self.kind!r}")
        if not np.all(np.isfinite(q)):
            raise TrajectoryFormatError("segment q contains NaN or inf")
        for name, arr in (("q", q), ("tcp_target", tgt), ("plan_index", idx)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class JointPath:
    """An untimed joint path: arm segments with gripper actions between them.

    ``gripper_actions[i]`` runs after ``segments[i]`` (so there are ``len(segments) - 1`` of them,
    or as many as segments when the path ends with a gripper action).

    Attributes:
        segments: the arm segments in order; each ends at rest.
        gripper_actions: the Franka Hand calls between segments.
        initial_gripper_width: finger opening [m] at the start.
        metadata: provenance (source plan hash, IK backend and settings, tracking report).
    """

    segments: tuple[PathSegment, ...]
    gripper_actions: tuple[GripperAction, ...]
    initial_gripper_width: float = 0.08
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.segments:
            raise TrajectoryFormatError("a joint path needs at least one segment")
        n = len(self.segments)
        if len(self.gripper_actions) not in (n - 1, n):
            raise TrajectoryFormatError(
                f"{n} segments need {n - 1} or {n} gripper actions, got {len(self.gripper_actions)}"
            )
