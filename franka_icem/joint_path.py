"""JointPath: the IK's output, a geometric joint path cut into arm segments at gripper events."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction

__all__ = [
    "JOINT_PATH_FORMAT",
    "SEGMENT_KINDS",
    "JointPath",
    "PathSegment",
    "SegmentKind",
    "load_joint_path",
    "save_joint_path",
]

SegmentKind = Literal["move", "follow"]
"""How an arm segment moves: ``"move"`` (state to state) or ``"follow"`` (along the plan's path)."""
SEGMENT_KINDS: tuple[SegmentKind, ...] = ("move", "follow")

JOINT_PATH_FORMAT = "franka-icem/joint-path/1"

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
    kind: SegmentKind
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

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary; rows of ``tcp_target`` without a target become ``null``."""
        return {
            "kind": self.kind,
            "q": self.q.tolist(),
            "tcp_target": [None if np.any(np.isnan(row)) else row.tolist() for row in self.tcp_target],
            "plan_index": self.plan_index.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PathSegment:
        """Inverse of :meth:`to_dict`.

        Raises:
            TrajectoryFormatError: on a missing field or bad shapes.
        """
        try:
            targets = [[np.nan] * 3 if row is None else row for row in data["tcp_target"]]
            return cls(
                q=np.asarray(data["q"], dtype=np.float64),
                kind=data["kind"],
                tcp_target=np.asarray(targets, dtype=np.float64).reshape(-1, 3),
                plan_index=np.asarray(data["plan_index"], dtype=np.float64),
            )
        except KeyError as exc:
            raise TrajectoryFormatError(f"path segment is missing the field {exc.args[0]!r}") from exc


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
        plan_dt: [s] control period of the plan the path follows (``plan_index`` times it is
            the twin's time of a waypoint); None for a path without plan timing.
    """

    segments: tuple[PathSegment, ...]
    gripper_actions: tuple[GripperAction, ...]
    initial_gripper_width: float = 0.08
    metadata: dict[str, Any] = field(default_factory=dict)
    plan_dt: float | None = None

    def __post_init__(self) -> None:
        if not self.segments:
            raise TrajectoryFormatError("a joint path needs at least one segment")
        n = len(self.segments)
        if len(self.gripper_actions) not in (n - 1, n):
            raise TrajectoryFormatError(
                f"{n} segments need {n - 1} or {n} gripper actions, got {len(self.gripper_actions)}"
            )
        if self.plan_dt is not None and not (np.isfinite(self.plan_dt) and self.plan_dt > 0.0):
            raise TrajectoryFormatError(f"plan_dt must be a positive number of seconds, got {self.plan_dt!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the on-disk format)."""
        return {
            "format": JOINT_PATH_FORMAT,
            "initial_gripper_width": float(self.initial_gripper_width),
            "segments": [seg.to_dict() for seg in self.segments],
            "gripper_actions": [g.to_dict() for g in self.gripper_actions],
            "metadata": self.metadata,
            "plan_dt": self.plan_dt,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JointPath:
        """Inverse of :meth:`to_dict`.

        Raises:
            TrajectoryFormatError: on a missing field or an unknown format tag.
        """
        if data.get("format") != JOINT_PATH_FORMAT:
            raise TrajectoryFormatError(
                f"not a franka-icem joint path: format is {data.get('format')!r}, "
                f"expected {JOINT_PATH_FORMAT!r}"
            )
        try:
            return cls(
                segments=tuple(PathSegment.from_dict(seg) for seg in data["segments"]),
                gripper_actions=tuple(GripperAction.from_dict(g) for g in data["gripper_actions"]),
                initial_gripper_width=float(data.get("initial_gripper_width", 0.08)),
                metadata=dict(data.get("metadata", {})),
                plan_dt=None if data.get("plan_dt") is None else float(data["plan_dt"]),
            )
        except KeyError as exc:
            raise TrajectoryFormatError(f"joint path is missing the field {exc.args[0]!r}") from exc


def save_joint_path(path: JointPath, file: str | Path) -> Path:
    """Write ``path`` as JSON atomically.

    Returns:
        The file written.
    """
    from franka_icem.io_utils import atomic_write_text

    file = Path(file)
    atomic_write_text(file, json.dumps(path.to_dict(), allow_nan=False))
    return file


def load_joint_path(file: str | Path) -> JointPath:
    """Read a joint path written by :func:`save_joint_path`.

    Raises:
        TrajectoryFormatError: if the file is missing, not JSON, or not a joint path.
    """
    from franka_icem.io_utils import load_json_input

    file = Path(file)
    data = load_json_input(file, "joint path file")
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"joint path file {str(file)!r} does not hold a JSON object")
    return JointPath.from_dict(data)
