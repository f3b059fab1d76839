"""Pre-flight checks of ``execute``: is this file the validated export, and where is the arm?

Nothing here talks to the robot: :func:`check_trajectory_file` reads the file and its manifest,
:func:`start_offset` compares a measured configuration with the trajectory's start.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ExecutionRefused, TrajectoryFormatError
from franka_icem.export.manifest import load_manifest, manifest_path, verify_manifest
from franka_icem.io_utils import sha256_file
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.limits import ARM_JOINT_NAMES, FR3_LIMITS
from franka_icem.trajectory_io import read_trajectory

__all__ = ["PreflightResult", "StartOffset", "check_trajectory_file", "start_offset"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PreflightResult:
    """A trajectory file that may be executed.

    Attributes:
        path: the trajectory file.
        trajectory: its contents.
        manifest: the export manifest beside it (None when missing and overridden).
        overrides: what ``--force`` let through (empty for a validated, matching export).
    """

    path: Path
    trajectory: JointTrajectory
    manifest: dict[str, Any] | None
    overrides: tuple[str, ...]


def _manifest_problems(path: Path) -> tuple[dict[str, Any] | None, list[str]]:
    mpath = manifest_path(path)
    if not mpath.is_file():
        return None, [f"{path} has no export manifest ({mpath.name}); export it with "
                      f"'franka-icem export --trajectory {path}'"]
    try:
        manifest = load_manifest(mpath)
    except TrajectoryFormatError as exc:
        return None, [str(exc)]
    problems: list[str] = []
    status = manifest.get("status")
    if status != "validated" or manifest.get("validation_passed") is not True:
        problems.append(f"{mpath.name} says status {status!r}, not 'validated'")
    listed = {(mpath.parent / str(f.get("path", ""))).resolve(): f for f in manifest.get("files", [])}
    entry = listed.get(path.resolve())
    if entry is None:
        problems.append(f"{mpath.name} does not list {path.name}")
    elif sha256_file(path) != entry.get("sha256"):
        problems.append(f"{path.name} differs from the file the manifest validated (sha256)")
    problems.extend(p for p in verify_manifest(mpath) if not p.startswith(str(path)))
    return manifest, problems


def check_trajectory_file(path: str | Path, force: bool = False) -> PreflightResult:
    """Read a trajectory file and make sure it is the validated export its manifest describes.

    Args:
        path: the trajectory file (any format ``franka-icem export`` writes).
        force: accept a missing, failed or mismatching manifest; each problem becomes an override
            (logged as a warning and recorded by the caller).

    Raises:
        ExecutionRefused: when the file is missing, does not read as a trajectory, or (without
            ``force``) its manifest is missing, not ``validated`` or its hashes do not match.
    """
    path = Path(path)
    if not path.is_file():
        raise ExecutionRefused(f"trajectory file {str(path)!r} does not exist")
    manifest, problems = _manifest_problems(path)
    if problems and not force:
        raise ExecutionRefused(f"refusing to execute {path}: {problems[0]}"
                               + (f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else "")
                               + "; --force overrides")
    for p in problems:
        logger.warning("override (--force): %s", p)
    try:
        traj = read_trajectory(path)
    except TrajectoryFormatError as exc:
        raise ExecutionRefused(f"refusing to execute {path}: {exc}") from exc
    q_all = np.concatenate([s.q for s in traj.segments])
    outside = np.flatnonzero(np.any((q_all < FR3_LIMITS.q_min) | (q_all > FR3_LIMITS.q_max), axis=0))
    if outside.size:
        raise ExecutionRefused(f"refusing to execute {path}: {ARM_JOINT_NAMES[int(outside[0])]} leaves "
                               "the FR3's joint range (the file cannot be a validated export)")
    return PreflightResult(path=path, trajectory=traj, manifest=manifest, overrides=tuple(problems))


@dataclass(frozen=True)
class StartOffset:
    """How far the robot is from a trajectory's start.

    Attributes:
        difference: (7,) [rad] measured minus start.
        joint: index of the joint with the largest absolute difference.
    """

    difference: Array

    @property
    def joint(self) -> int:
        return int(np.argmax(np.abs(self.difference)))

    @property
    def max_abs(self) -> float:
        """[rad] largest absolute joint difference."""
        return float(np.max(np.abs(self.difference)))

    def describe(self) -> str:
        j = self.joint
        return (f"{ARM_JOINT_NAMES[j]} is {self.difference[j]:+.4f} rad from the trajectory's start "
                f"(largest of 7; {self.max_abs * 1e3:.1f} mrad)")


def start_offset(q_measured: Array, q_start: Array) -> StartOffset:
    """Difference between the robot's configuration and the trajectory's start.

    Raises:
        ExecutionRefused: when ``q_measured`` is not 7 finite numbers.
    """
    q = np.asarray(q_measured, dtype=np.float64).reshape(-1)
    if q.shape != (7,) or not np.all(np.isfinite(q)):
        raise ExecutionRefused(f"the robot reported an invalid joint state {q_measured!r}")
    return StartOffset(difference=q - np.asarray(q_start, dtype=np.float64))
