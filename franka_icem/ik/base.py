"""What every differential-IK backend provides, and the per-waypoint tracking report."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import IKError

__all__ = [
    "IKBackend",
    "IKStep",
    "TrackingError",
    "TrackingReport",
    "orientation_error",
]

Array = NDArray[np.float64]


def orientation_error(rot: Array, target: Array) -> float:
    """Geodesic angle [rad] between two rotation matrices (3, 3), accurate near 0 and pi."""
    e = target.T @ rot
    sin = 0.5 * float(np.linalg.norm([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]]))
    cos = 0.5 * (float(np.trace(e)) - 1.0)
    return float(np.arctan2(sin, cos))


@dataclass(frozen=True)
class IKStep:
    """Result of driving the IK towards one target.

    Attributes:
        q: (7,) [rad] configuration reached.
        position: (3,) [m] TCP position reached.
        position_error: [m] distance from the target position.
        orientation_error: [rad] angle from the target orientation.
        iterations: differential-IK iterations used.
    """

    q: Array
    position: Array
    position_error: float
    orientation_error: float
    iterations: int


class IKBackend(Protocol):
    """A differential-IK solver that moves one configuration continuously towards targets.

    Backends are stateful: :meth:`solve` starts from the configuration the previous call (or
    :meth:`reset`) left, so successive targets give a continuous path and never a fresh global
    IK solution.
    """

    name: str

    def reset(self, q: Array) -> None:
        """Set the current configuration (7,) [rad]."""
        ...

    @property
    def q(self) -> Array:
        """(7,) [rad] the current configuration (a copy)."""
        ...

    def solve(
        self, position: Array, rotation: Array, avoid_obstacles: bool = True, min_iterations: int = 0,
    ) -> IKStep:
        """Iterate from the current configuration towards the TCP pose until it is reached
        (``config.convergence`` of the tolerances) or ``config.max_iterations`` have run.

        A target already within the convergence band is not chased (no iteration runs).

        Args:
            position: (3,) [m] target TCP position in the base frame.
            rotation: (3, 3) target TCP orientation in the base frame.
            avoid_obstacles: whether the obstacle constraint is active (off only where the
                iterations themselves are not executed, e.g. when seeking the first pose).
            min_iterations: iterations that run even once the target is reached, so the
                posture task settles the null space (only where they are not executed).

        Raises:
            IKError: if the solver finds no step.
        """
        ...

    def tcp_pose(self, q: Array) -> tuple[Array, Array]:
        """Forward kinematics (does not change the current configuration).

        Returns:
            (position (3,) [m], rotation (3, 3)) of the TCP.
        """
        ...

    def obstacle_distance(self, q: Array) -> tuple[float, str]:
        """Smallest distance [m] between the arm and an obstacle at ``q``, and the pair's name
        (``inf`` and ``""`` without obstacles)."""
        ...


@dataclass(frozen=True)
class TrackingReport:
    """How closely the IK followed the plan, per plan waypoint.

    Attributes:
        plan_index: (K,) [-] plan waypoint (row of ``CartesianPlan.tcp``) of each entry.
        target: (K, 3) [m] TCP position the plan asks for.
        reached: (K, 3) [m] TCP position the IK reached.
        position_error: (K,) [m] |reached - target|.
        orientation_error: (K,) [rad] angle between the reached and the target orientation.
        tolerance_pos: [m] position tolerance.
        tolerance_rot: [rad] orientation tolerance.
        max_densified_position_error: [m] largest position error over every IK target,
            densified ones included.
        max_densified_orientation_error: [rad] the same for orientation.
        min_obstacle_distance: [m] smallest arm-obstacle distance over the waypoints.
        held_back: (K,) [-] True where the obstacle constraint held the arm back from the
            target; such a waypoint may miss it by up to ``obstacle_tolerance_pos``.
        obstacle_tolerance_pos: [m] position tolerance at held-back waypoints.
        violations: what went wrong, one sentence each (empty when the plan was followed).
    """

    plan_index: Array
    target: Array
    reached: Array
    position_error: Array
    orientation_error: Array
    tolerance_pos: float
    tolerance_rot: float
    max_densified_position_error: float = 0.0
    max_densified_orientation_error: float = 0.0
    min_obstacle_distance: float = float("inf")
    held_back: NDArray[np.bool_] | None = None
    obstacle_tolerance_pos: float = 0.0
    violations: tuple[str, ...] = ()

    @property
    def allowed_position_error(self) -> Array:
        """(K,) [m] the position tolerance that applies at each waypoint."""
        allowed = np.full(self.position_error.shape, self.tolerance_pos)
        if self.held_back is not None and self.held_back.shape == allowed.shape:
            allowed[self.held_back] = max(self.tolerance_pos, self.obstacle_tolerance_pos)
        return allowed

    @property
    def passed(self) -> bool:
        """True when every waypoint is within tolerance and nothing was violated."""
        return (
            not self.violations
            and bool(np.all(self.position_error <= self.allowed_position_error))
            and bool(np.all(self.orientation_error <= self.tolerance_rot))
        )

    @property
    def max_position_error(self) -> float:
        """[m] worst position error over the plan's waypoints."""
        return float(np.max(self.position_error)) if self.position_error.size else 0.0

    @property
    def max_orientation_error(self) -> float:
        """[rad] worst orientation error over the plan's waypoints."""
        return float(np.max(self.orientation_error)) if self.orientation_error.size else 0.0

    def summary(self) -> dict[str, Any]:
        """Small JSON-ready summary (for metadata and the CLI)."""
        worst = int(np.argmax(self.position_error)) if self.position_error.size else -1
        return {
            "passed": self.passed,
            "waypoints": int(self.plan_index.size),
            "max_position_error_m": self.max_position_error,
            "max_orientation_error_deg": float(np.rad2deg(self.max_orientation_error)),
            "worst_waypoint": int(self.plan_index[worst]) if worst >= 0 else None,
            "max_densified_position_error_m": self.max_densified_position_error,
            "max_densified_orientation_error_deg": float(
                np.rad2deg(self.max_densified_orientation_error)
            ),
            "min_obstacle_distance_m": (
                None if not np.isfinite(self.min_obstacle_distance) else self.min_obstacle_distance
            ),
            "tolerance_pos_m": self.tolerance_pos,
            "held_back_waypoints": (
                [] if self.held_back is None
                else self.plan_index[self.held_back].astype(int).tolist()
            ),
            "obstacle_tolerance_pos_m": self.obstacle_tolerance_pos,
            "tolerance_rot_deg": float(np.rad2deg(self.tolerance_rot)),
            "violations": list(self.violations),
        }

    def to_dict(self) -> dict[str, Any]:
        """Summary plus the per-waypoint arrays."""
        out = self.summary()
        out.update(
            plan_index=self.plan_index.astype(int).tolist(),
            target=self.target.tolist(),
            reached=self.reached.tolist(),
            position_error=self.position_error.tolist(),
            orientation_error=self.orientation_error.tolist(),
        )
        return out


class TrackingError(IKError):
    """The IK could not follow the plan; names the waypoint and carries what was tracked.

    Attributes:
        waypoint: plan waypoint index (row of ``CartesianPlan.tcp``), or None.
        report: the tracking report up to the failure, or None.
    """

    def __init__(self, message: str, waypoint: int | None = None,
                 report: TrackingReport | None = None) -> None:
        super().__init__(message)
        self.waypoint = waypoint
        self.report = report
