"""The ``json`` format: everything, segment by segment, at full double precision.

Layout::

    {"format": "franka-icem/joint-trajectory/1", "sample_period": 0.001,
     "joint_names": ["fr3_joint1", ...], "initial_gripper_width": 0.08,
     "segments": [{"start_time": 0.0, "q": [[...7], ...], "dq": [...], "ddq": [...]}, ...],
     "gripper_actions": [{"kind": "grasp", "width": ..., ...}, ...],
     "metadata": {...}}

``start_time`` is the segment's first sample on the timeline (see
:mod:`franka_icem.trajectory_io.timeline`). Numbers are written with Python's shortest
round-trip representation, so a round trip is exact; non-finite numbers are written as the
JavaScript literals ``NaN`` / ``Infinity`` that Python's json module reads back.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from franka_icem.errors import TrajectoryFormatError
from franka_icem.gripper import GripperAction
from franka_icem.joint_trajectory import SAMPLE_PERIOD, JointTrajectory, TrajectorySegment
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.trajectory_io._plain import plain
from franka_icem.trajectory_io.timeline import Timeline, timeline_from_trajectory

__all__ = ["JSON_FORMAT", "format_json", "read_json", "trajectory_from_dict", "trajectory_to_dict"]

JSON_FORMAT = "franka-icem/joint-trajectory/1"


def trajectory_to_dict(
    traj: JointTrajectory, joint_names: tuple[str, ...] = ARM_JOINT_NAMES
) -> dict[str, Any]:
    """JSON-ready dictionary of a trajectory (the ``json`` format)."""
    timeline = timeline_from_trajectory(traj)
    starts = [float(timeline.t[a]) for a, _ in timeline.segment_rows()]
    return {
        "format": JSON_FORMAT,
        "sample_period": SAMPLE_PERIOD,
        "joint_names": list(joint_names),
        "initial_gripper_width": traj.initial_gripper_width,
        "segments": [
            {"start_time": start, "q": s.q.tolist(), "dq": s.dq.tolist(), "ddq": s.ddq.tolist()}
            for start, s in zip(starts, traj.segments, strict=True)
        ],
        "gripper_actions": [a.to_dict() for a in traj.gripper_actions],
        "metadata": plain(traj.metadata),
    }


def trajectory_from_dict(
    data: dict[str, Any], source: str = "<memory>"
) -> tuple[JointTrajectory, tuple[str, ...]]:
    """Inverse of :func:`trajectory_to_dict`; also returns the joint names as written.

    Raises:
        TrajectoryFormatError: on a wrong format tag, a missing field or a bad shape.
    """
    if data.get("format") != JSON_FORMAT:
        raise TrajectoryFormatError(
            f"{source}: format is {data.get('format')!r}, expected {JSON_FORMAT!r}"
        )
    period = data.get("sample_period", SAMPLE_PERIOD)
    if period != SAMPLE_PERIOD:
        raise TrajectoryFormatError(f"{source}: sample_period is {period!r}, expected {SAMPLE_PERIOD}")
    try:
        segments = []
        for i, s in enumerate(data["segments"]):
            try:
                segments.append(TrajectorySegment(
                    q=np.asarray(s["q"], dtype=np.float64),
                    dq=np.asarray(s["dq"], dtype=np.float64),
                    ddq=np.asarray(s["ddq"], dtype=np.float64),
                ))
            except (TrajectoryFormatError, ValueError) as exc:
                raise TrajectoryFormatError(f"{source}: segments[{i}]: {exc}") from exc
        actions = []
        for i, a in enumerate(data.get("gripper_actions", [])):
            try:
                actions.append(GripperAction.from_dict(a))
            except (KeyError, TypeError, ValueError) as exc:
                raise TrajectoryFormatError(f"{source}: gripper_actions[{i}]: {exc!r}") from exc
        names = tuple(str(n) for n in data.get("joint_names", ARM_JOINT_NAMES))
        traj = JointTrajectory(
            segments=tuple(segments),
            gripper_actions=tuple(actions),
            initial_gripper_width=float(data.get("initial_gripper_width", 0.08)),
            metadata=dict(data.get("metadata") or {}),
        )
    except KeyError as exc:
        raise TrajectoryFormatError(f"{source}: missing field {exc.args[0]!r}") from exc
    if len(names) != 7:
        raise TrajectoryFormatError(f"{source}: joint_names must list 7 names, got {list(names)}")
    return traj, names


def format_json(traj: JointTrajectory) -> str:
    """The text of a ``json`` file."""
    return json.dumps(trajectory_to_dict(traj), separators=(",", ":")) + "\n"


def read_json(path: str | Path) -> Timeline:
    """Read a ``json`` trajectory file as a :class:`Timeline`.

    Raises:
        TrajectoryFormatError: when the file is not JSON (with line and column) or not a
            trajectory.
    """
    path = Path(path)
    if not path.is_file():
        raise TrajectoryFormatError(f"trajectory file {str(path)!r} does not exist")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise TrajectoryFormatError(f"{path}:{exc.lineno}:{exc.colno}: not valid JSON: {exc.msg}") from exc
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"{path}: expected a JSON object, got {type(data).__name__}")
    traj, names = trajectory_from_dict(data, str(path))
    return dataclasses.replace(timeline_from_trajectory(traj, source=str(path)), joint_names=names,
                               fmt="json")
