"""JointTrajectory: 1 kHz joint samples per arm segment, with gripper actions between segments."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction
from franka_icem.joint_path import SEGMENT_KINDS, SegmentKind

__all__ = [
    "SAMPLE_PERIOD",
    "TRAJECTORY_FORMAT",
    "JointTrajectory",
    "TrajectorySegment",
    "load_trajectory_json",
    "recorded_segment_kinds",
    "save_trajectory_json",
]

TRAJECTORY_FORMAT = "franka-icem/joint-trajectory/1"

SAMPLE_PERIOD = 0.001
"""The FR3's command period [s] (1 kHz)."""

Array = NDArray[np.float64]


def recorded_segment_kinds(metadata: Any, n: int) -> tuple[SegmentKind, ...] | None:
    """The segment kinds a trajectory's metadata records (``retime.segments[i].kind``, as
    :func:`franka_icem.timing.retime.retime` writes it and every format with metadata keeps it).

    Args:
        metadata: the trajectory's metadata.
        n: its number of segments.

    Returns:
        One kind per segment, or None when the metadata does not record all ``n`` of them.
    """
    retime = metadata.get("retime") if isinstance(metadata, dict) else None
    timing = retime.get("segments") if isinstance(retime, dict) else None
    if not (isinstance(timing, list) and len(timing) == n
            and all(isinstance(s, dict) and s.get("kind") in SEGMENT_KINDS for s in timing)):
        return None
    return tuple(s["kind"] for s in timing)


@dataclass(frozen=True)
class TrajectorySegment:
    """One timed arm segment, sampled every 1 ms from rest to rest.

    Attributes:
        q: (N, 7) [rad] commanded positions; row k is at time k * 1 ms from the segment start.
        dq: (N, 7) [rad/s] commanded velocities.
        ddq: (N, 7) [rad/s^2] commanded accelerations.
        kind: the path segment's kind (``"move"`` or ``"follow"``), or None when unknown (a file
            that does not record it). Not part of :meth:`to_dict`: files keep it in the
            trajectory's retiming metadata, which :class:`JointTrajectory` reads it back from.
    """

    q: Array
    dq: Array
    ddq: Array
    kind: SegmentKind | None = None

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
        if self.kind is not None and self.kind not in SEGMENT_KINDS:
            raise TrajectoryFormatError(f"segment kind must be one of {', '.join(SEGMENT_KINDS)} or None, "
                                        f"got {self.kind!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return {"q": self.q.tolist(), "dq": self.dq.tolist(), "ddq": self.ddq.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrajectorySegment:
        """Inverse of :meth:`to_dict`.

        Raises:
            TrajectoryFormatError: on a missing field or bad shapes.
        """
        try:
            return cls(
                q=np.asarray(data["q"], dtype=np.float64),
                dq=np.asarray(data["dq"], dtype=np.float64),
                ddq=np.asarray(data["ddq"], dtype=np.float64),
            )
        except KeyError as exc:
            raise TrajectoryFormatError(
                f"trajectory segment is missing the field {exc.args[0]!r}"
            ) from exc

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
        kinds = recorded_segment_kinds(self.metadata, n)
        if kinds is not None and any(seg.kind is None for seg in self.segments):
            object.__setattr__(self, "segments", tuple(
                seg if seg.kind is not None else replace(seg, kind=kind)
                for seg, kind in zip(self.segments, kinds, strict=True)))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the ``json`` file format)."""
        return {
            "format": TRAJECTORY_FORMAT,
            "sample_period": SAMPLE_PERIOD,
            "initial_gripper_width": float(self.initial_gripper_width),
            "segments": [seg.to_dict() for seg in self.segments],
            "gripper_actions": [g.to_dict() for g in self.gripper_actions],
            "metadata": self.metadata,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JointTrajectory:
        """Inverse of :meth:`to_dict`.

        Raises:
            TrajectoryFormatError: on a missing field, an unknown format tag or another sample
                period.
        """
        if data.get("format") != TRAJECTORY_FORMAT:
            raise TrajectoryFormatError(
                f"not a franka-icem trajectory: format is {data.get('format')!r}, "
                f"expected {TRAJECTORY_FORMAT!r}"
            )
        if data.get("sample_period", SAMPLE_PERIOD) != SAMPLE_PERIOD:
            raise TrajectoryFormatError(
                f"trajectory sample_period is {data.get('sample_period')!r} s, expected {SAMPLE_PERIOD}"
            )
        try:
            return cls(
                segments=tuple(TrajectorySegment.from_dict(seg) for seg in data["segments"]),
                gripper_actions=tuple(GripperAction.from_dict(g) for g in data["gripper_actions"]),
                initial_gripper_width=float(data.get("initial_gripper_width", 0.08)),
                metadata=dict(data.get("metadata", {})),
            )
        except KeyError as exc:
            raise TrajectoryFormatError(f"trajectory is missing the field {exc.args[0]!r}") from exc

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


def save_trajectory_json(traj: JointTrajectory, file: str | Path) -> Path:
    """Write ``traj`` as JSON atomically.

    Returns:
        The file written.
    """
    from franka_icem.io_utils import atomic_write_text

    file = Path(file)
    atomic_write_text(file, json.dumps(traj.to_dict(), allow_nan=False))
    return file


def load_trajectory_json(file: str | Path) -> JointTrajectory:
    """Read a trajectory written by :func:`save_trajectory_json`.

    Raises:
        TrajectoryFormatError: if the file is missing, not JSON, or not a trajectory.
    """
    from franka_icem.io_utils import load_json_input

    file = Path(file)
    data = load_json_input(file, "trajectory file")
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"trajectory file {str(file)!r} does not hold a JSON object")
    return JointTrajectory.from_dict(data)
