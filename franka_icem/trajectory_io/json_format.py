"""The ``json`` format: everything, segment by segment, at full double precision.

Layout::

    {"format": "franka-icem/joint-trajectory/1", "sample_period": 0.001,
     "joint_names": ["fr3_joint1", ...], "initial_gripper_width": 0.08,
     "segments": [{"start_time": 0.0, "q": [[...7], ...], "dq": [...], "ddq": [...]}, ...],
     "gripper_actions": [{"kind": "grasp", "width": ..., ...}, ...],
     "metadata": {...}}

This is :meth:`JointTrajectory.to_dict` (the same file ``save_trajectory_json`` writes) plus
``joint_names`` and each segment's ``start_time``, its first sample on the timeline (see
:mod:`franka_icem.trajectory_io.timeline`). Numbers are written with Python's shortest
round-trip representation, so a round trip is exact; NaN and infinity are refused (strict JSON).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError, TrajectoryFormatError
from franka_icem.io_utils import load_json_input
from franka_icem.joint_trajectory import TRAJECTORY_FORMAT, JointTrajectory
from franka_icem.limits import ARM_JOINT_NAMES
from franka_icem.trajectory_io._plain import plain
from franka_icem.trajectory_io.timeline import Timeline, timeline_from_trajectory

__all__ = ["JSON_FORMAT", "format_json", "read_json", "trajectory_from_dict", "trajectory_to_dict"]

JSON_FORMAT = TRAJECTORY_FORMAT


def trajectory_to_dict(
    traj: JointTrajectory, joint_names: tuple[str, ...] = ARM_JOINT_NAMES
) -> dict[str, Any]:
    """JSON-ready dictionary of a trajectory (the ``json`` format).

    :meth:`JointTrajectory.to_dict` plus the joint names and each segment's start time on the
    timeline; :meth:`JointTrajectory.from_dict` (and ``load_trajectory_json``) read it back.
    """
    data = traj.to_dict()
    timeline = timeline_from_trajectory(traj)
    for seg, (first, _) in zip(data["segments"], timeline.segment_rows(), strict=True):
        seg["start_time"] = float(timeline.t[first])
    data["joint_names"] = list(joint_names)
    data["metadata"] = plain(traj.metadata)
    return data


def trajectory_from_dict(
    data: dict[str, Any], source: str = "<memory>"
) -> tuple[JointTrajectory, tuple[str, ...]]:
    """Inverse of :func:`trajectory_to_dict`; also returns the joint names as written.

    Raises:
        TrajectoryFormatError: on a wrong format tag, a missing field or a bad shape, naming
            ``source``.
    """
    try:
        traj = JointTrajectory.from_dict(data)
    except (TrajectoryFormatError, ConfigError, TypeError, ValueError) as exc:
        raise TrajectoryFormatError(f"{source}: {exc}") from exc
    names = tuple(str(n) for n in data.get("joint_names", ARM_JOINT_NAMES))
    if len(names) != 7:
        raise TrajectoryFormatError(f"{source}: joint_names must list 7 names, got {list(names)}")
    return traj, names


def format_json(traj: JointTrajectory) -> str:
    """The text of a ``json`` file (strict JSON: non-finite numbers are refused).

    Raises:
        TrajectoryFormatError: when the trajectory holds NaN or infinity.
    """
    try:
        return json.dumps(trajectory_to_dict(traj), separators=(",", ":"), allow_nan=False) + "\n"
    except ValueError as exc:
        raise TrajectoryFormatError(f"cannot write json: {exc} (the trajectory holds NaN or inf)") from exc


def read_json(path: str | Path) -> Timeline:
    """Read a ``json`` trajectory file as a :class:`Timeline`.

    Raises:
        TrajectoryFormatError: when the file is not JSON (with line and column) or not a
            trajectory.
    """
    path = Path(path)
    data = load_json_input(path, "trajectory file")
    if not isinstance(data, dict):
        raise TrajectoryFormatError(f"{path}: expected a JSON object, got {type(data).__name__}")
    traj, names = trajectory_from_dict(data, str(path))
    starts: list[float | None] = []
    for k, seg in enumerate(data["segments"]):
        start = seg.get("start_time") if isinstance(seg, dict) else None
        try:
            starts.append(None if start is None else float(start))
        except (TypeError, ValueError):
            raise TrajectoryFormatError(f"{path}: segments[{k}].start_time must be a number [s], got "
                                        f"{start!r}") from None
    stated = tuple(starts) if any(s is not None for s in starts) else None
    return dataclasses.replace(timeline_from_trajectory(traj, source=str(path)), joint_names=names,
                               fmt="json", segment_start_times=stated)
